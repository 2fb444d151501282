r"""Run every learner of the comparison on the same seeds, and write the comparison into
``docs/comparators.md``.

    python -m cerebtorch.studies.compare                    # every configs/compare/*.yaml, 32 x 1000
    python -m cerebtorch.studies.compare --models gradient surrogate
    python -m cerebtorch.studies.compare --report-only      # re-write the report from the latest runs
    python -m cerebtorch.studies.compare --configs DIR --out RUNS --docs PAGE.md

The comparison set is the YAML files of ``--configs`` (default: ``configs/compare`` of the
checkout the command runs in), one model per file, named by its stem and labelled by the file's
``# label:`` header line (the stem where it has none); what each is told is its learner class's
``observes``, read from the config. Each model is the real entry point, ``cerebtorch fit --config
<file>``, in a subprocess (so each run is what a user gets, with its own TensorBoard events,
``trials.csv``, ``snapshots.pt`` and checkpoint under ``<out>/<name>/version_<N>``); its wall and
CPU time go to ``compare_timing.json`` next to ``trials.csv``. The learners' cost per
learner-trial and memory per learner come from one side-by-side benchmark
(:mod:`cerebtorch.bench.learners`), and the report (:mod:`cerebtorch.studies.compare_report`)
from the runs' files alone, between the ``<!-- results -->`` markers of ``--docs``.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from cerebtorch.validation import ConfigError


@dataclass(frozen=True)
class Model:
    """One learner of the comparison: its config file, label and what it observes."""

    name: str
    config: Path
    label: str
    observes: tuple[str, ...]


def find_checkout(start: Path | None = None) -> Path | None:
    """The cerebtorch checkout holding ``start`` (default: the working directory), or None: the
    first parent with a ``pyproject.toml`` naming cerebtorch and a ``configs/compare`` folder."""
    start = (start or Path.cwd()).resolve()
    for d in (start, *start.parents):
        toml = d / "pyproject.toml"
        if toml.is_file() and 'name = "cerebtorch"' in toml.read_text() and (d / "configs" / "compare").is_dir():
            return d
    return None


def read_model(path: Path) -> Model:
    """A comparison config -> its :class:`Model` (label from ``# label:``, observes from the
    learner class the config selects)."""
    import yaml

    from cerebtorch.task.config_io import config_from_dict

    text = path.read_text()
    label = next((line.split(":", 1)[1].strip() for line in text.splitlines()
                  if line.lstrip("# ").lower().startswith("label:") and line.startswith("#")), path.stem)
    data = yaml.safe_load(text) or {}
    model = data.get("model") if isinstance(data, dict) else None
    if not isinstance(model, dict):
        raise ConfigError(f"{path}: a comparison config needs a 'model' mapping (cerebtorch fit's YAML)")
    learner = config_from_dict(model.get("config"), f"{path.name}: model.config").learner
    return Model(path.stem, path, label or path.stem, tuple(learner.learner_class.observes))


def read_models(configs: Path, names: list[str] | None = None) -> list[Model]:
    """The comparison set: every ``*.yaml`` of ``configs`` in name order, or those ``names``."""
    found = {p.stem: p for p in sorted(configs.glob("*.yaml"))}
    if not found:
        raise ConfigError(f"--configs: no *.yaml in {configs}")
    unknown = [n for n in names or [] if n not in found]
    if unknown:
        raise ConfigError(f"--models: {unknown} not in {configs}; allowed: {sorted(found)}")
    return [read_model(found[n]) for n in (names or list(found))]


def run_model(model: Model, root: Path, n_learners: int, n_trials: int, seed: int, cwd: Path) -> Path:
    """``cerebtorch fit --config <model.config>`` in a subprocess -> its run directory."""
    cmd = [sys.executable, "-m", "cerebtorch", "fit", "--config", str(model.config.resolve()),
           "--run.root", str(root.resolve()), "--run.name", model.name, "--model.n_learners", str(n_learners),
           "--model.n_trials", str(n_trials), "--model.seed", str(seed)]
    # one thread per run unless told otherwise: on a small shared CPU torch's thread pool
    # spinning against other work costs far more than it gains for these small tensors
    env = {"OMP_NUM_THREADS": "1", **os.environ, "PYTHONWARNINGS": "ignore"}
    commit = subprocess.run(["git", "describe", "--always", "--dirty"], cwd=model.config.parent,
                            capture_output=True, text=True).stdout.strip() or None
    start = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    out = proc.stdout.read()
    _, status, usage = os.wait4(proc.pid, 0)            # reap it ourselves: its own CPU time
    proc.returncode = os.waitstatus_to_exitcode(status)
    proc.stdout.close()
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise RuntimeError(f"{model.name}: cerebtorch fit failed ({proc.returncode}):\n{out[-4000:]}")
    match = re.search(r"run directory: (.+)", out)
    if not match:
        raise RuntimeError(f"{model.name}: no run directory in the output:\n{out[-4000:]}")
    run_dir = Path(match.group(1).strip())
    (run_dir / "compare_timing.json").write_text(json.dumps(
        {"wall_s": wall, "cpu_s": usage.ru_utime + usage.ru_stime, "max_rss_kib": usage.ru_maxrss,
         "omp_num_threads": env["OMP_NUM_THREADS"], "git": commit, "n_learners": n_learners,
         "n_trials": n_trials, "seed": seed, "load_average_at_end": os.getloadavg()[0],
         "command": " ".join(cmd[1:])}, indent=1))
    print(f"{model.name}: {wall:.0f} s wall -> {run_dir}", flush=True)
    return run_dir


def latest_run(root: Path, name: str) -> Path | None:
    """The highest ``version_<N>`` under ``root/name`` that holds a trials.csv."""
    versions = sorted((int(p.name.split("_")[1]), p) for p in (Path(root) / name).glob("version_*")
                      if p.name.split("_")[1].isdigit() and (p / "trials.csv").exists())
    return versions[-1][1] if versions else None


def _parser(checkout: Path | None) -> argparse.ArgumentParser:
    here = (lambda *parts: checkout.joinpath(*parts)) if checkout else (lambda *parts: None)
    parser = argparse.ArgumentParser(prog="python -m cerebtorch.studies.compare", allow_abbrev=False,
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--configs", type=Path, default=here("configs", "compare"),
                        help="folder of the comparison's YAML configs (default: the checkout's configs/compare)")
    parser.add_argument("--models", nargs="+", default=None, help="config names (stems) to run; default: all")
    parser.add_argument("--out", type=Path, default=here("runs", "compare"), help="run.root of the runs")
    parser.add_argument("--docs", type=Path, default=here("docs", "comparators.md"), help="the report page")
    parser.add_argument("--figures", type=Path, default=None,
                        help="folder of the report's figures (default: figures/ beside --docs)")
    parser.add_argument("--n-learners", type=int, default=32)
    parser.add_argument("--n-trials", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0, help="learner b gets seed + b, in every model")
    parser.add_argument("--jobs", type=int, default=1, help="runs at a time")
    parser.add_argument("--bench-trials", type=int, default=10,
                        help="trials per repeat of the side-by-side cost benchmark (0: no benchmark)")
    parser.add_argument("--report-only", action="store_true", help="no runs: report the latest run of each model")
    return parser


def main(argv: list[str] | None = None) -> int:
    from cerebtorch.bench.learners import benchmark
    from cerebtorch.studies.compare_report import report

    checkout = find_checkout()
    args = _parser(checkout).parse_args(argv)
    for flag in ("configs", "out", "docs"):
        if getattr(args, flag) is None:
            print(f"--{flag} is required outside a cerebtorch checkout", file=sys.stderr)
            return 2
    try:
        models = read_models(args.configs, args.models)
    except ConfigError as err:
        print(err, file=sys.stderr)
        return 2
    if args.report_only:
        runs = {m.name: latest_run(args.out, m.name) for m in models}
        missing = [n for n, r in runs.items() if r is None]
        if missing:
            print(f"no finished run under {args.out} for {missing}", file=sys.stderr)
            return 1
    else:
        if args.n_learners < 32:
            print("note: fewer than 32 learners per model", file=sys.stderr)
        cwd = checkout or Path.cwd()
        with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            futures = {m.name: pool.submit(run_model, m, args.out, args.n_learners, args.n_trials, args.seed, cwd)
                       for m in models}
            runs = {n: f.result() for n, f in futures.items()}
    bench_path = args.out / "compare_bench.json"
    if args.bench_trials > 0 and not args.report_only:
        bench = benchmark({m.name: m.config for m in models}, n_learners=args.n_learners,
                          n_trials=args.bench_trials)
        bench_path.parent.mkdir(parents=True, exist_ok=True)
        bench_path.write_text(json.dumps(bench, indent=1))
    bench = json.loads(bench_path.read_text()) if bench_path.exists() else None
    figures = args.figures or args.docs.parent / "figures"
    command = "python -m cerebtorch.studies.compare " + " ".join(argv if argv is not None else sys.argv[1:])
    print(report(models, runs, bench, args.docs, figures, command.strip(), checkout))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
