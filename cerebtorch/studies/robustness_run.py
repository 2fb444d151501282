"""One condition of the robustness study (and of a tune's objective): train B learners for N trials
on one config and summarise them (:func:`~cerebtorch.studies.robustness_metrics.condition_metrics`).

Its cost is measured where it runs, a single-thread process (:mod:`cerebtorch.studies.executors`):
CPU milliseconds per learner-trial of the trials after the first (the task's construction and the
first trial, which loads the compiled kernels and fills the swing caches, left out).
"""

from __future__ import annotations

import time

import numpy as np

PRUNE_WINDOW = 50
"""trials the pruning check's hit rate is taken over"""


def run_condition(config: dict, learners: int, trials: int, seed: int, device: str = "cpu",
                  prune: dict | None = None) -> dict:
    """Train ``learners`` learners for ``trials`` trials on ``config`` (``model.config`` as a
    mapping); ``{"metrics", "cost_ms_per_learner_trial", "loop_wall_s", "pruned"}``.

    ``prune`` (``{"after_trials": n, "below": h}``): stop after trial n when the median over the
    learners of the hit rate over its last :data:`PRUNE_WINDOW` trials is below h; ``metrics`` is
    then None and ``pruned`` says where and at what rate."""
    from cerebtorch.studies.robustness_metrics import condition_metrics
    from cerebtorch.task.config_io import config_from_dict
    from cerebtorch.task.drift import release_drift_s
    from cerebtorch.task.throwing import ThrowingTask

    cfg = config_from_dict(config, "the condition's config")
    task = ThrowingTask(cfg, n_learners=learners, seed=seed, device=device)
    hits, drift, spikes, heights = [], [], [], []
    prev = None
    t_s = task.swing_batch().t_s
    cpu0 = wall0 = None
    for k in range(trials):
        if k == 1:
            cpu0, wall0 = time.process_time(), time.perf_counter()
        result = task.trial()
        hits.append(result.hit.cpu().numpy())
        heights.append(result.target_height_m.cpu().numpy())
        if result.spikes is not None:
            spikes.append(result.spikes[:, :, 0].sum(1).cpu().numpy())
        if prev is not None:
            drift.append(release_drift_s(prev, result, t_s, cfg.dt_s).cpu().numpy())
        prev = result
        if prune and k + 1 == prune["after_trials"]:
            rate = float(np.median(np.mean(hits[-PRUNE_WINDOW:], axis=0)))
            if rate < prune["below"]:
                return {"metrics": None, "pruned": {"after_trials": k + 1, "hit_rate": rate},
                        "cost_ms_per_learner_trial": 1e3 * (time.process_time() - cpu0) / (learners * k),
                        "loop_wall_s": time.perf_counter() - wall0}
    cpu = time.process_time() - cpu0
    wall = time.perf_counter() - wall0
    drift.append(np.full(learners, np.nan))
    metrics = condition_metrics(np.array(hits), task.alpha_per_s.cpu().numpy(), np.array(drift),
                                np.array(spikes) if spikes else None, np.array(heights))
    return {"metrics": metrics, "pruned": None, "cost_ms_per_learner_trial": 1e3 * cpu / (learners * (trials - 1)),
            "loop_wall_s": wall}
