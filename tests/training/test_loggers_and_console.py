"""Logging through Lightning's logger API and the console of ``cerebtorch fit``, through the real
entry point: a CSVLogger run gets the same scalars TensorBoard would (checked against trials.csv),
a run without a logger still trains, the console speaks in trials without Lightning's noise (a real
process, with the warnings a user gets: the one run of this file that is not made in-process),
run_info.json names the code, and resuming a finished run says so."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

import cerebtorch
import inprocess
from inprocess import ROOT

TINY = str(ROOT / "configs" / "tiny.yaml")
N_TRIALS = 12
CSV_LOGGER = '{"class_path": "pytorch_lightning.loggers.CSVLogger", "init_args": {"save_dir": "%s", "name": "csv"}}'


def fit(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    env.pop("PYTHONWARNINGS", None)                 # the console as a user sees it
    return subprocess.run([sys.executable, "-m", "cerebtorch", "fit", "--config", TINY, "--run.figures", "false", *args],
                          cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def fit_here(*args: str, cwd: Path):
    """The same command in this process (:func:`inprocess.cerebtorch`)."""
    return inprocess.cerebtorch("fit", "--config", TINY, "--run.figures", "false", *args, cwd=cwd)


@pytest.fixture(scope="module")
def csv_run(tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    root = tmp_path_factory.mktemp("csv")
    proc = fit("--trainer.logger", CSV_LOGGER % root, "--run.root", str(root), cwd=root)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return root / "tiny" / "version_0", proc            # run.root and run.name place every logger


def test_csv_logger_gets_the_scalars_and_the_final_metrics(csv_run):
    log_dir, _ = csv_run
    metrics = pd.read_csv(log_dir / "metrics.csv")
    df = pd.read_csv(log_dir / "trials.csv") if (log_dir / "trials.csv").is_file() else None
    assert df is not None, sorted(p.name for p in log_dir.iterdir())
    hit = metrics.dropna(subset=["accuracy/hit_rate"])
    assert hit.step.tolist() == list(range(2, N_TRIALS + 1, 2))          # tiny.yaml: every 2 trials
    for step, value in zip(hit.step, hit["accuracy/hit_rate"]):
        assert value == pytest.approx(df[(df.trial >= step - 2) & (df.trial < step)].hit.mean(), abs=1e-6)
    reached = df.outcome.isin(["hit", "too_high", "too_low"])
    for step, value in metrics.dropna(subset=["throw/height_at_wall_m"])[["step", "throw/height_at_wall_m"]].values:
        part = df[(df.trial >= step - 2) & (df.trial < step) & reached]
        assert value == pytest.approx(part.height_at_wall_m.mean(), rel=1e-5, abs=1e-6)
    for step, value in metrics.dropna(subset=["accuracy/short_rate"])[["step", "accuracy/short_rate"]].values:
        part = df[(df.trial >= step - 2) & (df.trial < step)]
        assert value == pytest.approx((part.outcome == "short").mean(), abs=1e-6)
    final = metrics.dropna(subset=["final/hit_rate_last100"])
    assert final.step.tolist() == [N_TRIALS]                              # once, at the end: no placeholder
    assert final["final/hit_rate_last100"].iloc[0] == pytest.approx(df.hit.mean(), abs=1e-6)
    assert (metrics.dropna(subset=["health/active_learners"])["health/active_learners"] == 2).all()
    hparams = (log_dir / "hparams.yaml").read_text()
    assert "learner: CerebellarParams" in hparams and "learner.rule: SelfTimedParams" in hparams          # the default rule (tiny.yaml names none)
    assert "n_learners: 2" in hparams and "seed: 0" in hparams


def test_the_console_speaks_in_trials_without_lightning_noise(csv_run):
    log_dir, proc = csv_run
    out = proc.stdout + proc.stderr
    assert f"trial {N_TRIALS}/{N_TRIALS} · hit " in out and " · α " in out
    for noise in ("Tip:", "max_epochs=1` reached", "LeafSpec", "v_num", "Training: "):
        assert noise not in out, noise
    df = pd.read_csv(log_dir / "trials.csv")
    last = df[df.trial >= df.trial.max() - 99]
    assert f"hit rate, last {N_TRIALS} trials:  {last.hit.mean():.3f}" in proc.stdout
    shown = log_dir.relative_to(log_dir.parent.parent)     # relative to the folder it ran in
    assert f"run directory: {shown}" in proc.stdout
    assert "tensorboard" not in proc.stdout                  # no TensorBoard logger: no TensorBoard command
    assert f"figures {shown}" in proc.stdout


def test_run_info_names_the_version_and_the_commit(csv_run):
    log_dir, _ = csv_run
    info = json.loads((log_dir / "run_info.json").read_text())
    assert info["cerebtorch"] == cerebtorch.__version__
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True)
    if head.returncode == 0:
        assert info["commit"] == head.stdout.strip()
    assert info["command"][1:3] == ["fit", "--config"]


def test_resuming_a_finished_run_says_so(csv_run, tmp_path):
    log_dir, _ = csv_run
    before = (log_dir / "trials.csv").read_bytes()
    proc = fit_here("--trainer.logger", CSV_LOGGER % tmp_path, "--ckpt_path", str(log_dir / "checkpoints" / "last.ckpt"),
               cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert f"already done its {N_TRIALS} trials" in proc.stderr
    assert "nothing trained" in proc.stdout
    assert (log_dir / "trials.csv").read_bytes() == before


def test_no_logger_still_trains_and_logs_nothing(tmp_path):
    proc = fit_here("--trainer.logger", "false", "--run.root", str(tmp_path / "runs"), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    found = list(tmp_path.rglob("trials.csv"))
    assert len(found) == 1 and len(pd.read_csv(found[0])) == 2 * N_TRIALS
    assert not list(tmp_path.rglob("events.out.tfevents.*")) and "tensorboard" not in proc.stdout


def test_no_progress_bar_when_turned_off(tmp_path):
    proc = fit_here("--run.root", str(tmp_path), "--trainer.enable_progress_bar", "false", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "trial 12/12" not in proc.stderr and "hit rate, last" in proc.stdout
