"""The real entry point end to end: `cerebtorch fit` (in this process, through the console entry
point), its run directory, resume, TensorBoard (the real server, over HTTP), figures, and bad input."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
import urllib.parse
import urllib.request
from pathlib import Path

import pandas as pd
import pytest

from cerebtorch.runfiles.run import load_scalars
from cerebtorch.runfiles.trials import COLUMNS
from conftest import ROOT, run_cli

TINY = str(ROOT / "configs" / "tiny.yaml")


def test_tiny_fit_writes_a_complete_run_directory(tiny_run: Path):
    assert (tiny_run / "config.yaml").is_file()
    assert (tiny_run / "checkpoints" / "last.ckpt").is_file()
    assert list(tiny_run.glob("events.out.tfevents.*"))
    df = pd.read_csv(tiny_run / "trials.csv")
    assert tuple(df.columns) == COLUMNS
    assert len(df) == 2 * 12 and sorted(df.learner.unique()) == [0, 1]
    assert sorted(df.trial.unique()) == list(range(12))
    assert set(df.outcome) <= {"hit", "too_high", "too_low", "short", "away"}
    # hit is the real target: 2.75 m <= height <= 3.25 m at the wall
    reached = df.outcome.isin(["hit", "too_high", "too_low"])
    expect = reached & df.height_at_wall_m.between(2.75, 3.25)
    assert (df.hit.astype(bool) == expect).all()
    figures = sorted(p.name for p in (tiny_run / "figures").glob("*.png"))
    assert figures == [f"fig_{n}.png" for n in ("3a", "3b", "3c", "3d", "3e", "3f", "4a", "4b", "4c", "4d")]


def test_trials_csv_agrees_with_tensorboard_scalars(tiny_run: Path):
    """Every logged hit-rate / gain point equals the mean over its trials in trials.csv."""
    df = pd.read_csv(tiny_run / "trials.csv")
    scalars = load_scalars(tiny_run)
    steps, values = scalars["accuracy/hit_rate"]
    assert steps == [2, 4, 6, 8, 10, 12]
    for step, value in zip(steps, values):
        part = df[(df.trial >= step - 2) & (df.trial < step)]
        assert value == pytest.approx(part.hit.mean(), abs=1e-6)
    steps, values = scalars["throw/height_at_wall_m"]          # over the throws that reached the wall
    for step, value in zip(steps, values):
        part = df[(df.trial >= step - 2) & (df.trial < step) & df.outcome.isin(["hit", "too_high", "too_low"])]
        if len(part):
            assert value == pytest.approx(part.height_at_wall_m.mean(), rel=1e-5, abs=1e-6)
    for tag in ("window/half_width_m", "arm/gain_alpha_per_s", "release/time_sd_ms", "pc/rate_hz/0_release"):
        assert tag in scalars


def test_resume_continues_the_same_trial_sequence(tiny_run: Path, tmp_path: Path):
    # the whole run to compare with: the session's tiny run (the same config, seeds and trials)
    part = run_cli("fit", "--config", TINY, "--run.root", str(tmp_path), "--run.name", "part",
                   "--model.n_trials", "8", cwd=ROOT)
    assert part.returncode == 0, part.stderr[-2000:]
    ckpt = tmp_path / "part" / "version_0" / "checkpoints" / "last.ckpt"
    resumed = run_cli("fit", "--config", TINY, "--run.root", str(tmp_path), "--ckpt_path", str(ckpt), cwd=ROOT)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    a = (tiny_run / "trials.csv").read_text()
    b = (tmp_path / "part" / "version_0" / "trials.csv").read_text()
    assert a == b
    assert not (tmp_path / "part" / "version_1").exists()        # resumed in its own directory


@pytest.mark.parametrize("override, field", [
    (["--model.config.dt_s", "-0.001"], "dt_s"),
    (["--model.n_learners", "0"], "n_learners"),
    (["--model.config.curriculum.shrink_factor", "1.5"], "curriculum.shrink_factor"),
    (["--model.config.arm.links", '[{"length_m": -1}]'], "length_m"),
    (["--model.config.encoding.granule_gain", "nan"], "encoding.granule_gain"),
])
def test_bad_config_is_rejected_by_name_before_any_file_exists(tmp_path: Path, override, field):
    proc = run_cli("fit", "--config", TINY, "--run.root", str(tmp_path / "runs"), *override, cwd=ROOT)
    assert proc.returncode == 2
    assert field in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "runs").exists()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _get(url: str):
    with urllib.request.urlopen(url, timeout=10) as r:
        return r.read()


@pytest.mark.timeout(180)
def test_real_tensorboard_server_serves_a_scalar_and_an_image(tiny_run: Path):
    port = _free_port()
    tb = Path(sys.executable).with_name("tensorboard")
    proc = subprocess.Popen([str(tb), "--logdir", str(tiny_run), "--host", "127.0.0.1", "--port", str(port),
                             "--load_fast", "false"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    base = f"http://127.0.0.1:{port}/data/plugin"
    try:
        deadline, tags = time.time() + 120, {}
        while time.time() < deadline:
            try:
                tags = json.loads(_get(f"{base}/scalars/tags"))
                if tags and any("accuracy/hit_rate" in t for t in tags.values()):
                    break
            except OSError:
                pass
            time.sleep(1)
        run = next(r for r, t in tags.items() if "accuracy/hit_rate" in t)
        q = urllib.parse.urlencode({"run": run, "tag": "accuracy/hit_rate"})
        points = json.loads(_get(f"{base}/scalars/scalars?{q}"))
        assert [p[1] for p in points] == [2, 4, 6, 8, 10, 12]
        images = json.loads(_get(f"{base}/images/tags"))
        assert "figures/release_pc_rate" in images[run]
        q = urllib.parse.urlencode({"run": run, "tag": "figures/release_pc_rate", "sample": 0})
        entries = json.loads(_get(f"{base}/images/images?{q}"))
        assert entries
        png = _get(f"{base}/images/individualImage?{entries[-1]['query']}")
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 1000
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def test_figures_command_rewrites_the_figures(tiny_run: Path, tmp_path: Path):
    proc = run_cli("figures", str(tiny_run), "--out", str(tmp_path / "figs"), cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert len(list((tmp_path / "figs").glob("fig_*.png"))) == 10


def test_figures_command_names_a_corrupt_file(tiny_run: Path, tmp_path: Path):
    import shutil

    bad = tmp_path / "run"
    shutil.copytree(tiny_run, bad)
    (bad / "snapshots.pt").write_bytes(b"not a torch file")
    proc = run_cli("figures", str(bad), cwd=ROOT)
    assert proc.returncode == 2
    assert "snapshots.pt" in proc.stderr and "Traceback" not in proc.stderr


def test_a_misspelt_key_is_one_line_with_did_you_mean_not_an_abbreviation(tmp_path: Path):
    proc = run_cli("fit", "--config", TINY, "--run.root", str(tmp_path / "runs"), "--model.n_learner", "4", cwd=ROOT)
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert len(lines) == 1 and "--model.n_learner" in lines[0] and "did you mean --model.n_learners?" in lines[0]
    assert not (tmp_path / "runs").exists()


def test_fit_help_leads_with_the_model_and_documents_every_config_field():
    proc = run_cli("fit", "--help", cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-2000:]
    text = proc.stdout
    assert text.startswith("usage: cerebtorch fit")
    assert text.index("--model.n_learners") < text.index("--trainer.accelerator")
    assert text.index("--run.name") < text.index("--trainer.accelerator")
    # the dataclass field docstrings are the help text
    block = text[text.index("  --model.config.noise.release_jitter_s"):]
    assert "sd of Gaussian jitter added to the chosen release time" in " ".join(block[:400].split())


@pytest.mark.parametrize("argv", [["compare", "--help"], ["study", "heights", "--help"], ["study", "two_link", "--help"]])
def test_studies_and_compare_are_subcommands(argv):
    proc = run_cli(*argv, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "usage:" in proc.stdout
