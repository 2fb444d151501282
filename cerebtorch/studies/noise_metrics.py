r"""Noise study metrics: distance of a release to the good window's edges, and per-learner numbers.

Definitions (see :mod:`cerebtorch.studies.noise` for the study): for a release at time t on a
learner's gain α, the signed distance (ms) from t to the nearest edge of the exact good window of
the *noise-free* swing at α (:func:`cerebtorch.physics.window.good_window`), positive inside;
the same mean for a release spread uniformly over that window (closed form); the release-state
spreads; medians and inter-quartile ranges across learners.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from cerebtorch.physics.window import good_window
from cerebtorch.task.throwing import ThrowingConfig


def edge_distance_ms(release_ms: np.ndarray, intervals_ms) -> np.ndarray:
    """Signed distance (ms) from each release time to the nearest edge of the union of
    ``intervals_ms`` [(t0, t1)] (disjoint): positive inside an interval, negative outside,
    -inf where there are no intervals. ``release_ms`` (...,) -> (...,)."""
    t = np.asarray(release_ms, dtype=np.float64)
    if len(intervals_ms) == 0:
        return np.full(t.shape, -np.inf)
    edges = np.asarray(intervals_ms, dtype=np.float64)                            # (K, 2)
    lo, hi = edges[:, 0], edges[:, 1]
    inside = np.minimum(t[..., None] - lo, hi - t[..., None])                     # (..., K)
    # inside an interval: min(t - t0, t1 - t) > 0 for that one interval; outside: max over
    # intervals of that min is minus the distance to the nearest edge
    return inside.max(axis=-1)


def uniform_edge_distance_ms(intervals_ms) -> float:
    r"""Mean distance to the nearest edge of a release uniform over the union of intervals:
    :math:`\sum_k L_k^2/4 \,/\, \sum_k L_k` (an interval of length L: mean of min(u, L - u) over
    u uniform on [0, L] is L/4). NaN for an empty window."""
    lengths = np.asarray([t1 - t0 for t0, t1 in intervals_ms], dtype=np.float64)
    total = lengths.sum()
    return float((lengths ** 2).sum() / 4.0 / total) if total > 0 else math.nan


@dataclass
class WindowCache:
    """Good windows of the noise-free swing per gain level (exact intervals, computed once)."""

    config: ThrowingConfig

    def __post_init__(self) -> None:
        self._windows: dict[int, tuple[tuple[float, float], ...]] = {}

    def intervals_ms(self, level: int):
        if level not in self._windows:
            alpha = float(self.config.curriculum.alpha(torch.tensor(level)))
            self._windows[level] = good_window(alpha, self.config.target, self.config.arm).intervals_ms
        return self._windows[level]


def learner_metrics(records: dict, windows: WindowCache, last: int) -> list[dict]:
    """Per-learner numbers over the last ``last`` trials (defined in :mod:`cerebtorch.studies.noise`)."""
    curriculum = windows.config.curriculum
    tail = slice(-last, None)
    out = []
    for b in range(records["hit"].shape[1]):
        t_ms = 1e3 * records["release_time_s"][tail, b]
        levels = records["gain_level"][tail, b]
        distance = np.empty_like(t_ms)
        uniform = np.empty_like(t_ms)
        for lv in np.unique(levels):
            at = levels == lv
            intervals = windows.intervals_ms(int(lv))
            distance[at] = edge_distance_ms(t_ms[at], intervals)
            uniform[at] = uniform_edge_distance_ms(intervals)
        inside = distance > 0
        final_level = int(records["final_gain_level"][b])
        final_intervals = windows.intervals_ms(final_level)
        mean_inside = float(distance[inside].mean()) if inside.any() else math.nan
        mean_uniform_inside = float(uniform[inside].mean()) if inside.any() else math.nan
        out.append({
            "hit_rate": float(records["hit"][tail, b].mean()),
            "too_high_rate": float(records["too_high"][tail, b].mean()),
            "release_time_sd_ms": float(t_ms.std(ddof=1)),
            "release_theta_sd_deg": float(np.degrees(records["release_theta_rad"][tail, b]).std(ddof=1)),
            "release_theta_dot_sd_deg_s": float(np.degrees(records["release_theta_dot_rad_s"][tail, b]).std(ddof=1)),
            "edge_distance_ms": float(np.mean(np.maximum(distance, -1e3))),
            "edge_distance_inside_ms": mean_inside,
            "uniform_edge_distance_ms": mean_uniform_inside,
            "edge_distance_ratio": mean_inside / mean_uniform_inside if inside.any() else math.nan,
            "inside_window": float(inside.mean()),
            "final_alpha_per_s": float(curriculum.alpha(torch.tensor(final_level))),
            "final_window_ms": float(sum(t1 - t0 for t0, t1 in final_intervals)),
        })
    return out


def summarise(values) -> dict:
    """Median and inter-quartile range across learners (NaNs left out; ``n`` counts the rest)."""
    v = np.asarray([x for x in values if not math.isnan(x)], dtype=np.float64)
    if v.size == 0:
        return {"median": math.nan, "q25": math.nan, "q75": math.nan, "n": 0}
    q25, med, q75 = np.percentile(v, [25, 50, 75])
    return {"median": float(med), "q25": float(q25), "q75": float(q75), "n": int(v.size)}
