"""The first trials of each release rule: where learning speed is won or lost.

``python -m cerebtorch.studies.first_trials --out DIR [--learners 32] [--trials 200] [--seed 0]``
runs the paper's AB–PF rule, the matched rule and the self-timed rule (the default) on the
default task, the same learners (seeds ``seed .. seed + learners - 1``) for each, and records per
trial and learner: the real-target hit, the throw kept by the target window, too high, the window's
half-width, the torque gain, the release distribution's concentration (its mass within 5 ms of its
peak) and the release PC's excitability offset (rules that have one). From these it reports, per
rule: the release distribution at trial 0 (its max / min ratio: 1 is uniform), the first kept
throw's trial, how concentrated the next trial's distribution is on that kept release, the
too-high rate in the ten trials after it, and trials to 50 % (the robustness study's measure; a
learner that does not reach it within the run counts as later than any that does).
Each rule is a condition of the study executor (``--executor``, ``--jobs``; stored in DIR as it
finishes). Writes ``first_trials.json`` and ``first_trials.png`` (median and IQR over the learners,
per trial, of hit rate, window, gain and concentration, one colour per rule) into DIR.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

RULES = {"paper": "cerebtorch.learners.rules.AbPfLtpParams",
         "matched": "cerebtorch.learners.rules_matched.MatchedParams",
         "self_timed": "cerebtorch.learners.rules_self_timed.SelfTimedParams"}
"""the rules compared, by label"""
NEAR_S = 0.005
"""a distribution's mass within this of a time is its concentration there (s)"""
TOO_HIGH_AFTER = 10
"""trials after the first kept throw whose too-high rate is reported"""


def run_rule(class_path: str, learners: int, trials: int, seed: int) -> dict:
    """Per-trial arrays (trials, learners) of one rule on the default task."""
    import importlib

    import torch

    from cerebtorch.learners.cerebellar import CerebellarParams
    from cerebtorch.task.throwing import ThrowingConfig, ThrowingTask

    torch.set_num_threads(1)
    module, name = class_path.rsplit(".", 1)
    config = ThrowingConfig(learner=CerebellarParams(rule=getattr(importlib.import_module(module), name)()))
    task = ThrowingTask(config, n_learners=learners, seed=seed)
    t = task.swing_batch().t_s.numpy() + 0.5 * config.dt_s
    rows = {k: [] for k in ("hit", "kept", "too_high", "window_m", "alpha_per_s", "release_s", "concentration",
                            "near_previous_kept", "excitability")}
    last_kept = np.full(learners, np.nan)
    first_distribution = None
    for _ in range(trials):
        r = task.trial()
        p = r.release_probability.numpy()                                          # (B, T)
        if first_distribution is None:
            first_distribution = p
        peak = t[p.argmax(-1)]
        rows["concentration"].append((p * (np.abs(t[None] - peak[:, None]) <= NEAR_S)).sum(-1))
        near = np.abs(t[None] - last_kept[:, None]) <= NEAR_S
        rows["near_previous_kept"].append(np.where(np.isfinite(last_kept), (p * near).sum(-1), np.nan))
        kept = r.window_hit.numpy()
        release = r.release_time_s.numpy()
        last_kept = np.where(kept, release, last_kept)
        rule = task.learner.rule
        rows["excitability"].append(rule.excitability.numpy().copy() if hasattr(rule, "excitability")
                                    else np.zeros(learners))
        for key, value in (("hit", r.hit), ("kept", r.window_hit), ("too_high", r.too_high),
                           ("window_m", r.window_half_width_m), ("alpha_per_s", r.alpha_per_s)):
            rows[key].append(value.numpy().astype(float))
        rows["release_s"].append(release)
    out = {k: np.array(v) for k, v in rows.items()}
    out["first_ratio"] = first_distribution.max(-1) / first_distribution.min(-1)
    return out


