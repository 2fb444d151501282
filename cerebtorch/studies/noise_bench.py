"""Noise study speed: CPU and wall time of one trial per noise kind, and a profile of one kind.

Timings are printed, never asserted (``python -m cerebtorch.studies.noise --bench`` /
``--profile KIND``); docs/noise.md records the numbers measured with them.
"""

from __future__ import annotations

import time

import numpy as np

from cerebtorch.task.throwing import NoiseParams, ThrowingConfig, ThrowingTask


BENCH_NOISE = {"sensory": dict(sensory_sd=0.02), "motor": dict(motor_sd_nm=2.0),
               "jitter": dict(release_jitter_s=0.002), "none": {}}
"""the settings :func:`bench` times (the cost does not depend on the level, only on the kind)"""


def bench(sizes=(1, 16), repeats: dict | None = None, log=print) -> list[dict]:
    """CPU and wall ms per learner-trial of ``task.trial()`` for each noise kind and batch size
    (medians over ``repeats[B]`` trials after one warm-up trial; CPU time is this process's)."""
    repeats = repeats or {1: 5, 16: 2}
    rows = []
    for kind, noise in BENCH_NOISE.items():
        for B in sizes:
            task = ThrowingTask(ThrowingConfig(noise=NoiseParams(**noise)), n_learners=B, seed=0)
            task.trial()
            cpu, wall = [], []
            for _ in range(repeats.get(B, 3)):
                c0, w0 = time.process_time(), time.perf_counter()
                task.trial()
                cpu.append(time.process_time() - c0)
                wall.append(time.perf_counter() - w0)
            row = {"kind": kind, "learners": B, "cpu_ms_per_learner_trial": 1e3 * float(np.median(cpu)) / B,
                   "wall_ms_per_learner_trial": 1e3 * float(np.median(wall)) / B, "trials": len(cpu)}
            rows.append(row)
            log(f"{kind:8s} B={B:3d}: {row['cpu_ms_per_learner_trial']:8.1f} CPU ms, "
                f"{row['wall_ms_per_learner_trial']:8.1f} wall ms per learner-trial (median of {len(cpu)})")
    return rows


def profile(kind: str, learners: int = 1, trials: int = 5, top: int = 12) -> None:
    """Print cProfile's top functions (by own time) over ``trials`` trials of one noise kind
    (after one warm-up trial that compiles and caches)."""
    import cProfile
    import pstats

    task = ThrowingTask(ThrowingConfig(noise=NoiseParams(**BENCH_NOISE[kind])), n_learners=learners, seed=0)
    task.trial()
    prof = cProfile.Profile()
    c0 = time.process_time()
    prof.enable()
    for _ in range(trials):
        task.trial()
    prof.disable()
    print(f"{kind} noise, B={learners}: {1e3 * (time.process_time() - c0) / (trials * learners):.1f} CPU ms "
          f"per learner-trial under the profiler")
    pstats.Stats(prof).sort_stats("tottime").print_stats(top)
