r"""Time integration of a serial arm: classical 4th-order Runge–Kutta under a torque profile.

:func:`rollout` integrates any arm that offers ``forward_dynamics(q, qd, tau)`` (the
:class:`ArmDynamics` protocol; :class:`cerebtorch.physics.arm.SerialArm` is the one in the
package, and :meth:`SerialArm.rollout` calls this function). It is generic in the joint count,
batched over leading dims, any float dtype and device, and differentiable.

The package's :class:`cerebtorch.physics.arm.SerialArm` under a held (tensor) torque on the CPU in
float64, with no gradient to track, is integrated by a compiled twin of the same loop
(:mod:`cerebtorch.physics.rollout_kernels`): the same RK4 stages with the arm's own equations of
motion evaluated per learner in scalar code, the same trajectory to float rounding, and a motor-
noise trial's swing in a fraction of a millisecond instead of 500 steps of batched torch ops.
:func:`rollout` chooses between them; the reference loop here needs no numba.

This module imports no other part of the package but :mod:`cerebtorch.validation` and its twin,
so that ``physics/arm.py`` can import it at module level without a cycle.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Protocol

import torch

from cerebtorch.physics import rollout_kernels
from cerebtorch.validation import ConfigError

TorqueFn = Callable[[torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor]
"""a torque profile ``tau(t_s, q, qd) -> (..., n)`` (N m), evaluated at every RK4 stage"""


class ArmDynamics(Protocol):
    """What :func:`rollout` needs of an arm (:class:`cerebtorch.physics.arm.SerialArm` has it)."""

    n_joints: int
    """joint count n"""
    params: Any
    """the arm's :class:`cerebtorch.physics.arm_params.ArmParams` (``links``, ``gravity_m_s2``); read only by
    the compiled single-link path"""

    def forward_dynamics(self, q: torch.Tensor, qd: torch.Tensor, tau: torch.Tensor) -> torch.Tensor:
        """Joint accelerations (rad/s^2), (..., n), from q (rad), qd (rad/s), tau (N m), each (..., n)."""
        ...


def rollout(
    arm: ArmDynamics,
    q0: torch.Tensor,
    qd0: torch.Tensor,
    tau: torch.Tensor | TorqueFn,
    dt_s: float,
    *,
    t0_s: float = 0.0,
    n_steps: int | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Integrate ``arm`` forward from ``q0, qd0`` (..., n) under a torque profile.

    ``tau`` is either a tensor (..., T, n), held constant over each step
    :math:`[t_0 + k\\,dt, t_0 + (k+1)dt)`, or a callable ``tau(t_s, q, qd) -> (..., n)``
    evaluated wherever the integrator needs it (then ``n_steps`` is required and ``t0_s`` sets
    the clock). The integrator is classical 4th-order Runge–Kutta.
    Returns ``q, qd`` of shape (..., T+1, n), the initial state first.

    Accuracy note (paper swing, α = 30 1/s, dt = 1 ms, RK4): a callable torque reproduces
    θ(t) to ~1e-8 rad; a held torque sampled at step *midpoints* to ~5e-5 rad (2nd order);
    one sampled at step starts only to ~2e-2 rad (1st order), so sample at midpoints.
    """
    if not (math.isfinite(dt_s) and dt_s > 0):
        raise ConfigError(f"dt_s must be finite and > 0, got {dt_s!r}")
    if callable(tau):
        if n_steps is None or n_steps < 0:
            raise ConfigError("a callable tau needs n_steps >= 0")
        steps = n_steps
    else:
        steps = tau.shape[-2]

    def accel(t_s: float, q: torch.Tensor, qd: torch.Tensor, tau_k: torch.Tensor | None) -> torch.Tensor:
        if tau_k is None:  # callable profile: evaluate the torque at the stage time
            tau_k = tau(torch.as_tensor(t_s, dtype=q.dtype, device=q.device), q, qd)
        return arm.forward_dynamics(q, qd, tau_k)

    if _compiled_rollout_applies(arm, q0, qd0, tau):
        if arm.n_joints == 1:
            return rollout_kernels.single_link_rk4(arm.params.links[0], arm.params.gravity_m_s2, q0, qd0, tau, dt_s)
        return rollout_kernels.serial_rk4(arm.params, q0, qd0, tau, dt_s)
    q, qd = torch.broadcast_tensors(q0, qd0)
    qs, qds = [q], [qd]
    for k in range(steps):
        t = t0_s + k * dt_s
        tau_k = None if callable(tau) else tau[..., k, :]
        k1q, k1v = qd, accel(t, q, qd, tau_k)
        k2q, k2v = qd + 0.5 * dt_s * k1v, accel(t + 0.5 * dt_s, q + 0.5 * dt_s * k1q, qd + 0.5 * dt_s * k1v, tau_k)
        k3q, k3v = qd + 0.5 * dt_s * k2v, accel(t + 0.5 * dt_s, q + 0.5 * dt_s * k2q, qd + 0.5 * dt_s * k2v, tau_k)
        k4q, k4v = qd + dt_s * k3v, accel(t + dt_s, q + dt_s * k3q, qd + dt_s * k3v, tau_k)
        q = q + dt_s / 6.0 * (k1q + 2 * k2q + 2 * k3q + k4q)
        qd = qd + dt_s / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
        qs.append(q)
        qds.append(qd)
    return torch.stack(qs, dim=-2), torch.stack(qds, dim=-2)


def _compiled_rollout_applies(arm: ArmDynamics, q0, qd0, tau) -> bool:
    """Whether :func:`rollout` may use its compiled twin (:mod:`cerebtorch.physics.rollout_kernels`)."""
    if callable(tau) or not _is_serial_arm(arm):
        return False
    tensors = (q0, qd0, tau)
    if any(t.device.type != "cpu" or t.dtype != torch.float64 for t in tensors):
        return False
    return not (torch.is_grad_enabled() and any(t.requires_grad for t in tensors))


def _is_serial_arm(arm) -> bool:
    """True for the package's own :class:`cerebtorch.physics.arm.SerialArm` (named, not imported:
    arm.py imports this module), whose equations of motion the compiled twins integrate; any other
    :class:`ArmDynamics` runs the reference loop."""
    kind = type(arm)
    return kind.__name__ == "SerialArm" and kind.__module__ == "cerebtorch.physics.arm"
