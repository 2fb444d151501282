"""The paper's swing: time grid, exact derivatives, and integrating its torque reproduces it."""

import math

import pytest
import torch

from cerebtorch.physics import SWING_END_S, SWING_START_S, SerialArm, paper_torque, paper_trajectory, swing_times


def test_swing_times_grid():
    t = swing_times(1e-3)
    assert t.shape == (500,) and t.dtype == torch.float64
    assert t[0] == SWING_START_S and abs(t[-1].item() - (SWING_END_S - 1e-3)) < 1e-15
    assert swing_times(0.05).shape == (10,)
    for bad in (0.0, -1e-3, 0.06, float("nan")):
        with pytest.raises(ValueError, match="dt_s"):
            swing_times(bad)


def test_trajectory_values_and_broadcasting():
    t = swing_times(1e-3)
    alpha = torch.tensor([[30.0], [18.0]], dtype=torch.float64)
    theta, theta_dot, theta_ddot = paper_trajectory(t, alpha)
    assert theta.shape == theta_dot.shape == theta_ddot.shape == (2, 500)
    # paper, degrees: θ = 90 + 90 tanh(α t)
    torch.testing.assert_close(torch.rad2deg(theta), 90 + 90 * torch.tanh(alpha * t))
    th0, thd0, thdd0 = paper_trajectory(0.0, 30.0)
    assert th0.item() == pytest.approx(math.pi / 2) and thd0.item() == pytest.approx(math.pi / 2 * 30)
    assert thdd0.item() == 0.0


def test_trajectory_derivatives_match_autograd():
    t = swing_times(1e-3)
    f = lambda t: paper_trajectory(t, 30.0)
    ones = torch.ones_like(t)
    (theta, theta_dot, _), (d_theta, d_theta_dot, _) = torch.func.jvp(f, (t,), (ones,))
    torch.testing.assert_close(d_theta, theta_dot, rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(d_theta_dot, paper_trajectory(t, 30.0)[2], rtol=1e-12, atol=1e-9)


ALPHAS = torch.tensor([[30.0], [30 * 0.95**10]], dtype=torch.float64)  # (B=2, 1): paper's first and last gain


def _exact_swing(dt_s):
    t_all = torch.cat((swing_times(dt_s), torch.tensor([SWING_END_S], dtype=torch.float64)))  # (T+1,)
    theta, theta_dot, _ = paper_trajectory(t_all, ALPHAS)  # (B, T+1)
    return theta, theta_dot


def test_integrating_paper_torque_reproduces_trajectory():
    """RK4 at the default 1 ms with τ(t) evaluated inside the integrator: error ≤ 1e-4 rad."""
    arm, dt = SerialArm(), 1e-3
    theta, theta_dot = _exact_swing(dt)

    def torque(t_s, q, qd):  # (B, 1): the paper's τ as a function of time
        th, _, thdd = paper_trajectory(t_s, ALPHAS)
        return paper_torque(th, thdd)

    q, _ = arm.rollout(theta[:, :1], theta_dot[:, :1], torque, dt, t0_s=SWING_START_S, n_steps=500)
    assert q.shape == (2, 501, 1)
    assert (q[..., 0] - theta).abs().max() <= 1e-4


def test_piecewise_constant_torque_sampled_at_step_midpoints():
    """A held torque (B, T, 1) on the 1 ms grid, sampled at step midpoints, also stays ≤ 1e-4 rad."""
    arm, dt = SerialArm(), 1e-3
    theta, theta_dot = _exact_swing(dt)
    th_mid, _, thdd_mid = paper_trajectory(swing_times(dt) + dt / 2, ALPHAS)  # (B, T)
    q, _ = arm.rollout(theta[:, :1], theta_dot[:, :1], paper_torque(th_mid, thdd_mid)[..., None], dt)
    assert q.shape == (2, 501, 1)
    assert (q[..., 0] - theta).abs().max() <= 1e-4
