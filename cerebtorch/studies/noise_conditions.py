"""Noise study conditions and runner: the noise kinds and levels, one level's trials, the whole study.

Each (kind, level) runs B learners (seeds ``seed .. seed + B - 1``) for N trials of the paper's
task (:class:`~cerebtorch.task.throwing.ThrowingTask` with the default :class:`~cerebtorch.task.config.ThrowingConfig`, only ``config.noise``
changed), one condition of the study's executor each; the noise-free level is one condition shared
by the kinds (the same config). The numbers taken from the trials are
:mod:`cerebtorch.studies.noise_metrics`.
"""

from __future__ import annotations

import time

import numpy as np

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


def noise_params(kind: str, level: float):
    """The :class:`~cerebtorch.task.config.NoiseParams` of one kind at one level (CLI units)."""
    from cerebtorch.task.throwing import NoiseParams

    if kind == "sensory":
        return NoiseParams(sensory_sd=level)
    if kind == "motor":
        return NoiseParams(motor_sd_nm=level)
    if kind == "jitter":
        return NoiseParams(release_jitter_s=1e-3 * level)
    raise ConfigError(f"noise kind must be one of {KINDS}, got {kind!r}")


def run_level(config, learners: int, trials: int, seed: int) -> dict:
    """Run B learners for N trials of ``config``; per-trial records (N, B) as arrays."""
    from cerebtorch.task.throwing import ThrowingTask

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


def level_condition(config: dict, learners: int, trials: int, last: int, seed: int) -> dict:
    """One noise setting (the executor's unit): per-learner numbers, its CPU and wall time, and
    the noise-free good windows it looked up."""
    from cerebtorch.studies.noise_metrics import WindowCache, learner_metrics
    from cerebtorch.task.config_io import config_from_dict
    from cerebtorch.task.throwing import ThrowingConfig

    windows = WindowCache(ThrowingConfig())
    records = run_level(config_from_dict(config), learners, trials, seed)
    return {"learners": learner_metrics(records, windows, last), "cpu_s": records["cpu_s"],
            "wall_s": records["wall_s"],
            "windows_ms": {str(k): [list(iv) for iv in v] for k, v in windows._windows.items()}}


def conditions(levels: dict, learners: int, trials: int, last: int, seed: int) -> list:
    """One condition per noise setting, ``kind=level``; the noise-free level is one condition,
    ``none``, shared by the kinds (the same config)."""
    from cerebtorch.studies.conditions import Condition
    from cerebtorch.task.config_io import config_to_dict
    from cerebtorch.task.throwing import ThrowingConfig

    out = {}
    for kind in levels:
        for level in levels[kind]:
            name = "none" if level == 0 else f"{kind}={level:g}"
            out.setdefault(name, Condition(name, "cerebtorch.studies.noise_conditions:level_condition", {
                "config": config_to_dict(ThrowingConfig(noise=noise_params(kind, level))), "learners": learners,
                "trials": trials, "last": last, "seed": seed}))
    return list(out.values())


def assemble(levels: dict, records: list[dict]) -> dict:
    """The study (results per kind and level, the windows) from the conditions' records."""
    from cerebtorch.studies.noise_metrics import summarise

    by = {r["condition"]: r["result"] for r in records}
    results, windows = [], {}
    for kind in levels:
        for level in levels[kind]:
            run = by.get("none" if level == 0 else f"{kind}={level:g}")
            if run is None:
                continue
            per_learner = run["learners"]
            windows.update(run["windows_ms"])
            summary = {key: summarise([m[key] for m in per_learner]) for key in per_learner[0]}
            results.append({"kind": kind, "level": level, "unit": UNITS[kind], "cpu_s": run["cpu_s"],
                            "wall_s": run["wall_s"], "summary": summary, "learners": per_learner})
    return {"results": results, "windows_ms": dict(sorted(windows.items(), key=lambda kv: int(kv[0])))}
