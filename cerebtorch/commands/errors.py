"""Every console command, one line per error: :func:`guarded`.

A command's bad input (:class:`~cerebtorch.validation.ConfigError`), a damaged run file
(:class:`~cerebtorch.runfiles.trials.RunFileError`) and an operating-system failure (a read-only
or full disk, a name too long, a path that is a file: :class:`OSError`) are printed as one line
``cerebtorch <command>: <message>`` and exit 2; Ctrl-C at any moment (start-up imports, the
final figure save) prints one line and exits 130. Any other exception is a bug and keeps its
traceback; one that wraps a ``ConfigError`` or ``RunFileError`` (a library building a plug-in
whose check refused a value) is reported as that error's line. ``--debug`` (anywhere on the command line) or ``CEREBTORCH_DEBUG=1`` shows the
traceback of every error instead.
"""

from __future__ import annotations

import os
import signal
import sys
import traceback
from collections.abc import Callable

DEBUG_ENV = "CEREBTORCH_DEBUG"


def take_debug_flag(argv: list[str]) -> tuple[list[str], bool]:
    """``argv`` without ``--debug``, and whether debugging is on (the flag or the variable)."""
    debug = "--debug" in argv or os.environ.get(DEBUG_ENV, "") not in ("", "0")
    return [a for a in argv if a != "--debug"], debug


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split()) or type(e).__name__


def os_error_message(e: OSError) -> str:
    """An OSError as one line naming the path and the cause."""
    from cerebtorch.runfiles.rundir import os_error_line

    path = e.filename if e.filename is not None else "(file)"
    return os_error_line(path, e)


def guarded(command: str, run: Callable[[], int], debug: bool = False) -> int:
    """``run()``'s exit status; the errors above as one line on stderr (their traceback too when
    ``debug``)."""
    from cerebtorch.runfiles.trials import RunFileError
    from cerebtorch.validation import ConfigError

    prog = f"cerebtorch {command}"
    try:
        return run()
    except KeyboardInterrupt:
        if debug:
            traceback.print_exc()
        print(f"{prog}: interrupted (Ctrl-C)", file=sys.stderr)
        return 128 + int(signal.SIGINT)
    except (ConfigError, RunFileError) as e:
        if debug:
            traceback.print_exc()
        print(f"{prog}: {_one_line(e)}", file=sys.stderr)
        return 2
    except OSError as e:
        if debug:
            traceback.print_exc()
        print(f"{prog}: {os_error_message(e)}", file=sys.stderr)
        return 2
    except MemoryError:
        if debug:
            traceback.print_exc()
        print(f"{prog}: out of memory (a smaller configuration needs less)", file=sys.stderr)
        return 2
    except Exception as e:              # a ConfigError or RunFileError wrapped by a library: its one line
        from cerebtorch.validation import find_cause

        cause = find_cause(e, (ConfigError, RunFileError))
        if cause is None:
            raise
        if debug:
            traceback.print_exc()
        print(f"{prog}: {_one_line(cause)}", file=sys.stderr)
        return 2
