"""The real entry points on tiny budgets: every comparator config trains and resumes through
``cerebtorch fit`` (slow: eight fits; the comparators themselves are tested in test_comparators.py)."""

from __future__ import annotations

import shutil
import subprocess
import sys

import pandas as pd
import pytest

from conftest import ROOT, run_cli

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("name", ["gradient", "reinforce", "cf_ltd", "surrogate_cf"])
def test_fit_compare_config_and_resume(tmp_path, name):
    config = str(ROOT / "configs" / "compare" / f"{name}.yaml")
    # the config's RunCheckpoint also saves after the last trial, so a 3-trial run leaves last.ckpt
    common = ["fit", "--config", config, "--run.root", str(tmp_path), "--model.n_learners", "2"]
    first = run_cli(*common, "--model.n_trials", "3", cwd=ROOT)
    assert first.returncode == 0, first.stdout[-2000:] + first.stderr[-2000:]
    run = tmp_path / name / "version_0"
    resumed = run_cli(*common, "--model.n_trials", "6", "--ckpt_path", str(run / "checkpoints" / "last.ckpt"),
                      cwd=ROOT)
    assert resumed.returncode == 0, resumed.stdout[-2000:] + resumed.stderr[-2000:]
    df = pd.read_csv(run / "trials.csv")
    assert sorted(df.trial.unique()) == list(range(6)) and len(df) == 12


def test_compare_script_writes_the_report(tmp_path):
    """The driver on a comparison set of its own folder (--configs), runs under --out, the report
    into --docs with the prose around its markers kept."""
    configs = tmp_path / "set"
    configs.mkdir()
    shutil.copy(ROOT / "configs" / "compare" / "surrogate.yaml", configs)
    reinforce = (ROOT / "configs" / "compare" / "reinforce.yaml").read_text().splitlines(keepends=True)
    (configs / "reinforce.yaml").write_text("".join(l for l in reinforce if not l.startswith("# label:")))
    docs = tmp_path / "page" / "comparators.md"
    docs.parent.mkdir()
    docs.write_text("# prose kept\n\n<!-- results -->\nold\n<!-- /results -->\n\nafter\n")
    proc = subprocess.run([sys.executable, "-m", "cerebtorch.studies.compare", "--configs", str(configs),
                           "--n-learners", "2", "--n-trials", "60", "--out", str(tmp_path / "runs"),
                           "--docs", str(docs), "--jobs", "2", "--bench-trials", "1"],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    text = docs.read_text()
    assert text.startswith("# prose kept") and text.rstrip().endswith("after") and "old" not in text
    # the surrogate's label comes from its '# label:' line, reinforce's (its label line taken out) from its file name
    assert "| surrogate gradient (BPTT, sees miss) | CF error, too high, height at wall" in text
    assert "| reinforce | CF error, too high |" in text
    assert "| surrogate gradient (BPTT, sees miss) | " in text.split("spiking model")[1]
    for name in ("comparators_learning_curves", "comparators_releases", "comparators_release_pc"):
        assert (docs.parent / "figures" / f"{name}.png").stat().st_size > 1000
    assert (tmp_path / "runs" / "compare_bench.json").is_file()
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == [".lock", "compare_bench.json", "conditions",
                                                                     "reinforce", "surrogate"]
