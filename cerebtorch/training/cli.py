"""``cerebtorch fit``: Lightning's CLI over :class:`ThrowingModule` and :class:`TrialDataModule`.

Config files in ``configs/`` set ``model.*`` (the model, B, seed, trial count), ``trainer.*``
(Lightning: device via ``trainer.accelerator``; what is logged and saved, and how often, via
``trainer.callbacks``, see :mod:`cerebtorch.training.callbacks`) and ``run.*`` (where the run
directory goes); every key can be overridden on the command line, e.g.::

    cerebtorch fit --config configs/paper.yaml --model.n_learners 64 --model.seed 7 \\
        --model.n_trials 500 --trainer.accelerator cpu --run.root runs --run.name my_run

A run writes ``<run.root>/<run.name>/version_<N>/``: TensorBoard events, ``config.yaml`` (the
resolved config), ``checkpoints/last.ckpt``, ``trials.csv``, ``snapshots.pt`` and ``figures/``.
``--ckpt_path <run>/checkpoints/last.ckpt`` resumes that run in its own directory.

Several processes (``--trainer.devices N``, ``--trainer.num_nodes M``) shard the learners with
the ``ddp_learners`` strategy (:mod:`cerebtorch.training.distributed`, ``docs/distributed.md``);
the run directory is the one a single process writes.

Exit status: 0 done; 2 a bad configuration, a corrupt, truncated, foreign or code-carrying run
file, or a file-system failure (one line naming the field, the file or the path; nothing is created
for a rejected configuration; ``--debug`` or ``CEREBTORCH_DEBUG=1`` shows the traceback); 3 the run
stopped because a learner became non-finite (``--model.on_nonfinite stop``); 130 / 143 stopped
by SIGINT / SIGTERM after saving ``checkpoints/last.ckpt`` at the trial boundary (resume with
``--ckpt_path``). A second Ctrl-C stops at once; the last periodic checkpoint is still whole.

Safety (docs/reliability.md): checkpoints are read as data (:mod:`cerebtorch.training.resume`,
:mod:`cerebtorch.training.checkpoint_io`); the run directory is always ``<run.root>/<run.name>/
version_<N>``, made exclusively and locked (:mod:`cerebtorch.runfiles.rundir`), whatever the
logger; Trainer options that break one trial per step are refused (:mod:`cerebtorch.training.cli_checks`).
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Callable
from pathlib import Path

from pytorch_lightning.cli import LightningCLI
from pytorch_lightning.utilities.exceptions import MisconfigurationException

from cerebtorch.runfiles import strict_yaml
from cerebtorch.runfiles.named_configs import resolve_config_args
from cerebtorch.runfiles.rundir import check_run_name, check_run_root
from cerebtorch.runfiles.trials import RunFileError
from cerebtorch.task.throwing import UnreachableTargetWarning
from cerebtorch.training.callback_checks import dropped_note
from cerebtorch.training.callbacks import DEFAULT_CALLBACKS
from cerebtorch.training.checkpoint_io import SafeCheckpointIO
from cerebtorch.training.cli_checks import check_trainer_options, parse_error_line
from cerebtorch.training.data import TrialDataModule
from cerebtorch.training.distributed import learner_slices
from cerebtorch.training.fit_run import run_fit
from cerebtorch.training.lit_module import ThrowingModule
from cerebtorch.training.placement import (RunConfigSaver, check_config_files, is_launching_process, place_run,
                                           resume_run_dir)
from cerebtorch.training.processes import choose_strategy, processes_per_node
from cerebtorch.training.resume import check_checkpoint, model_fingerprint
from cerebtorch.training.resume_rule import adopt_checkpoint_rule
from cerebtorch.training.trainer_checks import check_trainer_values, trainer_value_error
from cerebtorch.validation import ConfigError, find_cause

__all__ = ["CerebCLI", "check_checkpoint", "choose_strategy", "fit_command", "processes_per_node"]

TRAINER_DEFAULTS = {
    "max_epochs": 1,
    "accelerator": "cpu",
    "devices": 1,
    "enable_checkpointing": False,      # the RunCheckpoint callback writes checkpoints/last.ckpt, atomically
    "num_sanity_val_steps": 0,
    "enable_model_summary": False,
    "log_every_n_steps": 1,
    "logger": {"class_path": "pytorch_lightning.loggers.TensorBoardLogger",
               "init_args": {"save_dir": "runs", "name": "default", "default_hp_metric": False}},
}



FIT_DESCRIPTION = ("Train learners to throw. A plug-in's fields (a learner, rule, neuron model, callback) are not "
                   "listed here: --model.config.learner.help CLASS_PATH (e.g. cerebtorch.learners.gradient."
                   "GradientParams), --trainer.callbacks.help CLASS_PATH, and so on for any class_path option.")


class CerebCLI(LightningCLI):
    def parse_arguments(self, parser, args) -> None:
        self.raw_args = list(args or [])
        super().parse_arguments(parser, args)

    def _add_instantiators(self) -> None:
        """None: Lightning's instantiators dump the whole config for ``save_hyperparameters``,
        which :class:`ThrowingModule` does not call (the ``HParams`` callback logs the config)."""

    def add_core_arguments_to_parser(self, parser) -> None:
        """The model, data and run options first (``--help`` leads with them), the Trainer's last."""
        parser.add_lightning_class_args(self._model_class, "model", subclass_mode=self.subclass_mode_model)
        parser.add_lightning_class_args(self._datamodule_class, "data", subclass_mode=self.subclass_mode_data)
        parser.add_argument("--run.root", type=str, default="runs",
                            help="folder holding run directories")
        parser.add_argument("--run.name", type=str, default="default",
                            help="run name, one folder name (letters, digits, '.', '_', '+', '-'): the run "
                                 "directory is <root>/<name>/version_<N>")
        parser.add_argument("--run.figures", type=bool, default=True,
                            help="write the paper's figures into <run dir>/figures at the end")
        parser.add_argument("--run.allow_config_change", type=bool, default=False,
                            help="with --ckpt_path: resume even though the model config differs from the "
                                 "checkpoint's (the differing keys are printed) or the checkpoint carries no "
                                 "well-formed config fingerprint")
        parser.add_argument("--ckpt_path", type=str | None, default=None,
                            help="resume from this checkpoint (a run's checkpoints/last.ckpt)")
        parser.add_lightning_class_args(self.trainer_class, "trainer")
        parser.set_defaults({"trainer." + k: v for k, v in self.trainer_defaults.items() if k != "callbacks"})

    def add_arguments_to_parser(self, parser) -> None:
        _PARSERS[:] = [parser]
        parser.link_arguments("model.n_trials", "data.n_trials")
        parser.set_defaults({"trainer.callbacks": DEFAULT_CALLBACKS})

    def before_instantiate_classes(self) -> None:
        """Everything checked before any class is built or any file written: the run's place, the
        Trainer options, the strategy, the memory the learners need, the checkpoint's path."""
        cfg = self.config
        run = cfg.run
        check_run_name(run.name)
        check_run_root(run.root)
        check_trainer_options(cfg.trainer)
        check_trainer_values(cfg.trainer)
        processes = choose_strategy(cfg.trainer)
        if processes > 1:
            learner_slices(cfg.model.n_learners, processes)    # every process needs a learner
        note = dropped_note(cfg.trainer.get("callbacks"))      # a list without checkpoint, snapshots, run info
        if note and is_launching_process():
            print(f"cerebtorch fit: {note}", file=sys.stderr)
        root, name = run.root, run.name
        ckpt = cfg.get("ckpt_path")
        self.resume_version: int | None = None
        if ckpt:
            note = adopt_checkpoint_rule(cfg, self.raw_args, ckpt)
            if note:
                print(f"cerebtorch fit: {note}", file=sys.stderr)
            ckpt_root, ckpt_name, self.resume_version = resume_run_dir(ckpt)
            if self.resume_version is not None:        # resume in the checkpoint's own run directory
                root, name = ckpt_root, ckpt_name
        logger = cfg.trainer.logger
        init = logger.init_args if hasattr(logger, "init_args") else None
        if init is not None:
            if hasattr(init, "save_dir"):
                init.save_dir = str(root)
            if hasattr(init, "name"):
                init.name = name

    def _instantiate_trainer(self, config, callbacks):
        """Lightning's refusal of a Trainer value as one line (:mod:`cerebtorch.training.trainer_checks`)."""
        try:
            return super()._instantiate_trainer(config, callbacks)
        except (ValueError, TypeError) as e:
            raise trainer_value_error(e) from e

    def after_fit(self, write_figures: Callable[[Path], object] | None = None) -> None:
        """Rank 0: ``write_figures(run_dir)`` when ``run.figures`` is set and the run finished; then
        the closing note (:func:`cerebtorch.training.summary.print_summary`)."""
        if not self.trainer.is_global_zero:
            return
        from cerebtorch.training.summary import print_summary

        run_dir = self.model.run_dir
        if write_figures is not None and self.config.run.figures and \
                int(self.model.task.trial_count) >= self.model.n_trials:
            write_figures(run_dir)
        print_summary(self.trainer, self.model, run_dir / "figures")


