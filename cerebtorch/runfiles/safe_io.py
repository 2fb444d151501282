"""Run directories are data a user receives from others: writes that never follow a link out of
them, and small JSON files read with bounded size and depth.

- :func:`refuse_links`: a run directory (or anything in it) that is a symbolic link is refused
  before a run resumes into it or figures are written there, so no write (trials.csv appended,
  a checkpoint or figure renamed into place, the lock) can land outside the directory;
- :func:`create_exclusive`: a new file made with ``O_CREAT | O_EXCL | O_NOFOLLOW`` (a temporary
  name someone planted a link or a file at is removed first, never written through);
- :func:`read_json_bounded`: a JSON file of at most ``max_bytes``, nested at most ``max_depth``
  deep, read without following a link; anything else is a one-line
  :class:`~cerebtorch.runfiles.trials.RunFileError`.
"""

from __future__ import annotations

import errno
import json
import os
import stat
from pathlib import Path

from cerebtorch.runfiles.trials import RunFileError

MAX_ENTRIES = 200_000
"""most entries :func:`refuse_links` looks at (a run directory holds a few dozen)"""
MAX_JSON_BYTES = 4 * 2**20
"""largest small JSON run file read (run_info.json is a few kB)"""
MAX_JSON_DEPTH = 32
"""deepest nesting of a small JSON run file (run_info.json nests 3 deep)"""


def refuse_links(run_dir: str | Path, what: str = "run directory") -> None:
    """Refuse (RunFileError) ``run_dir`` when it, or any file or folder in it, is a symbolic link."""
    root = Path(run_dir)
    if root.is_symlink():
        raise RunFileError(f"{root}: the {what} is a symbolic link; give the directory itself (a link could "
                           "send the run's writes elsewhere)")
    stack, seen = [root], 0
    while stack:
        folder = stack.pop()
        try:
            entries = list(os.scandir(folder))
        except FileNotFoundError:
            continue
        except OSError as e:
            raise RunFileError(f"{folder}: cannot be listed ({e.strerror or e})") from None
        for entry in entries:
            seen += 1
            if seen > MAX_ENTRIES:
                raise RunFileError(f"{root}: holds more than {MAX_ENTRIES} files; not a run directory")
            if entry.is_symlink():
                raise RunFileError(f"{entry.path}: a symbolic link inside the {what}; the run writes there "
                                   "and would write through it (remove the link, or resume from a copy "
                                   "without links)")
            if entry.is_dir(follow_symlinks=False):
                stack.append(Path(entry.path))


def create_exclusive(path: str | Path) -> Path:
    """Make ``path`` a new empty file of this process's (``O_EXCL | O_NOFOLLOW``), removing what
    stands at that name first (a stale temporary file, or a link: the link, not what it points
    to). The caller then writes the file by name."""
    path = Path(path)
    try:
        info = os.lstat(path)
    except FileNotFoundError:
        info = None
    if info is not None:
        if stat.S_ISDIR(info.st_mode):
            raise RunFileError(f"{path}: a folder stands where a temporary file goes; remove it")
        os.unlink(path)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
    os.close(fd)
    return path


def open_nofollow(path: str | Path, flags: int, mode: int = 0o644) -> int:
    """``os.open`` that refuses (RunFileError) a symbolic link at ``path`` instead of following it."""
    try:
        return os.open(path, flags | os.O_NOFOLLOW, mode)
    except OSError as e:
        if e.errno == errno.ELOOP:
            raise RunFileError(f"{path}: a symbolic link where the run writes its own file; remove it") from None
        raise


def read_json_bounded(path: str | Path, max_bytes: int = MAX_JSON_BYTES, max_depth: int = MAX_JSON_DEPTH):
    """The JSON value in ``path``; RunFileError naming the file when it is a link, not a regular
    file, larger than ``max_bytes``, not UTF-8 JSON, or nested deeper than ``max_depth``."""
    path = Path(path)
    try:
        fd = open_nofollow(path, os.O_RDONLY)
    except OSError as e:
        raise RunFileError(f"{path}: cannot be read ({e.strerror or e})") from None
    info = os.fstat(fd)
    if not stat.S_ISREG(info.st_mode):
        os.close(fd)
        raise RunFileError(f"{path}: not a regular file ({'a folder' if stat.S_ISDIR(info.st_mode) else 'a device or pipe'})")
    with os.fdopen(fd, "rb") as f:
        if info.st_size > max_bytes:
            raise RunFileError(f"{path}: {info.st_size} bytes, more than the {max_bytes} such a file may hold")
        raw = f.read(max_bytes + 1)
    if len(raw) > max_bytes:
        raise RunFileError(f"{path}: more than the {max_bytes} bytes such a file may hold")
    depth = json_depth(raw)
    if depth > max_depth:
        raise RunFileError(f"{path}: JSON nested {depth} deep, more than the {max_depth} such a file may hold")
    try:
        return json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise RunFileError(f"{path}: not a JSON file ({type(e).__name__}: {' '.join(str(e).split())[:120]})") from None


def json_depth(raw: bytes) -> int:
    """The deepest nesting of brackets in JSON text ``raw``, strings skipped (no recursion)."""
    depth = deepest = 0
    in_string = escaped = False
    for byte in raw:
        if in_string:
            if escaped:
                escaped = False
            elif byte == 0x5C:               # backslash
                escaped = True
            elif byte == 0x22:               # closing quote
                in_string = False
        elif byte == 0x22:
            in_string = True
        elif byte in (0x5B, 0x7B):           # [ {
            depth += 1
            deepest = max(deepest, depth)
        elif byte in (0x5D, 0x7D):
            depth -= 1
    return deepest
