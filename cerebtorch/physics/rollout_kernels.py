r"""The compiled (numba) twins of :func:`cerebtorch.physics.rollout.rollout`'s RK4 loop, for the
package's :class:`~cerebtorch.physics.arm.SerialArm` under a held float64 torque on the CPU.

One link: the closed-form equation of motion (``_single_link_rk4_py``); any number of
links: the same RNEA and Lagrangian mass matrix as
:meth:`~cerebtorch.physics.arm.SerialArm.forward_dynamics`, solved by Cholesky
(``_serial_rk4_py``). The same RK4 stages, element by element in the same order, so the
trajectory is the reference loop's to float rounding (``tests/physics/test_compiled_serial_rollout.py``,
``tests/network/test_noisy_swings.py``). The kernels are compiled on first use: physics imports
no numba unless a motor-noise rollout asks for it.
"""

from __future__ import annotations

import math

import numpy as np
import torch


def single_link_rk4(link, gravity_m_s2: float, q0: torch.Tensor, qd0: torch.Tensor,
                         tau: torch.Tensor, dt_s: float) -> tuple[torch.Tensor, torch.Tensor]:
    r"""Classical RK4 for one link (a :class:`cerebtorch.physics.arm_params.LinkParams`) under a held
    torque, float64 on the CPU: q0, qd0 (..., 1), tau (..., T, 1) -> q, qd (..., T + 1, 1).

    The single link's equation of motion, which :meth:`cerebtorch.physics.arm.SerialArm.forward_dynamics` evaluates by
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


def serial_rk4(params, q0: torch.Tensor, qd0: torch.Tensor, tau: torch.Tensor,
                    dt_s: float) -> tuple[torch.Tensor, torch.Tensor]:
    """RK4 of an n-link :class:`cerebtorch.physics.arm_params.ArmParams` arm under a held torque, float64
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
    :func:`cerebtorch.physics.rollout.rollout` with :func:`_serial_accel`, element by element in the same order."""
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
    :func:`cerebtorch.physics.rollout.rollout` with :math:`\\ddot q = (\\tau - w \\cos(q + offset)) / I`."""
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