def _report_warnings(caught) -> None:
    """Print configuration warnings as one line each (whatever PYTHONWARNINGS says); re-issue the rest."""
    for w in caught:
        if issubclass(w.category, UnreachableTargetWarning):
            print(f"cerebtorch fit: warning: {w.message}", file=sys.stderr)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


def fit_command(argv: list[str], write_figures: Callable[[Path], object] | None = None) -> int:
    """Entry for ``cerebtorch fit ...``: parse and validate everything, then train.

    The config files are read by the strict YAML reader and the classes are built first
    (``run=False``), so a bad key or value (:class:`ConfigError`, a parse error with a "did you
    mean") is reported as one line naming it, before a run directory exists; a ``--ckpt_path`` is
    read as data and checked against the model; the run directory is made and locked; only then
    does ``Trainer.fit`` start (checkpoints through :class:`SafeCheckpointIO`), with SIGINT and
    SIGTERM turned into a save at the next trial boundary and a clean stop. ``write_figures(run_dir)``
    (given by the console command, which may import analysis) draws the figures of a finished run
    when ``run.figures`` is true. OS-level errors are reported by the console command's guard.
    """
    strict_yaml.install()
    _parse_field_docstrings(asks_for_help(argv))
    try:
        argv = resolve_config_args(argv)            # --config paper: the packaged config of that name
        check_config_files(argv)
    except (ConfigError, RunFileError) as e:
        print(f"cerebtorch fit: invalid configuration: {e}", file=sys.stderr)
        return 2
    saved_argv = sys.argv
    sys.argv = [saved_argv[0]]              # Lightning warns when args and sys.argv both carry options
    cli = None
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", UnreachableTargetWarning)
            cli = CerebCLI(ThrowingModule, TrialDataModule, args=argv, run=False,
                           trainer_defaults=TRAINER_DEFAULTS, seed_everything_default=False,
                           save_config_callback=RunConfigSaver, auto_configure_optimizers=False,
                           save_config_kwargs={"overwrite": True, "save_to_log_dir": False},
                           parser_kwargs={"exit_on_error": False, "allow_abbrev": False, "prog": "cerebtorch fit",
                                          "description": FIT_DESCRIPTION})
    except (ConfigError, RunFileError) as e:
        print(f"cerebtorch fit: invalid configuration: {e}", file=sys.stderr)
        return 2
    except argparse.ArgumentError as e:
        parser = getattr(cli, "parser", None) or _last_parser()
        line = parse_error_line(e, parser)
        where = "" if ".help " in line else " (cerebtorch fit --help lists the options)"
        print(f"cerebtorch fit: invalid configuration: {line}{where}", file=sys.stderr)
        return 2
    except (MisconfigurationException, ImportError) as e:   # Lightning's own check of a trainer.* value
        print(f"cerebtorch fit: invalid configuration: trainer: {' '.join(str(e).split())}", file=sys.stderr)
        return 2
    except MemoryError:
        print("cerebtorch fit: invalid configuration: the learners do not fit in memory (lower model.n_learners)",
              file=sys.stderr)
        return 2
    except RuntimeError as e:
        if "allocate" not in str(e):
            raise
        print(f"cerebtorch fit: invalid configuration: the learners do not fit in memory (lower "
              f"model.n_learners): {' '.join(str(e).split())[:200]}", file=sys.stderr)
        return 2
    except (ValueError, TypeError) as e:   # a plug-in's or a callback's ConfigError inside jsonargparse's error
        cause = find_cause(e, (ConfigError, RunFileError))
        if cause is None:
            raise
        print(f"cerebtorch fit: invalid configuration: {' '.join(str(cause).split())}", file=sys.stderr)
        return 2
    finally:
        sys.argv = saved_argv
    _report_warnings(caught)
    model, ckpt = cli.model, cli.config.ckpt_path
    try:
        if ckpt:
            check_checkpoint(ckpt, model, allow_config_change=bool(cli.config.run.allow_config_change))
        lock = place_run(cli)
    except RunFileError as e:
        print(f"cerebtorch fit: {'--ckpt_path: ' if ckpt else ''}{e}", file=sys.stderr)
        return 2
    cli.trainer.strategy.checkpoint_io = SafeCheckpointIO(model_fingerprint(model))
    try:
        return run_fit(cli, model, ckpt, write_figures)
    finally:
        if lock is not None:
            lock.release()


def asks_for_help(argv: list[str]) -> bool:
    """Whether ``argv`` asks for help text (``--help``, ``-h``, or a plug-in's ``--<key>.help``)."""
    return any(a in ("-h", "--help") or a.split("=", 1)[0].endswith(".help") for a in argv)


def _parse_field_docstrings(on: bool) -> None:
    """Help text for every ``model.config`` field from the dataclass field docstrings: read
    (from the source of every config class) only when help is printed, a second of start-up
    otherwise."""
    from jsonargparse import set_parsing_settings

    set_parsing_settings(docstring_parse_attribute_docstrings=on)


def _last_parser():
    """The parser of a CerebCLI whose construction failed (for the "did you mean" options)."""
    return _PARSERS[-1] if _PARSERS else None


_PARSERS: list = []
