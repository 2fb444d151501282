r"""Several target heights learned together by one learner, against each height learned alone.

``python -m cerebtorch.studies.heights --out DIR`` runs, on the paper's model with the target height
on the mossy fibres (:func:`heights_config`, the same as ``configs/heights.yaml``):

- **together**: every learner aims, trial by trial, at a height drawn from the set (``per: trial``),
  for ``n_heights x trials_per_height`` trials, each height with its own window and gain;
- **together, height not sensed**: the same, with the ``target_height`` mossy fibres removed (the
  network can tell the targets apart only through the swings of their different gains);
- **alone**: for each height, learners that only ever aim at it, for ``trials_per_height`` trials.

So every condition spends the same trial budget per height (on average, for the random draws).
For each height and condition: the hit rate against the number of trials thrown at that height
(mean over learners, in bins), the final hit rate (last ``final_window`` trials at that height)
and the final gain. Each condition (``together``, ``together_unsensed``, ``alone_2m``, ...) is one
condition of the study's executor, stored in DIR/conditions/ as it finishes, so a rerun computes
only what is missing. Writes heights.json and heights.png to DIR.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from cerebtorch.studies.study_cli import add_run_options, executor_of, run_study, study_parser

HEIGHTS_M = (2.0, 3.0, 4.0)
"""the study's target centres (m): the paper's 3 m and a metre either side"""
HEIGHT_RANGE_M = (1.5, 4.5)
"""range of the target-height mossy fibres' receptive fields (m)"""


def heights_encoding(sense_height: bool = True):
    """The paper's layout plus granule cells over (height, θ) and (height, θ̇), 7 x 60 each, and
    stellate cells over (height, θ), 7 x 12: cells tuned to one height (0.5 m apart, so the
    study's heights, 1 m apart, overlap at exp(-2)); an
    :class:`~cerebtorch.network.encoding.EncodingParams`."""
    from cerebtorch.network.encoding import PAIRS, EncodingParams, FieldGrid, MossyVariable, default_variables

    variables = default_variables()
    granule = [FieldGrid(PAIRS[0], (32, 40))] + [FieldGrid(p, (24, 25)) for p in PAIRS[1:]]
    stellate = [FieldGrid(p, (10, 12)) for p in PAIRS]
    if sense_height:
        variables.append(MossyVariable("target_height", *HEIGHT_RANGE_M))
        granule += [FieldGrid(("target_height", "theta"), (7, 60)),
                    FieldGrid(("target_height", "theta_dot"), (7, 60))]
        stellate += [FieldGrid(("target_height", "theta"), (7, 12))]
    return EncodingParams(variables=variables, granule_grids=granule, stellate_grids=stellate)


def heights_config(heights_m=HEIGHTS_M, per: str = "trial", sense_height: bool = True, lead_s: float = 0.0):
    """The paper's model and rule and task aiming at ``heights_m``, each with its own window and
    gain (a :class:`~cerebtorch.task.config.ThrowingConfig`); ``lead_s``: the release command's lead
    (``learner.purkinje.release_ab_lead_s``, 0 in the paper)."""
    from cerebtorch.learners.cerebellar import CerebellarParams
    from cerebtorch.learners.rules import AbPfLtpParams
    from cerebtorch.network.purkinje import PurkinjeParams
    from cerebtorch.task.targets import TargetHeights
    from cerebtorch.task.throwing import ThrowingConfig

    return ThrowingConfig(targets=TargetHeights(heights_m=list(heights_m), per=per),
                          encoding=heights_encoding(sense_height),
                          learner=CerebellarParams(purkinje=PurkinjeParams(release_ab_lead_s=lead_s),
                                                   rule=AbPfLtpParams()))


