"""``release/drift_ms``: how far a kept release moves before it recurs (:mod:`cerebtorch.task.drift`),
the median over the learners and kept trials since the last point, every ``every_n_trials``."""

from __future__ import annotations

import math

import torch

from cerebtorch.task.drift import release_drift_s
from cerebtorch.training.callbacks.base import EveryNTrials, tensorboard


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
            drift = release_drift_s(self._prev, result, module.task.swing_batch().t_s, module.config.dt_s)
            self._drift_ms.append(drift.cpu() * 1e3)
        self._prev = result
        step = self.due(module)
        tb = tensorboard(trainer)
        if step is None or tb is None or not self._drift_ms:
            return
        values, self._drift_ms = torch.cat(self._drift_ms), []
        values = values[torch.isfinite(values)]
        if trainer.is_global_zero and values.numel() and not math.isnan(float(values.median())):
            tb.add_scalar("release/drift_ms", float(values.median()), global_step=step)
