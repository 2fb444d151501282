"""The throwing task with a two-link arm: reduces to the paper's arm with the elbow locked, its
throws agree with the exact window, and the model learns its release timing."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import torch
import yaml

from cerebtorch.physics.arm import ArmParams, LinkParams
from cerebtorch.physics.target import Outcome
from cerebtorch.physics.swings import TwoLinkSwing
from cerebtorch.physics.two_link import two_link_arm
from cerebtorch.physics.window import release_state
from cerebtorch.task.throwing import NoiseParams, ThrowingConfig, ThrowingTask, release_window
from cerebtorch.task.config_io import config_from_dict
from cerebtorch.validation import ConfigError

pytestmark = pytest.mark.usefixtures("one_thread")
ROOT = Path(__file__).resolve().parents[2]
LOCKED = TwoLinkSwing(start_rad=0.0, end_rad=0.0)


def two_link_config() -> ThrowingConfig:
    return config_from_dict(yaml.safe_load((ROOT / "configs" / "two_link.yaml").read_text())["model"]["config"])


def test_a_locked_elbow_is_the_paper_rod():
    """Two 0.25 m, 0.5 kg uniform rods held straight are the paper's 0.5 m, 1 kg rod: the shoulder's
    angle, speed, acceleration and torque are the paper's closed forms, the elbow's are zero."""
    one = ThrowingTask(ThrowingConfig(), n_learners=1)
    two = ThrowingTask(ThrowingConfig(arm=two_link_arm(), swing=LOCKED), n_learners=1)
    t = torch.linspace(-0.25, 0.25, 101, dtype=torch.float64)
    k1, k2 = one.kinematics(t, 30.0), two.kinematics(t, 30.0)
    torch.testing.assert_close(k2[:, :4], k1, rtol=1e-9, atol=1e-9)
    torch.testing.assert_close(k2[:, 4:7], torch.zeros(101, 3, dtype=torch.float64))


def test_a_locked_elbow_throws_as_the_paper_arm():
    """Same release times -> the same ball at the wall as the paper's single link."""
    two = ThrowingTask(ThrowingConfig(arm=two_link_arm(), swing=LOCKED), n_learners=5)
    release = torch.linspace(-0.03, 0.0, 5, dtype=torch.float64)
    state = two.swings.state_at(two.swing_batch(), release)
    flight = two.throw(state)
    position, velocity, *_ = release_state(release, 30.0)
    from cerebtorch.physics.ballistics import flight_to_wall

    expected = flight_to_wall(position, velocity, 5.0, 9.81)
    torch.testing.assert_close(flight.height_at_wall_m, expected.height_at_wall_m, rtol=1e-9, atol=1e-9)


def test_releases_inside_the_exact_window_hit_and_just_outside_miss():
    cfg = two_link_config()
    task = ThrowingTask(cfg, n_learners=1)
    window = release_window(cfg, 30.0)
    t0, t1 = max(window.intervals_s, key=lambda iv: iv[1] - iv[0])
    times = torch.tensor([t0 - 1e-5, 0.5 * (t0 + t1), t1 + 1e-5], dtype=torch.float64)
    task = ThrowingTask(cfg, n_learners=3)
    flight = task.throw(task.swings.state_at(task.swing_batch(), times))
    from cerebtorch.physics.target import classify

    codes = classify(flight, 3.0, 0.25).tolist()
    assert codes[1] == int(Outcome.HIT) and codes[0] != int(Outcome.HIT) and codes[2] != int(Outcome.HIT)


def test_the_mossy_fibres_carry_both_joints():
    cfg = two_link_config()
    task = ThrowingTask(cfg, n_learners=1)
    batch = task.swing_batch()
    names = task.mossy_names()
    elbow = batch.mossy[0, :, names.index("theta2")]
    assert float(elbow[0]) == pytest.approx(cfg.swing.start_rad, abs=1e-6)
    assert float(elbow[-1]) == pytest.approx(cfg.swing.end_rad, abs=1e-3)


def test_the_model_learns_the_two_link_release():
    """4 learners x 150 trials: the last 50 trials hit far above a uniform release's rate at each
    learner's final gain (the window's share of the swing)."""
    cfg = two_link_config()
    task = ThrowingTask(cfg, n_learners=4, seed=0)
    hits = torch.stack([task.trial().hit for _ in range(150)])
    rate = hits[-50:].double().mean(0)
    chance = torch.tensor([release_window(cfg, float(a)).width_s / 0.5 for a in task.alpha_per_s])
    assert bool((rate > 5 * chance).all()), (rate, chance)
    assert float(rate.mean()) > 0.5


