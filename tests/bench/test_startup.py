"""``cerebtorch bench --startup``: its first-trial probe stops a real fit as the first trial starts,
and a fit started after another has run loads every numba kernel from numba's cache (compiles
none); the whole report (slow: it starts every command as a fresh process)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from cerebtorch.bench.startup import FIRST_TRIAL_PROBE, numba_cache_counts
from inprocess import TINY, cerebtorch


def test_a_fit_after_another_loads_its_kernels_from_the_cache_and_the_probe_stops_at_the_first_trial(
        tiny_run: Path, tmp_path: Path):
    # tiny_run has run the kernels in this process: the on-disk cache holds them
    env = {**os.environ, "PYTHONWARNINGS": "ignore", "OMP_NUM_THREADS": "1", "NUMBA_DEBUG_CACHE": "1"}
    proc = subprocess.run([sys.executable, "-c", FIRST_TRIAL_PROBE, "fit", "--config", TINY, "--run.root",
                           str(tmp_path), "--run.figures", "false"], env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    cache = numba_cache_counts(proc.stdout + proc.stderr)
    assert cache["loaded"] >= 1 and cache["compiled"] == 0, (cache, proc.stderr[-3000:])
    trials = tmp_path / "tiny" / "version_0" / "trials.csv"     # the run began, but no trial has run
    assert (tmp_path / "tiny" / "version_0").is_dir()
    assert not trials.exists() or len(trials.read_text().strip().splitlines()) <= 1
    assert "trial 1/12" not in proc.stderr


def test_startup_refuses_a_bad_repeat():
    ran = cerebtorch("bench", "--startup", "--repeat", "0")
    assert ran.returncode == 2 and "--repeat" in ran.stderr and len(ran.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_bench_startup_reports_every_row():
    ran = cerebtorch("bench", "--startup", "--repeat", "1", "--json")
    assert ran.returncode == 0, ran.stderr[-3000:]
    report = json.loads(ran.stdout)
    assert len(report["median_s"]) == 9 and all(s > 0 for s in report["median_s"].values())
    assert report["numba_cache"]["compiled"] == 0 and report["numba_cache"]["loaded"] >= 1
    # a command that imports Lightning cannot start before Lightning is imported
    assert report["median_s"]["fit paper, to its first trial"] > report["median_s"]["import torch"]