def run_condition(config, n_learners: int, n_trials: int, seed: int = 0):
    """Run ``n_trials`` trials of ``config``; returns (hit (n_trials, B) bool, height (n_trials, B),
    final gain level per slot (B, K))."""
    import torch

    from cerebtorch.task.throwing import ThrowingTask

    task = ThrowingTask(config, n_learners=n_learners, seed=seed)
    hits, heights = [], []
    for _ in range(n_trials):
        result = task.trial()
        hits.append(result.hit.cpu())
        heights.append(result.target_height_m.cpu())
    return torch.stack(hits).numpy(), torch.stack(heights).numpy(), task.gain_levels.cpu().numpy()


def per_height_curve(hit: np.ndarray, height: np.ndarray, h: float, n: int) -> np.ndarray:
    """(B, n) hits of each learner's first ``n`` trials at height ``h`` (NaN past its last one)."""
    out = np.full((hit.shape[1], n), np.nan)
    for b in range(hit.shape[1]):
        mine = hit[height[:, b] == h, b][:n]
        out[b, :len(mine)] = mine
    return out


def binned(curve: np.ndarray, width: int) -> tuple[np.ndarray, np.ndarray]:
    """Mean over learners and ``width``-trial bins: (bin centres (trial numbers), hit rate)."""
    n_bins = curve.shape[1] // width
    rates = np.array([np.nanmean(curve[:, k * width:(k + 1) * width]) for k in range(n_bins)])
    return (np.arange(n_bins) + 0.5) * width, rates


def per_height(hit: np.ndarray, height: np.ndarray, levels: np.ndarray, heights_m, slots, n: int,
               bin_trials: int, final_window: int) -> dict:
    """One condition's numbers per height it aimed at: binned hit-rate curve, final hit rate,
    final gain level of the height's slot."""
    out = {}
    for h, slot in zip(heights_m, slots):
        # a learner draws each height about n times in K * n trials; curves stop where the
        # least-drawn learner does
        counts = (height == h).sum(0)
        m = int(min(n, counts.min()))
        curve = per_height_curve(hit, height, h, m)
        x, rate = binned(curve, bin_trials)
        final = np.nanmean(curve[:, max(0, m - final_window):m], axis=1)
        out[f"{h:g}"] = {
            "trials": x.tolist(), "hit_rate": rate.tolist(),
            "final_hit_rate_mean": float(final.mean()), "final_hit_rate_median": float(np.median(final)),
            "final_hit_rate_iqr": [float(q) for q in np.percentile(final, [25, 75])],
            "final_gain_level_median": float(np.median(levels[:, slot])), "trials_at_height_min": m}
    return out


def condition(config: dict, learners: int, trials: int, seed: int, heights_m: list, trials_per_height: int,
              bin_trials: int, final_window: int) -> dict:
    """One condition (the executor's unit): ``config`` (a mapping) aiming at ``heights_m``."""
    from cerebtorch.task.config_io import config_from_dict

    hit, height, levels = run_condition(config_from_dict(config), learners, trials, seed)
    return per_height(hit, height, levels, heights_m, range(len(heights_m)), trials_per_height, bin_trials,
                      final_window)


def conditions(n_learners: int = 16, trials_per_height: int = 500, seed: int = 0, bin_trials: int = 50,
               final_window: int = 100, heights_m=HEIGHTS_M, lead_s: float = 0.0) -> list:
    """The study's conditions: together, together_unsensed (all heights, K x n trials) and each
    height alone (n trials)."""
    from cerebtorch.studies.conditions import Condition
    from cerebtorch.task.config_io import config_to_dict

    K, n = len(heights_m), trials_per_height
    common = {"learners": n_learners, "seed": seed, "trials_per_height": n, "bin_trials": bin_trials,
              "final_window": final_window}
    out = [Condition(name, "cerebtorch.studies.heights:condition",
                     {**common, "config": config_to_dict(heights_config(heights_m, sense_height=sensed,
                                                                        lead_s=lead_s)),
                      "trials": K * n, "heights_m": list(heights_m)})
           for name, sensed in (("together", True), ("together_unsensed", False))]
    out += [Condition(f"alone_{h:g}m", "cerebtorch.studies.heights:condition",
                      {**common, "config": config_to_dict(heights_config([h], per="learner", lead_s=lead_s)),
                       "trials": n, "heights_m": [h]}) for h in heights_m]
    return out


