"""The comparison's measures of a finished run (pure: trials.csv frames and snapshot dicts in,
numbers per learner out), shared by ``python -m cerebtorch.studies.compare`` and notebook 04.

- :func:`hit_matrix`, :func:`trials_to_criterion`, :func:`binned`: the learning curve;
- :func:`summarise`: one model's row of the table (per learner, each as an array over learners);
- :func:`release_vs_window`: where the last trials' releases fell against the good window at each
  learner's final gain (what each model learned, from trials.csv alone);
- :func:`release_cell`: the release PC's rate in and out of the good window and its weights after
  training, for a spiking learner's ``snapshots.pt`` (Fig. 3C–E's quantities).
"""

from __future__ import annotations

import numpy as np

from cerebtorch.physics.target import TargetParams
from cerebtorch.physics.window import good_window
from cerebtorch.runfiles.plots import smoothed_rate_hz

CRITERION_WINDOW, CRITERION_LEVEL, BIN = 50, 0.5, 10
"""trials to criterion: trailing window (trials) and level; learning-curve bin (trials)"""
FINAL_TRIALS = 100
"""the "final" hit rate and the learned releases: the last this many trials"""


def hit_matrix(df) -> np.ndarray:
    """trials.csv frame -> (B, N) real-target hits, learners by id, trials in order."""
    table = df.pivot(index="learner", columns="trial", values="hit").sort_index()
    return table.to_numpy(dtype=np.float64)


def trials_to_criterion(hits: np.ndarray, window: int = CRITERION_WINDOW, level: float = CRITERION_LEVEL
                        ) -> np.ndarray:
    """(B, N) hits -> (B,) the first trial number (1-based) at which the mean of the trailing
    ``window`` trials is >= ``level``; NaN where it never is (or fewer than ``window`` trials)."""
    B, N = hits.shape
    out = np.full(B, np.nan)
    if N < window:
        return out
    c = np.cumsum(np.concatenate([np.zeros((B, 1)), hits], axis=1), axis=1)
    trailing = (c[:, window:] - c[:, :-window]) / window              # (B, N - window + 1): ends at trial window..N
    reached = trailing >= level - 1e-12
    first = reached.argmax(axis=1)
    ok = reached.any(axis=1)
    out[ok] = first[ok] + window
    return out


def binned(hits: np.ndarray, width: int = BIN) -> np.ndarray:
    """(B, N) -> (B, N // width) mean per bin of ``width`` trials."""
    B, N = hits.shape
    n = N // width
    return hits[:, :n * width].reshape(B, n, width).mean(-1)


def median_iqr(values: np.ndarray, fmt: str = "{:.3g}") -> str:
    """'median [q25, q75]' of the finite values (or 'n/a')."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return "n/a"
    q25, q50, q75 = np.percentile(v, [25, 50, 75])
    return f"{fmt.format(q50)} [{fmt.format(q25)}, {fmt.format(q75)}]"


def summarise(df, timing: dict | None = None) -> dict:
    """One model's row of the table from its trials.csv frame (and its run's timing)."""
    hits = hit_matrix(df)
    B, N = hits.shape
    to50 = trials_to_criterion(hits)
    final = hits[:, max(0, N - FINAL_TRIALS):].mean(1)
    last = df[df.trial == df.trial.max()].sort_values("learner")
    late = df[df.trial > df.trial.max() - FINAL_TRIALS]
    spread = late.groupby("learner").release_time_ms.quantile([0.25, 0.75]).unstack().sort_index()
    release_iqr = (spread[0.75] - spread[0.25]).to_numpy(np.float64)    # robust to the floor's outliers
    per_1000 = (lambda s: s * 1000.0 / N) if timing else (lambda s: None)
    return {
        "learners": B, "trials": N,
        "to50": to50, "never": int(np.isnan(to50).sum()),
        "final_hit": final,
        "final_half_width_m": last.window_half_width_m.to_numpy(np.float64),
        "final_alpha_per_s": last.alpha_per_s.to_numpy(np.float64),
        "release_iqr_ms": release_iqr,
        "wall_s_per_1000": per_1000(timing["wall_s"]) if timing else None,
        "cpu_s_per_1000": per_1000(timing["cpu_s"]) if timing else None,
        "curve": binned(hits),
    }


def good_intervals_ms(alpha: float, target: TargetParams, cache: dict | None = None) -> tuple:
    """The exact good release intervals ((t0, t1), ...) in ms at gain ``alpha`` (cached by gain);
    at some gains the window is two disjoint intervals."""
    cache = {} if cache is None else cache
    key = (round(float(alpha), 9), target.height_m)
    if key not in cache:
        cache[key] = good_window(float(alpha), target).intervals_ms
    return cache[key]


def _inside(t_ms: np.ndarray, intervals) -> np.ndarray:
    out = np.zeros(np.shape(t_ms), dtype=bool)
    for lo, hi in intervals:
        out |= (t_ms >= lo) & (t_ms <= hi)
    return out


def _centre(intervals) -> float:
    """The middle of the window's hull (its first start to its last end), NaN when empty."""
    return 0.5 * (intervals[0][0] + intervals[-1][1]) if intervals else np.nan


