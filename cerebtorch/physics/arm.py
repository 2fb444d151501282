"""A planar serial arm of revolute links, described by Denavit–Hartenberg rows.

Conventions (SPEC §1; SI units throughout: s, m, rad, kg):

* The pivot (joint 1) sits on the ground at the origin; the arm swings in the vertical plane,
  gravity :math:`g` acts along :math:`-y`.
* Angles are measured from the horizontal pointing *away* from the target (the target is on the
  :math:`+x` side). Joint :math:`i`'s absolute angle is
  :math:`\\phi_i = \\sum_{j \\le i} (q_j + \\text{offset}_j)` and positions accumulate in the same
  mirrored convention, :math:`p_i = p_{i-1} + L_i(-\\cos\\phi_i, \\sin\\phi_i)`.
  For the paper's single link the tip is at :math:`(-L\\cos\\theta, L\\sin\\theta)` and moves with
  :math:`\\dot p = L\\dot\\theta(\\sin\\theta, \\cos\\theta)`.
* One DH row per link: :math:`a = L_i`, :math:`\\alpha = 0`, :math:`d = 0`,
  :math:`\\theta = q_i + \\text{offset}_i` (planar, so the DH transform reduces to a rotation by
  :math:`\\phi` and a step :math:`L_i` along the link).

Dynamics. The mirror :math:`x \\to -x` is a reflection: it changes neither kinetic nor potential
energy, so the joint-space equations of motion are exactly those of the textbook planar arm with
angles :math:`\\phi`. :meth:`SerialArm.inverse_dynamics` therefore runs the recursive
Newton–Euler algorithm (RNEA) in that un-mirrored frame (link direction
:math:`e_i = (\\cos\\phi_i, \\sin\\phi_i)`), with gravity entered as an upward base acceleration.
The mass matrix is the Lagrangian closed form :math:`M = \\sum_i m_i J_{c_i}^T J_{c_i} +
I_i\\, j_{\\omega_i} j_{\\omega_i}^T`. Every method is batched over leading dims, works for any
float dtype and device, and is differentiable (plain torch ops, no in-place writes).

The arm's parameters (:class:`~cerebtorch.physics.arm_params.LinkParams`,
:class:`~cerebtorch.physics.arm_params.ArmParams`) are in :mod:`cerebtorch.physics.arm_params`.
Time integration (RK4 and its compiled twins) is :mod:`cerebtorch.physics.rollout`;
:meth:`SerialArm.rollout` calls it.
"""

from __future__ import annotations

import torch

from cerebtorch.physics.arm_params import ArmParams, LinkParams  # noqa: F401 - the arm's params, imported with it
from cerebtorch.physics.rollout import TorqueFn, rollout
from cerebtorch.validation import ConfigError