def test_an_arm_the_swing_cannot_drive_is_refused_naming_the_fields():
    with pytest.raises(ConfigError, match="swing PaperSwing drives 1 joint.*arm.links has 3 link"):
        ThrowingConfig(arm=ArmParams(links=[LinkParams()] * 3))
    with pytest.raises(ConfigError, match="swing TwoLinkSwing drives 2 joint.*arm.links has 1 link"):
        ThrowingConfig(swing=TwoLinkSwing())


def test_motor_noise_moves_the_two_link_arm_by_forward_dynamics():
    """Without noise, RK4 forward dynamics of the inverse-dynamics torque held over each step
    follows the desired two-joint swing (to the error of holding the torque over each 1 ms step,
    measured 0.4 and 1.1 mrad); with noise on both joints the
    real motion departs from it, and the mossy fibres and the release see the real motion."""
    cfg = two_link_config()
    task = ThrowingTask(cfg, n_learners=2)
    t = task.swing_batch().t_s
    alpha = torch.full((2,), 30.0, dtype=torch.float64)
    kin, actual = task.noisy_swing(t, alpha, torch.zeros(2, t.shape[0], 2, dtype=torch.float64))
    ideal = task.kinematics(t, 30.0)
    assert float((kin[0, :, [0, 4]] - ideal[:, [0, 4]]).abs().max()) < 2e-3      # rad, both joints
    noise = torch.randn(2, t.shape[0], 2, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    kin_n, actual_n = task.noisy_swing(t, alpha, 2.0 * noise)
    assert float((actual_n[..., :2] - actual[..., :2]).abs().max()) > 1e-3
    noisy = ThrowingTask(dataclasses.replace(cfg, noise=NoiseParams(motor_sd_nm=2.0)), n_learners=2, seed=0)
    r = noisy.trial()
    assert torch.isfinite(r.height_at_wall_m).all() and torch.isfinite(r.release_theta_rad).all()


def test_elbow_variables_need_the_elbow():
    cfg = two_link_config()
    with pytest.raises(ConfigError, match="'theta2' is not produced by the task with the swing PaperSwing"):
        ThrowingConfig(encoding=cfg.encoding)


def test_a_two_link_fit_writes_its_run_and_only_the_arm_agnostic_figures(tmp_path):
    """The real entry point on configs/two_link.yaml: trials.csv has every row, the figures are the
    panels that do not assume the paper's single link (3D, 3E, 3F)."""
    import pandas as pd

    import json

    from conftest import run_cli
    from cerebtorch.training.callbacks import DEFAULT_CALLBACKS

    every3 = [{**c, "init_args": {**c["init_args"], "every_n_trials": 3}} if "every_n_trials" in c["init_args"] else c
              for c in DEFAULT_CALLBACKS]
    proc = run_cli("fit", "--config", str(ROOT / "configs" / "two_link.yaml"), "--model.n_learners", "2",
                   "--model.n_trials", "6", "--trainer.callbacks", json.dumps(every3),
                   "--run.root", str(tmp_path), "--run.figures", "true", cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    run = tmp_path / "two_link" / "version_0"
    df = pd.read_csv(run / "trials.csv")
    assert len(df) == 12 and set(df.target_height_m) == {3.0}
    assert sorted(p.name for p in (run / "figures").iterdir()) == ["fig_3d.png", "fig_3e.png", "fig_3f.png"]


@pytest.mark.parametrize("arm", ["paper", "two_link"])
def test_release_state_is_the_swings_q_and_q_dot_bit_for_bit(arm):
    """A noise-free release state (q, q̇) is the desired swing's own kinematics at the release time,
    its q and q̇ columns (the swing's torque is not needed to throw), for learners at several gains."""
    from cerebtorch.task.arm_swings import joint_state
    cfg = ThrowingConfig() if arm == "paper" else two_link_config()
    task = ThrowingTask(cfg, n_learners=6, seed=1)
    task.gain_level.copy_(torch.tensor([0, 0, 3, 7, 11, 2]))
    batch = task.swing_batch()
    release = torch.linspace(-0.2, 0.2, 6, dtype=torch.float64)
    expected = torch.stack([joint_state(task.kinematics(release[b:b + 1], float(batch.alpha_per_s[b]))[0])
                            for b in range(6)])
    state = task.swings.state_at(batch, release)
    assert state.shape == (6, 2 * cfg.n_joints) and torch.equal(state, expected)
