"""``run_info.json`` in the run directory: the package version and, from a git checkout, the commit
(:mod:`cerebtorch.runfiles.run_info`), written when training starts; a resumed run appends its own
record under ``"resumed"``."""

from __future__ import annotations

import sys
from datetime import datetime, timezone

import pytorch_lightning as pl

from cerebtorch.runfiles.run_info import run_info, write_run_info


class RunInfo(pl.Callback):
    """Which code made the run: ``<run dir>/run_info.json`` (rank 0)."""

    def on_train_start(self, trainer, module) -> None:
        if trainer.is_global_zero:
            started = datetime.now(timezone.utc).isoformat(timespec="seconds")
            write_run_info(module.run_dir, run_info(sys.argv, started))
