"""Robustness study: does learning hold when one setting moves? Conditions x release mechanisms from
one or more grids, each run with B learners for N trials.

    cerebtorch study robustness --grid robustness/default [--grid robustness/wide] --out DIR \\
        [--executor local|ray] [--jobs N] [--conditions NAME,...] [--docs docs/robustness.md]
    cerebtorch study robustness --combine DIR1 DIR2 --out DIR [--docs PAGE]    # one report of several runs

A grid (:mod:`cerebtorch.studies.robustness_grid`) names dotted config keys with values, factors,
whole fit configs and the mechanisms to compare; --config is the base config of the conditions
that name none (default: the library defaults). Each (condition, mechanism) is one condition of
the executor, stored in DIR/conditions/ as it finishes: rerunning the same command computes only
what is missing or changed. Writes into DIR: robustness.json (every run: config, per-learner
final hit rates, the summaries), robustness.csv (one row per grid, condition and mechanism),
robustness.md (the report) and robustness.png (a panel per grid); with --docs PAGE, the report
replaces the generated part of PAGE (between its results markers) and the figure and CSV go to
figures/ beside PAGE.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from cerebtorch.studies.study_cli import add_run_options, executor_of, portable, run_study, study_parser
from cerebtorch.validation import ConfigError

RUN = "cerebtorch.studies.robustness_run:run_condition"


def load_grid(name: str, base_config: str | None) -> dict:
    """The grid YAML ``name`` (a file or a packaged name); ``base_config`` becomes the config of
    the conditions that name none."""
    import yaml

    from cerebtorch.runfiles.named_configs import named_config_path

    path = Path(named_config_path(name))
    try:
        grid = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
        raise ConfigError(f"--grid {path}: cannot be read ({' '.join(str(e).split())})") from None
    if base_config is not None and isinstance(grid, dict):
        grid = {**grid, "conditions": [c if "config" in c else {**c, "config": base_config}
                                       for c in grid.get("conditions") or [{"name": "defaults"}]]}
    return grid


def grid_runs(grids: list[str], args) -> tuple[list[tuple], list[dict]]:
    """Every (grid, run, condition) of the grids, the condition None for a config the model
    refuses (a result to report, not to run), and each grid's sizes."""
    from cerebtorch.studies.conditions import Condition
    from cerebtorch.studies.robustness_grid import expand, sizes

    entries, meta = [], []
    for name in grids:
        grid = load_grid(name, args.config)
        learners, trials, seed = sizes(grid, args.learners, args.trials, args.seed)
        shown = Path(name).name if Path(name).is_absolute() else name      # no machine paths in a report
        meta.append({"name": shown, "learners": learners, "trials": trials, "seed": seed})
        for run in expand(grid, Path.cwd()):
            label = f"{run.condition} · {run.mechanism}"
            condition = Condition(
                name=run.condition, label=f"{shown}: {label}" if len(grids) > 1 else label, function=RUN,
                args={"config": run.config, "learners": learners, "trials": trials, "seed": seed,
                      "device": args.device, "prune": None},
                gpus=int(args.device == "cuda"))
            entries.append((shown, run, condition))
    return entries, meta


def run(args, command: str) -> dict:
    """Run (or take from ``--out``) every selected condition; the study's record."""
    from cerebtorch.studies.conditions import select

    executor = executor_of(args)
    grids = args.grid or ["robustness/default"]
    entries, meta = grid_runs(grids, args)
    chosen = {id(c) for c in select([c for _, _, c in entries], args.conditions)}
    entries = [e for e in entries if id(e[2]) in chosen]
    todo = [c for _, run, c in entries if run.refused is None]
    mechanisms = list(dict.fromkeys(run.mechanism for _, run, _ in entries))
    print(f"robustness: {len(entries)} runs of {len(grids)} grid(s), mechanisms {', '.join(mechanisms)}; "
          + "; ".join(f"{m['name']}: {m['learners']} learners x {m['trials']} trials, seed {m['seed']}" for m in meta),
          file=sys.stderr, flush=True)
    args.conditions = None                       # selected above, refused runs included
    start = time.perf_counter()
    records = iter(run_study(todo, args, describe, executor=executor))
    rows = []
    for grid, run, condition in entries:
        size = next(m for m in meta if m["name"] == grid)
        row = {"grid": grid, "condition": run.condition, "mechanism": run.mechanism, "baseline": run.baseline,
               "learners": size["learners"], "trials": size["trials"], "seed": size["seed"], "config": run.config,
               "refused": run.refused, "metrics": None, "cost_ms_per_learner_trial": None, "wall_s": 0.0,
               "cpu_s": 0.0, "host": None}
        if run.refused is None:
            record = next(records)
            result = record["result"]
            row.update(metrics=result["metrics"], cost_ms_per_learner_trial=result["cost_ms_per_learner_trial"],
                       wall_s=record["wall_s"], cpu_s=record["cpu_s"], host=record["host"])
        rows.append(row)
    return {"command": command, "grids": meta, "mechanisms": mechanisms, "executor": args.executor,
            "jobs": args.jobs, "wall_s": time.perf_counter() - start, "runs": rows}


