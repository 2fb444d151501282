"""The good release region in state space (paper Fig. 3B): where along (θ, θ̇) a release hits,
with the swings of given torque gains drawn through it; and the two-link arm's good window along
its swing (``cerebtorch window --two-link --plot``)."""

from __future__ import annotations

import math

import numpy as np
import torch

from cerebtorch.physics.arm import ArmParams, SerialArm
from cerebtorch.physics.ballistics import flight_to_wall
from cerebtorch.physics.swings import SWING_END_S, SWING_START_S, TwoLinkSwing, paper_trajectory
from cerebtorch.physics.target import TargetParams
from cerebtorch.physics.two_link import two_link_arm
from cerebtorch.physics.window import good_window, release_window, state_space_good_region, tip_release_state


def plot_good_region(path=None, alphas_per_s=(30.0, 30 * 0.95**10), target: TargetParams = TargetParams(),
                     n_theta: int = 300, n_theta_dot: int = 300, ax=None):
    """Draw the good region (gray) and the swings for ``alphas_per_s`` in (θ deg, θ̇ deg/s); PNG if ``path``."""
    theta = torch.linspace(0.0, math.pi, n_theta, dtype=torch.float64)
    theta_dot = torch.linspace(0.0, 1.1 * math.pi / 2 * max(alphas_per_s), n_theta_dot, dtype=torch.float64)
    good = state_space_good_region(theta, theta_dot, target).numpy()
    if ax is None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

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


def plot_two_link_window(path=None, swing: TwoLinkSwing = TwoLinkSwing(), alpha_per_s: float = 30.0,
                         target: TargetParams = TargetParams(), arm: ArmParams | None = None):
    """Height at the wall vs release time along ``swing`` at shoulder gain ``alpha_per_s`` with the
    good window shaded, and the arm's poses; PNG if ``path``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    params = two_link_arm() if arm is None else arm
    serial = SerialArm(params)
    fig = Figure(figsize=(10, 4), layout="constrained")
    FigureCanvasAgg(fig)
    ax_h, ax_arm = fig.subplots(1, 2)
    t = torch.linspace(SWING_START_S, SWING_END_S, 5001, dtype=torch.float64)
    pos, vel = tip_release_state(swing, serial, t, alpha_per_s)
    flight = flight_to_wall(pos, vel, target.distance_m, params.gravity_m_s2)
    window = release_window(swing, params, alpha_per_s, target)
    ax_h.plot(t.numpy() * 1e3, flight.height_at_wall_m.numpy(), color="k", lw=1)
    ax_h.axhspan(target.bottom_m, target.top_m, color="tab:red", alpha=0.3, label="target")
    for n, (t0, t1) in enumerate(window.intervals_ms):
        ax_h.axvspan(t0, t1, color="tab:green", alpha=0.4, label="good window" if n == 0 else None)
    ax_h.set_xlabel("release time (ms)")
    ax_h.set_ylabel("height at wall (m; 0: does not reach)")
    ax_h.set_title(f"two-link arm: good window {window.width_ms:.2f} ms")
    ax_h.legend(fontsize=8)
    for tk in torch.linspace(-0.1, 0.1, 9, dtype=torch.float64):
        q, _, _ = swing.joints(tk, alpha_per_s)
        joints = serial.joint_positions(q).numpy()
        ax_arm.plot(joints[:, 0], joints[:, 1], "-o", ms=3, color=str(0.2 + 0.6 * float(tk + 0.1) / 0.2))
    ax_arm.set_aspect("equal")
    ax_arm.set_title("poses from -100 to +100 ms")
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig
