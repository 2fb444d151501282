"""The ``cerebtorch`` console command: one entry point, one sub-command per job.

``fit`` is Lightning's CLI (configs in ``configs/``); the others are small argparse commands
owned by the module that does the work.
"""

from __future__ import annotations

import sys

USAGE = """usage: cerebtorch <command> [options]

commands:
  fit       train learners (Lightning CLI): cerebtorch fit --config configs/paper.yaml
  window    exact good release window for a torque gain: cerebtorch window --alpha-per-s 30
  figures   the paper's figures from a run directory: cerebtorch figures RUN_DIR
  bench     trial-rate benchmark: cerebtorch bench [--json] [--peers]

'cerebtorch <command> --help' describes each command; 'cerebtorch --version' the code's version.
"""


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(USAGE)
        return 0
    if argv[0] == "--version":
        from cerebtorch.runfiles.run_info import version_line

        print(version_line())
        return 0
    command, rest = argv[0], argv[1:]
    if command == "window":
        from cerebtorch.commands.window import window_command

        return window_command(rest)
    if command == "fit":
        from cerebtorch.commands.figures import figures_after_fit
        from cerebtorch.training.cli import fit_command

        return fit_command(rest, write_figures=figures_after_fit)
    if command == "figures":
        from cerebtorch.commands.figures import figures_command

        return figures_command(rest)
    if command == "bench":
        from cerebtorch.bench.bench import bench_command

        return bench_command(rest)
    print(f"cerebtorch: unknown command {command!r}\n\n{USAGE}", file=sys.stderr)
    return 2
