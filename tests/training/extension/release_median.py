"""A worked example of a new scalar as one file: the median release time.

Selected by ``class_path: release_median.ReleaseMedian`` in ``tiny_extra_scalar.yaml`` beside
it; nothing in ``cerebtorch`` names it. It logs through ``logger.log_metrics`` of every logger
(:func:`cerebtorch.training.callbacks.loggers.log_metrics`), so TensorBoard, CSV or any other
Lightning logger gets it.
"""

from __future__ import annotations

import torch

from cerebtorch.training.callbacks.base import EveryNTrials
from cerebtorch.training.callbacks.loggers import log_metrics
from cerebtorch.task.batch import active_mask


class ReleaseMedian(EveryNTrials):
    """``release/time_median_ms``: median release time over the learners and trials since the last point."""

    def __init__(self, every_n_trials: int = 10):
        super().__init__(every_n_trials)
        self._times_ms: list[torch.Tensor] = []

    def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx) -> None:
        result = module.last_result
        if result is None:
            return
        active = active_mask(result)
        self._times_ms.append(result.release_time_s.double().cpu()[active.cpu()] * 1e3)
        step = self.due(module)
        if step is None:
            return
        times, self._times_ms = torch.cat(self._times_ms), []
        if trainer.is_global_zero:
            log_metrics(trainer, {"release/time_median_ms": float(times.quantile(0.5))}, step=step)
