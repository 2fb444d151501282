"""Noise study conditions and runner: the noise kinds and levels, one level's trials, the whole study.

Each (kind, level) runs B learners (seeds ``seed .. seed + B - 1``) for N trials of the paper's
task (:class:`ThrowingTask` with the default :class:`ThrowingConfig`, only ``config.noise``
changed); the noise-free level is one run shared by the kinds (the same config). The numbers
taken from the trials are :mod:`cerebtorch.studies.noise_metrics`.
"""

from __future__ import annotations

import time

import numpy as np

from cerebtorch.studies.noise_metrics import WindowCache, learner_metrics, summarise
from cerebtorch.task.throwing import NoiseParams, ThrowingConfig, ThrowingTask
from cerebtorch.validation import ConfigError

KINDS = ("sensory", "motor", "jitter")
"""noise kinds, each a field of :class:`NoiseParams`"""
UNITS = {"sensory": "fraction of range", "motor": "N m", "jitter": "ms"}
DEFAULT_LEVELS = {"sensory": (0.0, 0.02, 0.05, 0.1), "motor": (0.0, 2.0, 5.0, 10.0),
                  "jitter": (0.0, 1.0, 2.0, 4.0)}
"""levels in the CLI's units: sensory sd as a fraction of each mossy variable's encoder range,
motor sd in N m (held over each 1 ms step), release-time jitter sd in ms"""
QUICK = dict(learners=2, trials=20, last=10, levels={"sensory": (0.0, 0.05), "motor": (0.0, 5.0),
                                                     "jitter": (0.0, 2.0)})


def noise_params(kind: str, level: float) -> NoiseParams:
    """The :class:`NoiseParams` of one kind at one level (CLI units)."""
    if kind == "sensory":
        return NoiseParams(sensory_sd=level)
    if kind == "motor":
        return NoiseParams(motor_sd_nm=level)
    if kind == "jitter":
        return NoiseParams(release_jitter_s=1e-3 * level)
    raise ConfigError(f"noise kind must be one of {KINDS}, got {kind!r}")


def run_level(kind: str, level: float, learners: int, trials: int, seed: int) -> dict:
    """Run B learners for N trials with one noise setting; per-trial records (N, B) as arrays."""
    config = ThrowingConfig(noise=noise_params(kind, level))
    task = ThrowingTask(config, n_learners=learners, seed=seed)
    names = ("release_time_s", "release_theta_rad", "release_theta_dot_rad_s", "gain_level", "hit",
             "too_high", "window_hit")
    records = {n: [] for n in names}
    cpu0, wall0 = time.process_time(), time.perf_counter()
    for _ in range(trials):
        result = task.trial()
        for n in names:
            records[n].append(getattr(result, n).cpu().numpy())
    out = {n: np.stack(v) for n, v in records.items()}                            # (N, B)
    out["final_gain_level"] = task.gain_level.cpu().numpy()
    out["cpu_s"], out["wall_s"] = time.process_time() - cpu0, time.perf_counter() - wall0
    return out


def run_study(levels: dict, learners: int, trials: int, last: int, seed: int, log=print) -> dict:
    """Every (kind, level); the noise-free level runs once and is shared by the kinds."""
    windows = WindowCache(ThrowingConfig())
    results, shared_zero = [], None
    for kind in levels:
        for level in levels[kind]:
            if level == 0 and shared_zero is not None:
                per_learner, cpu_s, wall_s = shared_zero
            else:
                records = run_level(kind, level, learners, trials, seed)
                per_learner = learner_metrics(records, windows, last)
                cpu_s, wall_s = records["cpu_s"], records["wall_s"]
                if level == 0:
                    shared_zero = (per_learner, cpu_s, wall_s)
                log(f"{kind} {level:g} {UNITS[kind]}: {learners} x {trials} trials, {cpu_s:.1f} CPU s, "
                    f"median hit rate {summarise([m['hit_rate'] for m in per_learner])['median']:.2f}")
            summary = {key: summarise([m[key] for m in per_learner]) for key in per_learner[0]}
            results.append({"kind": kind, "level": level, "unit": UNITS[kind], "cpu_s": cpu_s,
                            "wall_s": wall_s, "summary": summary, "learners": per_learner})
    return {"results": results,
            "windows_ms": {str(k): [list(iv) for iv in v] for k, v in windows._windows.items()}}
