"""Reading a run directory back: trials.csv, snapshots, the resolved config, TensorBoard scalars.

Every loader names the file it could not read, so a truncated or foreign file gives a clear
error rather than a traceback from deep inside pandas or torch.
"""

from __future__ import annotations

from pathlib import Path

from cerebtorch.runfiles.safe_load import safe_torch_load
from cerebtorch.runfiles.trials import COLUMNS, RunFileError
from cerebtorch.runfiles.upgrades import upgrade_trials


def load_trials(run_dir: str | Path):
    """``trials.csv`` as a pandas DataFrame (one row per learner and trial)."""
    import pandas as pd

    if not Path(run_dir).is_dir():
        raise RunFileError(f"{run_dir}: not a run directory ({'a file' if Path(run_dir).exists() else 'no such folder'})")
    path = Path(run_dir) / "trials.csv"
    if not path.is_file():
        raise RunFileError(f"{path}: no trials.csv in this run directory")
    try:
        df = pd.read_csv(path, encoding="utf-8")
    except UnicodeDecodeError as e:
        raise RunFileError(f"{path}: not a cerebtorch trials.csv (not UTF-8 text, byte {e.start})") from None
    except Exception as e:  # pandas raises several types for malformed files
        raise RunFileError(f"{path}: cannot be read as CSV ({' '.join(str(e).split())})") from None
    df = upgrade_trials(df, lambda: load_config(run_dir))
    missing = [c for c in COLUMNS if c not in df.columns]
    if missing:
        raise RunFileError(f"{path}: not a cerebtorch trials.csv (missing columns {missing})")
    if len(df) == 0:
        raise RunFileError(f"{path}: holds no trials yet (only its header)")
    return df


def load_snapshots(path: str | Path) -> dict:
    """``snapshots.pt``: {'before'|'during'|'after': snapshot dict}."""
    path = Path(path)
    if path.is_dir():
        path = path / "snapshots.pt"
    if not path.is_file():
        raise RunFileError(f"{path}: no snapshots file")
    snaps = safe_torch_load(path, "snapshot")       # data: never runs code it may carry
    if not isinstance(snaps, dict) or not all(isinstance(v, dict) and "t_s" in v for v in snaps.values()):
        raise RunFileError(f"{path}: not a cerebtorch snapshot file")
    return snaps


def load_config(run_dir: str | Path):
    """The run's :class:`ThrowingConfig`, rebuilt from its resolved ``config.yaml`` (read by the
    strict YAML reader, :mod:`cerebtorch.runfiles.strict_yaml`)."""
    from cerebtorch.runfiles.configs import model_config
    from cerebtorch.runfiles.strict_yaml import load_yaml_file

    path = Path(run_dir) / "config.yaml"
    if not path.is_file():
        raise RunFileError(f"{path}: no config.yaml in this run directory")
    raw = load_yaml_file(path, "run config")
    try:
        return model_config(raw, f"{path}: model.config")
    except ValueError as e:
        raise RunFileError(f"{path}: not a cerebtorch run config ({e})") from e


def load_scalars(run_dir: str | Path) -> dict:
    """TensorBoard scalars of a run: {tag: (steps, values)} read from its event files."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(run_dir), size_guidance={"scalars": 0})
    acc.Reload()
    out = {}
    for tag in acc.Tags().get("scalars", []):
        events = acc.Scalars(tag)
        out[tag] = ([e.step for e in events], [e.value for e in events])
    return out
