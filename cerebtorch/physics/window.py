"""The good release window: which release times along the paper's swing hit the target.

Releasing at time t on the swing of gain α, the ball leaves with the tip's state
:math:`p = (-L\\cos\\theta, L\\sin\\theta)`, :math:`\\dot p = L\\dot\\theta(\\sin\\theta, \\cos\\theta)`
(exact, from the analytic :math:`\\theta(t)`), and flies to the wall
(:mod:`cerebtorch.physics.ballistics`). The window is the set

.. math::
    W(\\alpha) = \\{t \\in [-0.25, 0.25]\\,\\text{s} : \\text{the throw reaches the wall and }
    c - r \\le h_{wall}(t) \\le c + r\\}.

:func:`good_window` computes it exactly: on a fine float64 grid it brackets every sign change of
:math:`h(t) - (c + r)`, :math:`h(t) - (c - r)` (h the unclipped parabola's height, smooth while
:math:`v_x > 0`), :math:`x_{land}(t) - D` and :math:`v_x(t)`; grid extrema close to a level are
refined too, so a pair of roots inside one grid cell (a trajectory that just grazes an edge) is
not missed. Each root is refined with Brent's method to ``tol_s``; the window is the union of the
pieces between consecutive roots whose midpoint hits. Milliseconds appear only in the CLI and
in :class:`GoodWindow`'s ``*_ms`` views.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from dataclasses import dataclass

import numpy as np
import torch
from scipy.optimize import brentq, minimize_scalar

from cerebtorch.physics.arm import ArmParams, SerialArm
from cerebtorch.physics.ballistics import FlightToWall, flight_to_wall
from cerebtorch.physics.target import Outcome, TargetParams, classify
from cerebtorch.physics.trajectory import SWING_END_S, SWING_START_S, paper_trajectory

GRID_STEP_S = 2.0e-5
"""spacing of the bracketing grid (s); roots are refined far below it"""


def _single_link(arm: SerialArm | None) -> SerialArm:
    arm = SerialArm() if arm is None else arm
    if arm.n_joints != 1:
        raise ValueError(f"the paper trajectory drives a single link; got an arm with {arm.n_joints} joints")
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
    if not (isinstance(alpha_per_s, (int, float)) and math.isfinite(alpha_per_s) and alpha_per_s > 0):
        raise ValueError(f"alpha_per_s must be a finite number > 0, got {alpha_per_s!r}")


def good_window(
    alpha_per_s: float,
    target: TargetParams = TargetParams(),
    arm_params: ArmParams = ArmParams(),
    t_start_s: float = SWING_START_S,
    t_end_s: float = SWING_END_S,
    tol_s: float = 1e-10,
) -> GoodWindow:
    """Exact good release window on :math:`[t_{start}, t_{end}]` (see module docstring)."""
    _check_alpha(alpha_per_s)
    if not (math.isfinite(t_start_s) and math.isfinite(t_end_s) and t_start_s < t_end_s):
        raise ValueError(f"need finite t_start_s < t_end_s, got {t_start_s!r}, {t_end_s!r}")
    if not (math.isfinite(tol_s) and tol_s > 0):
        raise ValueError(f"tol_s must be finite and > 0, got {tol_s!r}")
    arm = _single_link(SerialArm(arm_params))
    intervals = window_intervals(lambda t: release_state(t, alpha_per_s, arm)[:2], target,
                                 arm_params.gravity_m_s2, t_start_s, t_end_s, tol_s)
    return GoodWindow(float(alpha_per_s), float(target.height_m), intervals)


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


def max_height_at_wall(alpha_per_s: float, target: TargetParams = TargetParams(),
                       arm_params: ArmParams = ArmParams()) -> float:
    """Highest crossing height (m) at the wall over all releases on the swing (0.0 if none reaches)."""
    _check_alpha(alpha_per_s)
    arm = _single_link(SerialArm(arm_params))
    t_grid = torch.linspace(SWING_START_S, SWING_END_S, 25001, dtype=torch.float64)
    heights = throw_from_release(t_grid, alpha_per_s, target, arm).height_at_wall_m
    i = int(torch.argmax(heights))
    lo, hi = float(t_grid[max(i - 1, 0)]), float(t_grid[min(i + 1, len(t_grid) - 1)])
    f = lambda t: -float(throw_from_release(torch.tensor(t, dtype=torch.float64), alpha_per_s, target, arm).height_at_wall_m)
    best = minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": 1e-10})
    return max(float(heights[i]), -float(best.fun))


def window_sweep(alpha0_per_s: float = 30.0, factor: float = 0.95, n_steps: int = 14,
                 target: TargetParams = TargetParams()) -> list[GoodWindow]:
    """Windows along the paper's gain path :math:`\\alpha_k = \\alpha_0 f^k`, k = 0..n_steps."""
    _check_alpha(alpha0_per_s)
    if not (math.isfinite(factor) and factor > 0):
        raise ValueError(f"factor must be a finite number > 0, got {factor!r}")
    return [good_window(alpha0_per_s * factor**k, target) for k in range(n_steps + 1)]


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


