"""``cerebtorch figures RUN_DIR [--out DIR]``: the paper's figures from a run directory, and the
same figures written at the end of ``cerebtorch fit`` when ``run.figures`` is true."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cerebtorch.analysis.figures import write_paper_figures
from cerebtorch.runfiles.trials import RunFileError


def figures_after_fit(run_dir: Path) -> Path:
    """Write the paper's figures of a finished run into ``run_dir/figures``; that folder."""
    out = Path(run_dir) / "figures"
    write_paper_figures(run_dir, out)
    return out


def figures_command(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="cerebtorch figures",
                                     description="Write the paper's figures 3A-3F and 4A-4D from a run.")
    parser.add_argument("run_dir", help="a run directory (holding trials.csv, snapshots.pt, config.yaml)")
    parser.add_argument("--out", default=None, help="output folder (default: RUN_DIR/figures)")
    args = parser.parse_args(argv)
    try:
        paths = write_paper_figures(args.run_dir, args.out)
    except RunFileError as e:
        print(f"cerebtorch figures: {e}", file=sys.stderr)
        return 2
    for p in paths:
        print(p)
    return 0
