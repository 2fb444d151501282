"""``snapshots.pt``: the network before, at half-way through and after training, for the figures.

``{"before" | "during" | "after": snapshot}`` (:func:`cerebtorch.task.throwing.snapshot` of the
first ``learners`` learners; rank 0's first ones under DDP). Written with every checkpoint (so a
resumed run keeps its 'before') and at the end, to a temporary name unique to this process and
renamed (:func:`~cerebtorch.runfiles.rundir.atomic_torch_save`); a resumed run reads the file back
as data (``weights_only``, :func:`~cerebtorch.runfiles.run.load_snapshots`).
"""

from __future__ import annotations

import sys

import pytorch_lightning as pl
from cerebtorch.runfiles.rundir import atomic_torch_save
from cerebtorch.runfiles.run import load_snapshots
from cerebtorch.task.throwing import snapshot
from cerebtorch.training.callbacks.base import callback_field
from cerebtorch.validation import check_int


class Snapshots(pl.Callback):
    """The first ``learners`` learners' snapshots, written to ``<run dir>/snapshots.pt``."""

    def __init__(self, learners: int = 64):
        """
        Args:
            learners: how many learners' network snapshots are kept (the first ones).
        """
        check_int(callback_field(self, "learners"), learners, 1, 10_000_000)
        self.learners = learners
        self.snapshots: dict = {}

    def on_train_start(self, trainer, module) -> None:
        if not trainer.is_global_zero:
            return
        path = module.run_dir / "snapshots.pt"
        start = int(module.task.trial_count)
        if start > 0 and path.exists():
            self.snapshots = load_snapshots(path)
        if start == 0:
            self.snapshots["before"] = snapshot(module.task, self.learners)
        if module.shard is not None and self.learners > module.shard.n_local:
            print(f"cerebtorch fit: note: snapshots.pt and the release-rate figures hold the first "
                  f"{module.shard.n_local} learners (those of process 0), not Snapshots learners="
                  f"{self.learners}", file=sys.stderr)

    def _take_during(self, trainer, module) -> None:
        """Half-way through the run (whatever order the callbacks run in, before that trial's checkpoint)."""
        result = module.last_result
        if (trainer.is_global_zero and result is not None and result.trial + 1 == module.n_trials // 2
                and "during" not in self.snapshots):
            self.snapshots["during"] = snapshot(module.task, self.learners)

    def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx) -> None:
        self._take_during(trainer, module)

    def on_save_checkpoint(self, trainer, module, checkpoint: dict) -> None:
        self._take_during(trainer, module)
        if trainer.is_global_zero:
            atomic_torch_save(self.snapshots, module.run_dir / "snapshots.pt")

    def on_train_end(self, trainer, module) -> None:
        if trainer.is_global_zero and int(module.task.trial_count) >= module.n_trials:
            self.snapshots["after"] = snapshot(module.task, self.learners)
            atomic_torch_save(self.snapshots, module.run_dir / "snapshots.pt")

