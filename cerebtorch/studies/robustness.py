"""Robustness study: does learning hold when one setting moves? Conditions x mechanisms, each run
with B learners for N trials, side by side.

    python -m cerebtorch.studies.robustness --grid configs/robustness/default.yaml --out DIR \\
        [--config C] [--jobs N] [--learners B] [--trials N] [--seed S]

The grid (:mod:`cerebtorch.studies.robustness_grid`) names dotted config keys with values,
factors, whole fit configs and the mechanisms to compare; ``--config`` gives the base config of
the conditions that name none (default: the library defaults). Conditions run concurrently in
``--jobs`` processes (one torch thread each). Writes into ``--out``:

- ``robustness.json``: every run (its config, its per-learner final hit rates and the summaries of
  :mod:`cerebtorch.studies.robustness_metrics`), the command and the wall time;
- ``robustness.csv`` and ``robustness.md``: one row per (condition, mechanism) / per condition;
- ``robustness.png``: final hit rate per condition, one marker per mechanism, the baseline marked.

The last line printed is the study's wall time (a benchmark line, not a test).
"""

from __future__ import annotations

import json
import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

from cerebtorch.cli_args import OneLineParser
from cerebtorch.runfiles.named_configs import named_config_path
from cerebtorch.studies.robustness_grid import Run, expand, sizes
from cerebtorch.studies.robustness_metrics import condition_metrics
from cerebtorch.studies.robustness_report import figure, markdown, write_csv
from cerebtorch.validation import ConfigError, check_int


def run_condition(run: Run, learners: int, trials: int, seed: int) -> dict:
    """Train ``learners`` learners for ``trials`` trials on ``run``'s config; its summary."""
    import torch

    from cerebtorch.task.config_io import config_from_dict
    from cerebtorch.task.drift import release_drift_s
    from cerebtorch.task.throwing import ThrowingTask

    torch.set_num_threads(1)
    start = time.perf_counter()
    row = {"condition": run.condition, "mechanism": run.mechanism, "baseline": run.baseline, "learners": learners,
           "trials": trials, "seed": seed, "config": run.config}
    if run.refused is not None:
        return {**row, "refused": run.refused, "metrics": None, "wall_s": 0.0}
    config = config_from_dict(run.config, f"condition {run.condition!r}")
    task = ThrowingTask(config, n_learners=learners, seed=seed)
    hits, drift, spikes, heights = [], [], [], []
    prev = None
    t_s = task.swing_batch().t_s
    for _ in range(trials):
        result = task.trial()
        hits.append(result.hit.cpu().numpy())
        heights.append(result.target_height_m.cpu().numpy())
        if result.spikes is not None:
            spikes.append(result.spikes[:, :, 0].sum(1).cpu().numpy())
        if prev is not None:
            drift.append(release_drift_s(prev, result, t_s, config.dt_s).cpu().numpy())
        prev = result
    drift.append(np.full(learners, np.nan))
    metrics = condition_metrics(np.array(hits), task.alpha_per_s.cpu().numpy(), np.array(drift),
                                np.array(spikes) if spikes else None, np.array(heights))
    return {**row, "refused": None, "metrics": metrics, "wall_s": time.perf_counter() - start}


def _worker(args):
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    return run_condition(*args)


def run_grid(runs: list[Run], learners: int, trials: int, seed: int, jobs: int, log=sys.stderr) -> list[dict]:
    """Every run, ``jobs`` at a time in separate processes (1: in this process); in grid order."""
    jobs = max(1, min(jobs, len(runs)))
    if jobs == 1:
        out = []
        for k, run in enumerate(runs):
            out.append(run_condition(run, learners, trials, seed))
            _progress(out[-1], k + 1, len(runs), log)
        return out
    done: dict[int, dict] = {}
    with ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = {pool.submit(_worker, (run, learners, trials, seed)): k for k, run in enumerate(runs)}
        for future in as_completed(futures):
            done[futures[future]] = future.result()
            _progress(done[futures[future]], len(done), len(runs), log)
    return [done[k] for k in range(len(runs))]


def _progress(row: dict, k: int, n: int, log) -> None:
    if row["refused"]:
        print(f"[{k}/{n}] {row['condition']} · {row['mechanism']}: refused by the model: {row['refused']}",
              file=log, flush=True)
        return
    f = row["metrics"]["final_hit"]
    print(f"[{k}/{n}] {row['condition']} · {row['mechanism']}: final hit {f['median']:.2f} (min {f['min']:.2f}), "
          f"{row['wall_s']:.0f} s", file=log, flush=True)


def main(argv: list[str] | None = None) -> int:
    p = OneLineParser(prog="cerebtorch study robustness", description=__doc__.split("\n")[0],
)
    p.add_argument("--grid", default="robustness/default", help="the grid YAML: a file, or a packaged name "
                   "(default: robustness/default, the grid of docs/robustness.md)")
    p.add_argument("--config", default=None, help="base fit config of the conditions that name none")
    p.add_argument("--out", required=True, help="folder for robustness.json/.csv/.md/.png")
    p.add_argument("--jobs", type=int, default=1, help="processes running conditions at once (1..64)")
    p.add_argument("--learners", type=int, default=None, help="learners per condition (default: the grid's, or 16)")
    p.add_argument("--trials", type=int, default=None, help="trials per learner (default: the grid's, or 1000)")
    p.add_argument("--seed", type=int, default=None, help="seed of learner 0 (default: the grid's, or 0)")
    args = p.parse_args(argv)
    try:
        import yaml

        check_int("--jobs", args.jobs, 1, 64)
        grid_path = Path(named_config_path(args.grid))
        try:
            grid = yaml.safe_load(grid_path.read_text())
        except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
            raise ConfigError(f"--grid {grid_path}: cannot be read ({' '.join(str(e).split())})") from None
        if args.config is not None:
            grid = {**grid, "conditions": [c if "config" in c else {**c, "config": args.config}
                                           for c in grid.get("conditions") or [{"name": "defaults"}]]}
        learners, trials, seed = sizes(grid, args.learners, args.trials, args.seed)
        runs = expand(grid, Path.cwd())
    except ConfigError as e:
        print(f"robustness: {e}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    mechanisms = list(dict.fromkeys(r.mechanism for r in runs))
    print(f"robustness: {len(runs)} runs ({len(runs) // len(mechanisms)} conditions x {len(mechanisms)} mechanisms), "
          f"{learners} learners x {trials} trials each, {args.jobs} process(es)", file=sys.stderr, flush=True)
    start = time.perf_counter()
    rows = run_grid(runs, learners, trials, seed, args.jobs)
    wall = time.perf_counter() - start
    command = "python -m cerebtorch.studies.robustness " + " ".join(sys.argv[1:] if argv is None else argv)
    tmp = out / "robustness.json.tmp"
    tmp.write_text(json.dumps({"command": command, "grid": str(args.grid), "wall_s": wall, "jobs": args.jobs,
                               "mechanisms": mechanisms, "runs": rows}, indent=1))
    tmp.replace(out / "robustness.json")
    write_csv(rows, out / "robustness.csv")
    (out / "robustness.md").write_text(markdown(rows, mechanisms))
    figure(rows, mechanisms, out / "robustness.png")
    print(f"wrote {out}/robustness.json, .csv, .md, .png")
    print(f"study wall time: {wall:.0f} s for {len(runs)} runs on {args.jobs} process(es)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
