"""The closing note of ``cerebtorch fit``: how the run ended, where it is, and what to run next.

Every command printed works as printed from the current folder on that run: the TensorBoard and
``cerebtorch`` executables of the Python environment that ran the fit (a fresh shell need not
have activated it), ``cerebtorch figures`` only when the run holds what it reads, and notebook 03
with ``CEREBTORCH_RUN_DIR`` (which the notebook reads) where the notebooks are at hand, through
``jupyter lab`` only when JupyterLab is installed (else the install command).
"""

from __future__ import annotations

import math
import os
import shlex
import sys
from pathlib import Path

from pytorch_lightning.loggers import TensorBoardLogger

from cerebtorch.runfiles.run import load_trials
from cerebtorch.runfiles.trials import RunFileError

NOTEBOOK = Path("notebooks") / "03_analyse_a_run.ipynb"
FIGURE_FILES = ("trials.csv", "snapshots.pt", "config.yaml")
"""what ``cerebtorch figures`` reads of a run"""


def shown(path: Path) -> str:
    """``path`` relative to the current folder when it is inside it, else absolute; shell-quoted."""
    path = Path(path).absolute()
    try:
        text = str(path.relative_to(Path.cwd()))
    except ValueError:
        text = str(path)
    return shlex.quote(text)


def env_command(name: str, module: str) -> str:
    """``name`` of this Python environment's ``bin`` folder when it is there, else ``python -m module``."""
    exe = Path(sys.executable).parent / name
    if exe.is_file() and os.access(exe, os.X_OK):
        return shown(exe)
    return f"{shown(Path(sys.executable))} -m {module}"


def final_numbers(run_dir: Path, last_n: int = 100) -> dict | None:
    """From trials.csv: the hit rate over the last ``last_n`` trials, the mean gain (1/s) and
    target-window half-width (m) of the last trial over the learners still running, the number
    of trials and learners; None when the file is missing or empty."""
    try:
        df = load_trials(run_dir)
    except RunFileError:
        return None
    if df.empty:
        return None
    last_trial = int(df.trial.max())
    last = df[df.trial == last_trial]
    recent = df[df.trial > last_trial - last_n]
    return {"trials": last_trial + 1, "learners": int(df.learner.nunique()), "window_trials": min(last_n, last_trial + 1),
            "hit_rate": float(recent.hit.mean()), "alpha_per_s": float(last.alpha_per_s.mean()),
            "half_width_m": float(last.window_half_width_m.mean()), "active": int(len(last))}


def summary_lines(trainer, module, figures_dir: Path | None = None) -> list[str]:
    """The closing note of a fit that ended by itself (finished, or resumed when already finished)."""
    run_dir = Path(module.run_dir)
    lines = [""]
    if module.last_result is None and int(module.task.trial_count) >= module.n_trials:
        lines.append(f"nothing trained: the run had already done its {module.n_trials} trials")
    numbers = final_numbers(run_dir)
    if numbers is not None:
        start = module.config.curriculum.alpha0_per_s
        lines += [f"done: {numbers['trials']} trials x {numbers['learners']} learners "
                  f"({numbers['active']} still running at the end)",
                  f"  hit rate, last {numbers['window_trials']} trials:  {numbers['hit_rate']:.3f}",
                  f"  torque gain α:                 {numbers['alpha_per_s']:.1f} 1/s (from {start:g})",
                  f"  target window half-width:      {numbers['half_width_m']:.3f} m"
                  if math.isfinite(numbers["half_width_m"]) else "  target window half-width: -"]
    lines.append(f"run directory: {shown(run_dir)}")
    files = [name for name in ("trials.csv", "checkpoints/last.ckpt", "snapshots.pt", "run_info.json", "config.yaml")
             if (run_dir / name).exists()]
    lines.append(f"  holds: {', '.join(files)}")
    if figures_dir is not None and Path(figures_dir).is_dir():
        lines.append(f"  figures: {shown(Path(figures_dir))}")
    lines.append("next:")
    tensorboards = [lg for lg in trainer.loggers if isinstance(lg, TensorBoardLogger)]
    if tensorboards:
        logdir = Path(tensorboards[0].root_dir)          # <root>/<name>: this run and its siblings
        lines.append(f"  {env_command('tensorboard', 'tensorboard.main')} --logdir {shown(logdir)}"
                     "     # then open http://localhost:6006")
    if all((run_dir / name).is_file() for name in FIGURE_FILES):    # what `cerebtorch figures` reads
        lines.append(f"  {env_command('cerebtorch', 'cerebtorch')} figures {shown(run_dir)}     # the paper's figures")
    else:
        missing = [name for name in FIGURE_FILES if not (run_dir / name).is_file()]
        lines.append(f"  (no `cerebtorch figures`: the run has no {', '.join(missing)}; keep the Snapshots "
                     "callback in trainer.callbacks)")
    if NOTEBOOK.is_file() and (run_dir / "trials.csv").is_file():
        jupyter = Path(sys.executable).parent / "jupyter"
        if jupyter.is_file() and (jupyter.parent / "jupyter-lab").is_file():   # `jupyter lab` runs jupyter-lab
            lines.append(f"  CEREBTORCH_RUN_DIR={shown(run_dir)} {shown(jupyter)} lab {shown(NOTEBOOK)}")
        else:
            lines.append(f"  notebook {shown(NOTEBOOK)} with CEREBTORCH_RUN_DIR={shown(run_dir)} "
                         f"(Jupyter: {env_command('pip', 'pip')} install -e '.[notebooks]')")
    return lines


def print_summary(trainer, module, figures_dir: Path | None = None, file=None) -> None:
    """Print :func:`summary_lines` (rank 0 only)."""
    if trainer.is_global_zero:
        print("\n".join(summary_lines(trainer, module, figures_dir)), file=file or sys.stdout)
