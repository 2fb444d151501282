"""One window function over every swing: it gives the numbers of the old per-arm wrappers, and
those of the unchanged root-finding on release states written out here by hand."""

from __future__ import annotations

import math

import pytest
import torch

from cerebtorch.physics.arm import ArmParams, LinkParams, SerialArm
from cerebtorch.physics.ballistics import flight_to_wall
from cerebtorch.physics.swings import SWING_END_S, SWING_START_S, PaperSwing, TwoLinkSwing
from cerebtorch.physics.target import TargetParams
from cerebtorch.physics.two_link import two_link_arm
from cerebtorch.physics.window import (
    good_window,
    max_height_at_wall,
    release_max_height,
    release_window,
    window_intervals,
    window_sweep,
)
from cerebtorch.validation import ConfigError


def _one_link_release(alpha, length_m=0.5):
    """Tip state of the paper's link written from its geometry: θ = π/2 (1 + tanh αt),
    p = (-L cos θ, L sin θ), ṗ = L θ̇ (sin θ, cos θ)."""

    def release(t):
        u = torch.tanh(alpha * t)
        theta, theta_dot = math.pi / 2 * (1 + u), math.pi / 2 * alpha * (1 - u * u)
        position = torch.stack((-length_m * torch.cos(theta), length_m * torch.sin(theta)), -1)
        velocity = length_m * theta_dot[..., None] * torch.stack((torch.sin(theta), torch.cos(theta)), -1)
        return position, velocity

    return release


def _two_link_release(alpha, swing: TwoLinkSwing, l1=0.25, l2=0.25):
    """Tip state of the two-link arm from its geometry: absolute angles φ1 = q1, φ2 = q1 + q2,
    p = -Σ L_i (cos φ_i, -sin φ_i), ṗ = Σ L_i φ̇_i (sin φ_i, cos φ_i)."""

    def release(t):
        u1 = torch.tanh(alpha * t)
        q1, q1_dot = math.pi / 2 * (1 + u1), math.pi / 2 * alpha * (1 - u1 * u1)
        g2 = swing.gain_ratio * alpha
        u2 = torch.tanh(g2 * (t - swing.lag_s))
        half = (swing.end_rad - swing.start_rad) / 2
        q2, q2_dot = swing.start_rad + half * (1 + u2), half * g2 * (1 - u2 * u2)
        phi1, phi2, phi2_dot = q1, q1 + q2, q1_dot + q2_dot
        position = torch.stack((-l1 * torch.cos(phi1) - l2 * torch.cos(phi2),
                                l1 * torch.sin(phi1) + l2 * torch.sin(phi2)), -1)
        velocity = torch.stack((l1 * q1_dot * torch.sin(phi1) + l2 * phi2_dot * torch.sin(phi2),
                                l1 * q1_dot * torch.cos(phi1) + l2 * phi2_dot * torch.cos(phi2)), -1)
        return position, velocity

    return release


def _assert_same_intervals(got, want, tol_s=1e-9):
    assert len(got) == len(want), (got, want)
    for (a0, a1), (b0, b1) in zip(got, want):
        assert abs(a0 - b0) < tol_s and abs(a1 - b1) < tol_s


@pytest.mark.parametrize("alpha", [30.0, 24.0, 30 * 0.95**10])
def test_one_link_window_equals_the_hand_written_release(alpha):
    target = TargetParams()
    expect = window_intervals(_one_link_release(alpha), target, 9.81, SWING_START_S, SWING_END_S)
    assert expect
    new = release_window(PaperSwing(), ArmParams(), alpha, target)
    _assert_same_intervals(new.intervals_s, expect)
    assert good_window(alpha, target).intervals_s == new.intervals_s
    assert new.alpha_per_s == alpha and new.target_height_m == target.height_m


@pytest.mark.parametrize("alpha, swing", [
    (30.0, TwoLinkSwing()),
    (22.0, TwoLinkSwing()),
    (26.0, TwoLinkSwing(start_rad=-1.0, end_rad=0.1, gain_ratio=1.4, lag_s=0.01)),
])
def test_two_link_window_equals_the_hand_written_release(alpha, swing):
    target = TargetParams(height_m=2.8)
    expect = window_intervals(_two_link_release(alpha, swing), target, 9.81, SWING_START_S, SWING_END_S)
    assert expect
    new = release_window(swing, two_link_arm(), alpha, target)
    _assert_same_intervals(new.intervals_s, expect)


def test_window_on_another_arm_uses_that_arm():
    long_arm = ArmParams(links=[LinkParams(0.6, 1.0)])
    expect = window_intervals(_one_link_release(26.0, 0.6), TargetParams(), 9.81, SWING_START_S, SWING_END_S)
    _assert_same_intervals(release_window(PaperSwing(), long_arm, 26.0).intervals_s, expect)


def test_window_refuses_a_swing_the_arm_cannot_follow():
    with pytest.raises(ConfigError, match="arm.links"):
        release_window(TwoLinkSwing(), ArmParams(), 30.0)
    with pytest.raises(ConfigError, match="arm.links"):
        release_window(PaperSwing(), two_link_arm(), 30.0)
    with pytest.raises(ConfigError, match="alpha_per_s"):
        release_window(PaperSwing(), ArmParams(), 0.0)
    with pytest.raises(ConfigError, match="tol_s"):
        release_window(PaperSwing(), ArmParams(), 30.0, tol_s=-1.0)


@pytest.mark.parametrize("swing, arm, release", [
    (PaperSwing(), ArmParams(), _one_link_release(20.0)),
    (TwoLinkSwing(), two_link_arm(), _two_link_release(20.0, TwoLinkSwing())),
])
def test_max_height_against_a_fine_grid(swing, arm, release):
    t = torch.linspace(SWING_START_S, SWING_END_S, 500_001, dtype=torch.float64)
    position, velocity = release(t)
    grid_best = float(flight_to_wall(position, velocity).height_at_wall_m.max())
    h = release_max_height(swing, arm, 20.0)
    assert grid_best - 1e-9 <= h <= grid_best + 1e-6
    if isinstance(swing, PaperSwing):
        assert max_height_at_wall(20.0) == h


def test_sweep_on_the_two_link_swing():
    windows = window_sweep(30.0, 0.9, 2, swing=TwoLinkSwing(), arm=two_link_arm())
    assert [w.alpha_per_s for w in windows] == [30.0, 30.0 * 0.9, 30.0 * 0.9**2]
    for w in windows:
        assert w.intervals_s == release_window(TwoLinkSwing(), two_link_arm(), w.alpha_per_s).intervals_s
