"""Where ``cerebtorch fit`` writes, decided by the CLI and never by the logger.

A new run gets ``<run.root>/<run.name>/version_<N>`` (made exclusively, see
:func:`~cerebtorch.runfiles.rundir.create_version_dir`); a resume from
``<dir>/checkpoints/last.ckpt`` writes into ``<dir>``. Either way the directory is locked for this
process (:class:`~cerebtorch.runfiles.rundir.RunLock`), told to the module
(:meth:`~cerebtorch.training.lit_module.ThrowingModule.assign_run_dir`) and to every logger that
keeps a version (TensorBoard, CSV), so ``--trainer.logger false`` or another logger cannot move
trials.csv, checkpoints or snapshots elsewhere. A run directory resumed into must hold no
symbolic link (:func:`check_resume_dir`). Under several processes only the launching
process (rank 0) makes and locks it; the others learn it from rank 0 in the module's ``setup``.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from pytorch_lightning.cli import SaveConfigCallback

from cerebtorch.runfiles.rundir import RunLock, atomic_write, check_free_space, create_version_dir
from cerebtorch.runfiles.strict_yaml import load_yaml_file
from cerebtorch.runfiles.trials import RunFileError

_VERSION_DIR = re.compile(r"^version_(\d+)$")


def is_launching_process() -> bool:
    """True in the process that will be global rank 0 (Lightning's children carry LOCAL_RANK)."""
    return os.environ.get("LOCAL_RANK", "0") == "0" and os.environ.get("NODE_RANK", "0") == "0" \
        and os.environ.get("GROUP_RANK", "0") == "0"


def check_config_files(argv: list[str]) -> None:
    """Every ``--config FILE`` read through the strict YAML reader first, and refused by name when
    it is missing, too big, not UTF-8, has a duplicate key, or is empty or not a mapping."""
    for k, arg in enumerate(argv):
        if arg == "--config" and k + 1 < len(argv):
            value = argv[k + 1]
        elif arg.startswith("--config="):
            value = arg.split("=", 1)[1]
        else:
            continue
        if value.lstrip().startswith(("{", "[")) or "\n" in value:
            continue                # an inline config: the parser reads it (strict loader installed)
        data = load_yaml_file(value, "config")
        if data is None or data == {}:
            raise RunFileError(f"{value}: an empty config file (it must hold a mapping with model:, trainer:, "
                               "run: sections)")
        if not isinstance(data, dict):
            raise RunFileError(f"{value}: a config file must hold a mapping with model:, trainer:, run: "
                               f"sections, not a {type(data).__name__}")


def resume_run_dir(ckpt: str) -> tuple[str, str, int | None]:
    """``(root, name, version)`` of the run a checkpoint belongs to; version None: a checkpoint
    outside a run directory (the resumed run gets a new one). RunFileError for a missing path or
    a directory."""
    path = Path(ckpt)
    if path.is_dir():
        raise RunFileError(f"--ckpt_path {ckpt}: is a directory, not a checkpoint file (give "
                           "<run dir>/checkpoints/last.ckpt)")
    if not path.is_file():
        raise RunFileError(f"--ckpt_path {ckpt}: no such file")
    # the directory as named, not as links resolve it: a link inside it is refused before a write
    # (check_resume_dir), never followed out of it
    named = Path(os.path.abspath(path))
    version_dir = named.parent.parent
    match = _VERSION_DIR.match(version_dir.name)
    if named.parent.name == "checkpoints" and match:
        return str(version_dir.parent.parent), version_dir.parent.name, int(match.group(1))
    return "", "", None


def place_run(cli) -> RunLock | None:
    """Make (or, resuming, reuse) and lock the run directory; tell the module and the loggers.
    Returns the lock to release when the run ends (None in a non-launching process)."""
    if not is_launching_process():
        return None
    cfg = cli.config
    version = getattr(cli, "resume_version", None)
    if version is not None:
        root, name, _ = resume_run_dir(cfg.ckpt_path)
        run_dir = Path(root) / name / f"version_{version}"
        check_resume_dir(run_dir)
    else:
        parent = Path(cfg.run.root) / cfg.run.name
        check_free_space(parent)
        run_dir = create_version_dir(parent)
    lock = RunLock(run_dir).acquire()
    n = int(run_dir.name.split("_", 1)[1])
    for logger in cli.trainer.loggers:
        if hasattr(logger, "_version"):
            logger._version = n
        if hasattr(logger, "_root_dir") and hasattr(logger, "_name"):
            logger._root_dir, logger._name = str(run_dir.parent.parent), run_dir.parent.name
    cli.model.assign_run_dir(run_dir)
    return lock


def check_resume_dir(run_dir: Path) -> None:
    """A run directory received from someone else, before this run writes into it: no symbolic
    link in it (:func:`~cerebtorch.runfiles.safe_io.refuse_links`), and its ``run_info.json``
    (which the resumed run extends) read as data."""
    from cerebtorch.runfiles.run_info import FILE_NAME, read_run_info
    from cerebtorch.runfiles.safe_io import refuse_links

    refuse_links(run_dir)
    if os.path.lexists(run_dir / FILE_NAME):
        read_run_info(run_dir)


class RunConfigSaver(SaveConfigCallback):
    """Lightning's config saver writing ``config.yaml`` into the run directory (not
    ``trainer.log_dir``, which is the working directory under ``--trainer.logger false``),
    through a temporary name and a rename."""

    def save_config(self, trainer, pl_module, stage: str) -> None:
        path = Path(pl_module.run_dir) / self.config_filename
        # the call Lightning's own saver makes, into a temporary name; the config was checked when
        # it was parsed, so not again (half a second of start-up)
        atomic_write(path, lambda tmp: self.parser.save(self.config, str(tmp), overwrite=True, skip_validation=True,
                                                        multifile=self.multifile, **keep_none_kwargs()))


def keep_none_kwargs() -> dict:
    """The keyword that makes jsonargparse's ``save`` write entries whose value is None (a config
    that says ``null`` should read back as it was): ``skip_unset=False`` from jsonargparse 4.49,
    which deprecates ``skip_none`` and drops it in 5.0 (an unknown keyword is an error there),
    ``skip_none=False`` before."""
    import jsonargparse

    major, minor = (int(x) for x in re.findall(r"\d+", jsonargparse.__version__)[:2])
    return {"skip_unset": False} if (major, minor) >= (4, 49) else {"skip_none": False}
