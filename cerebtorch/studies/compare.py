r"""Compare: every learner of the comparison on the same seeds, their report written into --out
(or into a docs page with --docs).

    cerebtorch compare                                  # every configs/compare/*.yaml, 32 x 1000 -> runs/compare
    cerebtorch compare --models gradient surrogate      # or --conditions 'surrogate*'
    cerebtorch compare --docs docs/comparators.md       # the report into the page's results markers
    cerebtorch compare --report-only                    # re-write the report from the latest runs
    cerebtorch compare --executor ray --jobs 4          # one Ray task per model

The comparison set is the YAML files of ``--configs`` (default: ``configs/compare`` of the
checkout the command runs in), one model per file, named by its stem and labelled by the file's
``# label:`` header line (the stem where it has none); what each is told is its learner class's
``observes``, read from the config. Each model is the real entry point, ``cerebtorch fit --config
<file>``, in a subprocess (so each run is what a user gets, with its own TensorBoard events,
``trials.csv``, ``snapshots.pt`` and checkpoint under ``<out>/<name>/version_<N>``); its wall and
CPU time go to ``compare_timing.json`` next to ``trials.csv``. Each model's run is one condition
of the study's executor (one CPU; one GPU where its config's ``trainer.accelerator`` asks for one),
stored in ``<out>/conditions/`` as it finishes, so a rerun runs only the models whose config or
sizes changed. The learners' cost per learner-trial and memory per learner come from one
side-by-side benchmark (:mod:`cerebtorch.bench.learners`, a condition of its own, after the runs),
and the report (:mod:`cerebtorch.studies.compare_report`) from the runs' files alone: into
``<out>/comparators.md`` and ``<out>/figures/``, or between the ``<!-- results -->`` markers of the
``--docs`` page and into ``figures/`` beside it.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from cerebtorch.studies.study_cli import add_run_options, executor_of, portable, run_study, study_parser
from cerebtorch.validation import ConfigError, check_int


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


def model_condition(config: str, config_text: str, out: str, n_learners: int, n_trials: int, seed: int) -> dict:
    """One model's run (the executor's unit): :func:`run_model` on the config file ``config``
    (``config_text``: its text, so a changed file is a changed condition); its run directory."""
    model = read_model(Path(config))
    return {"run_dir": str(run_model(model, Path(out), n_learners, n_trials, seed, find_checkout() or Path.cwd()))}


def bench_condition(configs: dict, config_texts: dict, n_learners: int, n_trials: int) -> dict:
    """The side-by-side cost benchmark of every model's config (``config_texts``: their texts)."""
    from cerebtorch.bench.learners import benchmark

    return benchmark({name: Path(path) for name, path in configs.items()}, n_learners=n_learners, n_trials=n_trials)


def asks_for_gpu(path: Path) -> int:
    """1 when the config's ``trainer.accelerator`` is gpu or cuda, else 0."""
    import yaml

    trainer = (yaml.safe_load(path.read_text()) or {}).get("trainer") or {}
    return int(isinstance(trainer, dict) and str(trainer.get("accelerator", "")).lower() in ("gpu", "cuda"))


def latest_run(root: Path, name: str) -> Path | None:
    """The highest ``version_<N>`` under ``root/name`` that holds a trials.csv."""
    versions = sorted((int(p.name.split("_")[1]), p) for p in (Path(root) / name).glob("version_*")
                      if p.name.split("_")[1].isdigit() and (p / "trials.csv").exists())
    return versions[-1][1] if versions else None


