"""The tune's report, from its Optuna study alone: ``tune.json`` (every evaluation), ``tune.md``
(best settings, the Pareto front, parameter importances, the commands that reproduce the best
point), ``tune.png`` (the Pareto front) and two config files of the best point: ``best_grid.yaml``
(the objective's conditions as a robustness grid, the best point against the starting values) and
``best_fit.yaml`` (a ``cerebtorch fit`` config of the best point at the defaults).

The best point is the Pareto point with the highest final hit objective (fewest trials to 50 % on
a tie), or the best evaluation of a one-objective study.
"""

from __future__ import annotations

import copy
import json
import re
from pathlib import Path

import yaml

from cerebtorch.studies.tune_spec import OBJECTIVES, grid_of

UNITS = {"final_hit": "final hit rate", "trials_to_50": "trials to 50 %"}


def _redacted(url: str) -> str:
    """A storage URL without its password (``user:***@host``)."""
    return re.sub(r"(://[^:/@]+):[^@]*@", r"\1:***@", url)


def _portable(url: str) -> str:
    return re.sub(r"^sqlite:///.*/([^/]+)$", r"sqlite:///OUT/\1", _redacted(url))


def evaluations(study) -> list[dict]:
    out = []
    for t in study.get_trials(deepcopy=False):
        out.append({"number": t.number, "state": t.state.name, "params": t.params,
                    "values": t.values, "start": bool(t.user_attrs.get("start")),
                    "conditions": t.user_attrs.get("conditions")})
    return out


def pareto(study, names: list[str]) -> list:
    """The complete evaluations no other dominates (the best one for one objective)."""
    from optuna.trial import TrialState

    done = [t for t in study.get_trials(deepcopy=False) if t.state == TrialState.COMPLETE]
    if not done:
        return []
    return list(study.best_trials) if len(names) > 1 else [study.best_trial]


def best_of(front: list, names: list[str]):
    """The Pareto point with the highest final hit (fewest trials on a tie), or the first objective's best."""
    if not front:
        return None
    if "final_hit" in names:
        i = names.index("final_hit")
        j = names.index("trials_to_50") if "trials_to_50" in names else i
        return max(front, key=lambda t: (t.values[i], -t.values[j]))
    return front[0]


def importances(study, names: list[str]) -> dict:
    """Parameter importances per objective (PED-ANOVA, Optuna's default evaluator: which parameters
    decide reaching the best values; a maximised objective is negated for it), or why there are none."""
    import warnings

    import optuna

    out = {}
    for k, name in enumerate(names):
        sign = -1.0 if OBJECTIVES[name] == "maximize" else 1.0
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)   # its notes on the direction and on few trials
                out[name] = optuna.importance.get_param_importances(
                    study, target=lambda t, k=k, sign=sign: sign * t.values[k],
                    evaluator=optuna.importance.PedAnovaImportanceEvaluator())
        except (RuntimeError, ValueError, ZeroDivisionError) as e:
            out[name] = f"not computed ({' '.join(str(e).split())[:120]})"
    return out


