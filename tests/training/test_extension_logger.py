"""The worked example of a new scalar (``extension/release_median.py``) logs through
``logger.log_metrics``, so it runs under the CSVLogger the README recommends, and its numbers
are the medians of trials.csv; a callback list that drops what makes a run resumable and
analysable says so in one line at the start."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pandas as pd
import pytest

from inprocess import cerebtorch

EXTENSION = Path(__file__).parent / "extension"
ROOT = Path(__file__).resolve().parents[2]
if str(EXTENSION) not in sys.path:
    sys.path.insert(0, str(EXTENSION))

pytestmark = pytest.mark.usefixtures("one_thread")

CSV_LOGGER = json.dumps({"class_path": "pytorch_lightning.loggers.CSVLogger", "init_args": {"save_dir": "runs"}})


def test_the_worked_scalar_runs_under_the_csv_logger_and_agrees_with_trials_csv(tmp_path):
    ran = cerebtorch("fit", "--config", str(EXTENSION / "tiny_extra_scalar.yaml"), "--run.root", str(tmp_path),
                     "--trainer.logger", CSV_LOGGER)
    assert ran.returncode == 0, ran.stderr[-3000:]
    run = tmp_path / "extra_scalar" / "version_0"
    metrics = pd.read_csv(next(run.rglob("metrics.csv")))
    logged = metrics.dropna(subset=["release/time_median_ms"]).set_index("step")["release/time_median_ms"]
    trials = pd.read_csv(run / "trials.csv")
    assert list(logged.index) == [4, 8, 12]
    for step, value in logged.items():               # the median over the trials since the last point
        window = trials[(trials.trial >= step - 4) & (trials.trial < step)]
        assert value == pytest.approx(float(window.release_time_ms.median()), abs=2e-6)   # trials.csv: 6 decimals


def test_a_callback_list_without_checkpoint_snapshots_or_run_info_says_so_at_the_start(tmp_path):
    only = json.dumps([{"class_path": "release_median.ReleaseMedian", "init_args": {"every_n_trials": 2}}])
    ran = cerebtorch("fit", "--config", str(ROOT / "configs" / "tiny.yaml"), "--run.root", str(tmp_path),
                     "--model.n_trials", "2", "--trainer.callbacks", only)
    assert ran.returncode == 0, ran.stderr[-3000:]
    notes = [line for line in ran.stderr.splitlines() if "trainer.callbacks" in line]
    assert len(notes) == 1 and notes[0].startswith("cerebtorch fit: note: "), ran.stderr
    for name in ("RunCheckpoint", "Snapshots", "RunInfo", "--trainer.callbacks+="):
        assert name in notes[0]
    run = tmp_path / "tiny" / "version_0"
    assert not (run / "snapshots.pt").exists() and not (run / "run_info.json").exists()
    full = cerebtorch("fit", "--config", str(ROOT / "configs" / "tiny.yaml"), "--run.root", str(tmp_path),
                      "--model.n_trials", "2", "--trainer.callbacks+=release_median.ReleaseMedian")
    assert full.returncode == 0, full.stderr[-3000:]
    assert "trainer.callbacks" not in full.stderr
