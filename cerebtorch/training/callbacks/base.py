"""What every logging callback shares: an interval in trials and the run's TensorBoard writer."""

from __future__ import annotations

import pytorch_lightning as pl

from cerebtorch.validation import check_int


class EveryNTrials(pl.Callback):
    """A callback that acts every ``every_n_trials`` trials and after the run's last trial."""

    def __init__(self, every_n_trials: int):
        check_int(callback_field(self, "every_n_trials"), every_n_trials, 1, 10_000_000)
        self.every_n_trials = every_n_trials

    def due(self, module) -> int | None:
        """The number of trials done if this step's trial is one to act on, else None."""
        result = module.last_result
        if result is None:
            return None
        done = result.trial + 1
        return done if done % self.every_n_trials == 0 or done == module.n_trials else None


def callback_field(callback, name: str) -> str:
    """How an error names a callback's ``init_args`` field: ``trainer.callbacks[Class].name``."""
    return f"trainer.callbacks[{type(callback).__name__}].{name}"


def tensorboard(trainer):
    """The logger's writer (``SummaryWriter`` on rank 0), or None without a logger."""
    return None if trainer.logger is None else trainer.logger.experiment