def summary(records: list[dict], n_learners: int, trials_per_height: int, seed: int, bin_trials: int,
            final_window: int, heights_m=HEIGHTS_M, lead_s: float = 0.0) -> dict:
    """heights.json's content from the conditions' records (those run: a part of the study may be)."""
    out = {"heights_m": list(heights_m), "lead_s": lead_s, "n_learners": n_learners,
           "trials_per_height": trials_per_height, "seed": seed, "bin_trials": bin_trials,
           "final_window": final_window, "conditions": {}}
    for record in records:
        name = record["condition"]
        if name.startswith("alone_"):
            out["conditions"].setdefault("alone", {}).update(record["result"])
        else:
            out["conditions"][name] = record["result"]
    return out


def plot(summary: dict, path) -> None:
    """Hit rate vs trials at each height, one panel per height, one line per condition."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    heights = summary["heights_m"]
    fig = Figure(figsize=(4 * len(heights), 3.4), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(heights), sharey=True)
    styles = {"alone": ("k", "alone"), "together": ("tab:blue", "3 together, height sensed"),
              "together_unsensed": ("tab:orange", "3 together, height not sensed")}
    for ax, h in zip(np.atleast_1d(axes), heights):
        for name, (colour, label) in styles.items():
            data = summary["conditions"].get(name, {}).get(f"{h:g}")
            if data is None:
                continue
            ax.plot(data["trials"], data["hit_rate"], color=colour, label=label)
        ax.set_title(f"target at {h:g} m (release command lead {summary['lead_s'] * 1e3:g} ms)")
        ax.set_xlabel("trials thrown at this height")
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel(f"hit rate (mean of {summary['n_learners']} learners)")
    np.atleast_1d(axes)[0].legend(fontsize=8)
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    p = study_parser("cerebtorch study heights", __doc__)
    p.add_argument("--out", required=True, help="folder for the stored conditions, heights.json and heights.png")
    p.add_argument("--learners", type=int, default=16, help="learners per condition (1..1024)")
    p.add_argument("--trials-per-height", type=int, default=500, help="trial budget per height (>= 10)")
    p.add_argument("--seed", type=int, default=0, help="learner b uses seed + b")
    p.add_argument("--lead-ms", type=float, default=0.0,
                   help="the release command's lead, purkinje.release_ab_lead_s in ms (-50..50)")
    p.add_argument("--quick", action="store_true", help="2 learners x 12 trials per height (a smoke run)")
    add_run_options(p)
    args = p.parse_args(argv)
    if args.quick:
        args.learners, args.trials_per_height = 2, 12
    if not 1 <= args.learners <= 1024:
        p.error(f"--learners must be in [1, 1024], got {args.learners}")
    if args.trials_per_height < 10:
        p.error(f"--trials-per-height must be >= 10, got {args.trials_per_height}")
    if not -50 <= args.lead_ms <= 50:
        p.error(f"--lead-ms must be in [-50, 50], got {args.lead_ms}")
    executor = executor_of(args)
    sizes = dict(n_learners=args.learners, trials_per_height=args.trials_per_height, seed=args.seed,
                 bin_trials=4 if args.quick else 50, final_window=min(100, args.trials_per_height // 2),
                 lead_s=args.lead_ms / 1e3)
    describe = lambda result: "final hit rate (median) " + ", ".join(
        f"{h} m {d['final_hit_rate_median']:.2f}" for h, d in result.items())
    records = run_study(conditions(**sizes), args, describe, executor=executor)
    result = summary(records, **sizes)
    out = Path(args.out)
    (out / "heights.json").write_text(json.dumps(result, indent=1))
    plot(result, out / "heights.png")
    for name, per in result["conditions"].items():
        finals = ", ".join(f"{h} m {d['final_hit_rate_median']:.2f}" for h, d in per.items())
        print(f"{name:>18}: final hit rate (median) {finals}")
    print(f"wrote {out / 'heights.json'} and {out / 'heights.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
