"""The desired-swing protocol: every swing against closed forms, finite differences and the arm's
inverse dynamics; the paper's swing bit for bit against the functions the task used before."""

from __future__ import annotations

import dataclasses
import inspect
import math

import pytest
import torch

from cerebtorch.physics import swings as swings_module
from cerebtorch.physics.arm import ArmParams, LinkParams, SerialArm
from cerebtorch.physics.swings import (
    SWING_END_S,
    SWING_START_S,
    DesiredSwing,
    PaperSwing,
    TwoLinkSwing,
    paper_torque,
    paper_trajectory,
    swing_steps,
    swing_times,
)
from cerebtorch.physics.two_link import two_link_arm
from cerebtorch.validation import ConfigError

SWINGS = [cls for _, cls in inspect.getmembers(swings_module, inspect.isclass)
          if cls.__module__ == swings_module.__name__ and dataclasses.is_dataclass(cls)
          and cls is not swings_module.SwingParams]                     # the plug-in base, no swing of its own
"""every swing defined in the module: a new one is tested here without editing this file"""


def _arm_for(swing) -> ArmParams:
    """An arm of the swing's joint count, links deliberately unlike the defaults."""
    links = [LinkParams(0.3 + 0.1 * j, 0.7 + 0.2 * j) for j in range(swing.n_joints)]
    return ArmParams(links=links, gravity_m_s2=9.5)


def test_every_swing_is_found():
    assert {PaperSwing, TwoLinkSwing} <= set(SWINGS)


@pytest.mark.parametrize("cls", SWINGS)
def test_swing_follows_the_protocol(cls):
    swing = cls()
    assert isinstance(swing, DesiredSwing)
    arm = SerialArm(_arm_for(swing))
    t = swing_times(1e-3)                                                           # (T,)
    alpha = torch.tensor([[30.0], [18.0]], dtype=torch.float64)                     # (B, 1)
    q, qd, qdd = swing.joints(t, alpha)
    J = swing.n_joints
    assert q.shape == qd.shape == qdd.shape == (2, 500, J) and q.dtype == torch.float64
    kin = swing.kinematics(t, alpha, arm)
    names = swing.variables()
    assert kin.shape == (2, 500, 4 * J) and len(names) == 4 * J == len(set(names))
    assert names[:4] == ("theta", "theta_dot", "theta_ddot", "torque")
    for j in range(J):
        assert torch.equal(kin[..., 4 * j], q[..., j])
        assert torch.equal(kin[..., 4 * j + 1], qd[..., j])
        assert torch.equal(kin[..., 4 * j + 2], qdd[..., j])


@pytest.mark.parametrize("cls", SWINGS)
def test_velocity_and_acceleration_are_the_derivatives_of_the_angle(cls):
    swing, h = cls(), 1e-6
    t = torch.linspace(SWING_START_S + 0.01, SWING_END_S - 0.01, 97, dtype=torch.float64)
    for alpha in (30.0, 17.0):
        q, qd, qdd = swing.joints(t, alpha)
        q_plus, qd_plus, _ = swing.joints(t + h, alpha)
        q_minus, qd_minus, _ = swing.joints(t - h, alpha)
        # central differences: error ~ h² q''' ~ 1e-12 * alpha³ scale, far under the tolerance
        torch.testing.assert_close((q_plus - q_minus) / (2 * h), qd, rtol=1e-6, atol=1e-6)
        torch.testing.assert_close((qd_plus - qd_minus) / (2 * h), qdd, rtol=1e-6, atol=1e-4)


@pytest.mark.parametrize("cls", SWINGS)
def test_torque_drives_the_swing_on_the_arm(cls):
    """Integrating the swing's torque on a uniform-rod arm reproduces the swing (the torque is
    the inverse dynamics of the motion, whichever formula a swing uses for it)."""
    swing = cls()
    arm = SerialArm(ArmParams(links=[LinkParams(0.5 / swing.n_joints, 1.0 / swing.n_joints)] * swing.n_joints))
    t0, dt, n, alpha = SWING_START_S, 1e-3, swing_steps(1e-3), 30.0
    q0, qd0, _ = swing.joints(torch.tensor([t0], dtype=torch.float64), alpha)
    J = swing.n_joints

    def torque(t, q, qd):
        return swing.kinematics(torch.as_tensor(t, dtype=torch.float64).expand(q.shape[:-1]), alpha, arm)[..., 3::4]

    q, _ = arm.rollout(q0, qd0, torque, dt, t0_s=t0, n_steps=n)
    expect, _, _ = swing.joints(t0 + dt * torch.arange(n + 1, dtype=torch.float64), alpha)
    assert q.shape == (1, n + 1, J) and (q[0] - expect).abs().max() < 1e-4