def _cross(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """z-component of the planar cross product, (..., 2) x (..., 2) -> (...)."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


class SerialArm:
    """Kinematics and rigid-body dynamics of a planar serial arm (no learnable parameters)."""

    def __init__(self, params: ArmParams = ArmParams()):
        self.params = params
        self.n_joints: int = len(params.links)
        self._constants: dict[tuple[torch.dtype, torch.device], dict[str, torch.Tensor]] = {}

    # ---------------------------------------------------------------- parameters as tensors
    def _const(self, like: torch.Tensor) -> dict[str, torch.Tensor]:
        """Link constants as tensors of ``like``'s dtype/device, built once per (dtype, device)."""
        key = (like.dtype, like.device)
        if key not in self._constants:
            links, n = self.params.links, self.n_joints
            as_t = lambda v: torch.tensor(v, dtype=like.dtype, device=like.device)
            lengths, coms = as_t([l.length_m for l in links]), as_t([l.com for l in links])
            inertias = as_t([l.inertia for l in links])
            idx = torch.arange(n, device=like.device)
            i, j, k = idx.view(n, 1, 1), idx.view(1, n, 1), idx.view(1, 1, n)
            zero = torch.zeros((), dtype=like.dtype, device=like.device)
            # weight of u_k in d c_i / d q_j: L_k for j <= k < i, r_i for k == i >= j
            com_weight = torch.where((j <= k) & (k < i), lengths.view(1, 1, n), zero) + torch.where(
                (k == i) & (j <= i), coms.view(n, 1, 1), zero
            )
            # joints j and k both turn link i when i >= max(j, k): sum_{i >= max(j, k)} I_i
            tail = torch.flip(torch.cumsum(torch.flip(inertias, (0,)), 0), (0,))
            self._constants[key] = {
                "lengths": lengths,
                "coms": coms,
                "masses": as_t([l.mass_kg for l in links]),
                "offsets": as_t([l.theta_offset_rad for l in links]),
                "com_weight": com_weight,
                "rotational": tail[torch.maximum(idx.view(n, 1), idx.view(1, n))],
            }
        return self._constants[key]

    def dh_table(self, dtype: torch.dtype = torch.float64, device=None) -> torch.Tensor:
        """DH rows ``(a, alpha, d, theta_offset)`` per link, shape (n, 4)."""
        rows = [[l.length_m, 0.0, 0.0, l.theta_offset_rad] for l in self.params.links]
        return torch.tensor(rows, dtype=dtype, device=device)

    def _check_q(self, q: torch.Tensor) -> None:
        if q.shape[-1] != self.n_joints:
            raise ConfigError(f"expected joint tensor (..., {self.n_joints}), got shape {tuple(q.shape)}")

    def absolute_angles(self, q: torch.Tensor) -> torch.Tensor:
        """:math:`\\phi_i = \\sum_{j\\le i}(q_j + \\text{offset}_j)`, (..., n) rad."""
        self._check_q(q)
        return torch.cumsum(q + self._const(q)["offsets"], dim=-1)

    # ---------------------------------------------------------------- kinematics
    def _trig(self, q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Link lengths (n,) and :math:`\\cos\\phi_i`, :math:`\\sin\\phi_i` (..., n) of :meth:`absolute_angles`."""
        phi = self.absolute_angles(q)
        return self._const(q)["lengths"], torch.cos(phi), torch.sin(phi)

    @staticmethod
    def _ends(lengths: torch.Tensor, cos: torch.Tensor, sin: torch.Tensor) -> torch.Tensor:
        """:meth:`_link_ends` from :meth:`_trig`."""
        return torch.cumsum(torch.stack((-lengths * cos, lengths * sin), dim=-1), dim=-2)  # (..., n, 2)

    @staticmethod
    def _jacobian(lengths: torch.Tensor, cos: torch.Tensor, sin: torch.Tensor) -> torch.Tensor:
        """:meth:`jacobian` from :meth:`_trig`: the reverse cumulative sum over links i >= j."""
        cols = torch.stack((lengths * sin, lengths * cos), dim=-2)                       # (..., 2, n)
        return torch.flip(torch.cumsum(torch.flip(cols, dims=(-1,)), dim=-1), dims=(-1,))

    def _link_ends(self, q: torch.Tensor) -> torch.Tensor:
        """World positions (x, y) in m of every joint after the pivot and of the tip: (..., n, 2)."""
        return self._ends(*self._trig(q))

    def joint_positions(self, q: torch.Tensor) -> torch.Tensor:
        """World positions (x, y) in m of the pivot, every joint and the tip: (..., n+1, 2)."""
        ends = self._link_ends(q)
        return torch.cat((torch.zeros_like(ends[..., :1, :]), ends), dim=-2)

    def forward_kinematics(self, q: torch.Tensor) -> torch.Tensor:
        """Tip position (x, y) in m, (..., 2): the last of :meth:`joint_positions`."""
        return self._link_ends(q)[..., -1, :]

    def jacobian(self, q: torch.Tensor) -> torch.Tensor:
        """Analytic :math:`\\partial p_{tip} / \\partial q_j = \\sum_{i \\ge j} L_i(\\sin\\phi_i, \\cos\\phi_i)`, (..., 2, n)."""
        return self._jacobian(*self._trig(q))

    def tip_velocity(self, q: torch.Tensor, qd: torch.Tensor) -> torch.Tensor:
        """Tip velocity :math:`J(q)\\dot q` in m/s, (..., 2)."""
        return (self.jacobian(q) @ qd.unsqueeze(-1)).squeeze(-1)

    def tip_state(self, q: torch.Tensor, qd: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(:meth:`forward_kinematics`, :meth:`tip_velocity`) of one state, both (..., 2), from one
        set of angles and their sines and cosines (the same arithmetic: the same values)."""
        trig = self._trig(q)
        return self._ends(*trig)[..., -1, :], (self._jacobian(*trig) @ qd.unsqueeze(-1)).squeeze(-1)

    def com_jacobians(self, q: torch.Tensor) -> torch.Tensor:
        """Jacobians of every link's centre of mass, (..., n_links, 2, n_joints), mirrored frame.

        :math:`\\partial c_i/\\partial q_j = \\sum_{j \\le k < i} L_k u_k + r_i u_i` for :math:`j \\le i`,
        else 0, with :math:`u_k = (\\sin\\phi_k, \\cos\\phi_k)`.
        """
        phi = self.absolute_angles(q)
        u = torch.stack((torch.sin(phi), torch.cos(phi)), dim=-1)  # (..., n, 2)
        jc = torch.einsum("ijk,...kd->...ijd", self._const(q)["com_weight"], u)
        return jc.transpose(-1, -2)  # (..., n_links, 2, n_joints)

    # ---------------------------------------------------------------- dynamics
    def mass_matrix(self, q: torch.Tensor) -> torch.Tensor:
        """Joint-space inertia :math:`M(q) = \\sum_i m_i J_{c_i}^T J_{c_i} + I_i j_{\\omega_i} j_{\\omega_i}^T`, (..., n, n)."""
        c = self._const(q)
        jc = self.com_jacobians(q)  # (..., n, 2, n)
        translational = torch.einsum("i,...idj,...idk->...jk", c["masses"], jc, jc)
        return translational + c["rotational"]

    def inverse_dynamics(self, q: torch.Tensor, qd: torch.Tensor, qdd: torch.Tensor) -> torch.Tensor:
        """Joint torques (N m) :math:`\\tau = M\\ddot q + C\\dot q + G`, gravity included, (..., n).

        Recursive Newton–Euler in the un-mirrored frame (see module docstring). Forward pass, with
        :math:`\\omega_i = \\sum_{j\\le i}\\dot q_j`, :math:`\\dot\\omega_i = \\sum_{j\\le i}\\ddot q_j`,
        :math:`e_i = (\\cos\\phi_i, \\sin\\phi_i)`, :math:`n_i = (-\\sin\\phi_i, \\cos\\phi_i)`:
        :math:`a_{c_i} = a_{i-1} + r_i(\\dot\\omega_i n_i - \\omega_i^2 e_i)`,
        :math:`a_i = a_{i-1} + L_i(\\dot\\omega_i n_i - \\omega_i^2 e_i)`, :math:`a_0 = (0, g)`.
        Backward pass: :math:`f_i = m_i a_{c_i} + f_{i+1}`,
        :math:`\\tau_i = I_i\\dot\\omega_i + r_i e_i \\times m_i a_{c_i} + L_i e_i \\times f_{i+1} + \\tau_{i+1}`.
        """
        self._check_q(q)
        q, qd, qdd = torch.broadcast_tensors(q, qd, qdd)
        phi = self.absolute_angles(q)
        omega = torch.cumsum(qd, dim=-1)
        omega_dot = torch.cumsum(qdd, dim=-1)
        e = torch.stack((torch.cos(phi), torch.sin(phi)), dim=-1)  # (..., n, 2)
        nrm = torch.stack((-torch.sin(phi), torch.cos(phi)), dim=-1)  # (..., n, 2)
        a_prev = torch.zeros_like(e[..., 0, :])
        a_prev = torch.stack((a_prev[..., 0], a_prev[..., 1] + self.params.gravity_m_s2), dim=-1)
        com_acc = []
        for i, link in enumerate(self.params.links):
            rel = omega_dot[..., i, None] * nrm[..., i, :] - omega[..., i, None] ** 2 * e[..., i, :]
            com_acc.append(a_prev + link.com * rel)
            a_prev = a_prev + link.length_m * rel
        force_next = torch.zeros_like(a_prev)
        tau_next = torch.zeros_like(a_prev[..., 0])
        taus = [None] * self.n_joints
        for i in reversed(range(self.n_joints)):
            link = self.params.links[i]
            inertial = link.mass_kg * com_acc[i]
            tau_i = (
                link.inertia * omega_dot[..., i]
                + _cross(link.com * e[..., i, :], inertial)
                + _cross(link.length_m * e[..., i, :], force_next)
                + tau_next
            )
            taus[i] = tau_i
            force_next = inertial + force_next
            tau_next = tau_i
        return torch.stack(taus, dim=-1)

    def bias_torques(self, q: torch.Tensor, qd: torch.Tensor) -> torch.Tensor:
        """:math:`C(q,\\dot q)\\dot q + G(q)` (N m), (..., n): inverse dynamics at zero acceleration."""
        return self.inverse_dynamics(q, qd, torch.zeros_like(q))

    def forward_dynamics(self, q: torch.Tensor, qd: torch.Tensor, tau: torch.Tensor) -> torch.Tensor:
        """Joint accelerations (rad/s^2) :math:`\\ddot q = M^{-1}(\\tau - C\\dot q - G)`, (..., n)."""
        q, qd, tau = torch.broadcast_tensors(q, qd, tau)
        rhs = tau - self.bias_torques(q, qd)
        if self.n_joints == 1:  # same equation, without a batched LAPACK call per step
            return rhs / self.mass_matrix(q)[..., 0]
        return torch.linalg.solve(self.mass_matrix(q), rhs.unsqueeze(-1)).squeeze(-1)

    def energy(self, q: torch.Tensor, qd: torch.Tensor) -> torch.Tensor:
        """Total mechanical energy (J) :math:`\\tfrac12\\dot q^T M\\dot q + \\sum_i m_i g\\,y_{c_i}`, (...)."""
        kinetic = 0.5 * (qd.unsqueeze(-2) @ self.mass_matrix(q) @ qd.unsqueeze(-1)).squeeze(-1).squeeze(-1)
        joints = self.joint_positions(q)  # (..., n+1, 2)
        phi = self.absolute_angles(q)
        c = self._const(q)
        y_com = joints[..., :-1, 1] + c["coms"] * torch.sin(phi)
        return kinetic + self.params.gravity_m_s2 * (c["masses"] * y_com).sum(-1)

    # ---------------------------------------------------------------- integration
    def rollout(
        self,
        q0: torch.Tensor,
        qd0: torch.Tensor,
        tau: torch.Tensor | TorqueFn,
        dt_s: float,
        *,
        t0_s: float = 0.0,
        n_steps: int | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Integrate this arm forward under a torque profile: :func:`cerebtorch.physics.rollout.rollout`
        (classical RK4; ``q, qd`` of shape (..., T+1, n), the initial state first)."""
        return rollout(self, q0, qd0, tau, dt_s, t0_s=t0_s, n_steps=n_steps)
