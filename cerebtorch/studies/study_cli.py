"""The options every study shares, and a help that shows each option's default.

:func:`study_parser` is a :class:`~cerebtorch.cli_args.OneLineParser` (one-line errors, no
abbreviations) whose ``--help`` appends ``(default: X)`` to every option that has one;
:func:`add_run_options` adds ``--conditions``, ``--executor``, ``--ray-address`` and ``--jobs``;
:func:`run_study` opens ``--out``'s result store (its lock refuses a second study on it) and the
executor, and runs the conditions. Nothing here imports torch: a study's ``--help`` stays fast.
"""

from __future__ import annotations

import argparse
import sys

from cerebtorch.cli_args import OneLineParser


class DefaultsHelp(argparse.RawDescriptionHelpFormatter):
    """Each option's help ends with its default (none shown for None, False or a help that names it)."""

    def _get_help_string(self, action):
        text = action.help or ""
        default = action.default
        if "default" in text.lower() or default in (None, False, argparse.SUPPRESS) or not action.option_strings:
            return text
        return f"{text} (default: {default})"


def study_parser(prog: str, doc: str) -> OneLineParser:
    """The parser of one study: ``doc``'s first paragraph as its description, the rest as epilog."""
    head, _, rest = doc.strip().partition("\n\n")
    return OneLineParser(prog=prog, description=head, epilog=rest or None, formatter_class=DefaultsHelp)


def add_run_options(parser: argparse.ArgumentParser, jobs_help: str = "") -> None:
    """``--conditions``, ``--executor``, ``--ray-address``, ``--jobs``."""
    parser.add_argument("--conditions", default=None, metavar="NAME,...",
                        help="run only these conditions: comma-separated names or shell patterns ('height*', "
                             "'* · matched'); default: all of them")
    parser.add_argument("--executor", default="local", choices=("local", "ray"),
                        help="where the conditions run: local processes, or Ray (one task per condition; "
                             "pip install 'cerebtorch[scale]')")
    parser.add_argument("--ray-address", default="none", metavar="auto|HOST:PORT|none",
                        help="with --executor ray: a running Ray cluster to join (auto: the one 'ray start' "
                             "made here), or none for a private local Ray of --jobs CPUs")
    parser.add_argument("--jobs", type=int, default=1,
                        help=jobs_help or "conditions at once: local worker processes, or the CPUs of a "
                                          "private local Ray (1: one after another in this process)")


def executor_of(args: argparse.Namespace):
    """The executor ``args`` asks for, checked (options, and Ray installed) before a study starts."""
    from cerebtorch.studies.executors import make_executor

    return make_executor(args.executor, args.ray_address, args.jobs)


def run_study(conditions: list, args: argparse.Namespace, describe=None, log=None, executor=None,
              keep=None) -> list[dict]:
    """Select ``args.conditions``, then run them on ``executor`` (default: the one ``args`` names),
    results stored in ``args.out`` (:func:`~cerebtorch.studies.conditions.run_conditions`); the
    stored records."""
    from cerebtorch.studies.conditions import run_conditions, select
    from cerebtorch.studies.result_store import ResultStore

    chosen = select(conditions, getattr(args, "conditions", None))
    executor = executor or executor_of(args)
    with ResultStore(args.out) as store, executor:
        return run_conditions(chosen, executor, store, describe, log=log, keep=keep)


def portable(argv: list[str]) -> list[str]:
    """The command line with absolute paths reduced to their last part (no machine paths in a report)."""
    from pathlib import PurePath

    return [PurePath(a).name if a.startswith("/") else a for a in argv]
