"""``run_info.json``: which code made a run (package version and, from a git checkout, the commit).

``{"cerebtorch": "0.1.0", "commit": "<40 hex>" | null, "dirty": bool | null, "python": "3.11.9",
"torch": "2.13.0", "started": "<ISO time>", "command": [argv...]}``; ``commit`` and ``dirty`` are
null when the package is not inside a git work tree (an installed wheel) or git is missing.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
from pathlib import Path

import cerebtorch
from cerebtorch.runfiles.trials import RunFileError

FILE_NAME = "run_info.json"
"""the run directory's record of which code made the run"""


def git_commit(folder: Path | None = None) -> tuple[str | None, bool | None]:
    """(commit, dirty) of the git work tree holding ``folder`` (default: this package), or
    (None, None) when it is not in one."""
    folder = Path(cerebtorch.__file__).resolve().parent if folder is None else folder
    try:
        top = subprocess.run(["git", "-C", str(folder), "rev-parse", "--show-toplevel", "HEAD"],
                             capture_output=True, text=True, timeout=10)
        if top.returncode != 0:
            return None, None
        root, commit = top.stdout.split()
        status = subprocess.run(["git", "-C", root, "status", "--porcelain", "--untracked-files=no"],
                                capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired, ValueError):
        return None, None
    return commit, bool(status.stdout.strip()) if status.returncode == 0 else None


def version_line() -> str:
    """``cerebtorch 0.1.0`` plus ``(commit abc1234, modified)`` from a git checkout."""
    commit, dirty = git_commit()
    where = "" if commit is None else f" (commit {commit[:12]}{', modified' if dirty else ''})"
    return f"cerebtorch {cerebtorch.__version__}{where}"


def run_info(command: list[str], started: str) -> dict:
    """What :data:`FILE_NAME` holds for a run started now by ``command``."""
    import torch

    commit, dirty = git_commit()
    return {"cerebtorch": cerebtorch.__version__, "commit": commit, "dirty": dirty,
            "python": platform.python_version(), "torch": torch.__version__, "started": started,
            "command": list(command)}


def write_run_info(run_dir: Path, info: dict) -> Path:
    """Write ``info`` as ``run_dir/run_info.json``; a resumed run keeps the first start's record
    under ``"resumed"``, newest last."""
    from cerebtorch.runfiles.rundir import atomic_write

    path = Path(run_dir) / FILE_NAME
    if os.path.lexists(path):
        first = read_run_info(run_dir)
        info = {**first, "resumed": [*first.get("resumed", []), info]}
    text = json.dumps(info, indent=2) + "\n"
    atomic_write(path, lambda tmp: tmp.write_text(text))    # whole or absent; no temporary file left
    return path


def read_run_info(run_dir: Path) -> dict:
    """``run_dir/run_info.json``, read as data (bounded size and depth, no link followed,
    :func:`~cerebtorch.runfiles.safe_io.read_json_bounded`); :class:`RunFileError` naming the file
    when it is unreadable or not of this shape (an object; ``"resumed"``, if there, a list of objects)."""
    from cerebtorch.runfiles.safe_io import read_json_bounded

    path = Path(run_dir) / FILE_NAME
    data = read_json_bounded(path)
    if not isinstance(data, dict):
        raise RunFileError(f"{path}: not a run_info.json (a JSON {type(data).__name__}, not an object)")
    resumed = data.get("resumed", [])
    if not isinstance(resumed, list) or not all(isinstance(r, dict) for r in resumed):
        raise RunFileError(f"{path}: not a run_info.json (\"resumed\" must be a list of objects, got "
                           f"{type(resumed).__name__})")
    return data
