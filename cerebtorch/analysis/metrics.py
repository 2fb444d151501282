"""Per-learner measures of a finished run, the numbers the paper reports (SPEC §5).

All functions read what a run wrote (``trials.csv`` as a DataFrame, ``snapshots.pt`` as a dict)
and return one value per learner, so that a table can give mean, sd and min over learners with
none dropped.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from cerebtorch.analysis.figures import r_squared
from cerebtorch.physics.target import TargetParams
from cerebtorch.physics.window import good_window
from cerebtorch.runfiles.plots import smoothed_rate_hz


def per_learner(df: pd.DataFrame, first: int, last: int, column: str, how: str = "mean") -> pd.Series:
    """``column`` aggregated over trials ``first..last`` (inclusive, 0-based) for each learner."""
    part = df[(df.trial >= first) & (df.trial <= last)].groupby("learner")[column]
    return getattr(part, how)()


def gain_reductions(df: pd.DataFrame) -> pd.Series:
    """How many times each learner's gain was lowered (its too-high throws that changed the level)."""
    last = df.sort_values("trial").groupby("learner").tail(1).set_index("learner")
    # gain_level is the level a trial was thrown at; a too-high last trial lowers it once more
    return last.gain_level + last.too_high.astype(int)


def final_alpha(df: pd.DataFrame, alpha0_per_s: float, gain_factor: float) -> pd.Series:
    return alpha0_per_s * gain_factor ** gain_reductions(df)


def window_ms(alphas, target: TargetParams) -> np.ndarray:
    cache: dict[float, float] = {}
    out = []
    for a in np.asarray(alphas, dtype=float):
        key = round(float(a), 9)
        if key not in cache:
            cache[key] = good_window(float(a), target).width_ms
        out.append(cache[key])
    return np.array(out)


def state_cell_r2(snap: dict, sigma_s: float = 0.004) -> np.ndarray:
    """R² of each state PC's smoothed rate against its AB variable: (n_learners, n_state)."""
    spikes, ab = snap["spikes"], snap["state_ab"]
    B, _, n_pc = spikes.shape
    out = np.zeros((B, n_pc - 1))
    for b in range(B):
        rates = smoothed_rate_hz(spikes[b, :, 1:].T, snap["dt_s"], sigma_s)
        for j in range(n_pc - 1):
            out[b, j] = r_squared(rates[j], ab[b, :, j].numpy())
    return out


def release_spikes_near_window(snap: dict, target: TargetParams, margin_s: float = 0.010) -> np.ndarray:
    """Fraction of each learner's release-PC spikes within ``margin_s`` of its good window.

    NaN for a learner whose release PC did not fire or whose good window is empty.
    """
    t = snap["t_s"].numpy()
    spikes = snap["spikes"][..., 0].numpy()
    out = np.full(spikes.shape[0], np.nan)
    for b in range(spikes.shape[0]):
        intervals = good_window(float(snap["alpha_per_s"][b]), target).intervals_s
        if spikes[b].sum() == 0 or not intervals:
            continue
        near = np.zeros_like(t, dtype=bool)
        for t0, t1 in intervals:
            near |= (t >= t0 - margin_s) & (t <= t1 + margin_s)
        out[b] = spikes[b, near].sum() / spikes[b].sum()
    return out
