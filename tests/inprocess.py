"""``cerebtorch ARGS`` run in this process: the console entry point under a patched ``sys.argv``,
stdout and stderr captured (for tests of what a user sees, where the process itself is not under
test; a subprocess costs seconds of start-up)."""

from __future__ import annotations

import contextlib
import io
import os
import sys
from typing import NamedTuple


class Ran(NamedTuple):
    returncode: int
    stdout: str
    stderr: str


def cerebtorch(*args: str, cwd: str | os.PathLike | None = None) -> Ran:
    """``cerebtorch ARGS`` in-process: its exit status (a ``SystemExit`` caught) and output."""
    from cerebtorch.commands import main

    out, err = io.StringIO(), io.StringIO()
    saved_argv, saved_cwd = sys.argv, os.getcwd()
    sys.argv = ["cerebtorch", *args]
    try:
        if cwd is not None:
            os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                rc = main(list(args))
            except SystemExit as e:
                rc = e.code if isinstance(e.code, int) else (0 if e.code is None else 2)
    finally:
        sys.argv = saved_argv
        os.chdir(saved_cwd)
    return Ran(int(rc), out.getvalue(), err.getvalue())


def error_lines(ran: Ran) -> list[str]:
    """The non-empty lines of ``ran``'s stderr that are not the progress bar's."""
    return [line for line in ran.stderr.splitlines() if line.strip() and not line.startswith("trial ")]
