"""Running ``cerebtorch`` from the tests, in one place.

:func:`cerebtorch` runs a command in this process: the console entry point under a patched
``sys.argv`` (as Lightning's own CLI tests drive ``LightningCLI``), from the repository root, its
``SystemExit`` caught, stdout and stderr captured (Lightning's log handlers too). It is what every
test uses that checks what a command does or prints; a subprocess costs the seconds of torch and
Lightning start-up again. :func:`start` and :func:`finish` run the real console command as its own
process, for the tests where the process is what is under test (signals, Ctrl-C at start-up,
resource limits, two processes at once, DDP, the installed wheel, the console a user sees).
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import logging
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import NamedTuple

ROOT = Path(__file__).resolve().parents[1]
TINY = str(ROOT / "configs" / "tiny.yaml")
_LOGGERS = ("pytorch_lightning", "lightning_fabric", "lightning.pytorch", "pytorch_lightning.utilities.rank_zero")


class Ran(NamedTuple):
    """What a command did: as :class:`subprocess.CompletedProcess` names it."""

    returncode: int
    stdout: str
    stderr: str


@contextlib.contextmanager
def _log_handlers_to(stream):
    """Lightning's stream handlers write to ``stream`` for the duration (they hold the stream they
    were created with, so redirecting ``sys.stderr`` alone would not catch them)."""
    saved = []
    for name in _LOGGERS:
        for handler in logging.getLogger(name).handlers:
            if isinstance(handler, logging.StreamHandler) and not isinstance(handler, logging.FileHandler):
                saved.append((handler, handler.setStream(stream)))
    try:
        yield
    finally:
        for handler, previous in saved:
            handler.setStream(previous)


def cerebtorch(*args: str, cwd: str | os.PathLike | None = None, env: dict[str, str] | None = None) -> Ran:
    """``cerebtorch ARGS`` in this process, in ``cwd`` (default: the repository root), with the
    environment variables ``env`` set for the duration: its exit status and output. An exception
    that the command does not turn into an exit status (a bug) propagates with its traceback."""
    from cerebtorch.commands import main

    out, err = io.StringIO(), io.StringIO()
    saved_argv, saved_cwd = sys.argv, os.getcwd()
    saved_env = {k: os.environ.get(k) for k in (env or {})}
    saved_sigint = signal.getsignal(signal.SIGINT)
    sys.argv = ["cerebtorch", *args]
    os.environ.update(env or {})
    try:
        os.chdir(ROOT if cwd is None else cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), _log_handlers_to(err):
            try:
                rc = main(list(args))
            except SystemExit as e:          # argparse's --help and usage errors
                rc = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    finally:
        os.chdir(saved_cwd)
        sys.argv = saved_argv
        signal.signal(signal.SIGINT, saved_sigint)
        for k, v in saved_env.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return Ran(int(rc or 0), out.getvalue(), err.getvalue())


def fit(*args: str, **kwargs) -> Ran:
    """``cerebtorch fit ARGS`` in this process (:func:`cerebtorch`)."""
    return cerebtorch("fit", *args, **kwargs)


def callbacks_arg(**init_args: dict) -> list[str]:
    """``--trainer.callbacks JSON``: the default set with some callbacks' init_args replaced,
    e.g. ``callbacks_arg(RunCheckpoint={"every_n_trials": 7})``."""
    from cerebtorch.training.callbacks import DEFAULT_CALLBACKS

    listed = copy.deepcopy(DEFAULT_CALLBACKS)
    for c in listed:
        c["init_args"].update(init_args.get(c["class_path"].rsplit(".", 1)[1], {}))
    return ["--trainer.callbacks", json.dumps(listed)]


def process_env(**extra: str) -> dict[str, str]:
    """The environment of a child ``cerebtorch`` process: this one's, warnings off, one thread."""
    return {**os.environ, "PYTHONWARNINGS": "ignore", "OMP_NUM_THREADS": "1", **extra}


def run_process(*args: str, cwd: str | os.PathLike = ROOT, env: dict | None = None,
                timeout: float = 300) -> subprocess.CompletedProcess:
    """``python -m cerebtorch ARGS`` as its own process, to its end."""
    return subprocess.run([sys.executable, "-m", "cerebtorch", *args], cwd=cwd,
                          env=process_env() if env is None else env, capture_output=True, text=True,
                          timeout=timeout)


def start(*args: str, log: Path, preexec=None, env: dict | None = None) -> subprocess.Popen:
    """``python -m cerebtorch ARGS`` in the background, stdout and stderr to ``log``; SIGINT acts
    as in a terminal (a suite started in the background ignores it, and a child inherits that);
    ``preexec()`` runs in the child before it starts (e.g. a resource limit)."""
    def begin():
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        if preexec is not None:
            preexec()

    with open(log, "w") as out:
        return subprocess.Popen([sys.executable, "-m", "cerebtorch", *args], cwd=ROOT,
                                env=process_env() if env is None else env, stdout=out,
                                stderr=subprocess.STDOUT, text=True, preexec_fn=begin)


def start_fit(*args: str, log: Path, **kwargs) -> subprocess.Popen:
    """``python -m cerebtorch fit ARGS`` in the background (:func:`start`)."""
    return start("fit", *args, log=log, **kwargs)


def finish(proc: subprocess.Popen, log: Path, timeout: float = 300) -> tuple[int, str]:
    """Wait for ``proc`` (killing it past ``timeout``); its exit status and output."""
    try:
        rc = proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        raise
    return rc, log.read_text()


def error_lines(ran: Ran) -> list[str]:
    """The non-empty lines of ``ran``'s stderr that are not the progress bar's."""
    return [line for line in ran.stderr.splitlines() if line.strip() and not line.startswith("trial ")]
