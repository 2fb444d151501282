"""What one condition of the robustness study measures, from its trials (pure functions on arrays).

Per learner: the final hit rate (the real target, last ``last`` trials), the trial at which the
trailing-50 hit rate first reaches 0.5 (NaN: never), the final torque gain, and the median release drift per
kept trial over the second half (:mod:`cerebtorch.task.drift`); per condition: median, quartiles
and minimum over the learners, and the release PC's spikes per trial at the end.
"""

from __future__ import annotations

import math

import numpy as np

from cerebtorch.analysis.comparison import trials_to_criterion

def spread(values: np.ndarray) -> dict:
    """median, quartiles and minimum of finite ``values`` (NaN where there are none)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {"median": math.nan, "q25": math.nan, "q75": math.nan, "min": math.nan, "n": 0}
    return {"median": float(np.median(v)), "q25": float(np.quantile(v, 0.25)), "q75": float(np.quantile(v, 0.75)),
            "min": float(v.min()), "n": int(v.size)}


def condition_metrics(hits: np.ndarray, alpha_end: np.ndarray, drift_s: np.ndarray, release_spikes: np.ndarray | None,
                      heights: np.ndarray | None = None, last: int = 100) -> dict:
    """Summary of one condition.

    ``hits`` (N, B) bool, ``alpha_end`` (B,) final gains, ``drift_s`` (N, B) drift after each
    trial (NaN where the trial was not kept), ``release_spikes`` (N, B) release-PC spikes per trial
    or None, ``heights`` (N, B) the target each trial aimed at or None.
    """
    N, B = hits.shape
    last = min(last, max(1, N // 2))
    final = hits[-last:].mean(0)                                               # (B,)
    late = drift_s[N // 2:]
    with np.errstate(all="ignore"):
        drift_b = np.array([np.nanmedian(late[:, b]) if np.isfinite(late[:, b]).any() else np.nan for b in range(B)])
        abs_b = np.array([np.nanmedian(np.abs(late[:, b])) if np.isfinite(late[:, b]).any() else np.nan
                          for b in range(B)])
    to_50 = trials_to_criterion(hits.T.astype(float))                            # (B,), NaN: never
    out = {
        "final_hit": spread(final), "trials_to_50": spread(to_50), "never_reached_50": int(np.isnan(to_50).sum()),
        "trials_to_50_per_learner": [float(x) for x in to_50],
        "final_alpha_per_s": spread(alpha_end), "drift_ms": spread(drift_b * 1e3), "abs_drift_ms": spread(abs_b * 1e3),
        "final_hit_per_learner": [float(x) for x in final],
    }
    if release_spikes is not None:
        out["release_spikes_per_trial"] = spread(release_spikes[-last:].mean(0))
    if heights is not None and len(np.unique(heights)) > 1:
        per = {}
        for h in np.unique(heights):
            tail = heights[-last:] == h
            with np.errstate(all="ignore"):
                rate = (hits[-last:] & tail).sum(0) / tail.sum(0)
            per[f"{h:g}"] = spread(rate)
        out["final_hit_per_height"] = per
    return out
