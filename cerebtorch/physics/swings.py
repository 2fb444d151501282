r"""Desired swings: what each joint should do during the throw, and the torque that drives it.

The task, the release window, the figures and the comparators ask a :class:`DesiredSwing` for the
joints' motion instead of switching on the number of joints. Two swings:

* :class:`PaperSwing`, the paper's single link (degrees in the paper):
  :math:`\theta = 90 + 90\tanh(\alpha t)`, :math:`t \in [-250, 250]` ms. In SI,

  .. math::
      \theta(t) = \tfrac{\pi}{2} + \tfrac{\pi}{2}\tanh(\alpha t), \quad
      \dot\theta = \tfrac{\pi}{2}\alpha\,\mathrm{sech}^2(\alpha t), \quad
      \ddot\theta = -\pi\alpha^2\,\mathrm{sech}^2(\alpha t)\tanh(\alpha t),

  with :math:`\alpha` (1/s) the *torque gain*, and the paper's torque
  :math:`\tau = m L^2\ddot\theta/3 + m g L\cos\theta/2`, the inverse dynamics of a uniform rod of
  mass m and length L about its end (inertia :math:`mL^2/3`, centre of mass at :math:`L/2`).
* :class:`TwoLinkSwing`, shoulder and elbow (a documented choice; the paper has none for two
  links): the shoulder follows the paper's profile, the elbow starts flexed and extends,

  .. math::
      q_1(t) = \tfrac{\pi}{2}\big(1 + \tanh(\alpha t)\big), \qquad
      q_2(t) = q_2^{0} + \tfrac{q_2^{1} - q_2^{0}}{2}\big(1 + \tanh(\alpha_2 (t - t_2))\big),

  :math:`\alpha_2` = ``gain_ratio`` α, with exact derivatives; the torques are the arm's inverse
  dynamics along it.

Angles follow the arm's convention (:mod:`cerebtorch.physics.arm`): from the horizontal pointing
away from the target, so the shoulder goes from behind the pivot (0) over the top (:math:`\pi/2`
at t = 0) to in front of it (:math:`\pi`). The swing lasts from :data:`SWING_START_S` to
:data:`SWING_END_S`, here and nowhere else.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Protocol, runtime_checkable

import torch

from cerebtorch.physics.arm import ArmParams, LinkParams, SerialArm
from cerebtorch.plugins import plugin_base
from cerebtorch.validation import ConfigError, check_range

SWING_START_S = -0.25
"""start of the swing (s)"""
SWING_END_S = 0.25
"""end of the swing (s)"""


def swing_steps(dt_s: float) -> int:
    """Number T of steps of length ``dt_s`` (s) that cover the swing: round((end - start) / dt)."""
    if not (isinstance(dt_s, (int, float)) and math.isfinite(dt_s) and 0 < dt_s <= 0.05):
        raise ConfigError(f"dt_s must be in (0, 0.05] s, got {dt_s!r}")
    return round((SWING_END_S - SWING_START_S) / dt_s)


def swing_times(dt_s: float, dtype: torch.dtype = torch.float64, device=None) -> torch.Tensor:
    """Step start times :math:`t_k = -0.25 + k\\,dt`, k = 0..T-1, T = :func:`swing_steps`: (T,), s.

    The T steps of length dt cover the swing exactly; the state after the last step is at +0.25 s.
    """
    k = torch.arange(swing_steps(dt_s), dtype=dtype, device=device)
    return SWING_START_S + k * dt_s


@runtime_checkable
class DesiredSwing(Protocol):
    """A desired motion of every joint as a function of swing time and torque gain.

    ``t_s`` and ``alpha_per_s`` broadcast (e.g. t (T,), alpha (B, 1) -> (B, T)); J = ``n_joints``.
    """

    n_joints: int
    """number of joints the swing drives (the arm must have as many links)"""

    def joints(self, t_s, alpha_per_s) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """q (rad), q̇ (rad/s), q̈ (rad/s²), each (..., J)."""

    def kinematics(self, t_s, alpha_per_s, arm: SerialArm) -> torch.Tensor:
        """(..., 4 J): per joint q, q̇, q̈ and the torque τ (N m) that drives the swing on ``arm``."""

    def variables(self) -> tuple[str, ...]:
        """Names of :meth:`kinematics`' columns, in order."""

    def check_arm(self, arm: ArmParams) -> None:
        """Raise :class:`~cerebtorch.validation.ConfigError` if the swing cannot drive ``arm``."""


