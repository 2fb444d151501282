r"""A two-link throwing arm (shoulder + elbow): its desired swing and its good release window.

The same DH code as the paper's single link (:class:`cerebtorch.physics.arm.SerialArm`), with two
rows. Default arm: upper arm and forearm each 0.25 m and 0.5 kg, uniform rods (so the arm has the
paper arm's 0.5 m reach and 1 kg mass). Angles in the project's mirrored convention: joint 1 is
measured from the horizontal pointing away from the target, joint 2 relative to link 1.

Desired swing (documented choice; the paper has none for two links): the shoulder follows the
paper's profile, the elbow starts flexed and extends during the throw, a little later:

.. math::

    q_1(t) = \tfrac{\pi}{2}\big(1 + \tanh(\alpha t)\big), \qquad
    q_2(t) = q_2^{0} + \tfrac{q_2^{1} - q_2^{0}}{2}\big(1 + \tanh(\alpha_2 (t - t_2))\big),

with exact derivatives; the torques are the arm's inverse dynamics along it. The good region is
four-dimensional (q₁, q₂, q̇₁, q̇₂); along a given swing the window is, as for one link, a set of
release times, computed exactly by :func:`cerebtorch.physics.window.window_intervals`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from cerebtorch.physics.arm import ArmParams, LinkParams, SerialArm
from cerebtorch.physics.target import TargetParams
from cerebtorch.physics.trajectory import SWING_END_S, SWING_START_S
from cerebtorch.physics.window import GoodWindow, window_intervals
from cerebtorch.validation import check_positive, check_range


def two_link_arm() -> ArmParams:
    """Upper arm and forearm, 0.25 m and 0.5 kg each, uniform rods."""
    return ArmParams(links=[LinkParams(0.25, 0.5), LinkParams(0.25, 0.5)])


@dataclass(frozen=True)
class ElbowParams:
    """The elbow's part of the desired swing; the shoulder's gain comes from the curriculum.

    The elbow's gain is ``gain_ratio`` times the shoulder's, so lowering the torque gain slows the
    whole throw and keeps its shape (the gain heuristic of the two-link task)."""

    start_rad: float = -math.pi / 4
    """elbow angle at the start of the swing (flexed back 45 deg, so that its extension whips the
    tip forward)"""
    end_rad: float = 0.0
    """elbow angle at the end (extended)"""
    gain_ratio: float = 1.0
    """elbow gain / shoulder gain"""
    lag_s: float = 0.0
    """how much later than the shoulder the elbow extends (s)"""

    def __post_init__(self) -> None:
        check_range("elbow.start_rad", self.start_rad, -math.pi, math.pi)
        check_range("elbow.end_rad", self.end_rad, -math.pi, math.pi)
        check_range("elbow.gain_ratio", self.gain_ratio, 0.0, 10.0, lower_open=True)
        check_range("elbow.lag_s", self.lag_s, -0.25, 0.25)


def _profile(t, start, end, gain, lag):
    """``start + (end - start)(1 + tanh(gain (t - lag))) / 2`` and its exact first two derivatives."""
    u = torch.tanh(gain * (t - lag))
    s2 = 1.0 - u * u                                                             # sech²
    half = 0.5 * (end - start)
    return start + half * (1.0 + u), half * gain * s2, -2.0 * half * gain * gain * s2 * u


def two_link_joints(t_s, alpha_per_s, elbow: ElbowParams = ElbowParams()):
    """q, q̇, q̈, each (..., 2), of the desired two-joint swing; ``t_s`` and ``alpha_per_s``
    (the shoulder's gain, 1/s) broadcast like :func:`cerebtorch.physics.trajectory.paper_trajectory`."""
    t = torch.as_tensor(t_s, dtype=torch.float64)
    alpha = torch.as_tensor(alpha_per_s, dtype=torch.float64, device=t.device)
    q1, qd1, qdd1 = _profile(t, 0.0, math.pi, alpha, 0.0)
    q2, qd2, qdd2 = _profile(t, elbow.start_rad, elbow.end_rad, elbow.gain_ratio * alpha, elbow.lag_s)
    return torch.stack([q1, q2], -1), torch.stack([qd1, qd2], -1), torch.stack([qdd1, qdd2], -1)


@dataclass(frozen=True)
class TwoLinkSwing:
    """The desired two-joint swing."""

    alpha_per_s: float = 20.0
    """shoulder gain (1/s), as the single link's alpha"""
    elbow_start_rad: float = -math.pi / 2
    """elbow angle at the start of the swing (flexed back, so that its extension whips the tip
    forward)"""
    elbow_end_rad: float = 0.0
    """elbow angle at the end (extended)"""
    elbow_alpha_per_s: float = 25.0
    """elbow gain (1/s)"""
    elbow_lag_s: float = 0.01
    """how much later than the shoulder the elbow extends (s)"""

    def __post_init__(self) -> None:
        check_range("two_link.alpha_per_s", self.alpha_per_s, 0.0, 200.0, lower_open=True)
        check_range("two_link.elbow_alpha_per_s", self.elbow_alpha_per_s, 0.0, 200.0, lower_open=True)
        check_range("two_link.elbow_start_rad", self.elbow_start_rad, -math.pi, math.pi)
        check_range("two_link.elbow_end_rad", self.elbow_end_rad, -math.pi, math.pi)
        check_range("two_link.elbow_lag_s", self.elbow_lag_s, -0.25, 0.25)

    @classmethod
    def from_elbow(cls, alpha_per_s: float, elbow: ElbowParams = ElbowParams()) -> "TwoLinkSwing":
        """The swing the two-link task drives at shoulder gain ``alpha_per_s``."""
        return cls(alpha_per_s=alpha_per_s, elbow_start_rad=elbow.start_rad, elbow_end_rad=elbow.end_rad,
                   elbow_alpha_per_s=elbow.gain_ratio * alpha_per_s, elbow_lag_s=elbow.lag_s)

    def joints(self, t_s: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """q, q̇, q̈, each (..., 2), at times ``t_s`` (...)."""
        t = torch.as_tensor(t_s, dtype=torch.float64)
        q1, qd1, qdd1 = _profile(t, 0.0, math.pi, self.alpha_per_s, 0.0)
        q2, qd2, qdd2 = _profile(t, self.elbow_start_rad, self.elbow_end_rad, self.elbow_alpha_per_s,
                                 self.elbow_lag_s)
        return (torch.stack([q1, q2], -1), torch.stack([qd1, qd2], -1), torch.stack([qdd1, qdd2], -1))

    def release_state(self, t_s: torch.Tensor, arm: SerialArm) -> tuple[torch.Tensor, torch.Tensor]:
        """Tip position and velocity (..., 2) at release times ``t_s``."""
        q, qd, _ = self.joints(t_s)
        return arm.forward_kinematics(q), arm.tip_velocity(q, qd)

    def torques(self, t_s: torch.Tensor, arm: SerialArm) -> torch.Tensor:
        """Joint torques (..., 2) that produce the swing: the arm's inverse dynamics."""
        q, qd, qdd = self.joints(t_s)
        return arm.inverse_dynamics(q, qd, qdd)


def two_link_window(swing: TwoLinkSwing = TwoLinkSwing(), target: TargetParams = TargetParams(),
                    arm_params: ArmParams | None = None,
                    tol_s: float = 1e-10) -> GoodWindow:
    """Exact release-time window along the two-link swing (``alpha_per_s`` is the shoulder's)."""
    params = two_link_arm() if arm_params is None else arm_params
    check_positive("tol_s", tol_s)
    arm = SerialArm(params)
    intervals = window_intervals(lambda t: swing.release_state(t, arm), target, params.gravity_m_s2,
                                 SWING_START_S, SWING_END_S, tol_s)
    return GoodWindow(float(swing.alpha_per_s), float(target.height_m), intervals)


def two_link_window_at(alpha_per_s: float, target: TargetParams = TargetParams(),
                       elbow: ElbowParams = ElbowParams(), arm_params: ArmParams | None = None) -> GoodWindow:
    """:func:`two_link_window` of the task's swing at shoulder gain ``alpha_per_s``."""
    return two_link_window(TwoLinkSwing.from_elbow(alpha_per_s, elbow), target, arm_params)


def two_link_max_height(alpha_per_s: float, target: TargetParams = TargetParams(),
                        elbow: ElbowParams = ElbowParams(), n_grid: int = 20001) -> float:
    """Highest crossing height (m) at the wall over releases on the task's swing (0.0: none reach),
    on a grid of ``n_grid`` release times."""
    from cerebtorch.physics.ballistics import flight_to_wall

    arm = SerialArm(two_link_arm())
    t = torch.linspace(SWING_START_S, SWING_END_S, n_grid, dtype=torch.float64)
    position, velocity = TwoLinkSwing.from_elbow(alpha_per_s, elbow).release_state(t, arm)
    flight = flight_to_wall(position, velocity, target.distance_m, arm.params.gravity_m_s2)
    return float(flight.height_at_wall_m.max())


def plot_two_link_window(path=None, swing: TwoLinkSwing = TwoLinkSwing(), target: TargetParams = TargetParams()):
    """Height at the wall vs release time with the good window shaded, and the arm's poses."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from cerebtorch.physics.ballistics import flight_to_wall

    arm = SerialArm(two_link_arm())
    fig = Figure(figsize=(10, 4), layout="constrained")
    FigureCanvasAgg(fig)
    ax_h, ax_arm = fig.subplots(1, 2)
    t = torch.linspace(SWING_START_S, SWING_END_S, 5001, dtype=torch.float64)
    pos, vel = swing.release_state(t, arm)
    flight = flight_to_wall(pos, vel, target.distance_m, arm.params.gravity_m_s2)
    window = two_link_window(swing, target)
    ax_h.plot(t.numpy() * 1e3, flight.height_at_wall_m.numpy(), color="k", lw=1)
    ax_h.axhspan(target.bottom_m, target.top_m, color="tab:red", alpha=0.3, label="target")
    for n, (t0, t1) in enumerate(window.intervals_ms):
        ax_h.axvspan(t0, t1, color="tab:green", alpha=0.4, label="good window" if n == 0 else None)
    ax_h.set_xlabel("release time (ms)")
    ax_h.set_ylabel("height at wall (m; 0: does not reach)")
    ax_h.set_title(f"two-link arm: good window {window.width_ms:.2f} ms")
    ax_h.legend(fontsize=8)
    for tk in torch.linspace(-0.1, 0.1, 9, dtype=torch.float64):
        q, _, _ = swing.joints(tk)
        joints = arm.joint_positions(q).numpy()
        ax_arm.plot(joints[:, 0], joints[:, 1], "-o", ms=3, color=str(0.2 + 0.6 * float(tk + 0.1) / 0.2))
    ax_arm.set_aspect("equal")
    ax_arm.set_title("poses from -100 to +100 ms")
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig
