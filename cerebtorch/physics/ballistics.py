"""Closed-form flight of the released ball to the wall.

From the release position :math:`(x_0, y_0)` (m) and velocity :math:`(v_x, v_y)` (m/s) the ball
flies under gravity only (mass and drag neglected, as in the paper):

.. math::
    x(t) = x_0 + v_x t, \\qquad y(t) = y_0 + v_y t - \\tfrac12 g t^2 .

The ground is :math:`y = 0`; the ball lands at
:math:`t_g = (v_y + \\sqrt{v_y^2 + 2 g y_0}) / g` (the positive root; :math:`y_0` is clamped at 0,
so a release on or below the ground moving down lands at once) at
:math:`x_g = x_0 + v_x t_g`. The wall is the plane :math:`x = D`; it is reached at
:math:`t_w = (D - x_0)/v_x` when :math:`v_x > 0`, :math:`x_0 \\le D` and :math:`x_g \\ge D`
(a ball that lands before the wall has not reached it; one landing exactly at the wall foot has,
at height 0).

Finite values for every case (documented, so that no NaN or inf leaks into callers):

* ``time_to_wall_s``: :math:`t_w` if the wall is reached, else :math:`t_g` (time to the ground).
* ``height_at_wall_m``: :math:`y(t_w)` if reached, else 0.0 (the ground).
* ``parabola_height_at_wall_m``: :math:`y(t_w)` of the unclipped parabola whenever
  :math:`v_x > 0` (smooth in the release state, for gradient-trained comparators), with
  :math:`t_w` clamped to at most ``MAX_FLIGHT_S`` (and :math:`v_x` floored at ``MIN_VX_M_S``)
  so value and gradient stay finite for tiny :math:`v_x`;
  0.0 otherwise.
* ``landing_x_m``: :math:`x_g`.
* ``heading_to_wall``: :math:`v_x > 0` and :math:`x_0 \\le D` (tells SHORT from AWAY).

Every branch is computed with safe denominators and selected with ``torch.where``, so gradients
are finite everywhere (zero in the fallback branches).
"""

from __future__ import annotations

from typing import NamedTuple

import torch

MAX_FLIGHT_S = 1.0e4
"""clamp on the unclipped parabola's time to the wall (s), keeps its height finite"""
MIN_VX_M_S = 1.0e-6
"""floor on v_x (m/s) in the time to the wall; below it the clamp above is active anyway"""


class FlightToWall(NamedTuple):
    """Result of :func:`flight_to_wall`; every field has the batch shape (...)."""

    reaches_wall: torch.Tensor
    """bool: the ball crosses the wall plane before touching the ground"""
    time_to_wall_s: torch.Tensor
    """time from release to the wall (s); for throws that do not reach it, time to the ground"""
    height_at_wall_m: torch.Tensor
    """height where the ball crosses the wall (m); 0.0 (the ground) for throws that do not reach it"""
    parabola_height_at_wall_m: torch.Tensor
    """height of the unclipped parabola at the wall when v_x > 0 (m); 0.0 otherwise"""
    landing_x_m: torch.Tensor
    """x where the ball would hit the ground y = 0 (m)"""
    heading_to_wall: torch.Tensor
    """bool: v_x > 0 and released in front of the wall (x_0 <= D); a non-reaching throw that was
    heading to the wall fell short, any other one flew away"""


def flight_to_wall(
    position: torch.Tensor,
    velocity: torch.Tensor,
    wall_distance_m: float | torch.Tensor = 5.0,
    gravity_m_s2: float = 9.81,
) -> FlightToWall:
    """Closed-form flight from release state ``position``, ``velocity`` (..., 2) to the wall x = D."""
    if position.shape != velocity.shape:
        position, velocity = torch.broadcast_tensors(position, velocity)
    x0, y0 = position[..., 0], position[..., 1]
    vx, vy = velocity[..., 0], velocity[..., 1]
    g = gravity_m_s2

    # time to the ground: positive root of y0 + vy t - g t^2 / 2 = 0
    disc = vy * vy + 2.0 * g * torch.clamp(y0, min=0.0)
    has_root = disc > 0
    sqrt_disc = torch.where(has_root, torch.sqrt(torch.where(has_root, disc, 1.0)), 0.0)
    if g > 0:
        time_to_ground = torch.clamp((vy + sqrt_disc) / g, min=0.0)
    else:                                   # no gravity: a straight line, down only when thrown down
        falling = vy < 0
        time_to_ground = torch.where(falling, torch.clamp(y0, min=0.0) / torch.where(falling, -vy, 1.0),
                                     torch.full_like(vy, float("inf")))
    landing_x = x0 + vx * time_to_ground

    moving_on = vx > 0
    # floor v_x so that neither t_w nor its gradient overflows (float32 included) before the clamp
    vx_safe = torch.where(moving_on, torch.clamp(vx, min=MIN_VX_M_S), 1.0)
    t_wall = torch.clamp((wall_distance_m - x0) / vx_safe, max=MAX_FLIGHT_S)
    parabola = y0 + vy * t_wall - 0.5 * g * t_wall * t_wall
    heading = moving_on & (x0 <= wall_distance_m)
    reaches = heading & (landing_x >= wall_distance_m)

    return FlightToWall(
        reaches_wall=reaches,
        time_to_wall_s=torch.where(reaches, t_wall, time_to_ground),
        height_at_wall_m=torch.where(reaches, parabola, 0.0),
        parabola_height_at_wall_m=torch.where(moving_on, parabola, 0.0),
        landing_x_m=landing_x,
        heading_to_wall=heading,
    )
