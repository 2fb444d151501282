"""``trials.csv``: one row per (learner, trial), the tidy table notebooks and pandas read.

Rows are written a whole trial at a time and flushed, so the file never ends in a partial row
unless the process is killed mid-write; on resume :meth:`TrialCsv.open` keeps exactly the rows of
trials before the checkpoint's trial counter (dropping any partial line), then appends.
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:                   # a file module: torch and the task load only where tensors are read
    from cerebtorch.task.throwing import TrialResult

COLUMNS = ("learner", "trial", "alpha_per_s", "gain_level", "release_time_ms", "release_angle_deg",
           "release_velocity_deg_s", "height_at_wall_m", "outcome", "hit", "too_high",
           "window_hit", "window_half_width_m", "release_pc_spikes", "target_height_m")
"""``release_pc_spikes`` is -1 for learners without a release PC (comparators); ``target_height_m``
is the centre of the target the trial aimed at; the release angle and velocity are joint 1's"""


class RunFileError(RuntimeError):
    """A run-directory file that cannot be read as what it should be (names the file)."""


def result_rows(result: TrialResult, learner_offset: int = 0, index: list[int] | None = None) -> list[list]:
    """Rows (as lists, in COLUMNS order) for one trial's result; ``index`` numbers the learners
    (default ``learner_offset + 0, 1, ...``), for a result restricted to the active learners."""
    from cerebtorch.physics.target import outcome_names

    names = outcome_names()
    deg = 180.0 / math.pi
    cols = [result.alpha_per_s.tolist(), result.gain_level.tolist(),
            (result.release_time_s * 1e3).tolist(), (result.release_theta_rad * deg).tolist(),
            (result.release_theta_dot_rad_s * deg).tolist(), result.height_at_wall_m.tolist(),
            result.outcome.tolist(), result.hit.tolist(), result.too_high.tolist(),
            result.window_hit.tolist(), result.window_half_width_m.tolist(),
            result.spikes[..., 0].sum(-1).tolist() if result.spikes is not None
            else [-1] * len(result.hit),
            result.target_height_m.tolist() if result.target_height_m is not None
            else [float("nan")] * len(result.hit)]
    rows = []
    for b, (alpha, level, t, a, v, h, o, hit, high, wh, hw, n, c) in enumerate(zip(*cols)):
        rows.append([b + learner_offset if index is None else index[b], result.trial, f"{alpha:.6g}", level,
                     f"{t:.6f}", f"{a:.5f}", f"{v:.4f}", f"{h:.6f}", names[o], int(hit), int(high), int(wh),
                     f"{hw:.6f}", int(n), f"{c:.6g}"])
    return rows


def active_rows(result: TrialResult) -> list[list]:
    """Rows of the learners still active after ``result`` (a dropped learner's rows stop)."""
    import torch

    if result.active is None:
        return result_rows(result)
    keep = result.active
    kept = result._replace(**{name: value[keep] for name, value in result._asdict().items()
                              if isinstance(value, torch.Tensor) and name != "active"})
    return result_rows(kept, index=keep.nonzero().flatten().tolist())


class TrialCsv:
    """Append-only writer of ``trials.csv``."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self._file = None
        self._writer = None

    def open(self, resume_from_trial: int = 0, expected_rows: int | None = None) -> None:
        """Open for appending; keep only rows with ``trial < resume_from_trial`` if the file exists.

        ``expected_rows``: how many such rows the checkpoint implies; a file holding another number
        (a foreign or heavily truncated trials.csv) raises :class:`RunFileError` and is left as it is.
        """
        try:
            self._open(resume_from_trial, expected_rows)
        except UnicodeDecodeError as e:
            raise RunFileError(f"{self.path}: not a cerebtorch trials.csv (not UTF-8 text, byte {e.start})") from None
        except OSError as e:
            raise RunFileError(f"{self.path}: cannot be read or written ({e.strerror or e})") from None

    def _open(self, resume_from_trial: int, expected_rows: int | None) -> None:
        if self.path.is_dir():
            raise RunFileError(f"{self.path}: is a directory, not a trials.csv")
        if self.path.exists() and resume_from_trial > 0:
            kept = self._rows_before(resume_from_trial)
            if expected_rows is not None and len(kept) != expected_rows:
                raise RunFileError(f"{self.path}: holds {len(kept)} rows before trial {resume_from_trial}, "
                                   f"the checkpoint expects {expected_rows} (this trials.csv does not belong "
                                   "to that checkpoint)")
            tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")   # unique per process
            tmp.unlink(missing_ok=True)     # a stale file or a planted link: removed, never written through
            with open(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644), "w", newline="") as f:
                w = csv.writer(f)
                w.writerow(COLUMNS)
                w.writerows(kept)
            os.replace(tmp, self.path)
        elif self.path.exists():
            self.path.unlink()
        new = not self.path.exists()
        self._file = open(os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_NOFOLLOW, 0o644), "a",
                          newline="")
        self._writer = csv.writer(self._file)
        if new:
            self._writer.writerow(COLUMNS)
            self._file.flush()

    def _rows_before(self, trial: int) -> list[list[str]]:
        with open(self.path, newline="") as f:
            text = f.read()
        lines = text.split("\n")
        if lines and lines[-1] != "":
            lines = lines[:-1]          # a partial last line (killed mid-write) is dropped
        reader = csv.reader(lines)
        header = next(reader, None)
        if header is None or tuple(header) != COLUMNS:
            raise RunFileError(f"{self.path}: not a cerebtorch trials.csv (header {header!r}, expected "
                               f"{','.join(COLUMNS)})")
        kept = []
        for k, row in enumerate(reader, start=2):
            if not row:
                continue
            if len(row) != len(COLUMNS):
                raise RunFileError(f"{self.path}: line {k} has {len(row)} fields, expected {len(COLUMNS)}")
            try:
                t = int(row[1])
            except ValueError as e:
                raise RunFileError(f"{self.path}: line {k}: trial {row[1]!r} is not an integer") from e
            if t < trial:
                kept.append(row)
        return kept

    def write(self, rows: list[list]) -> None:
        self._writer.writerows(rows)
        self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
