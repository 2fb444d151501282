"""Where a run writes: ``<run.root>/<run.name>/version_<N>``, contained, exclusive and locked.

- :func:`check_run_name` / :func:`check_run_root`: a run name is one path component of safe
  characters (so the run directory can never escape ``run.root``); both are checked before
  anything is written.
- :func:`create_version_dir`: ``version_N`` is made with an exclusive ``mkdir`` (the lowest free
  N), so two runs started at once never share one.
- :class:`RunLock`: ``<run dir>/.lock`` holds the writer's process id under an exclusive
  ``flock``; a second process (a resume started while the run still goes) is refused.
- :func:`atomic_write`: write to a temporary name unique to this process (made anew with
  ``O_EXCL | O_NOFOLLOW``, :mod:`cerebtorch.runfiles.safe_io`), then rename, so a file is whole or
  absent, two processes never share a temporary file and no write follows a planted link.
- :func:`check_free_space`: a cheap ``statvfs`` check before a big write.

Every refusal is a :class:`~cerebtorch.validation.ConfigError` (a bad name or root) or a
:class:`~cerebtorch.runfiles.trials.RunFileError` naming the path and the cause.
"""

from __future__ import annotations

import errno
import fcntl
import os
import re
import shutil
from collections.abc import Callable
from pathlib import Path

from cerebtorch.runfiles.safe_io import create_exclusive, open_nofollow
from cerebtorch.runfiles.trials import RunFileError
from cerebtorch.validation import ConfigError

RUN_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._+-]{0,127}$")
"""a run name: 1-128 letters, digits, '.', '_', '+', '-', not starting with '.' or '-'"""
VERSION_DIR = re.compile(r"^version_(\d+)$")
MAX_VERSIONS = 100_000
MIN_FREE_BYTES = 16 * 2**20
"""refuse to start writing a run with less free space than this on run.root's file system"""


def check_run_name(name) -> str:
    if not isinstance(name, str) or not RUN_NAME.match(name) or ".." in name:
        raise ConfigError(f"run.name must be one folder name of 1-128 letters, digits, '.', '_', '+' or '-' "
                          f"(not starting with '.' or '-', no '..', no '/'), got {name!r}")
    return name


def check_run_root(root) -> Path:
    """``run.root`` as a path; refuse one that exists as a file or holds NUL bytes."""
    if not isinstance(root, str) or not root or "\x00" in root or len(root) > 4000:
        raise ConfigError(f"run.root must be a folder path, got {root!r}")
    path = Path(root)
    if path.exists() and not path.is_dir():
        raise ConfigError(f"run.root {root!r} exists and is not a folder")
    return path


def os_error_line(path: str | Path, e: OSError) -> str:
    """One line naming ``path`` and the cause of ``e``, with what to do where it is obvious."""
    causes = {errno.ENOSPC: "no space left on the device (free some space or choose another run.root)",
              errno.EDQUOT: "disk quota exceeded (free some space or choose another run.root)",
              errno.EROFS: "read-only file system (choose a writable run.root)",
              errno.EACCES: "permission denied (choose a writable location)",
              errno.EPERM: "operation not permitted (choose a writable location)",
              errno.ENAMETOOLONG: "file name too long (choose a shorter run.name or run.root)",
              errno.ENOTDIR: "a part of the path is a file, not a folder",
              errno.EEXIST: "exists already",
              errno.EISDIR: "is a directory, not a file",
              errno.EFBIG: "file too large (a file size limit, e.g. ulimit -f, was reached)",
              errno.ENOENT: "no such file or folder"}
    cause = causes.get(e.errno, e.strerror or str(e))
    return f"{path}: {cause}"


def check_free_space(path: str | Path, need_bytes: int = MIN_FREE_BYTES) -> None:
    """Refuse (RunFileError) when the file system holding ``path`` (or its nearest existing parent)
    has fewer than ``need_bytes`` free."""
    p = Path(path).absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        free = shutil.disk_usage(p).free
    except OSError:
        return
    if free < need_bytes:
        raise RunFileError(f"{path}: only {free / 2**20:.1f} MiB free on its file system, a run needs at least "
                           f"{need_bytes / 2**20:.0f} MiB (free some space or choose another run.root)")


def create_version_dir(parent: Path) -> Path:
    """``parent/version_N`` for the lowest free N, made exclusively (never one another run made)."""
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise RunFileError(f"{parent}: exists and is not a folder (choose another run.name)") from None
    except OSError as e:
        raise RunFileError(os_error_line(parent, e)) from None
    if not parent.is_dir():
        raise RunFileError(f"{parent}: exists and is not a folder (choose another run.name)")
    taken = [int(m.group(1)) for p in parent.iterdir() if (m := VERSION_DIR.match(p.name))]
    n = max(taken, default=-1) + 1
    for n in range(n, n + MAX_VERSIONS):
        path = parent / f"version_{n}"
        try:
            path.mkdir()
            return path
        except FileExistsError:
            continue
        except OSError as e:
            raise RunFileError(os_error_line(path, e)) from None
    raise RunFileError(f"{parent}: no free version_N folder")


class RunLock:
    """An exclusive ``flock`` on ``<run dir>/.lock`` for as long as this process writes the run."""

    def __init__(self, run_dir: str | Path):
        self.path = Path(run_dir) / ".lock"
        self._fd: int | None = None

    def acquire(self) -> "RunLock":
        try:
            fd = open_nofollow(self.path, os.O_RDWR | os.O_CREAT, 0o644)   # never a link's target
        except OSError as e:
            raise RunFileError(os_error_line(self.path, e)) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "another process"
            os.close(fd)
            raise RunFileError(f"{self.path.parent}: another live process (pid {holder}) is writing this run "
                               "directory; wait for it to finish or stop it first") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None


def temp_name(path: Path) -> Path:
    """A temporary file name beside ``path``, unique to this process."""
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


def atomic_write(path: str | Path, write: Callable[[Path], object]) -> Path:
    """``write(tmp)`` then rename ``tmp`` to ``path``: ``path`` is whole or absent; on any failure
    the temporary file is removed and an OSError becomes a one-line :class:`RunFileError`."""
    path = Path(path)
    tmp = temp_name(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        create_exclusive(tmp)           # a link or file planted at the temporary name is not written through
        write(tmp)
        os.replace(tmp, path)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        raise RunFileError(os_error_line(path, e)) from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def atomic_torch_save(obj, path: str | Path) -> Path:
    """``torch.save`` through :func:`atomic_write`; torch reports a failed write (a full disk, a
    file-size limit) as RuntimeError, turned here into a one-line :class:`RunFileError`."""
    import torch

    path = Path(path)

    def write(tmp: Path) -> None:
        try:
            torch.save(obj, tmp)
        except RuntimeError as e:
            text = str(e)
            if not any(mark in text for mark in ("inline_container", "PytorchStreamWriter", "unexpected pos")) \
                    and "writ" not in text.lower():
                raise
            raise RunFileError(f"{path}: cannot be written (is the disk full, or a file-size limit such as "
                               f"ulimit -f reached?): {' '.join(str(e).split())[:160]}") from None

    return atomic_write(path, write)