def figure(study, names: list[str], front: list, best, path: Path) -> None:
    """All complete evaluations, the Pareto front joined, the start and the best point labelled."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from optuna.trial import TrialState

    done = [t for t in study.get_trials(deepcopy=False) if t.state == TrialState.COMPLETE]
    fig = Figure(figsize=(6.4, 4.6), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    how = study.user_attrs.get("objectives", {})
    if len(names) > 1:
        x, y = names.index("trials_to_50"), names.index("final_hit")
        ax.plot([t.values[x] for t in done], [t.values[y] for t in done], "o", color="0.65", ms=4,
                label="evaluations")
        line = sorted(front, key=lambda t: t.values[x])
        ax.step([t.values[x] for t in line], [t.values[y] for t in line], "-o", where="post", color="tab:red", ms=5,
                label="Pareto front")
        ax.set_xlabel(f"trials to 50 % ({how.get('trials_to_50', '')} over the conditions; lower is better)")
        ax.set_ylabel(f"final hit rate ({how.get('final_hit', '')} over the conditions; higher is better)")
        point = lambda t: (t.values[x], t.values[y])
    else:
        ax.plot([t.number for t in done], [t.values[0] for t in done], "o", color="0.65", ms=4, label="evaluations")
        ax.set_xlabel("evaluation")
        ax.set_ylabel(f"{UNITS[names[0]]} ({how.get(names[0], '')} over the conditions)")
        point = lambda t: (t.number, t.values[0])
    for t in done:
        if t.user_attrs.get("start"):
            ax.plot(*point(t), "s", color="tab:blue", ms=8, mfc="none", label=f"start (evaluation {t.number})")
    if best is not None:
        ax.plot(*point(best), "*", color="k", ms=13, label=f"best (evaluation {best.number})")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"tune {study.study_name}: {len(done)} complete evaluations", fontsize=9)
    fig.savefig(path, dpi=130)


def _fmt(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def write_report(study, spec: dict, out: Path, command: str, storage: str) -> None:
    names = list(spec["objectives"])
    study.set_user_attr("objectives", spec["objectives"])
    front = pareto(study, names)
    best = best_of(front, names)
    imp = importances(study, names)
    rows = evaluations(study)
    keys = [p.key for p in spec["parameters"]]
    (out / "tune.json").write_text(json.dumps({
        "command": command, "storage": _portable(storage), "study_name": study.study_name,
        "objectives": spec["objectives"], "parameters": keys, "evaluations": rows,
        "pareto": [t.number for t in front], "best": None if best is None else best.number,
        "importances": imp}, indent=1))
    figure(study, names, front, best, out / "tune.png")
    start = next((t for t in study.trials if t.user_attrs.get("start")), None)
    write_configs(spec, best, start, out)
    head = "| evaluation | " + " | ".join(f"`{k}`" for k in keys) + " | " + " | ".join(
        f"{UNITS[n]} ({spec['objectives'][n]})" for n in names) + " | state |"
    table = [head, "| --- " * (2 + len(keys) + len(names)) + "|"]
    on_front = {t.number for t in front}
    for r in rows:
        mark = " ★" if best is not None and r["number"] == best.number else (" (front)" if r["number"] in on_front else "")
        start_mark = " (start)" if r["start"] else ""
        values = r["values"] or [None] * len(names)
        table.append(f"| {r['number']}{start_mark}{mark} | " + " | ".join(_fmt(r["params"].get(k, "")) for k in keys)
                     + " | " + " | ".join("—" if v is None else f"{v:.3g}" for v in values) + f" | {r['state']} |")
    lines = [f"# Tune `{study.study_name}`", "",
             f"Generated by `{command}`; storage `{_portable(storage)}`. Each evaluation: {spec['learners']} "
             f"learners (seeds {spec['seed']}–{spec['seed'] + spec['learners'] - 1}) × {spec['trials']} trials on "
             "each of the objective's conditions; final hit: a condition's median over its learners of the hit rate "
             "over the last 100 trials; trials to 50 %: a condition's median over its learners of the first trial "
             "at which the trailing-50 hit rate reaches 0.5 (the run's length where it never does).", ""]
    if best is not None:
        lines += ["## Best point", "", f"Evaluation {best.number}: " + ", ".join(
            f"`{k}` = {_fmt(best.params[k])}" for k in keys) + "; " + ", ".join(
            f"{UNITS[n]} {v:.3g}" for n, v in zip(names, best.values)) + ".", "",
                  "Per condition: " + "; ".join(
                      f"{c}: final hit {d['final_hit']:.2f}, trials to 50 % {d['trials_to_50']:.0f}"
                      for c, d in (best.user_attrs.get("conditions") or {}).items()) + ".", "",
                  "Reproduce it (the objective's conditions, best point against the start), and train with it:", "",
                  "```bash", "cerebtorch study robustness --grid OUT/best_grid.yaml --out DIR"
                  + (f" --conditions '{grid_of(spec, {})[1]}'" if grid_of(spec, {})[1] else ""),
                  "cerebtorch fit --config OUT/best_fit.yaml", "```", ""]
    lines += ["## Pareto front" if len(names) > 1 else "## Evaluations", "", "![Pareto front](tune.png)", "",
              *table, "", "★: the best point; (front): on the Pareto front; (start): the mechanism's values.", "",
              "## Parameter importances", "", "(PED-ANOVA over the complete evaluations, per objective: how much "
              "each parameter decides reaching the objective's best values)", ""]
    for name, values in imp.items():
        text = values if isinstance(values, str) else ", ".join(f"`{k}` {v:.2f}" for k, v in values.items())
        lines.append(f"- {UNITS[name]}: {text}")
    (out / "tune.md").write_text("\n".join(lines) + "\n")


def write_configs(spec: dict, best, start, out: Path) -> None:
    """``best_grid.yaml`` and ``best_fit.yaml`` (module docstring); nothing before a first result."""
    from cerebtorch.studies.robustness_grid import expand

    if best is None:
        return
    grid, _ = grid_of(spec, dict(best.params))
    mechanisms = {"best": copy.deepcopy(grid["mechanisms"]["tuned"])}
    if start is not None:
        mechanisms["start"] = copy.deepcopy({**spec["mechanism"], **start.params})
    text = yaml.safe_dump({"learners": spec["learners"], "trials": spec["trials"], "seed": spec["seed"],
                           "mechanisms": mechanisms, "conditions": grid["conditions"]}, sort_keys=False)
    (out / "best_grid.yaml").write_text(f"# the tune's best point (evaluation {best.number}) on its conditions\n" + text)
    defaults = expand({"mechanisms": mechanisms, "conditions": [{"name": "defaults"}]})[0]
    fit = {"model": {"n_learners": spec["learners"], "n_trials": 1000, "seed": spec["seed"],
                     "config": defaults.config}}
    (out / "best_fit.yaml").write_text(f"# the tune's best point (evaluation {best.number}) at the defaults: "
                                       "cerebtorch fit --config best_fit.yaml\n" + yaml.safe_dump(fit, sort_keys=False))
