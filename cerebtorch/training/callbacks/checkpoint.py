"""``checkpoints/last.ckpt``: the whole run state (task, learners, random streams, Lightning's
loop), written atomically every ``every_n_trials`` trials, after the last trial, and at the trial
boundary where a stop was requested, so an interrupted run resumes exactly where it stopped.

Lightning raises its ``SIGTERMException`` at the end of the batch in which SIGTERM came, so the
trial has finished and its rows are written: the state is at a trial boundary and safe to save
(:meth:`RunCheckpoint.on_exception`). A ``KeyboardInterrupt`` can come mid-trial, so it is never
saved (the CLI turns the first Ctrl-C into a stop at the next boundary; a second one leaves the
last periodic checkpoint, which resume trims trials.csv back to).
"""

from __future__ import annotations

import os
from pathlib import Path

from pytorch_lightning.utilities.exceptions import SIGTERMException

from cerebtorch.runfiles.rundir import temp_name
from cerebtorch.training.callbacks.base import EveryNTrials


class RunCheckpoint(EveryNTrials):
    """``<run dir>/checkpoints/last.ckpt`` every ``every_n_trials`` trials, at the end and on stop."""

    def __init__(self, every_n_trials: int = 100):
        """
        Args:
            every_n_trials: checkpoint interval (trials).
        """
        super().__init__(every_n_trials)
        self.saved_at_stop: int | None = None
        """trial counter of the checkpoint saved when the run was stopped (None: none saved)"""

    @staticmethod
    def path(module) -> Path:
        return module.run_dir / "checkpoints" / "last.ckpt"

    def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx) -> None:
        if self.due(module) is not None:
            self.save(trainer, module)
        elif module.last_result is None and module.stop_requested is not None:   # every rank agreed to stop
            self._save_at_stop(trainer, module)

    def on_exception(self, trainer, module, exception) -> None:
        # under DDP the save is a collective that the other ranks may never join: not attempted
        # (the CLI's SIGINT/SIGTERM handler stops every rank at one trial boundary instead)
        if isinstance(exception, SIGTERMException) and module.shard is None:
            self._save_at_stop(trainer, module)

    def _save_at_stop(self, trainer, module) -> None:
        trial = int(module.task.trial_count)
        if trial > 0 and self.saved_at_stop is None:
            self.save(trainer, module)
            self.saved_at_stop = trial

    def save(self, trainer, module) -> None:
        """Atomic ``last.ckpt`` (a collective under DDP: the module gathers the whole run's state),
        through a temporary name unique to this process (a second process never shares it)."""
        ckpt = self.path(module)
        tmp = temp_name(ckpt)
        if trainer.is_global_zero:
            ckpt.parent.mkdir(parents=True, exist_ok=True)
        trainer.save_checkpoint(tmp, weights_only=False)     # the whole run state, loops included
        if trainer.is_global_zero:
            os.replace(tmp, ckpt)