def release_vs_window(df, target: TargetParams = TargetParams(), last: int = FINAL_TRIALS) -> dict:
    """Per learner (B,), over its last ``last`` trials: the share of releases inside the exact
    good window at its final gain, the median release time minus the window's centre (ms; the
    middle of its hull) and the window's width (ms, the intervals' total); plus all those releases
    relative to their learner's centre, pooled (ms)."""
    final = df[df.trial == df.trial.max()].sort_values("learner")
    late = df[df.trial > df.trial.max() - last]
    cache: dict = {}
    inside, offset, width, pooled = [], [], [], []
    for row in final.itertuples():
        intervals = good_intervals_ms(row.alpha_per_s, target, cache)
        t = late[late.learner == row.learner].release_time_ms.to_numpy(np.float64)
        centre = _centre(intervals)
        inside.append(np.mean(_inside(t, intervals)))
        offset.append(np.median(t) - centre)
        width.append(sum(hi - lo for lo, hi in intervals))
        pooled.append(t - centre)
    return {"inside": np.array(inside), "offset_ms": np.array(offset), "window_ms": np.array(width),
            "relative_ms": np.concatenate(pooled) if pooled else np.zeros(0)}


def release_cell(snapshot: dict, t_ms: np.ndarray, windows_ms: list) -> dict:
    """A spiking learner's release PC after training (a ``snapshots.pt`` entry with ``spikes``
    (B, T, n_cells), cell 0 the release PC, and ``w_exc_release`` (B, n_gc)): per learner (B,)
    its mean rate inside and outside its good window ``windows_ms[b]`` (its intervals, ms) in Hz,
    the time of its peak rate minus the window's centre (ms; NaN for a silent cell) and its
    relative spike times; its excitatory weights pooled over learners."""
    spikes = snapshot["spikes"][..., 0]                                         # (B, T)
    rate = smoothed_rate_hz(spikes, float(snapshot.get("dt_s", 1e-3)))          # (B, T)
    inside, outside, peak = [], [], []
    for b in range(rate.shape[0]):
        mask = _inside(t_ms, windows_ms[b])
        inside.append(rate[b, mask].mean() if mask.any() else np.nan)
        outside.append(rate[b, ~mask].mean())
        silent = not bool(spikes[b].any())
        peak.append(np.nan if silent else t_ms[int(np.argmax(rate[b]))] - _centre(windows_ms[b]))
    return {"rate_inside_hz": np.array(inside), "rate_outside_hz": np.array(outside),
            "peak_offset_ms": np.array(peak), "rate_hz": rate, "silent": int(np.sum(np.isnan(peak))),
            "w_exc": snapshot["w_exc_release"].double().numpy().ravel()}
