"""Where a study keeps each condition's result: ``<out>/conditions/<fingerprint>.json``, written
atomically the moment the condition finishes, and the lock that keeps one study per ``--out``.

A condition's **fingerprint** is a SHA-256 over its function, its arguments (the resolved config,
learners, trials, seed, ...) and the **code version** (:func:`code_version`): cerebtorch's version,
the torch and numpy versions, and a digest of the package's Python sources that compute results
(everything but the command line, report, executor and benchmark modules, so rewriting a report
does not invalidate results). A rerun of the same study finds every finished condition by its
fingerprint and computes only those missing or changed; a stored file whose content does not
carry the fingerprint it is named by is ignored and recomputed.

Stored files are data: read as JSON with a size bound, never executed.
"""

from __future__ import annotations

import functools
import hashlib
import json
import re
import time
from importlib import metadata
from pathlib import Path

import cerebtorch
from cerebtorch.validation import ConfigError

MAX_RESULT_BYTES = 256 * 2**20
"""largest stored condition result read back (a condition's result is kilobytes to a few megabytes)"""

NOT_RESULTS = re.compile(r"^(commands|bench)/|^studies/(\w+_report|executors|conditions|result_store|study_cli"
                         r"|pages|robustness|tune)\.py$")
"""package sources left out of the code version: they parse options, run, report or benchmark, and
compute no condition's numbers (a condition's whole input is in its arguments)"""


@functools.cache
def code_version() -> str:
    """``cerebtorch <version> torch <v> numpy <v> src <digest>``: what computed a result."""
    root = Path(cerebtorch.__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        if NOT_RESULTS.search(rel):
            continue
        digest.update(rel.encode() + b"\0" + path.read_bytes() + b"\0")
    versions = []
    for package in ("torch", "numpy"):
        try:
            versions.append(f"{package} {metadata.version(package)}")
        except metadata.PackageNotFoundError:
            versions.append(f"{package} ?")
    return f"cerebtorch {cerebtorch.__version__} {' '.join(versions)} src {digest.hexdigest()[:16]}"


def fingerprint(condition, code: str | None = None) -> str:
    """SHA-256 hex of the condition's function, arguments and ``code`` (default :func:`code_version`)."""
    text = json.dumps({"function": condition.function, "args": condition.args,
                       "code": code_version() if code is None else code}, sort_keys=True, allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()


class ResultStore:
    """The stored results of the study writing ``out``; :meth:`open` takes the run-directory lock
    (:class:`~cerebtorch.runfiles.rundir.RunLock`), so a second study on the same ``out`` is refused."""

    def __init__(self, out: str | Path):
        self.out = Path(out)
        self.folder = self.out / "conditions"
        self._lock = None

    def open(self) -> "ResultStore":
        from cerebtorch.runfiles.rundir import RunLock, os_error_line

        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise ConfigError(f"--out {os_error_line(self.folder, e)}") from None
        self._lock = RunLock(self.out).acquire()
        return self

    def close(self) -> None:
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    def __enter__(self) -> "ResultStore":
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def path(self, fp: str) -> Path:
        return self.folder / f"{fp[:32]}.json"

    def load(self, fp: str) -> dict | None:
        """The stored record of fingerprint ``fp``, or None when there is none (or it is damaged or
        holds another fingerprint: it is then computed again and overwritten)."""
        path = self.path(fp)
        try:
            if not path.is_file() or path.is_symlink() or path.stat().st_size > MAX_RESULT_BYTES:
                return None
            record = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, ValueError, RecursionError):
            return None
        if not isinstance(record, dict) or record.get("fingerprint") != fp or "result" not in record:
            return None
        return record

    def save(self, fp: str, condition, envelope: dict) -> dict:
        """Write the record of one finished condition atomically; returns it as :meth:`load` reads it."""
        from cerebtorch.runfiles.rundir import atomic_write

        record = {"fingerprint": fp, "condition": condition.shown, "function": condition.function,
                  "args": condition.args, **envelope,
                  "finished": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
        text = json.dumps(record, allow_nan=True)
        atomic_write(self.path(fp), lambda tmp: tmp.write_text(text))
        return json.loads(text)
