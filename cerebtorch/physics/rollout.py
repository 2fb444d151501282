r"""Time integration of a serial arm: classical 4th-order Runge–Kutta under a torque profile.

:func:`rollout` integrates any arm that offers ``forward_dynamics(q, qd, tau)`` (the
:class:`ArmDynamics` protocol; :class:`cerebtorch.physics.arm.SerialArm` is the one in the
package, and :meth:`SerialArm.rollout` calls this function). It is generic in the joint count,
batched over leading dims, any float dtype and device, and differentiable.

The package's :class:`cerebtorch.physics.arm.SerialArm` under a held (tensor) torque on the CPU in
float64, with no gradient to track, is integrated by a compiled twin of the same loop (numba,
compiled on first use): the same RK4 stages with the arm's own equations of motion evaluated per
learner in scalar code, the same trajectory to float rounding, ~1000x faster than 500 steps of
batched torch ops (the cost of every motor-noise trial). One link: the closed form
(:func:`_single_link_rk4_py`); any number of links: the same RNEA and mass matrix as
:meth:`SerialArm.forward_dynamics`, solved by Cholesky (:func:`_serial_rk4_py`). The reference
loop never imports its accelerator; :func:`rollout` chooses between them.

This module imports no other part of the package but :mod:`cerebtorch.validation`, so that
``physics/arm.py`` can import it at module level without a cycle.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Protocol

import numpy as np
import torch

from cerebtorch.validation import ConfigError

TorqueFn = Callable[[torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor]
"""a torque profile ``tau(t_s, q, qd) -> (..., n)`` (N m), evaluated at every RK4 stage"""


class ArmDynamics(Protocol):
    """What :func:`rollout` needs of an arm (:class:`cerebtorch.physics.arm.SerialArm` has it)."""

    n_joints: int
    """joint count n"""
    params: Any
    """the arm's :class:`cerebtorch.physics.arm.ArmParams` (``links``, ``gravity_m_s2``); read only by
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
            return _single_link_rk4_cpu(arm.params.links[0], arm.params.gravity_m_s2, q0, qd0, tau, dt_s)
        return _serial_rk4_cpu(arm.params, q0, qd0, tau, dt_s)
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
    """Whether :func:`rollout` may use :func:`_single_link_rk4_cpu`."""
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


def _single_link_rk4_cpu(link, gravity_m_s2: float, q0: torch.Tensor, qd0: torch.Tensor,
                         tau: torch.Tensor, dt_s: float) -> tuple[torch.Tensor, torch.Tensor]:
    r"""Classical RK4 for one link (a :class:`cerebtorch.physics.arm.LinkParams`) under a held
    torque, float64 on the CPU: q0, qd0 (..., 1), tau (..., T, 1) -> q, qd (..., T + 1, 1).

    The single link's equation of motion, which :meth:`SerialArm.forward_dynamics` evaluates by
    the RNEA and the mass matrix, in closed form:
    :math:`\ddot q = (\tau - m g r \cos(q + \text{offset})) / (m r^2 + I)`.
    """
    lead = torch.broadcast_shapes(q0.shape[:-1], qd0.shape[:-1], tau.shape[:-2])
    T = tau.shape[-2]
    q_start = torch.broadcast_to(q0, lead + (1,)).reshape(-1).to(torch.float64).contiguous()
    qd_start = torch.broadcast_to(qd0, lead + (1,)).reshape(-1).to(torch.float64).contiguous()
    torque = torch.broadcast_to(tau, lead + (T, 1)).reshape(-1, T).to(torch.float64).contiguous()
    q = torch.empty(q_start.shape[0], T + 1, dtype=torch.float64)
    qd = torch.empty_like(q)
    weight = link.mass_kg * gravity_m_s2 * link.com
    inertia = link.mass_kg * link.com ** 2 + link.inertia
    _rk4_kernel()(q_start.numpy(), qd_start.numpy(), torque.numpy(), float(dt_s), float(weight),
                    float(inertia), float(link.theta_offset_rad), q.numpy(), qd.numpy())
    shape = lead + (T + 1, 1)
    return q.reshape(shape), qd.reshape(shape)


_KERNELS: dict = {}


def _compiled(kernel):
    """``kernel`` compiled by numba on first use (physics imports no numba unless a motor-noise
    rollout asks for it)."""
    if kernel not in _KERNELS:
        import numba

        _KERNELS[kernel] = numba.njit(cache=True, fastmath=False)(kernel)
    return _KERNELS[kernel]


