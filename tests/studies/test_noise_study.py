"""The noise study: its edge-distance metric, its quick run end to end, and noise off == the paper."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from cerebtorch.studies.noise import main
from cerebtorch.studies.noise_metrics import edge_distance_ms, uniform_edge_distance_ms
from cerebtorch.task.throwing import N_UNIFORMS, NoiseParams, ThrowingConfig, ThrowingTask
from inprocess import cerebtorch



# ---------------------------------------------------------------------------- the metric
def test_edge_distance_on_synthetic_intervals():
    intervals = [(0.0, 4.0), (10.0, 12.0)]
    t = np.array([1.0, 3.0, 2.0, 11.0, 11.5, 7.0, 6.0, -1.0, 15.0, 0.0])
    expected = np.array([1.0, 1.0, 2.0, 1.0, 0.5, -3.0, -2.0, -1.0, -3.0, 0.0])
    np.testing.assert_allclose(edge_distance_ms(t, intervals), expected, rtol=0, atol=1e-12)
    assert np.isneginf(edge_distance_ms(np.array([1.0]), [])).all()


def test_uniform_edge_distance_closed_form_and_monte_carlo():
    intervals = [(0.0, 4.0), (10.0, 12.0)]
    # closed form: (4^2/4 + 2^2/4) / 6 = 5/6
    assert uniform_edge_distance_ms(intervals) == pytest.approx(5.0 / 6.0, rel=1e-12)
    assert uniform_edge_distance_ms([(2.0, 2.0 + 8.0)]) == pytest.approx(2.0, rel=1e-12)   # L/4
    assert math.isnan(uniform_edge_distance_ms([]))
    # a second method: the metric's mean over releases drawn uniformly over the window
    rng = np.random.default_rng(0)
    lengths = np.array([4.0, 2.0])
    which = rng.choice(2, size=400_000, p=lengths / lengths.sum())
    t = np.where(which == 0, rng.uniform(0.0, 4.0, which.size), rng.uniform(10.0, 12.0, which.size))
    assert edge_distance_ms(t, intervals).mean() == pytest.approx(5.0 / 6.0, abs=0.005)


# ---------------------------------------------------------------------------- noise off
def test_zero_noise_is_the_paper_run_and_draws_only_the_papers_numbers():
    """All-zero NoiseParams == the default config bit for bit, and each learner's stream has
    given exactly N_UNIFORMS uniforms per trial (noise at 0 consumes no draws)."""
    trials = 5
    quiet = ThrowingTask(ThrowingConfig(noise=NoiseParams(0.0, 0.0, 0.0)), n_learners=2, seed=3)
    paper = ThrowingTask(ThrowingConfig(), n_learners=2, seed=3)
    for _ in range(trials):
        a, b = quiet.trial(), paper.trial()
        for name in ("release_time_s", "height_at_wall_m", "spikes", "gain_level"):
            assert torch.equal(getattr(a, name), getattr(b, name)), name
    assert torch.equal(quiet.learner.w_exc, paper.learner.w_exc)
    for b, g in enumerate(quiet.generators):
        fresh = torch.Generator().manual_seed(3 + b)
        torch.rand(trials * N_UNIFORMS, generator=fresh, dtype=torch.float64)
        assert torch.equal(g.get_state(), fresh.get_state())


# ---------------------------------------------------------------------------- the entry point
def test_quick_study_end_to_end(tmp_path):
    proc = cerebtorch("study", "noise", "--quick", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    study = json.loads((tmp_path / "noise_study.json").read_text())
    for name in ("noise_summary.png", "noise_edge_distance.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    kinds = {(r["kind"], r["level"]) for r in study["results"]}
    assert kinds == {("sensory", 0.0), ("sensory", 0.05), ("motor", 0.0), ("motor", 5.0),
                     ("jitter", 0.0), ("jitter", 2.0)}
    for r in study["results"]:
        assert len(r["learners"]) == study["learners"] == 2
        for m in r["learners"]:
            for key in ("hit_rate", "release_time_sd_ms", "release_theta_sd_deg", "release_theta_dot_sd_deg_s",
                        "edge_distance_ms", "final_alpha_per_s", "final_window_ms", "inside_window"):
                assert m[key] is not None and math.isfinite(m[key]), (r["kind"], r["level"], key)
            assert 0.0 <= m["hit_rate"] <= 1.0
            assert m["final_window_ms"] > 0
    zero = [r for r in study["results"] if r["level"] == 0.0]
    assert all(r["learners"] == zero[0]["learners"] for r in zero)       # one shared noise-free run
    assert study["windows_ms"]["0"]                                      # the initial gain's window
    # two runs merged (here the same one twice): results concatenated, their zero levels agree
    assert main(["--combine", str(tmp_path), str(tmp_path), "--out", str(tmp_path / "both")]) == 0
    both = json.loads((tmp_path / "both" / "noise_study.json").read_text())
    assert len(both["results"]) == 2 * len(study["results"]) and both["zero_levels_identical"]
    assert both["cpu_s"] == pytest.approx(2 * study["cpu_s"])
    assert str(tmp_path) not in json.dumps(both)                         # no machine paths recorded


@pytest.mark.parametrize("argv, message", [
    (["--kinds", "thermal"], "--kinds"),
    (["--sensory-levels", "0,-1"], "--sensory-levels"),
    (["--jitter-levels", "a"], "--jitter-levels"),
    (["--trials", "1"], "--trials"),
    (["--last", "500", "--trials", "100"], "--last"),
])
def test_bad_study_options_are_named(argv, message, tmp_path, capsys):
    assert main(argv + ["--out", str(tmp_path / "x")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()                                 # nothing half-written
