r"""The good release window: which release times along a desired swing hit the target.

Releasing at time t on a swing (:class:`~cerebtorch.physics.swings.DesiredSwing`) of gain α, the
ball leaves with the tip's state, exact from the analytic joint motion: for the paper's link
:math:`p = (-L\cos\theta, L\sin\theta)`, :math:`\dot p = L\dot\theta(\sin\theta, \cos\theta)`;
for any arm :math:`p = \mathrm{FK}(q)`, :math:`\dot p = J(q)\dot q`. It flies to the wall
(:mod:`cerebtorch.physics.ballistics`). The window is the set

.. math::
    W(\alpha) = \{t \in [-0.25, 0.25]\,\text{s} : \text{the throw reaches the wall and }
    c - r \le h_{wall}(t) \le c + r\}.

:func:`release_window` computes it exactly for any swing (:func:`good_window` is the paper's
swing): on a fine float64 grid :func:`window_intervals` brackets every sign change of
:math:`h(t) - (c + r)`, :math:`h(t) - (c - r)` (h the unclipped parabola's height, smooth while
:math:`v_x > 0`), :math:`x_{land}(t) - D` and :math:`v_x(t)`; grid extrema close to a level are
refined too, so a pair of roots inside one grid cell (a trajectory that just grazes an edge) is
not missed. Each root is refined with Brent's method to ``tol_s``; the window is the union of the
pieces between consecutive roots whose midpoint hits. Milliseconds appear only in the command
and in :class:`GoodWindow`'s ``*_ms`` views.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from scipy.optimize import brentq, minimize_scalar

from cerebtorch.physics.arm import ArmParams, SerialArm
from cerebtorch.physics.ballistics import FlightToWall, flight_to_wall
from cerebtorch.physics.swings import SWING_END_S, SWING_START_S, DesiredSwing, PaperSwing, paper_trajectory
from cerebtorch.physics.target import Outcome, TargetParams, classify
from cerebtorch.validation import ConfigError, check_positive

GRID_STEP_S = 2.0e-5
"""spacing of the bracketing grid (s); roots are refined far below it"""


def _single_link(arm: SerialArm | None) -> SerialArm:
    """``arm`` (default: the paper's), refused unless it has the paper's one link."""
    arm = SerialArm() if arm is None else arm
    PaperSwing().check_arm(arm)
    return arm


def release_state(t_release_s, alpha_per_s, arm: SerialArm | None = None):
    """Tip position (..., 2) m, velocity (..., 2) m/s, θ (...) rad, θ̇ (...) rad/s at release."""
    arm = _single_link(arm)
    theta, theta_dot, _ = paper_trajectory(t_release_s, alpha_per_s)
    q, qd = theta.unsqueeze(-1), theta_dot.unsqueeze(-1)  # (..., 1)
    return arm.forward_kinematics(q), arm.tip_velocity(q, qd), theta, theta_dot


def throw_from_release(t_release_s, alpha_per_s, target: TargetParams = TargetParams(), arm=None) -> FlightToWall:
    """Flight to the target's wall of a ball released at ``t_release_s`` on the swing of gain α."""
    arm = _single_link(arm)
    position, velocity, _, _ = release_state(t_release_s, alpha_per_s, arm)
    return flight_to_wall(position, velocity, target.distance_m, arm.params.gravity_m_s2)


@dataclass(frozen=True)
class GoodWindow:
    """The set of good release times for one gain and target height."""

    alpha_per_s: float
    """torque gain α of the swing (1/s)"""
    target_height_m: float
    """height of the target's centre (m)"""
    intervals_s: tuple[tuple[float, float], ...]
    """disjoint, sorted release-time intervals [t0, t1] that hit (s, swing time, 0 = top)"""

    @property
    def width_s(self) -> float:
        """Total width (s)."""
        return float(sum(t1 - t0 for t0, t1 in self.intervals_s))

    @property
    def width_ms(self) -> float:
        """Total width (ms)."""
        return 1e3 * self.width_s

    @property
    def intervals_ms(self) -> tuple[tuple[float, float], ...]:
        """Intervals in ms."""
        return tuple((1e3 * t0, 1e3 * t1) for t0, t1 in self.intervals_s)

    def to_json(self) -> dict:
        """``{"alpha_per_s", "target_height_m", "window_ms", "intervals_ms"}``; ms rounded to 1 ns."""
        return {
            "alpha_per_s": self.alpha_per_s,
            "target_height_m": self.target_height_m,
            "window_ms": round(self.width_ms, 6),
            "intervals_ms": [[round(t0, 6), round(t1, 6)] for t0, t1 in self.intervals_ms],
        }


def _window_functions(release_fn, target: TargetParams, gravity_m_s2: float):
    """Vectorised level functions of release time whose zeros bound the window, (..., 4).

    ``release_fn(t) -> (position, velocity)`` (..., 2) gives the ball's state at release.
    """

    def levels(t: torch.Tensor) -> torch.Tensor:
        position, velocity = release_fn(t)
        flight = flight_to_wall(position, velocity, target.distance_m, gravity_m_s2)
        h = flight.parabola_height_at_wall_m
        return torch.stack(
            (velocity[..., 0], flight.landing_x_m - target.distance_m, h - target.top_m, h - target.bottom_m), -1
        )

    return levels


def _check_alpha(alpha_per_s: float) -> None:
    check_positive("alpha_per_s", alpha_per_s)


def tip_release_state(swing: DesiredSwing, arm: SerialArm, t_s, alpha_per_s) -> tuple[torch.Tensor, torch.Tensor]:
    """Tip position (..., 2) m and velocity (..., 2) m/s when releasing at ``t_s`` on ``swing``."""
    q, qd, _ = swing.joints(t_s, alpha_per_s)                                     # (..., J) each
    return arm.forward_kinematics(q), arm.tip_velocity(q, qd)


def release_window(swing: DesiredSwing, arm: ArmParams, alpha_per_s: float,
                   target: TargetParams = TargetParams(), *, t_start_s: float = SWING_START_S,
                   t_end_s: float = SWING_END_S, tol_s: float = 1e-10) -> GoodWindow:
    """Exact good release window on :math:`[t_{start}, t_{end}]` along ``swing`` at gain
    ``alpha_per_s`` (1/s) on the arm ``arm`` (see module docstring)."""
    swing.check_arm(arm)
    _check_alpha(alpha_per_s)
    if not (math.isfinite(t_start_s) and math.isfinite(t_end_s) and t_start_s < t_end_s):
        raise ConfigError(f"t_start_s, t_end_s must be finite with t_start_s < t_end_s, got {t_start_s!r}, {t_end_s!r}")
    check_positive("tol_s", tol_s)
    serial = SerialArm(arm)
    intervals = window_intervals(lambda t: tip_release_state(swing, serial, t, alpha_per_s), target,
                                 arm.gravity_m_s2, t_start_s, t_end_s, tol_s)
    return GoodWindow(float(alpha_per_s), float(target.height_m), intervals)


def good_window(
    alpha_per_s: float,
    target: TargetParams = TargetParams(),
    arm_params: ArmParams = ArmParams(),
    t_start_s: float = SWING_START_S,
    t_end_s: float = SWING_END_S,
    tol_s: float = 1e-10,
) -> GoodWindow:
    """:func:`release_window` of the paper's swing (:class:`~cerebtorch.physics.swings.PaperSwing`)."""
    return release_window(PaperSwing(), arm_params, alpha_per_s, target, t_start_s=t_start_s,
                          t_end_s=t_end_s, tol_s=tol_s)


def window_intervals(release_fn, target: TargetParams, gravity_m_s2: float, t_start_s: float,
                     t_end_s: float, tol_s: float = 1e-10) -> tuple[tuple[float, float], ...]:
    """Exact release-time intervals that hit, for any release state ``release_fn(t) -> (pos, vel)``.

    The single link's window (:func:`good_window`) and any other arm's window along a given
    trajectory (e.g. :mod:`cerebtorch.physics.two_link`) are this same root-finding.
    """
    levels = _window_functions(release_fn, target, gravity_m_s2)
    n_grid = max(3, int(math.ceil((t_end_s - t_start_s) / GRID_STEP_S)) + 1)
    t_grid = np.linspace(t_start_s, t_end_s, n_grid)
    values = levels(torch.from_numpy(t_grid)).numpy()  # (N, 4)

    def scalar(j: int):
        return lambda t: float(levels(torch.tensor(t, dtype=torch.float64))[j])

    breaks = {t_start_s, t_end_s}
    for j in range(values.shape[1]):
        f, v = scalar(j), values[:, j]
        candidates = [(t_grid[i], t_grid[i + 1]) for i in np.nonzero(np.sign(v[:-1]) != np.sign(v[1:]))[0]]
        # grid extrema near the level: refine and split the cell so a grazing pair is bracketed
        dv = np.diff(v)
        for i in np.nonzero(np.sign(dv[:-1]) * np.sign(dv[1:]) < 0)[0] + 1:
            if abs(v[i]) > abs(dv[i - 1]) + abs(dv[i]):
                continue
            sign = 1.0 if dv[i - 1] > 0 else -1.0  # +1 at a maximum
            best = minimize_scalar(lambda t: -sign * f(t), bounds=(t_grid[i - 1], t_grid[i + 1]),
                                   method="bounded", options={"xatol": tol_s})
            t_star = float(best.x)
            if np.sign(f(t_star)) != np.sign(v[i - 1]):
                candidates += [(t_grid[i - 1], t_star), (t_star, t_grid[i + 1])]
        for a, b in candidates:
            fa, fb = f(a), f(b)
            if fa == 0.0:
                breaks.add(float(a))
            elif fb == 0.0:
                breaks.add(float(b))
            elif np.sign(fa) != np.sign(fb):
                breaks.add(float(brentq(f, a, b, xtol=tol_s, rtol=4 * np.finfo(float).eps)))
    edges = np.array(sorted(breaks))
    mids = torch.from_numpy(0.5 * (edges[:-1] + edges[1:]))
    position, velocity = release_fn(mids)
    flight = flight_to_wall(position, velocity, target.distance_m, gravity_m_s2)
    hits = (classify(flight, target.height_m, target.radius_m) == int(Outcome.HIT)).numpy()
    intervals: list[tuple[float, float]] = []
    for k in np.nonzero(hits)[0]:
        t0, t1 = float(edges[k]), float(edges[k + 1])
        if intervals and intervals[-1][1] == t0:
            intervals[-1] = (intervals[-1][0], t1)
        else:
            intervals.append((t0, t1))
    return tuple(intervals)


def release_max_height(swing: DesiredSwing, arm: ArmParams, alpha_per_s: float,
                       target: TargetParams = TargetParams()) -> float:
    """Highest crossing height (m) at the wall over all releases along ``swing`` at gain
    ``alpha_per_s`` (0.0 if none reaches): the best of a 25001-point grid, refined by a bounded
    search around it."""
    swing.check_arm(arm)
    _check_alpha(alpha_per_s)
    serial = SerialArm(arm)

    def heights(t: torch.Tensor) -> torch.Tensor:
        position, velocity = tip_release_state(swing, serial, t, alpha_per_s)
        return flight_to_wall(position, velocity, target.distance_m, arm.gravity_m_s2).height_at_wall_m

    t_grid = torch.linspace(SWING_START_S, SWING_END_S, 25001, dtype=torch.float64)
    on_grid = heights(t_grid)
    i = int(torch.argmax(on_grid))
    lo, hi = float(t_grid[max(i - 1, 0)]), float(t_grid[min(i + 1, len(t_grid) - 1)])
    best = minimize_scalar(lambda t: -float(heights(torch.tensor(t, dtype=torch.float64))), bounds=(lo, hi),
                           method="bounded", options={"xatol": 1e-10})
    return max(float(on_grid[i]), -float(best.fun))


def max_height_at_wall(alpha_per_s: float, target: TargetParams = TargetParams(),
                       arm_params: ArmParams = ArmParams()) -> float:
    """:func:`release_max_height` of the paper's swing."""
    return release_max_height(PaperSwing(), arm_params, alpha_per_s, target)


def window_sweep(alpha0_per_s: float = 30.0, factor: float = 0.95, n_steps: int = 14,
                 target: TargetParams = TargetParams(), *, swing: DesiredSwing = PaperSwing(),
                 arm: ArmParams = ArmParams()) -> list[GoodWindow]:
    """Windows along the paper's gain path :math:`\\alpha_k = \\alpha_0 f^k`, k = 0..n_steps, on
    ``swing`` (default the paper's) and ``arm``."""
    _check_alpha(alpha0_per_s)
    check_positive("factor", factor)
    return [release_window(swing, arm, alpha0_per_s * factor**k, target) for k in range(n_steps + 1)]


def state_space_good_region(theta_rad, theta_dot_rad_s, target: TargetParams = TargetParams(),
                            arm_params: ArmParams = ArmParams()) -> torch.Tensor:
    """Fig. 3B: bool (Nθ, Nθ̇), True where releasing the single link at (θ, θ̇) hits the target."""
    arm = _single_link(SerialArm(arm_params))
    theta = torch.as_tensor(theta_rad, dtype=torch.float64)
    theta_dot = torch.as_tensor(theta_dot_rad_s, dtype=theta.dtype)
    q = theta.view(-1, 1, 1).expand(-1, theta_dot.numel(), 1)  # (Nθ, Nθ̇, 1)
    qd = theta_dot.view(1, -1, 1).expand(theta.numel(), -1, 1)  # (Nθ, Nθ̇, 1)
    flight = flight_to_wall(arm.forward_kinematics(q), arm.tip_velocity(q, qd), target.distance_m,
                            arm_params.gravity_m_s2)
    return classify(flight, target.height_m, target.radius_m) == int(Outcome.HIT)
