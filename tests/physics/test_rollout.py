"""The RK4 rollout against closed forms, through the arm protocol it asks of any arm."""

import math

import pytest
import torch

from cerebtorch.physics.arm import SerialArm
from cerebtorch.physics.rollout import rollout
from cerebtorch.validation import ConfigError


class PointMasses:
    """Two unit point masses on lines, no gravity: :math:`\\ddot q = \\tau / m` (the protocol only)."""

    n_joints = 2
    params = None

    def __init__(self, mass_kg=(1.0, 4.0)):
        self.mass_kg = torch.tensor(mass_kg, dtype=torch.float64)

    def forward_dynamics(self, q, qd, tau):
        return tau / self.mass_kg


def test_held_torque_gives_the_exact_parabola():
    arm, dt, T = PointMasses(), 0.01, 50
    q0 = torch.tensor([[0.3, -1.0]], dtype=torch.float64)
    qd0 = torch.tensor([[2.0, 0.5]], dtype=torch.float64)
    tau = torch.tensor([3.0, -8.0], dtype=torch.float64).expand(1, T, 2)
    q, qd = rollout(arm, q0, qd0, tau, dt)
    t = dt * torch.arange(T + 1, dtype=torch.float64)[:, None]                  # (T+1, 1)
    accel = torch.tensor([3.0, -2.0], dtype=torch.float64)
    assert q.shape == qd.shape == (1, T + 1, 2)
    torch.testing.assert_close(q[0], q0 + qd0 * t + 0.5 * accel * t ** 2, rtol=0, atol=1e-12)
    torch.testing.assert_close(qd[0], qd0 + accel * t, rtol=0, atol=1e-12)


def test_callable_torque_is_evaluated_at_stage_times():
    """:math:`\\tau = c\\,t` gives a cubic :math:`q = q_0 + v_0 t + c t^3 / 6m`, which RK4 integrates
    exactly only if it evaluates the torque at t, t + dt/2 and t + dt of every step."""
    arm, dt, n, t0 = PointMasses((1.0, 1.0)), 0.02, 40, 0.25
    c = torch.tensor([6.0, -3.0], dtype=torch.float64)
    q0 = torch.zeros(2, dtype=torch.float64)
    qd0 = torch.tensor([1.0, 0.0], dtype=torch.float64)
    q, qd = rollout(arm, q0, qd0, lambda t, q, qd: c * t, dt, t0_s=t0, n_steps=n)
    t = t0 + dt * torch.arange(n + 1, dtype=torch.float64)[:, None]
    s = t - t0
    expected_qd = qd0 + c * (t ** 2 - t0 ** 2) / 2
    expected_q = q0 + qd0 * s + c * (t ** 3 / 6 - t0 ** 2 * t / 2 + t0 ** 3 / 3)
    torch.testing.assert_close(qd, expected_qd, rtol=0, atol=1e-12)
    torch.testing.assert_close(q, expected_q, rtol=0, atol=1e-12)


def test_method_and_free_function_agree_on_both_paths():
    """``SerialArm.rollout`` is the free function; the compiled single-link path (float64, no
    gradient) and the torch path (gradient tracked) give the same swing to float rounding."""
    arm = SerialArm()
    gen = torch.Generator().manual_seed(0)
    q0 = torch.rand(3, 1, generator=gen, dtype=torch.float64)
    qd0 = torch.randn(3, 1, generator=gen, dtype=torch.float64)
    tau = 5 * torch.randn(3, 200, 1, generator=gen, dtype=torch.float64)
    fast = rollout(arm, q0, qd0, tau, 1e-3)
    for a, b in zip(fast, arm.rollout(q0, qd0, tau, 1e-3)):
        assert torch.equal(a, b)
    reference = rollout(arm, q0, qd0, tau.clone().requires_grad_(True), 1e-3)
    for a, b in zip(fast, reference):
        torch.testing.assert_close(a, b.detach(), rtol=0, atol=1e-12)


@pytest.mark.parametrize("dt_s", [0.0, -1e-3, math.inf, math.nan])
def test_bad_step_is_named(dt_s):
    with pytest.raises(ConfigError, match="dt_s"):
        rollout(PointMasses(), torch.zeros(2), torch.zeros(2), torch.zeros(3, 2), dt_s)


def test_callable_torque_needs_a_step_count():
    with pytest.raises(ConfigError, match="n_steps"):
        rollout(PointMasses(), torch.zeros(2), torch.zeros(2), lambda t, q, qd: q, 1e-3)
