"""Health of a run, to every logger: ``health/active_learners``, ``health/weight_min`` and
``health/weight_max`` (over the active learners' synaptic weights, 0 and 0 for a learner without
any), ``health/rss_mb`` and ``health/peak_rss_mb`` (this process, rank 0 under DDP)."""

from __future__ import annotations

import math
import os
import resource

from cerebtorch.training.callbacks.base import EveryNTrials
from cerebtorch.training.callbacks.loggers import log_metrics


class Health(EveryNTrials):
    """Active learners, weight range and memory every ``every_n_trials`` trials."""

    def __init__(self, every_n_trials: int = 10):
        """
        Args:
            every_n_trials: logging interval (trials).
        """
        super().__init__(every_n_trials)

    def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx) -> None:
        step = self.due(module)
        if step is None or not trainer.loggers:
            return
        state = module.learner_state()          # collectives first, on every rank
        weight_min, weight_max = weight_range(module)
        if trainer.is_global_zero:
            log_metrics(trainer, {"health/active_learners": float(state.active.sum()),
                                  "health/weight_min": weight_min, "health/weight_max": weight_max,
                                  "health/rss_mb": rss_mb(), "health/peak_rss_mb": peak_rss_mb()}, step)


def weight_range(module) -> tuple[float, float]:
    """Smallest and largest synaptic weight over the run's active learners (0, 0: no weights);
    a collective under DDP."""
    task = module.task
    weights = [w[task.active] for w in task.learner.synaptic_weights()]
    lo = min((float(w.min()) for w in weights if w.numel()), default=math.inf)
    hi = max((float(w.max()) for w in weights if w.numel()), default=-math.inf)
    both = module.gather_values([lo, hi])               # (W, 2)
    lo, hi = float(both[:, 0].min()), float(both[:, 1].max())
    return (lo, hi) if math.isfinite(lo) else (0.0, 0.0)


def rss_mb() -> float:
    """Resident set size of this process now (MiB; 0 where /proc is missing)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError, IndexError):
        return 0.0


def peak_rss_mb() -> float:
    """Peak resident set size of this process so far (MiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