def _rk4_kernel():
    return _compiled(_single_link_rk4_py)


def _serial_rk4_cpu(params, q0: torch.Tensor, qd0: torch.Tensor, tau: torch.Tensor,
                    dt_s: float) -> tuple[torch.Tensor, torch.Tensor]:
    """RK4 of an n-link :class:`cerebtorch.physics.arm.ArmParams` arm under a held torque, float64
    on the CPU: q0, qd0 (..., n), tau (..., T, n) -> q, qd (..., T + 1, n)."""
    n = len(params.links)
    lead = torch.broadcast_shapes(q0.shape[:-1], qd0.shape[:-1], tau.shape[:-2])
    T = tau.shape[-2]
    q_start = torch.broadcast_to(q0, lead + (n,)).reshape(-1, n).to(torch.float64).contiguous()
    qd_start = torch.broadcast_to(qd0, lead + (n,)).reshape(-1, n).to(torch.float64).contiguous()
    torque = torch.broadcast_to(tau, lead + (T, n)).reshape(-1, T, n).to(torch.float64).contiguous()
    q = torch.empty(q_start.shape[0], T + 1, n, dtype=torch.float64)
    qd = torch.empty_like(q)
    links = params.links
    global _serial_accel_jit
    _serial_accel_jit = _compiled(_serial_accel)       # the name _serial_rk4_py calls
    as_np = lambda values: torch.tensor(values, dtype=torch.float64).numpy()
    _compiled(_serial_rk4_py)(q_start.numpy(), qd_start.numpy(), torque.numpy(), float(dt_s),
                              as_np([l.length_m for l in links]), as_np([l.com for l in links]),
                              as_np([l.mass_kg for l in links]), as_np([l.inertia for l in links]),
                              as_np([l.theta_offset_rad for l in links]), float(params.gravity_m_s2),
                              q.numpy(), qd.numpy())
    shape = lead + (T + 1, n)
    return q.reshape(shape), qd.reshape(shape)


