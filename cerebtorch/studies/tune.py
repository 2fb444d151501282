"""Tune: an Optuna search of parameters over a grid's conditions, final hit rate against trials to 50 %.

    cerebtorch study tune --spec tune/matched --out DIR [--evaluations N] [--storage URL]
        [--executor local|ray] [--jobs N] [--parallel K]

The tune YAML (:mod:`cerebtorch.studies.tune_spec`) names the dotted keys searched (ranges, log
or linear, or choices), the objective's conditions and the objectives: the worst or median over the
conditions of each condition's median final hit rate (maximised) and of its median trials to 50 %
(minimised; a learner that never gets there counts as the run's length), a multi-objective study
whose Pareto front is the result. Every evaluation runs its conditions through the executor, each
condition stored in DIR/conditions/ by its fingerprint; the study itself lives in an Optuna storage
(default sqlite:///DIR/tune.db; any database URL, so that workers on many machines, each with its
own --out, share one study). A rerun resumes: it runs evaluations until the storage holds
--evaluations finished ones (an evaluation killed half-way is retried with its parameters once its
heartbeat is 90 s old, its finished conditions read back). The first evaluation of a new study is
the mechanism's current values. Writes into DIR: tune.json (every evaluation), tune.md (best
settings, the Pareto front, parameter importances, the commands that reproduce the best point),
tune.png (the Pareto front), best_grid.yaml (the objective's conditions as a robustness grid,
best point against the starting values) and best_fit.yaml (a fit config of the best point).
"""

from __future__ import annotations

import sys
from pathlib import Path

from cerebtorch.studies.study_cli import add_run_options, executor_of, portable, study_parser
from cerebtorch.studies.tune_spec import OBJECTIVES
from cerebtorch.validation import ConfigError, check_int

OPTUNA_HINT = "cerebtorch study tune needs Optuna, an optional extra: pip install 'cerebtorch[scale]'"
HEARTBEAT_S = 30


def objective_values(spec: dict, records: list[dict]) -> tuple[list[float] | None, dict]:
    """The evaluation's objective values (None when a condition was pruned) and per condition its
    median final hit and median trials to 50 %."""
    import numpy as np

    per, pruned = {}, False
    for record in records:
        result = record["result"]
        if result["metrics"] is None:
            pruned = True
            per[record["condition"]] = {"pruned": result["pruned"]}
            continue
        to_50 = np.array(result["metrics"]["trials_to_50_per_learner"], dtype=float)
        to_50[np.isnan(to_50)] = spec["trials"]                        # never: the run's length
        per[record["condition"]] = {"final_hit": result["metrics"]["final_hit"]["median"],
                                    "trials_to_50": float(np.median(to_50))}
    if pruned:
        return None, per
    values = []
    for name, how in spec["objectives"].items():
        column = [c[name] for c in per.values()]
        worst = min(column) if name == "final_hit" else max(column)
        values.append(worst if how == "worst" else float(np.median(column)))
    return values, per


def starting_values(spec: dict) -> dict:
    """The tuned keys' values in the mechanism at the defaults (those a parameter's range holds)."""
    from cerebtorch.studies.robustness_grid import expand, get_key

    run = expand({"mechanisms": {"tuned": spec["mechanism"]}, "conditions": [{"name": "defaults"}]})[0]
    values = {}
    for p in spec["parameters"]:
        value = get_key(run.config, p.key)
        if p.holds(value):
            values[p.key] = value
    return values


def open_study(spec: dict, storage: str, name: str):
    import warnings

    import optuna
    from optuna.storages import RDBStorage, RetryHeartbeatStaleTrialCallback

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)   # the heartbeat's
    try:
        store = RDBStorage(storage, heartbeat_interval=HEARTBEAT_S, grace_period=3 * HEARTBEAT_S,
                           heartbeat_stale_trial_callback=RetryHeartbeatStaleTrialCallback(max_retry=2))
    except Exception as e:     # sqlalchemy's errors for a bad URL or an unreachable database
        raise ConfigError(f"--storage: cannot open the Optuna storage ({' '.join(str(e).split())[:200]})") from None
    directions = [optuna.study.StudyDirection.MAXIMIZE if OBJECTIVES[k] == "maximize"
                  else optuna.study.StudyDirection.MINIMIZE for k in spec["objectives"]]
    existing = {s.study_name: s for s in optuna.get_all_study_summaries(store)}
    if name in existing and list(existing[name].directions) != directions:
        raise ConfigError(f"--study-name {name}: the storage's study has other objectives; choose another name")
    done = existing[name].n_trials if name in existing else 0
    sampler = optuna.samplers.TPESampler(seed=spec["seed"] + done, n_startup_trials=spec["startup"])
    study = optuna.create_study(storage=store, study_name=name, directions=directions, sampler=sampler,
                                load_if_exists=True)
    if not study.trials:
        study.enqueue_trial(starting_values(spec), user_attrs={"start": True})
    return study