_JOINT_VARIABLES = ("theta", "theta_dot", "theta_ddot", "torque")


def _variables(n_joints: int) -> tuple[str, ...]:
    """Column names: joint 1 plain, joint j > 1 with j after ``theta`` (``theta2_dot``, ``torque2``)."""
    names = _JOINT_VARIABLES
    for j in range(2, n_joints + 1):
        names += (f"theta{j}", f"theta{j}_dot", f"theta{j}_ddot", f"torque{j}")
    return names


def _check_links(swing: DesiredSwing, arm: ArmParams | SerialArm) -> None:
    links = arm.params.links if isinstance(arm, SerialArm) else arm.links
    if len(links) != swing.n_joints:
        raise ConfigError(f"swing {type(swing).__name__} drives {swing.n_joints} joint(s), but arm.links has "
                          f"{len(links)} link(s); give arm.links {swing.n_joints} link(s) or another swing")


@plugin_base
@dataclass(frozen=True)
class SwingParams:
    """Base of a configurable desired swing (a :class:`DesiredSwing`), so that a config selects
    one by ``class_path`` (:mod:`cerebtorch.plugins`); a subclass implements the protocol."""

    n_joints: ClassVar[int]

    def variables(self) -> tuple[str, ...]:
        return _variables(self.n_joints)

    def check_arm(self, arm: ArmParams) -> None:
        _check_links(self, arm)