def summarise(curves: dict) -> dict:
    """The per-rule numbers of the report (module docstring), medians over learners."""
    from cerebtorch.analysis.comparison import trials_to_criterion

    kept, too_high = curves["kept"], curves["too_high"]
    N, B = kept.shape
    first = np.array([np.argmax(kept[:, b]) if kept[:, b].any() else np.nan for b in range(B)])
    after_first, too_high_after = [], []
    for b in range(B):
        if np.isfinite(first[b]) and first[b] + 1 < N:
            k = int(first[b])
            after_first.append(curves["near_previous_kept"][k + 1, b])
            too_high_after.append(too_high[k + 1:k + 1 + TOO_HIGH_AFTER, b].mean())
    t50 = trials_to_criterion(curves["hit"].T)
    return {"trial0_max_over_min": float(np.median(curves["first_ratio"])),
            "first_kept_trial": float(np.nanmedian(first)),
            "mass_near_first_kept_next_trial": float(np.median(after_first)) if after_first else float("nan"),
            "too_high_after_first_kept": float(np.median(too_high_after)) if too_high_after else float("nan"),
            "trials_to_50": float(np.median(np.where(np.isfinite(t50), t50, np.inf))),
            "never_reached_50": int(np.isnan(t50).sum()),
            "excitability_trial0": float(np.median(curves["excitability"][0])),
            "excitability_trial20": float(np.median(curves["excitability"][min(20, N - 1)])),
            "hit_rate_by_10_trials": [float(x) for x in curves["hit"][:N // 10 * 10].reshape(-1, 10, B).mean((1, 2))]}


PANELS = (("hit", "real-target hit rate\n(trailing 10 trials)"), ("window_m", "target window\nhalf-width (m)"),
          ("alpha_per_s", "torque gain α (1/s)"),
          ("concentration", "release distribution's\nmass within 5 ms of its peak"))
"""the figure's panels: a per-trial quantity of :func:`run_rule` and its axis label"""


def quartiles(curves: dict) -> dict:
    """Per panel of :data:`PANELS`, the 25 %, 50 % and 75 % quantiles over learners per trial (the
    hit rate as the trailing mean of 10 trials)."""
    out = {}
    for key, _ in PANELS:
        y = curves[key]
        if key == "hit":
            c = np.cumsum(np.concatenate([np.zeros((1, y.shape[1])), y]), axis=0)
            n = np.minimum(np.arange(1, y.shape[0] + 1), 10)[:, None]
            y = (c[1:] - c[np.maximum(np.arange(1, y.shape[0] + 1) - 10, 0)]) / n
        out[key] = [list(map(float, row)) for row in np.quantile(y, [0.25, 0.5, 0.75], axis=1)]
    return out


def condition(class_path: str, learners: int, trials: int, seed: int) -> dict:
    """One rule (an executor condition): its summary and the figure's quartile curves."""
    curves = run_rule(class_path, learners, trials, seed)
    return {"summary": summarise(curves), "quartiles": quartiles(curves)}


def figure(results: dict[str, dict], path: Path) -> None:
    """Median and IQR over learners per trial of each panel, a colour per rule."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(PANELS), 1, figsize=(7.5, 9), sharex=True)
    for (name, result), colour in zip(results.items(), ("tab:grey", "tab:blue", "tab:red")):
        for ax, (key, label) in zip(axes, PANELS):
            q25, med, q75 = (np.array(q) for q in result["quartiles"][key])
            x = np.arange(1, med.shape[0] + 1)
            ax.plot(x, med, color=colour, label=name)
            ax.fill_between(x, q25, q75, color=colour, alpha=0.2, linewidth=0)
            ax.set_ylabel(label)
    axes[0].legend(title="rule (median, IQR)", loc="upper left")
    axes[1].set_yscale("log")
    axes[-1].set_xlabel("trial")
    fig.suptitle("The first trials of each release rule (default task)")
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    from cerebtorch.studies.study_cli import add_run_options, executor_of, portable, run_study, study_parser

    p = study_parser("cerebtorch study first_trials", __doc__)
    p.add_argument("--out", required=True, help="folder for the stored conditions, first_trials.json and .png")
    p.add_argument("--learners", type=int, default=32, help="learners per rule (1..1024)")
    p.add_argument("--trials", type=int, default=200, help="trials per learner (20..10000)")
    p.add_argument("--seed", type=int, default=0, help="learner b uses seed + b")
    add_run_options(p)
    args = p.parse_args(argv)
    if not 1 <= args.learners <= 1024:
        p.error(f"--learners must be in [1, 1024], got {args.learners}")
    if not 20 <= args.trials <= 10_000:
        p.error(f"--trials must be in [20, 10000], got {args.trials}")
    executor = executor_of(args)
    from cerebtorch.studies.conditions import Condition

    conditions = [Condition(name, "cerebtorch.studies.first_trials:condition",
                            {"class_path": path, "learners": args.learners, "trials": args.trials, "seed": args.seed})
                  for name, path in RULES.items()]
    describe = lambda r: (f"first kept throw at trial {r['summary']['first_kept_trial']:.0f}, the next trial's "
                          f"mass within 5 ms of it {r['summary']['mass_near_first_kept_next_trial']:.2f}, "
                          f"trials to 50 % {r['summary']['trials_to_50']:.1f}")
    results = {record["condition"]: record["result"] for record in run_study(conditions, args, describe,
                                                                             executor=executor)}
    out = Path(args.out)
    report = {"command": "cerebtorch study first_trials " + " ".join(portable(sys.argv[1:] if argv is None else argv)),
              "learners": args.learners, "trials": args.trials, "seed": args.seed,
              "rules": {name: {"class_path": RULES[name], **results[name]["summary"]} for name in results}}
    tmp = out / "first_trials.json.tmp"
    tmp.write_text(json.dumps(report, indent=1))
    tmp.replace(out / "first_trials.json")
    if len(results) == len(RULES):
        figure({name: results[name] for name in RULES}, out / "first_trials.png")
    print(f"wrote {out / 'first_trials.json'}" + (" and first_trials.png" if len(results) == len(RULES) else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
