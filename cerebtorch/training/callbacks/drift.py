"""``release/drift_ms``: how far a kept release moves before it recurs (:mod:`cerebtorch.task.drift`),
the median over the learners and kept trials since the last point, every ``every_n_trials``."""

from __future__ import annotations

import torch

from cerebtorch.physics.swings import swing_times
from cerebtorch.task.drift import release_drift_s
from cerebtorch.training.callbacks.base import EveryNTrials
from cerebtorch.training.callbacks.loggers import log_metrics


class ReleaseDrift(EveryNTrials):
    """The release drift per kept trial (ms); NaN points (no kept trial since the last) are skipped."""

    def __init__(self, every_n_trials: int = 10):
        super().__init__(every_n_trials)
        self._prev = None
        self._drift_ms: list[torch.Tensor] = []

    def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx) -> None:
        result = module.last_result
        if result is None or result.release_probability is None:
            return
        if self._prev is not None and self._prev.trial == result.trial - 1 \
                and self._prev.release_time_s.shape == result.release_time_s.shape:
            dt = module.config.dt_s
            drift = release_drift_s(self._prev, result, swing_times(dt), dt)
            self._drift_ms.append(drift.cpu() * 1e3)
        self._prev = result
        step = self.due(module)
        if step is None or not self._drift_ms:
            return
        values, self._drift_ms = torch.cat(self._drift_ms), []
        values = values[torch.isfinite(values)]
        if trainer.is_global_zero and values.numel():
            log_metrics(trainer, {"release/drift_ms": float(values.median())}, step)
