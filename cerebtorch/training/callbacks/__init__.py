"""Everything a run writes besides trials.csv, one Lightning callback per concept.

Listed in the YAML under ``trainer.callbacks`` (``class_path`` + ``init_args``); a config that
lists none gets :data:`DEFAULT_CALLBACKS` (the paper's set). A new TensorBoard scalar or figure is
one new callback file and one YAML line (they log through :mod:`.loggers`, so any Lightning
logger gets the scalars): callbacks read ``module.task``, ``module.run_dir`` and
``module.last_result`` (the trial just run, None when none ran) and gather with
``module.whole`` / ``module.learner_state`` / ``module.gather_values``, which are collectives
under DDP (call them on every rank; write only where ``trainer.is_global_zero``).
"""

from cerebtorch.training.callbacks.checkpoint import RunCheckpoint
from cerebtorch.training.callbacks.drift import ReleaseDrift
from cerebtorch.training.callbacks.figures import FigureImages
from cerebtorch.training.callbacks.health import Health
from cerebtorch.training.callbacks.histograms import WeightHistograms
from cerebtorch.training.callbacks.hparams import HParams
from cerebtorch.training.callbacks.progress import TrialProgress
from cerebtorch.training.callbacks.run_info import RunInfo
from cerebtorch.training.callbacks.scalars import ThrowScalars
from cerebtorch.training.callbacks.snapshots import Snapshots

__all__ = ["DEFAULT_CALLBACKS", "FigureImages", "HParams", "Health", "ReleaseDrift", "RunCheckpoint", "RunInfo",
           "Snapshots", "ThrowScalars", "TrialProgress", "WeightHistograms"]

DEFAULT_CALLBACKS = [
    {"class_path": f"cerebtorch.training.callbacks.{name}", "init_args": init_args}
    for name, init_args in (("TrialProgress", {}), ("RunInfo", {}), ("ThrowScalars", {"every_n_trials": 10}),
                            ("ReleaseDrift", {"every_n_trials": 10}), ("Health", {"every_n_trials": 10}),
                            ("WeightHistograms", {"every_n_trials": 100}),
                            ("FigureImages", {"every_n_trials": 250, "learners": 64}), ("HParams", {}),
                            ("Snapshots", {"learners": 64}), ("RunCheckpoint", {"every_n_trials": 100}))
]
"""``trainer.callbacks`` of configs/paper.yaml, the default when a config lists none"""
