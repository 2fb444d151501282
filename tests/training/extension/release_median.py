"""A worked example of a new TensorBoard scalar as one file: the median release time.

Selected by ``class_path: release_median.ReleaseMedian`` in ``tiny_extra_scalar.yaml`` beside
it; nothing in ``cerebtorch`` names it.
"""

from __future__ import annotations

import torch

from cerebtorch.training.callbacks.base import EveryNTrials, tensorboard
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
        tb = tensorboard(trainer)
        if step is None or tb is None:
            return
        times, self._times_ms = torch.cat(self._times_ms), []
        if trainer.is_global_zero:
            tb.add_scalar("release/time_median_ms", float(times.quantile(0.5)), global_step=step)
