"""``cerebtorch figures RUN_DIR [--out DIR] [--format png|svg|pdf]``: the paper's figures from a run directory, and the
same figures written at the end of ``cerebtorch fit`` when ``run.figures`` is true.

The figures are drawn into a temporary folder beside ``--out`` (unique to this process) and each
file is then renamed into place, so an interrupted or failed save leaves no partial figure. A
``--out`` folder that is, or holds, a symbolic link is refused (the figures would land elsewhere).
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

from cerebtorch.analysis.formats import FORMATS
from cerebtorch.cli_args import OneLineParser
from cerebtorch.runfiles.rundir import check_free_space, os_error_line
from cerebtorch.runfiles.safe_io import refuse_links
from cerebtorch.runfiles.trials import RunFileError


def write_figures_atomically(run_dir: str | Path, out: str | Path, format: str = "png",
                             skipped: list[str] | None = None) -> list[Path]:
    """:func:`~cerebtorch.analysis.figures.write_paper_figures` of ``run_dir`` into ``out`` as
    ``format``, each file whole or absent; the notes on figures the run has no data for appended
    to ``skipped`` (matplotlib and torch load here, not at import)."""
    from cerebtorch.analysis.figures import write_paper_figures

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise RunFileError(f"{out}: exists and is not a folder (choose another --out)")
    refuse_links(out, "figures folder")     # a link in it would take the figures elsewhere
    check_free_space(out)
    staging = out.parent / f".{out.name}.{os.getpid()}.tmp"
    try:
        out.mkdir(parents=True, exist_ok=True)
        if staging.is_symlink() or staging.is_file():
            staging.unlink()                # a planted link or file at the staging name: never written through
        elif staging.exists():
            shutil.rmtree(staging)
        staging.mkdir()
        paths = []
        for p in write_paper_figures(run_dir, staging, format=format, skipped=skipped):
            target = out / Path(p).name
            os.replace(p, target)
            paths.append(target)
        return paths
    except OSError as e:
        raise RunFileError(os_error_line(e.filename or out, e)) from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def figures_after_fit(run_dir: Path) -> Path:
    """Write the paper's figures of a finished run into ``run_dir/figures``; that folder."""
    out = Path(run_dir) / "figures"
    skipped: list[str] = []
    write_figures_atomically(run_dir, out, skipped=skipped)
    if skipped:
        print(f"cerebtorch fit: figures skipped {'; '.join(skipped)}", file=sys.stderr)
    return out


def figures_command(argv: list[str] | None = None) -> int:
    """Errors (a missing or damaged run, an unwritable --out) reach the console guard as one line."""
    parser = OneLineParser(prog="cerebtorch figures",
                            description="Write the paper's figures 3A-3F and 4A-4D from a run.")
    parser.add_argument("run_dir", help="a run directory (holding trials.csv, snapshots.pt, config.yaml)")
    parser.add_argument("--out", default=None, help="output folder (default: RUN_DIR/figures)")
    parser.add_argument("--format", choices=FORMATS, default="png",
                        help="png (200 dpi), or svg / pdf (vector, for slides and papers); default png")
    args = parser.parse_args(argv)
    run_dir = Path(args.run_dir)
    if not run_dir.is_dir():
        raise RunFileError(f"{run_dir}: not a run directory ({'a file' if run_dir.exists() else 'no such folder'})")
    skipped: list[str] = []
    for p in write_figures_atomically(run_dir, args.out or run_dir / "figures", args.format, skipped):
        print(p)
    if skipped:
        print(f"cerebtorch figures: skipped {'; '.join(skipped)}", file=sys.stderr)
    return 0
