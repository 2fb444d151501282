"""The soak: 64 learners for 100,000 trials with noise on (configs/soak.yaml), the real entry point.

    bash scripts/test.sh -m slow tests/reliability/test_soak.py -s

``SOAK_TRIALS=20000`` runs a prefix; ``SOAK_RUN_DIR=runs/soak/version_0`` checks an existing
(possibly still running or stopped) soak run instead of starting one; ``SOAK_CONFIG=soak_noisy.yaml``
runs the noisy soak (64 learners x 20,000 trials, sensory and motor noise) instead. Prints the
numbers. At ~23 ms per trial (64 learners, one thread, shared 2-core host) the full soak takes
~40 min; the noisy soak ~0.2 s per trial, about an hour.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from inprocess import ROOT
from soak_check import check_soak


@pytest.mark.slow
@pytest.mark.timeout(12 * 3600)
def test_soak(tmp_path: Path):
    run_dir = os.environ.get("SOAK_RUN_DIR")
    if run_dir is None:
        config = os.environ.get("SOAK_CONFIG", "soak.yaml")
        args = ["--model.n_trials", os.environ["SOAK_TRIALS"]] if "SOAK_TRIALS" in os.environ else []
        proc = subprocess.run([sys.executable, "-m", "cerebtorch", "fit", "--config",
                               str(ROOT / "configs" / config), "--run.root", str(tmp_path), "--run.name", "soak",
                               *args], cwd=ROOT, capture_output=True, text=True, timeout=12 * 3600)
        assert proc.returncode == 0, proc.stderr[-3000:]
        run_dir = tmp_path / "soak" / "version_0"
    numbers = check_soak(run_dir)
    for key, value in numbers.items():
        print(f"soak {key}: {value}")