def combine(folders: list[Path], command: str) -> dict:
    """One study of several study folders' ``robustness.json`` (runs of the same grid, condition and
    mechanism: the later folder's)."""
    runs, grids, mechanisms = {}, {}, []
    for folder in folders:
        path = Path(folder) / "robustness.json"
        try:
            data = json.loads(path.read_text())
            for row in data["runs"]:
                runs[(row.get("grid", "robustness/default"), row["condition"], row["mechanism"])] = row
            for g in data.get("grids") or [{"name": "robustness/default"}]:
                grids.setdefault(g["name"], g)
            mechanisms += [m for m in data["mechanisms"] if m not in mechanisms]
        except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as e:
            raise ConfigError(f"--combine {path}: not a robustness study's output ({type(e).__name__}: {e})") from None
    rows = [{**row, "grid": key[0]} for key, row in runs.items()]
    return {"command": command, "grids": list(grids.values()), "mechanisms": mechanisms, "combined": [
        str(f) for f in folders], "wall_s": 0.0, "runs": rows}


def describe(result: dict) -> str:
    """The progress line of one finished condition."""
    if result["metrics"] is None:
        return f"pruned after {result['pruned']['after_trials']} trials (hit rate {result['pruned']['hit_rate']:.2f})"
    f, t = result["metrics"]["final_hit"], result["metrics"]["trials_to_50"]["median"]
    return (f"final hit {f['median']:.2f} (min {f['min']:.2f}), trials to 50 % "
            f"{'never' if t != t else f'{t:.0f}'}, {result['cost_ms_per_learner_trial']:.2f} ms per learner-trial")


def main(argv: list[str] | None = None) -> int:
    p = study_parser("cerebtorch study robustness", __doc__)
    p.add_argument("--grid", action="append", default=None, metavar="GRID",
                   help="a grid YAML, a file or a packaged name; repeat for several grids (a report section "
                        "and a figure panel each); default: robustness/default, the grid of docs/robustness.md")
    p.add_argument("--config", default=None, help="base fit config of the conditions that name none "
                   "(default: the library defaults)")
    p.add_argument("--out", required=True, help="folder for the stored conditions and robustness.json/.csv/.md/.png")
    p.add_argument("--learners", type=int, default=None, help="learners per condition (default: the grid's, or 16)")
    p.add_argument("--trials", type=int, default=None, help="trials per learner (default: the grid's, or 1000)")
    p.add_argument("--seed", type=int, default=None, help="seed of learner 0 (default: the grid's, or 0)")
    p.add_argument("--device", default="cpu", choices=("cpu", "cuda"), help="where each condition's tensors live; "
                   "cuda asks the executor for one GPU per condition")
    p.add_argument("--docs", type=Path, default=None, metavar="PAGE",
                   help="also write the report into PAGE between its results markers (e.g. docs/robustness.md), "
                        "its figure and CSV into figures/ beside it")
    p.add_argument("--combine", nargs="+", type=Path, default=None, metavar="DIR",
                   help="no runs: one report of these study folders' robustness.json, written into --out")
    add_run_options(p)
    args = p.parse_args(argv)
    from cerebtorch.studies.robustness_report import write_report

    out = Path(args.out)
    command = "cerebtorch study robustness " + " ".join(portable(sys.argv[1:] if argv is None else argv))
    if args.combine:
        study = combine(args.combine, command)
    else:
        study = run(args, command)
    write_report(study, out, args.docs)
    print(f"wrote {out}/robustness.json, .csv, .md, .png" + (f" and {args.docs}" if args.docs else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