def plot_good_region(path=None, alphas_per_s=(30.0, 30 * 0.95**10), target: TargetParams = TargetParams(),
                     n_theta: int = 300, n_theta_dot: int = 300, ax=None):
    """Draw the good region (gray) and the swings for ``alphas_per_s`` in (θ deg, θ̇ deg/s); PNG if ``path``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    theta = torch.linspace(0.0, math.pi, n_theta, dtype=torch.float64)
    theta_dot = torch.linspace(0.0, 1.1 * math.pi / 2 * max(alphas_per_s), n_theta_dot, dtype=torch.float64)
    good = state_space_good_region(theta, theta_dot, target).numpy()
    if ax is None:
        fig = Figure(figsize=(6, 4.5))
        FigureCanvasAgg(fig)
        ax = fig.add_subplot(1, 1, 1)
    fig = ax.figure
    ax.pcolormesh(np.degrees(theta.numpy()), np.degrees(theta_dot.numpy()), good.T.astype(float),
                  cmap="Greys", vmin=0.0, vmax=2.5, shading="auto")
    t = torch.linspace(SWING_START_S, SWING_END_S, 2001, dtype=torch.float64)
    for n, alpha in enumerate(alphas_per_s):
        th, thd, _ = paper_trajectory(t, alpha)
        width = good_window(alpha, target).width_ms
        ax.plot(np.degrees(th.numpy()), np.degrees(thd.numpy()), ("-", "--", ":", "-.")[n % 4], color="k", lw=2,
                label=f"α = {alpha:.2f} 1/s, window {width:.2f} ms")
    ax.set_xlabel("θ (deg)")
    ax.set_ylabel("θ̇ (deg/s)")
    ax.set_title(f"good release region, target {target.height_m:g} m at {target.distance_m:g} m")
    ax.legend(loc="upper right", fontsize=8)
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig


class _OneLineParser(argparse.ArgumentParser):
    def error(self, message: str):
        raise _UsageError(message)


class _UsageError(Exception):
    pass


def _finite(option: str, value: float, low: float | None = 0.0, allow_equal: bool = False) -> None:
    ok = math.isfinite(value) and (low is None or value > low or (allow_equal and value == low))
    if not ok:
        bound = "" if low is None else f" {'>=' if allow_equal else '>'} {low:g}"
        raise _UsageError(f"{option} must be a finite number{bound}, got {value!r}")


def window_command(argv: list[str] | None = None) -> int:
    """``cerebtorch window``: print the exact good window, a sweep over α, or the Fig. 3B plot."""
    p = _OneLineParser(prog="cerebtorch window", description="Exact good release window of the paper's swing.")
    p.add_argument("--alpha-per-s", type=float, default=30.0, help="torque gain α (1/s, > 0), default 30")
    p.add_argument("--target-height", type=float, default=3.0, help="target centre height (m, > 0), default 3")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--sweep", action="store_true", help="table of window width vs α = α0·factor^k")
    p.add_argument("--alpha0", type=float, default=30.0, help="sweep start α0 (1/s, > 0), default 30")
    p.add_argument("--factor", type=float, default=0.95, help="sweep factor (> 0), default 0.95")
    p.add_argument("--steps", type=int, default=14, help="sweep steps k = 0..steps (0..1000), default 14")
    p.add_argument("--save", metavar="PATH", help="with --sweep: write the table to PATH.csv or PATH.json")
    p.add_argument("--plot", metavar="PATH.png", help="write the state-space good region figure")
    p.add_argument("--two-link", action="store_true",
                   help="the two-link arm's swing (shoulder gain --alpha-per-s, the default elbow of "
                        "cerebtorch.physics.two_link.ElbowParams): the window in release time along it")
    try:
        args = p.parse_args(argv)
        _finite("--alpha-per-s", args.alpha_per_s)
        _finite("--target-height", args.target_height)
        _finite("--alpha0", args.alpha0)
        _finite("--factor", args.factor)
        if not 0 <= args.steps <= 1000:
            raise _UsageError(f"--steps must be an integer in [0, 1000], got {args.steps}")
        if args.save and not args.save.endswith((".csv", ".json")):
            raise _UsageError(f"--save must name a .csv or .json file, got {args.save!r}")
        if args.save and not args.sweep:
            raise _UsageError("--save needs --sweep")
    except _UsageError as err:
        print(f"cerebtorch window: error: {err}", file=sys.stderr)
        return 2
    target = TargetParams(height_m=args.target_height)
    window_at, highest = good_window, max_height_at_wall
    if args.two_link:
        from cerebtorch.physics.two_link import two_link_max_height, two_link_window_at

        window_at, highest = two_link_window_at, two_link_max_height
    if args.plot:
        if args.two_link:
            from cerebtorch.physics.two_link import ElbowParams, TwoLinkSwing, plot_two_link_window

            plot_two_link_window(args.plot, TwoLinkSwing.from_elbow(args.alpha_per_s, ElbowParams()), target)
        else:
            plot_good_region(args.plot, target=target)
        print(f"wrote {args.plot}")
        return 0
    if args.sweep:
        rows = []
        alphas = [args.alpha0 * args.factor ** k for k in range(args.steps + 1)]
        for k, w in enumerate(window_at(a, target) for a in alphas):
            h_max = highest(w.alpha_per_s, target)
            rows.append({"k": k, "alpha_per_s": round(w.alpha_per_s, 6), "window_ms": round(w.width_ms, 6),
                         "n_intervals": len(w.intervals_s), "max_height_at_wall_m": round(h_max, 6),
                         "can_go_too_high": h_max > target.top_m})
        if args.save:
            with open(args.save, "w", newline="") as fh:
                if args.save.endswith(".json"):
                    json.dump(rows, fh, indent=1)
                else:
                    writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
                    writer.writeheader()
                    writer.writerows(rows)
        if args.json:
            print(json.dumps(rows))
        else:
            print(f"target centre {target.height_m:g} m, diameter {target.diameter_m:g} m, wall at {target.distance_m:g} m")
            print(f"{'k':>3} {'alpha_per_s':>12} {'window_ms':>10} {'intervals':>9} {'max_h_m':>8} {'too_high?':>9}")
            for r in rows:
                print(f"{r['k']:>3} {r['alpha_per_s']:>12.4f} {r['window_ms']:>10.4f} {r['n_intervals']:>9} "
                      f"{r['max_height_at_wall_m']:>8.4f} {'yes' if r['can_go_too_high'] else 'no':>9}")
            best = max(rows, key=lambda r: r["window_ms"])
            print(f"widest window: {best['window_ms']:.4f} ms at alpha = {best['alpha_per_s']:.4f} 1/s (k = {best['k']})")
        return 0
    w = window_at(args.alpha_per_s, target)
    if args.json:
        print(json.dumps(w.to_json()))
        return 0
    arm = "two-link arm, shoulder" if args.two_link else "the paper's arm,"
    print(f"good release window ({arm} alpha = {w.alpha_per_s:g} 1/s), target centre {w.target_height_m:g} m "
          f"(diameter {target.diameter_m:g} m, wall at {target.distance_m:g} m)")
    print(f"total width: {w.width_ms:.4f} ms in {len(w.intervals_s)} interval(s)")
    for t0, t1 in w.intervals_ms:
        print(f"  release t in [{t0:.6f}, {t1:.6f}] ms  ({t1 - t0:.4f} ms)")
    return 0
