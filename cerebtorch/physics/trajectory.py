"""The paper's desired swing and the torque that drives it.

Paper (degrees): :math:`\\theta = 90 + 90\\tanh(\\alpha t)`, :math:`t \\in [-250, 250]` ms. In SI:

.. math::
    \\theta(t) = \\tfrac{\\pi}{2} + \\tfrac{\\pi}{2}\\tanh(\\alpha t), \\quad
    \\dot\\theta = \\tfrac{\\pi}{2}\\alpha\\,\\mathrm{sech}^2(\\alpha t), \\quad
    \\ddot\\theta = -\\pi\\alpha^2\\,\\mathrm{sech}^2(\\alpha t)\\tanh(\\alpha t),

with :math:`\\alpha` (1/s) the *torque gain*. The torque is
:math:`\\tau = m L^2\\ddot\\theta/3 + m g L\\cos\\theta/2`, the inverse dynamics of a uniform rod
of mass m and length L about its end (inertia :math:`mL^2/3`, centre of mass at :math:`L/2`).
Angles follow the arm's convention (see :mod:`cerebtorch.physics.arm`): from the horizontal
pointing away from the target, so the swing goes from behind the pivot (0) over the top
(:math:`\\pi/2` at t = 0) to in front of it (:math:`\\pi`).
"""

from __future__ import annotations

import math

import torch

from cerebtorch.physics.arm import LinkParams

SWING_START_S = -0.25
"""start of the swing (s)"""
SWING_END_S = 0.25
"""end of the swing (s)"""


def swing_times(dt_s: float, dtype: torch.dtype = torch.float64, device=None) -> torch.Tensor:
    """Step start times :math:`t_k = -0.25 + k\\,dt`, k = 0..T-1, T = round(0.5 / dt): shape (T,), s.

    The T steps of length dt cover the swing exactly; the state after the last step is at +0.25 s.
    """
    if not (isinstance(dt_s, (int, float)) and math.isfinite(dt_s) and 0 < dt_s <= 0.05):
        raise ValueError(f"dt_s must be in (0, 0.05] s, got {dt_s!r}")
    n_steps = round((SWING_END_S - SWING_START_S) / dt_s)
    k = torch.arange(n_steps, dtype=dtype, device=device)
    return SWING_START_S + k * dt_s


def paper_trajectory(
    t_s: torch.Tensor | float, alpha_per_s: torch.Tensor | float
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Angle (rad), angular velocity (rad/s) and acceleration (rad/s^2) of the desired swing.

    ``t_s`` and ``alpha_per_s`` broadcast (e.g. t (T,), alpha (B, 1) -> (B, T)). Floats become
    float64 tensors. Exact derivatives; ``sech^2`` is computed as ``1 - tanh^2``.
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
