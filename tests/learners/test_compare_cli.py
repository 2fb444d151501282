"""The real entry points on tiny budgets (slow: Lightning start-up in subprocesses)."""

from __future__ import annotations

import subprocess
import sys

import pandas as pd
import pytest

from conftest import ROOT, run_cli

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("name", ["gradient", "reinforce", "cf_ltd"])
def test_fit_compare_config_and_resume(tmp_path, name):
    config = str(ROOT / "configs" / "compare" / f"{name}.yaml")
    common = ["fit", "--config", config, "--run.root", str(tmp_path), "--model.n_learners", "2",
              "--model.checkpoint_every_n_trials", "3", "--model.log_every_n_trials", "3"]
    first = run_cli(*common, "--model.n_trials", "3", cwd=ROOT)
    assert first.returncode == 0, first.stdout[-2000:] + first.stderr[-2000:]
    run = tmp_path / name / "version_0"
    resumed = run_cli(*common, "--model.n_trials", "6", "--ckpt_path", str(run / "checkpoints" / "last.ckpt"),
                      cwd=ROOT)
    assert resumed.returncode == 0, resumed.stdout[-2000:] + resumed.stderr[-2000:]
    df = pd.read_csv(run / "trials.csv")
    assert sorted(df.trial.unique()) == list(range(6)) and len(df) == 12


def test_compare_script_writes_the_report(tmp_path):
    docs, figure = tmp_path / "comparators.md", tmp_path / "curves.png"
    docs.write_text("# prose kept\n\n<!-- results -->\nold\n<!-- /results -->\n\nafter\n")
    proc = subprocess.run([sys.executable, "-m", "cerebtorch.studies.compare", "--models", "gradient",
                           "reinforce", "--n-learners", "2", "--n-trials", "60", "--root", str(tmp_path / "runs"),
                           "--docs", str(docs), "--figure", str(figure), "--jobs", "2"],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    text = docs.read_text()
    assert text.startswith("# prose kept") and text.rstrip().endswith("after") and "old" not in text
    assert "REINFORCE" in text and figure.stat().st_size > 1000