def _serial_accel(x, v, t, lengths, coms, masses, inertias, offsets, gravity, out, work, M, L):
    r"""Joint accelerations of a planar serial arm into ``out`` (n,): :math:`M^{-1}(\tau - h)` with
    h the RNEA at zero acceleration and M the Lagrangian mass matrix, as
    :meth:`cerebtorch.physics.arm.SerialArm.forward_dynamics`. ``work`` (10, n), ``M`` and ``L``
    (n, n) are scratch space (no allocation per call)."""
    n = x.shape[0]
    phi, omega, c, s, cx, cy, rhs, y = work[0], work[1], work[2], work[3], work[4], work[5], work[6], work[7]
    acc_phi, acc_omega = 0.0, 0.0
    for i in range(n):
        acc_phi += x[i] + offsets[i]
        acc_omega += v[i]
        phi[i], omega[i] = acc_phi, acc_omega
    for i in range(n):
        c[i], s[i] = math.cos(phi[i]), math.sin(phi[i])
    # RNEA at zero acceleration (the un-mirrored frame, gravity as an upward base acceleration)
    ax, ay = 0.0, gravity
    for i in range(n):
        w2 = omega[i] * omega[i]
        cx[i], cy[i] = ax - coms[i] * w2 * c[i], ay - coms[i] * w2 * s[i]
        ax, ay = ax - lengths[i] * w2 * c[i], ay - lengths[i] * w2 * s[i]
    fx, fy, tau_next = 0.0, 0.0, 0.0
    for i in range(n - 1, -1, -1):
        mx, my = masses[i] * cx[i], masses[i] * cy[i]
        tau_i = (coms[i] * (c[i] * my - s[i] * mx) + lengths[i] * (c[i] * fy - s[i] * fx) + tau_next)
        rhs[i] = t[i] - tau_i
        fx, fy, tau_next = fx + mx, fy + my, tau_i
    # M = sum_i m_i Jc_i^T Jc_i + sum_{i >= max(j, k)} I_i, Jc_i[:, j] = sum_{j<=k<i} L_k u_k + r_i u_i
    M[:, :] = 0.0
    jc = work[8:10]                               # (2, n): Jc_i's columns j <= i
    for i in range(n):
        for j in range(i + 1):
            jx, jy = coms[i] * s[i], coms[i] * c[i]
            for k in range(j, i):
                jx += lengths[k] * s[k]
                jy += lengths[k] * c[k]
            jc[0, j], jc[1, j] = jx, jy
        for j in range(i + 1):
            for k in range(i + 1):
                M[j, k] += masses[i] * (jc[0, j] * jc[0, k] + jc[1, j] * jc[1, k]) + inertias[i]
    # Cholesky solve (M is symmetric positive definite)
    L[:, :] = 0.0
    for j in range(n):
        d = M[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        L[j, j] = math.sqrt(d)
        for i in range(j + 1, n):
            e = M[i, j]
            for k in range(j):
                e -= L[i, k] * L[j, k]
            L[i, j] = e / L[j, j]
    for i in range(n):
        e = rhs[i]
        for k in range(i):
            e -= L[i, k] * y[k]
        y[i] = e / L[i, i]
    for i in range(n - 1, -1, -1):
        e = y[i]
        for k in range(i + 1, n):
            e -= L[k, i] * out[k]
        out[i] = e / L[i, i]


_serial_accel_jit = None      # :func:`_serial_accel` compiled, set before :func:`_serial_rk4_py` compiles


def _serial_rk4_py(q0, qd0, tau, dt, lengths, coms, masses, inertias, offsets, gravity, q, qd):
    """q0, qd0 (N, n), tau (N, T, n) -> q, qd (N, T + 1, n) written in place: the stages of
    :func:`rollout` with :func:`_serial_accel`, element by element in the same order."""
    N, T, n = tau.shape
    accel = _serial_accel_jit
    x, v = np.empty(n), np.empty(n)
    xs, vs = np.empty(n), np.empty(n)
    k1v, k2v, k3v, k4v = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    k2q, k3q, k4q = np.empty(n), np.empty(n), np.empty(n)
    work, M, L = np.empty((10, n)), np.empty((n, n)), np.empty((n, n))
    for b in range(N):
        for j in range(n):
            x[j], v[j] = q0[b, j], qd0[b, j]
            q[b, 0, j], qd[b, 0, j] = x[j], v[j]
        for k in range(T):
            t = tau[b, k]
            accel(x, v, t, lengths, coms, masses, inertias, offsets, gravity, k1v, work, M, L)
            for j in range(n):                     # k1q = v
                k2q[j] = v[j] + 0.5 * dt * k1v[j]
                xs[j] = x[j] + 0.5 * dt * v[j]
            accel(xs, k2q, t, lengths, coms, masses, inertias, offsets, gravity, k2v, work, M, L)
            for j in range(n):
                k3q[j] = v[j] + 0.5 * dt * k2v[j]
                xs[j] = x[j] + 0.5 * dt * k2q[j]
            accel(xs, k3q, t, lengths, coms, masses, inertias, offsets, gravity, k3v, work, M, L)
            for j in range(n):
                k4q[j] = v[j] + dt * k3v[j]
                xs[j] = x[j] + dt * k3q[j]
            accel(xs, k4q, t, lengths, coms, masses, inertias, offsets, gravity, k4v, work, M, L)
            for j in range(n):
                x[j] = x[j] + dt / 6.0 * (v[j] + 2 * k2q[j] + 2 * k3q[j] + k4q[j])
                v[j] = v[j] + dt / 6.0 * (k1v[j] + 2 * k2v[j] + 2 * k3v[j] + k4v[j])
                q[b, k + 1, j], qd[b, k + 1, j] = x[j], v[j]


def _single_link_rk4_py(q0, qd0, tau, dt, weight, inertia, offset, q, qd):
    """q0, qd0 (N,), tau (N, T) -> q, qd (N, T + 1) written in place: the stages of
    :func:`rollout` with :math:`\\ddot q = (\\tau - w \\cos(q + offset)) / I`."""
    N, T = tau.shape
    for b in range(N):
        x, v = q0[b], qd0[b]
        q[b, 0], qd[b, 0] = x, v
        for k in range(T):
            t = tau[b, k]
            k1q, k1v = v, (t - weight * math.cos(x + offset)) / inertia
            k2q = v + 0.5 * dt * k1v
            k2v = (t - weight * math.cos(x + 0.5 * dt * k1q + offset)) / inertia
            k3q = v + 0.5 * dt * k2v
            k3v = (t - weight * math.cos(x + 0.5 * dt * k2q + offset)) / inertia
            k4q = v + dt * k3v
            k4v = (t - weight * math.cos(x + dt * k3q + offset)) / inertia
            x = x + dt / 6.0 * (k1q + 2 * k2q + 2 * k3q + k4q)
            v = v + dt / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
            q[b, k + 1], qd[b, k + 1] = x, v