@pytest.mark.parametrize("cls", SWINGS)
def test_check_arm_refuses_another_joint_count(cls):
    swing = cls()
    swing.check_arm(_arm_for(swing))
    other = ArmParams(links=[LinkParams()] * (swing.n_joints + 1))
    with pytest.raises(ConfigError, match="swing") as err:
        swing.check_arm(other)
    assert "arm.links" in str(err.value) and cls.__name__ in str(err.value)


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_paper_swing_kinematics_is_the_paper_formula_bit_for_bit(dtype):
    """The contract the task relies on: the columns are exactly paper_trajectory and paper_torque
    for the arm's one link and gravity."""
    link = LinkParams(0.45, 1.3, com_m=0.2, inertia_kgm2=0.05)
    arm = SerialArm(ArmParams(links=[link], gravity_m_s2=9.7))
    t = swing_times(1e-3, dtype=dtype)
    alpha = torch.tensor([[30.0], [22.5], [17.96]], dtype=dtype)
    kin = PaperSwing().kinematics(t, alpha, arm)
    theta, theta_dot, theta_ddot = paper_trajectory(t, alpha)
    torque = paper_torque(theta, theta_ddot, link, 9.7)
    assert kin.dtype == dtype
    for column, want in enumerate((theta, theta_dot, theta_ddot, torque)):
        assert torch.equal(kin[..., column], want)


def test_paper_swing_is_the_papers_profile_in_degrees():
    t = swing_times(1e-3)
    q, _, _ = PaperSwing().joints(t, 30.0)
    torch.testing.assert_close(torch.rad2deg(q[..., 0]), 90 + 90 * torch.tanh(30.0 * t), rtol=1e-13, atol=1e-12)


def test_two_link_swing_closed_form_and_inverse_dynamics():
    swing = TwoLinkSwing(start_rad=-1.0, end_rad=0.2, gain_ratio=1.5, lag_s=0.02)
    arm = SerialArm(two_link_arm())
    t = swing_times(1e-3)
    q, qd, qdd = swing.joints(t, 25.0)
    torch.testing.assert_close(q[..., 0], math.pi / 2 * (1 + torch.tanh(25.0 * t)), rtol=1e-14, atol=1e-14)
    torch.testing.assert_close(q[..., 1], -1.0 + 0.6 * (1 + torch.tanh(37.5 * (t - 0.02))), rtol=1e-14, atol=1e-14)
    kin = swing.kinematics(t, 25.0, arm)
    assert torch.equal(kin[..., 3::4], arm.inverse_dynamics(q, qd, qdd))
    assert swing.variables()[4:] == ("theta2", "theta2_dot", "theta2_ddot", "torque2")


def test_two_link_swing_is_validated():
    for field, value in (("start_rad", 4.0), ("end_rad", -4.0), ("gain_ratio", 0.0), ("lag_s", 0.3)):
        with pytest.raises(ConfigError, match=f"elbow.{field}"):
            TwoLinkSwing(**{field: value})


@pytest.mark.parametrize("dt_s, steps", [(1e-3, 500), (0.05, 10), (2e-4, 2500), (3e-4, 1667)])
def test_swing_steps(dt_s, steps):
    assert swing_steps(dt_s) == steps == swing_times(dt_s).shape[0]
    assert abs(steps * dt_s - (SWING_END_S - SWING_START_S)) <= dt_s / 2


@pytest.mark.parametrize("bad", [0.0, -1e-3, 0.06, float("nan"), float("inf")])
def test_swing_steps_refuses_bad_steps(bad):
    with pytest.raises(ConfigError, match="dt_s"):
        swing_steps(bad)
