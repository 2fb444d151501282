"""``cerebtorch fit``: Lightning's CLI over :class:`ThrowingModule` and :class:`TrialDataModule`.

Config files in ``configs/`` set ``model.*`` (the model, B, seed, trial count), ``trainer.*``
(Lightning: device via ``trainer.accelerator``) and ``run.*`` (where the run directory goes);
every key can be overridden on the command line, e.g.::

    cerebtorch fit --config configs/paper.yaml --model.n_learners 64 --model.seed 7 \\
        --model.n_trials 500 --trainer.accelerator cpu --run.root runs --run.name my_run

A run writes ``<run.root>/<run.name>/version_<N>/``: TensorBoard events, ``config.yaml`` (the
resolved config), ``checkpoints/last.ckpt``, ``trials.csv``, ``snapshots.pt`` and ``figures/``.
``--ckpt_path <run>/checkpoints/last.ckpt`` resumes that run in its own directory.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from pytorch_lightning.cli import LightningCLI

from cerebtorch.training.data import TrialDataModule
from cerebtorch.training.lit_module import ThrowingModule

TRAINER_DEFAULTS = {
    "max_epochs": 1,
    "accelerator": "cpu",
    "devices": 1,
    "enable_checkpointing": False,      # the module writes checkpoints/last.ckpt itself, atomically
    "num_sanity_val_steps": 0,
    "enable_model_summary": False,
    "log_every_n_steps": 1,
    "logger": {"class_path": "pytorch_lightning.loggers.TensorBoardLogger",
               "init_args": {"save_dir": "runs", "name": "default", "default_hp_metric": False}},
}

_VERSION_DIR = re.compile(r"^version_(\d+)$")


class CerebCLI(LightningCLI):
    def add_arguments_to_parser(self, parser) -> None:
        parser.add_argument("--run.root", type=str, default="runs",
                            help="folder holding run directories")
        parser.add_argument("--run.name", type=str, default="default",
                            help="run name: the run directory is <root>/<name>/version_<N>")
        parser.add_argument("--run.figures", type=bool, default=True,
                            help="write the paper's figures into <run dir>/figures at the end")
        parser.add_argument("--ckpt_path", type=str | None, default=None,
                            help="resume from this checkpoint (a run's checkpoints/last.ckpt)")
        parser.link_arguments("model.n_trials", "data.n_trials")

    def before_instantiate_classes(self) -> None:
        cfg = self.config
        run = cfg.run
        logger = cfg.trainer.logger
        init = logger.init_args if hasattr(logger, "init_args") else None
        if init is None:
            return
        init.save_dir, init.name = run.root, run.name
        ckpt = cfg.get("ckpt_path")
        if ckpt:
            path = Path(ckpt)
            if not path.is_file():
                raise SystemExit(f"cerebtorch fit: --ckpt_path {ckpt}: no such file")
            version_dir = path.resolve().parent.parent
            match = _VERSION_DIR.match(version_dir.name)
            if path.parent.name == "checkpoints" and match:
                init.save_dir, init.name = str(version_dir.parent.parent), version_dir.parent.name
                init.version = int(match.group(1))

    def after_fit(self) -> None:
        if not self.trainer.is_global_zero:
            return
        run_dir = Path(self.trainer.log_dir)
        cfg = self.config
        if cfg.run.figures and int(self.model.task.trial_count) >= self.model.n_trials:
            from cerebtorch.analysis.figures import write_paper_figures

            write_paper_figures(run_dir, run_dir / "figures")
        print(f"\nrun directory: {run_dir}")
        print(f"  trials:      {run_dir / 'trials.csv'}")
        print(f"  checkpoint:  {run_dir / 'checkpoints' / 'last.ckpt'}")
        if (run_dir / "figures").is_dir():
            print(f"  figures:     {run_dir / 'figures'}")
        print(f"TensorBoard:   tensorboard --logdir {run_dir.parent.parent}")


def fit_command(argv: list[str]) -> int:
    """Entry for ``cerebtorch fit ...``: parse and validate everything, then train.

    The classes are built first (``run=False``), so a bad value is reported as one line naming
    the field, before a run directory exists; only then does ``Trainer.fit`` start.
    """
    saved_argv = sys.argv
    sys.argv = [saved_argv[0]]              # Lightning warns when args and sys.argv both carry options
    try:
        cli = CerebCLI(ThrowingModule, TrialDataModule, args=argv, run=False,
                       trainer_defaults=TRAINER_DEFAULTS, seed_everything_default=False,
                       save_config_kwargs={"overwrite": True}, auto_configure_optimizers=False)
    except ValueError as e:                 # ConfigError and the physics dataclasses' ValueError
        print(f"cerebtorch fit: invalid configuration: {e}", file=sys.stderr)
        return 2
    finally:
        sys.argv = saved_argv
    cli.trainer.fit(cli.model, datamodule=cli.datamodule, ckpt_path=cli.config.ckpt_path)
    cli.after_fit()
    return 0
