"""Opening run files as data: ``torch.load`` that cannot run code, and a content digest.

Run directories are shared between researchers, so a checkpoint or ``snapshots.pt`` is data and
opening one must never execute anything it carries. Every torch file a run reads back is loaded
with ``weights_only=True`` (torch's restricted unpickler: tensors, numbers, strings, bytes,
lists, tuples, dicts, ``OrderedDict``, ``torch.Size``, dtypes and devices) plus
:data:`ALLOWED_GLOBALS`; anything else in the pickle (a ``__reduce__`` payload, a class) is
refused with one line naming the file.

:func:`content_digest` is a SHA-256 over what a checkpoint holds (keys in sorted order, every
tensor's dtype, shape and bytes, every scalar's type and value), so a bit flip that changes any
loaded value is found, whatever part of the zip it hit.
"""

from __future__ import annotations

import hashlib
import math
import pickle
from pathlib import Path

import torch

from cerebtorch.runfiles.trials import RunFileError

ALLOWED_GLOBALS: tuple = ()
"""Globals allowed beyond torch's weights-only set. Empty on purpose: checkpoints (Lightning's dict
of plain values, the task's state with ``torch.Generator`` states as uint8 tensors, optimiser
state dicts) and snapshots hold only containers, tensors, numbers and strings. A new run-file
type that needs a class must be named here, after checking its ``__setstate__`` runs no code."""


def safe_torch_load(path: str | Path, what: str) -> object:
    """``torch.load(path, weights_only=True)`` on the CPU; :class:`RunFileError` naming ``path``
    for a missing, unreadable, truncated, foreign or code-carrying file (``what``: "checkpoint")."""
    path = Path(path)
    if path.is_dir():
        raise RunFileError(f"{path}: is a directory, not a {what} file")
    if not path.is_file():
        raise RunFileError(f"{path}: no such {what} file")
    try:
        with torch.serialization.safe_globals(list(ALLOWED_GLOBALS)):
            return torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else ""
        if "weights_only" in str(e) or "Unsupported global" in str(e) or "Unsupported operand" in str(e):
            raise RunFileError(f"{path}: refused: the {what} file holds Python objects other than tensors "
                               f"and plain values (possibly code), so it is not opened") from None
        raise RunFileError(f"{path}: corrupt or truncated {what} file ({first})") from None
    except OSError as e:
        raise RunFileError(f"{path}: cannot be read ({e.strerror or e})") from None
    except Exception as e:  # torch raises RuntimeError, EOFError, ValueError... for damaged zips
        first = str(e).strip().splitlines()[0] if str(e).strip() else ""
        raise RunFileError(f"{path}: corrupt or truncated {what} file ({type(e).__name__}: {first})") from None


def content_digest(obj, skip: frozenset[str] = frozenset()) -> str:
    """SHA-256 hex digest of ``obj`` (nested dicts, lists, tensors, scalars); top-level keys in
    ``skip`` are left out (the digest's own entry)."""
    h = hashlib.sha256()
    _feed(h, {k: v for k, v in obj.items() if k not in skip} if isinstance(obj, dict) else obj)
    return h.hexdigest()


def _feed(h, obj) -> None:
    if isinstance(obj, torch.Tensor):
        t = obj.detach().cpu().contiguous()
        h.update(f"T{t.dtype}{tuple(t.shape)}".encode())
        h.update(t.reshape(-1).view(torch.uint8).numpy().tobytes() if t.numel() else b"")
    elif isinstance(obj, dict):
        h.update(f"D{len(obj)}".encode())
        for k in sorted(obj, key=repr):
            h.update(repr(k).encode())
            _feed(h, obj[k])
    elif isinstance(obj, (list, tuple)):
        h.update(f"L{len(obj)}".encode())
        for v in obj:
            _feed(h, v)
    elif isinstance(obj, float):
        h.update(b"F" + (b"nan" if math.isnan(obj) else obj.hex().encode()))
    elif isinstance(obj, (bool, int, str, bytes, type(None))):
        h.update(f"{type(obj).__name__}:{obj!r}".encode())
    else:  # dtypes, devices, torch.Size
        h.update(f"{type(obj).__name__}:{obj!r}".encode())
