"""The compiled RK4 of an n-link arm against the generic torch loop, and against physics."""

from __future__ import annotations

import pytest
import torch

from cerebtorch.physics import rollout as rollout_module
from cerebtorch.physics.arm import ArmParams, LinkParams, SerialArm

ARMS = {
    "two links": ArmParams(links=(LinkParams(length_m=0.25, mass_kg=0.5), LinkParams(length_m=0.25, mass_kg=0.5))),
    "three uneven links": ArmParams(links=(
        LinkParams(length_m=0.4, mass_kg=1.5, com_m=0.1, inertia_kgm2=0.02, theta_offset_rad=0.2),
        LinkParams(length_m=0.3, mass_kg=0.7, theta_offset_rad=-0.4),
        LinkParams(length_m=0.2, mass_kg=0.3, com_m=0.15, inertia_kgm2=0.001))),
}


@pytest.mark.parametrize("name", list(ARMS))
def test_compiled_serial_rollout_equals_the_generic_rk4(name):
    """Generic RK4 (RNEA + torch.linalg.solve, the path a tracked gradient takes) vs the compiled one."""
    arm = SerialArm(ARMS[name])
    n = arm.n_joints
    g = torch.Generator().manual_seed(1)
    tau = 5 * torch.randn(3, 300, n, generator=g, dtype=torch.float64)
    q0 = torch.rand(3, n, generator=g, dtype=torch.float64)
    qd0 = torch.randn(3, n, generator=g, dtype=torch.float64)
    q, qd = arm.rollout(q0, qd0, tau, 1e-3)
    with torch.enable_grad():
        q_ref, qd_ref = arm.rollout(q0, qd0, tau.clone().requires_grad_(True), 1e-3)
    assert q_ref.requires_grad and not q.requires_grad                     # the two paths did run
    assert q.shape == (3, 301, n) and float((q[:, -1] - q[:, 0]).abs().max()) > 0.1   # it moved
    torch.testing.assert_close(q, q_ref.detach(), rtol=0, atol=1e-10)
    torch.testing.assert_close(qd, qd_ref.detach(), rtol=0, atol=1e-9)


def test_compiled_serial_rollout_conserves_energy_without_torque():
    """No torque, no friction: the double pendulum's energy stays constant (RK4 at 0.1 ms)."""
    arm = SerialArm(ARMS["two links"])
    q0 = torch.tensor([[0.3, 0.9]], dtype=torch.float64)
    qd0 = torch.tensor([[2.0, -1.0]], dtype=torch.float64)
    q, qd = arm.rollout(q0, qd0, torch.zeros(1, 5_000, 2, dtype=torch.float64), 1e-4)
    e = arm.energy(q[0], qd[0])
    assert float((q[0, :, 1] - q[0, 0, 1]).abs().max()) > 0.5                 # the elbow did swing
    assert float((e - e[0]).abs().max()) < 1e-8 * float(e[0].abs())


def test_another_arm_class_runs_the_reference_loop():
    """Only SerialArm's equations are compiled: an arm with other dynamics is integrated by them."""

    class Damped(SerialArm):
        def forward_dynamics(self, q, qd, tau):
            return super().forward_dynamics(q, qd, tau) - 5.0 * qd

    plain, damped = SerialArm(ARMS["two links"]), Damped(ARMS["two links"])
    assert rollout_module._is_serial_arm(plain) and not rollout_module._is_serial_arm(damped)
    q0 = torch.zeros(1, 2, dtype=torch.float64)
    qd0 = torch.ones(1, 2, dtype=torch.float64)
    tau = torch.zeros(1, 100, 2, dtype=torch.float64)
    assert not torch.allclose(plain.rollout(q0, qd0, tau, 1e-3)[1], damped.rollout(q0, qd0, tau, 1e-3)[1])
