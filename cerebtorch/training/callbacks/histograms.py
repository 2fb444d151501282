"""Weight histograms in TensorBoard (its loggers only: Lightning has no logger-neutral histogram): ``weights/<name>`` for every tensor the learner's
``weight_histograms()`` names (the cerebellar learner: ``release_excitatory`` and
``release_inhibitory``; a comparator: its parameters), over the run's active learners."""

from __future__ import annotations

from cerebtorch.training.callbacks.base import EveryNTrials
from cerebtorch.training.callbacks.loggers import tensorboard_writers


class WeightHistograms(EveryNTrials):
    """The learner's named weights as histograms every ``every_n_trials`` trials."""

    def __init__(self, every_n_trials: int = 100):
        """
        Args:
            every_n_trials: histogram interval (trials).
        """
        super().__init__(every_n_trials)

    def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx) -> None:
        step = self.due(module)
        writers = tensorboard_writers(trainer)      # the same on every rank (the loggers are configured alike)
        if step is None or not writers:
            return
        active = module.whole(module.task.active)          # collectives: on every rank
        hists = {name: module.whole(w.detach())[active] for name, w in module.task.learner.weight_histograms().items()}
        if not trainer.is_global_zero:
            return
        for tb in writers:
            for name, values in hists.items():
                tb.add_histogram(f"weights/{name}", values.float().cpu(), step)
