"""A checkpoint written before the plug-in layout still resumes, and exactly: the run it finishes
is byte for byte the run that code wrote without a stop (fixtures/pre_plugin_run/README.md)."""

from __future__ import annotations

import shutil
from pathlib import Path

from conftest import run_cli

FIXTURE = Path(__file__).parent / "fixtures" / "pre_plugin_run"
ROOT = Path(__file__).resolve().parents[2]


def test_a_pre_plugin_checkpoint_resumes_to_the_uninterrupted_run(tmp_path):
    run = tmp_path / "tiny" / "version_0"
    (run / "checkpoints").mkdir(parents=True)
    shutil.copy(FIXTURE / "last.ckpt", run / "checkpoints" / "last.ckpt")
    shutil.copy(FIXTURE / "trials_12.csv", run / "trials.csv")
    proc = run_cli("fit", "--config", str(ROOT / "configs" / "tiny.yaml"), "--run.root", str(tmp_path),
                   "--model.n_trials", "16", "--ckpt_path", str(run / "checkpoints" / "last.ckpt"), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (run / "trials.csv").read_bytes() == (FIXTURE / "trials_16.csv").read_bytes()