def finished(study) -> int:
    from optuna.trial import TrialState

    return sum(t.state in (TrialState.COMPLETE, TrialState.PRUNED) for t in study.get_trials(deepcopy=False))


def main(argv: list[str] | None = None) -> int:
    p = study_parser("cerebtorch study tune", __doc__)
    p.add_argument("--spec", default="tune/matched", help="the tune YAML: a file, or a packaged name "
                   "(default: tune/matched, the matched rule's rates over the defaults and hard conditions)")
    p.add_argument("--out", required=True, help="folder for the stored conditions, tune.db and the report "
                   "(tune.json/.md/.png, best_grid.yaml, best_fit.yaml)")
    p.add_argument("--evaluations", type=int, default=None,
                   help="finished evaluations the study should hold when this run stops (default: the spec's)")
    p.add_argument("--storage", default=None, help="Optuna storage URL shared by every worker of the study "
                   "(default: sqlite:///OUT/tune.db)")
    p.add_argument("--study-name", default=None, help="the study's name in the storage (default: the spec's file stem)")
    p.add_argument("--parallel", type=int, default=1, help="evaluations at once in this process (their conditions "
                   "share the executor)")
    add_run_options(p)
    args = p.parse_args(argv)
    check_int("--parallel", args.parallel, 1, 64)
    if args.conditions is not None:
        raise ConfigError("--conditions: a tune's conditions are its spec's (conditions: select:)")
    try:
        import optuna
    except ImportError:
        raise ConfigError(OPTUNA_HINT) from None
    from cerebtorch.studies.conditions import run_conditions
    from cerebtorch.studies.robustness import describe
    from cerebtorch.studies.result_store import ResultStore
    from cerebtorch.studies.tune_report import write_report
    from cerebtorch.studies.tune_spec import evaluation_conditions

    spec_path, spec = read_spec(args.spec)
    target = spec["evaluations"] if args.evaluations is None else args.evaluations
    check_int("--evaluations", target, 1, 100_000)
    out = Path(args.out)
    executor = executor_of(args)
    evaluation_conditions(spec, starting_values(spec))                 # every key and condition checked first
    name = args.study_name or spec_path.stem
    with ResultStore(out) as store:
        storage = args.storage or f"sqlite:///{(out / 'tune.db').resolve()}"
        study = open_study(spec, storage, name)
        todo = max(0, target - finished(study))
        print(f"tune {name}: {finished(study)} finished evaluation(s) in the storage, {todo} to run "
              f"({len(spec['parameters'])} parameters, objectives {spec['objectives']})", file=sys.stderr, flush=True)

        def evaluate(trial):
            overrides = {p.key: p.suggest(trial) for p in spec["parameters"]}
            shown = ", ".join(f"{k.rsplit('.', 1)[-1]}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                              for k, v in overrides.items())
            records = run_conditions(evaluation_conditions(spec, overrides), executor, store, describe,
                                     prefix=f"[evaluation {trial.number}] ")
            values, per = objective_values(spec, records)
            trial.set_user_attr("conditions", per)
            if values is None:
                print(f"evaluation {trial.number} ({shown}): pruned", file=sys.stderr, flush=True)
                raise optuna.TrialPruned()
            print(f"evaluation {trial.number} ({shown}): " + ", ".join(
                f"{k} ({how}) {v:.3g}" for (k, how), v in zip(spec["objectives"].items(), values)),
                file=sys.stderr, flush=True)
            return values if len(values) > 1 else values[0]

        if todo:
            with executor:
                study.optimize(evaluate, n_trials=todo, n_jobs=args.parallel, catch=(), gc_after_trial=False)
        command = "cerebtorch study tune " + " ".join(portable(sys.argv[1:] if argv is None else argv))
        write_report(study, spec, out, command, storage)
    print(f"wrote {out}/tune.json, tune.md, tune.png, best_grid.yaml, best_fit.yaml")
    return 0


def read_spec(name: str) -> tuple[Path, dict]:
    import yaml

    from cerebtorch.runfiles.named_configs import named_config_path
    from cerebtorch.studies.tune_spec import check_spec

    path = Path(named_config_path(name))
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
        raise ConfigError(f"--spec {path}: cannot be read ({' '.join(str(e).split())})") from None
    return path, check_spec(data, path.name)


if __name__ == "__main__":
    sys.exit(main())