def paper_trajectory(
    t_s: torch.Tensor | float, alpha_per_s: torch.Tensor | float
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Angle (rad), angular velocity (rad/s) and acceleration (rad/s^2) of the paper's swing.

    ``t_s`` and ``alpha_per_s`` broadcast. Floats become float64 tensors; tensors keep their
    dtype. Exact derivatives; ``sech^2`` is computed as ``1 - tanh^2``.
    """
    t_s, alpha_per_s = _as_tensors(t_s, alpha_per_s)
    tanh = torch.tanh(alpha_per_s * t_s)
    sech2 = 1.0 - tanh * tanh
    half_pi = math.pi / 2
    theta = half_pi + half_pi * tanh
    theta_dot = half_pi * alpha_per_s * sech2
    theta_ddot = -math.pi * alpha_per_s * alpha_per_s * sech2 * tanh
    return theta, theta_dot, theta_ddot


def paper_torque(
    theta: torch.Tensor,
    theta_ddot: torch.Tensor,
    link: LinkParams = LinkParams(),
    gravity_m_s2: float = 9.81,
) -> torch.Tensor:
    """The paper's torque (N m) :math:`\\tau = m L^2\\ddot\\theta/3 + m g L\\cos\\theta/2`.

    Exact only for a uniform rod driven about its end (``link`` with default com and inertia);
    it ignores ``link.com_m``/``inertia_kgm2`` on purpose, because it is the paper's formula.
    """
    m, length = link.mass_kg, link.length_m
    return m * length**2 * theta_ddot / 3.0 + m * gravity_m_s2 * length * torch.cos(theta) / 2.0


def _as_tensors(*values: torch.Tensor | float) -> list[torch.Tensor]:
    """Floats -> tensors matching the first tensor given (float64 CPU if none)."""
    ref = next((v for v in values if isinstance(v, torch.Tensor)), None)
    dtype = ref.dtype if ref is not None and ref.is_floating_point() else torch.float64
    device = ref.device if ref is not None else None
    return [v if isinstance(v, torch.Tensor) else torch.tensor(float(v), dtype=dtype, device=device) for v in values]


@dataclass(frozen=True)
class PaperSwing(SwingParams):
    """The paper's one-link swing, driven by the paper's torque formula (no parameters: the gain
    comes from the curriculum)."""

    n_joints: ClassVar[int] = 1

    def joints(self, t_s, alpha_per_s) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """θ, θ̇, θ̈ of :func:`paper_trajectory`, each (..., 1)."""
        theta, theta_dot, theta_ddot = paper_trajectory(t_s, alpha_per_s)
        return theta.unsqueeze(-1), theta_dot.unsqueeze(-1), theta_ddot.unsqueeze(-1)

    def kinematics(self, t_s, alpha_per_s, arm: SerialArm) -> torch.Tensor:
        """(..., 4): θ, θ̇, θ̈ and :func:`paper_torque` for ``arm``'s link and gravity."""
        theta, theta_dot, theta_ddot = paper_trajectory(t_s, alpha_per_s)
        torque = paper_torque(theta, theta_ddot, arm.params.links[0], arm.params.gravity_m_s2)
        return torch.stack([theta, theta_dot, theta_ddot, torque], dim=-1)



def _profile(t, start, end, gain, lag):
    """``start + (end - start)(1 + tanh(gain (t - lag))) / 2`` and its exact first two derivatives."""
    u = torch.tanh(gain * (t - lag))
    s2 = 1.0 - u * u                                                             # sech²
    half = 0.5 * (end - start)
    return start + half * (1.0 + u), half * gain * s2, -2.0 * half * gain * gain * s2 * u


@dataclass(frozen=True)
class TwoLinkSwing(SwingParams):
    """Shoulder and elbow: the shoulder follows the paper's profile at the curriculum's gain, the
    elbow extends from ``start_rad`` to ``end_rad``; torques by the arm's inverse dynamics.

    The elbow's gain is ``gain_ratio`` times the shoulder's, so lowering the torque gain slows the
    whole throw and keeps its shape (the gain heuristic of the two-link task)."""

    n_joints: ClassVar[int] = 2

    start_rad: float = -math.pi / 4
    """elbow angle at the start of the swing (flexed back 45 deg, so that its extension whips the
    tip forward); in [-pi, pi]"""
    end_rad: float = 0.0
    """elbow angle at the end (extended); in [-pi, pi]"""
    gain_ratio: float = 1.0
    """elbow gain / shoulder gain; in (0, 10]"""
    lag_s: float = 0.0
    """how much later than the shoulder the elbow extends (s); in [-0.25, 0.25]"""

    def __post_init__(self) -> None:
        check_range("elbow.start_rad", self.start_rad, -math.pi, math.pi)
        check_range("elbow.end_rad", self.end_rad, -math.pi, math.pi)
        check_range("elbow.gain_ratio", self.gain_ratio, 0.0, 10.0, lower_open=True)
        check_range("elbow.lag_s", self.lag_s, -0.25, 0.25)

    def joints(self, t_s, alpha_per_s) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """q, q̇, q̈, each (..., 2) float64; ``alpha_per_s`` is the shoulder's gain (1/s)."""
        t = torch.as_tensor(t_s, dtype=torch.float64)
        alpha = torch.as_tensor(alpha_per_s, dtype=torch.float64, device=t.device)
        q1, qd1, qdd1 = _profile(t, 0.0, math.pi, alpha, 0.0)
        q2, qd2, qdd2 = _profile(t, self.start_rad, self.end_rad, self.gain_ratio * alpha, self.lag_s)
        return torch.stack([q1, q2], -1), torch.stack([qd1, qd2], -1), torch.stack([qdd1, qdd2], -1)

    def kinematics(self, t_s, alpha_per_s, arm: SerialArm) -> torch.Tensor:
        """(..., 8): shoulder q, q̇, q̈, τ then elbow q, q̇, q̈, τ; τ = ``arm.inverse_dynamics``."""
        q, qd, qdd = self.joints(t_s, alpha_per_s)                                 # (..., 2) each
        tau = arm.inverse_dynamics(q, qd, qdd)
        return torch.stack([q[..., 0], qd[..., 0], qdd[..., 0], tau[..., 0],
                            q[..., 1], qd[..., 1], qdd[..., 1], tau[..., 1]], dim=-1)