def _parser(checkout: Path | None):
    here = (lambda *parts: checkout.joinpath(*parts)) if checkout else (lambda *parts: None)
    parser = study_parser("cerebtorch compare", __doc__)
    parser.add_argument("--configs", type=Path, default=here("configs", "compare"),
                        help="folder of the comparison's YAML configs (default: the checkout's configs/compare)")
    parser.add_argument("--models", nargs="+", default=None, help="config names (stems) to run; default: all")
    parser.add_argument("--out", type=Path, default=Path("runs") / "compare",
                        help="run.root of the runs, the stored conditions, compare_bench.json and, without --docs, "
                             "the report (comparators.md, figures/)")
    parser.add_argument("--docs", type=Path, default=None, metavar="PAGE",
                        help="write the report into PAGE between its results markers instead (e.g. "
                             "docs/comparators.md), its figures into figures/ beside it")
    parser.add_argument("--figures", type=Path, default=None,
                        help="folder of the report's figures (default: figures/ beside the report)")
    parser.add_argument("--n-learners", type=int, default=32, help="learners per model")
    parser.add_argument("--n-trials", type=int, default=1000, help="trials per learner")
    parser.add_argument("--seed", type=int, default=0, help="learner b gets seed + b, in every model")
    parser.add_argument("--bench-trials", type=int, default=10,
                        help="trials per repeat of the side-by-side cost benchmark (0: no benchmark)")
    parser.add_argument("--report-only", action="store_true", help="no runs: report the latest run of each model")
    add_run_options(parser, jobs_help="models at once: local worker processes, or the CPUs of a private local Ray")
    return parser


def main(argv: list[str] | None = None) -> int:
    checkout = find_checkout()
    args = _parser(checkout).parse_args(argv)
    check_int("--n-learners", args.n_learners, 1, 1 << 20)   # before any run starts
    check_int("--n-trials", args.n_trials, 1, 10_000_000)
    check_int("--seed", args.seed, 0, 2**62 - 1)
    from cerebtorch.studies.compare_report import report

    if args.configs is None:            # the console guard prints it as "cerebtorch compare: ..."
        raise ConfigError("--configs is required outside a cerebtorch checkout (the folder of the comparison's "
                          "YAML configs)")
    models = read_models(args.configs, args.models)
    from cerebtorch.studies.conditions import Condition, select

    by_name = {m.name: m for m in models}
    models = [by_name[c.name] for c in select([Condition(m.name, "", {}) for m in models], args.conditions)]
    out = args.out.resolve()
    if args.report_only:
        runs = {m.name: latest_run(out, m.name) for m in models}
        missing = [n for n, r in runs.items() if r is None]
        if missing:
            raise ConfigError(f"--report-only: no finished run under {args.out} for {missing}")
    else:
        executor = executor_of(args)
        if args.n_learners < 32:
            print("note: fewer than 32 learners per model", file=sys.stderr)
        args.conditions = None
        conditions = [Condition(m.name, "cerebtorch.studies.compare:model_condition", {
            "config": str(m.config.resolve()), "config_text": m.config.read_text(), "out": str(out),
            "n_learners": args.n_learners, "n_trials": args.n_trials, "seed": args.seed},
            gpus=asks_for_gpu(m.config)) for m in models]
        args.out = out
        records = run_study(conditions, args, lambda r: f"-> {r['run_dir']}", executor=executor,
                            keep=lambda record: (Path(record["result"]["run_dir"]) / "trials.csv").is_file())
        runs = {r["condition"]: Path(r["result"]["run_dir"]) for r in records}
        if args.bench_trials > 0:
            bench = Condition("bench", "cerebtorch.studies.compare:bench_condition", {
                "configs": {m.name: str(m.config.resolve()) for m in models},
                "config_texts": {m.name: m.config.read_text() for m in models},
                "n_learners": args.n_learners, "n_trials": args.bench_trials})
            (record,) = run_study([bench], args, lambda r: "side-by-side cost benchmark", executor=executor_of(args))
            (out / "compare_bench.json").write_text(json.dumps(record["result"], indent=1))
    bench_path = out / "compare_bench.json"
    bench = json.loads(bench_path.read_text()) if bench_path.exists() else None
    page = args.docs or out / "comparators.md"
    figures = args.figures or page.parent / "figures"
    command = "cerebtorch compare " + " ".join(portable(argv if argv is not None else sys.argv[1:]))
    print(report(models, runs, bench, page, figures, command.strip(), checkout))
    print(f"wrote {page} and its figures in {figures}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
