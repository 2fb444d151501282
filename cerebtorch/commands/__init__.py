"""The ``cerebtorch`` console command: one entry point, one sub-command per job.

``fit`` is Lightning's CLI (configs in ``configs/``); the others are small argparse commands
owned by the module that does the work. Every command runs under
:func:`cerebtorch.commands.errors.guarded`: one line per error, exit 2; Ctrl-C exits 130;
``--debug`` or ``CEREBTORCH_DEBUG=1`` shows tracebacks.
"""

from __future__ import annotations

import os
import signal
import sys

from cerebtorch.studies import STUDIES

USAGE = """usage: cerebtorch <command> [options]

commands:
  fit       train learners (Lightning CLI): cerebtorch fit --config configs/paper.yaml
  window    exact good release window for a torque gain: cerebtorch window --alpha-per-s 30
  figures   the paper's figures from a run directory: cerebtorch figures RUN_DIR
  bench     trial-rate benchmark: cerebtorch bench [--json] [--peers]
  compare   the learners compared on one task: cerebtorch compare --help
  study     a scripted study (robustness, heights, two_link, noise, tune): cerebtorch study --help

'cerebtorch <command> --help' describes each command; 'cerebtorch --version' the code's version;
--debug (or CEREBTORCH_DEBUG=1) shows the traceback of an error.
"""


def _interrupted_while_starting(signum, frame) -> None:
    """SIGINT while the command's modules load: leave at once. A KeyboardInterrupt raised inside an
    import can leave a half-initialised module behind (numpy's, once), and nothing has been
    written yet, so there is nothing to save or clean."""
    name = sys.argv[1] if len(sys.argv) > 1 else "cerebtorch"
    os.write(2, f"cerebtorch {name}: interrupted (Ctrl-C) while starting; nothing was written\n".encode())
    os._exit(128 + int(signal.SIGINT))


def _started() -> None:
    """The command's modules are loaded: Ctrl-C raises KeyboardInterrupt again (the guard's one line)."""
    if signal.getsignal(signal.SIGINT) is _interrupted_while_starting:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def _dispatch(command: str, rest: list[str]) -> int:
    if command == "window":
        from cerebtorch.commands.window import window_command

        _started()
        return window_command(rest)
    if command == "fit":
        from cerebtorch.commands.figures import figures_after_fit
        from cerebtorch.training.cli import fit_command

        _started()
        return fit_command(rest, write_figures=figures_after_fit)
    if command == "figures":
        from cerebtorch.commands.figures import figures_command

        _started()
        return figures_command(rest)
    if command == "bench":
        from cerebtorch.bench.bench import bench_command

        _started()
        return bench_command(rest)
    if command == "compare":
        from cerebtorch.runfiles import strict_yaml
        from cerebtorch.studies.compare import main as compare_main

        strict_yaml.install()
        _started()
        return int(compare_main(rest) or 0)
    if command == "study":
        import importlib

        if not rest or rest[0] in ("-h", "--help", "help"):
            from cerebtorch.studies import usage

            print(usage())
            return 0
        if rest[0] not in STUDIES:
            got = repr(rest[0]) if rest else "nothing"
            print(f"cerebtorch study: NAME must be one of {', '.join(STUDIES)}, got {got}", file=sys.stderr)
            return 2
        from cerebtorch.runfiles import strict_yaml

        strict_yaml.install()
        study = importlib.import_module(f"cerebtorch.studies.{rest[0]}")
        _started()
        return int(study.main(rest[1:]) or 0)
    print(f"cerebtorch: unknown command {command!r} (commands: fit, window, figures, bench, compare, study; "
          "cerebtorch --help)", file=sys.stderr)
    return 2


def main(argv: list[str] | None = None) -> int:
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _interrupted_while_starting)
    try:
        return _main(argv)
    finally:
        _started()


def _main(argv: list[str] | None) -> int:
    from cerebtorch.commands.errors import guarded, take_debug_flag

    argv, debug = take_debug_flag(list(sys.argv[1:] if argv is None else argv))
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(USAGE)
        return 0
    if argv[0] == "--version":
        from cerebtorch.runfiles.run_info import version_line

        print(version_line())
        return 0
    command, rest = argv[0], argv[1:]
    try:
        return guarded(command, lambda: _dispatch(command, rest), debug=debug)
    except KeyboardInterrupt:           # a Ctrl-C while the guard itself reports
        print(f"cerebtorch {command}: interrupted (Ctrl-C)", file=sys.stderr)
        return 128 + int(signal.SIGINT)
