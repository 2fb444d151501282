"""The good release region in state space (paper Fig. 3B): where along (θ, θ̇) a release hits,
with the swings of given torque gains drawn through it."""

from __future__ import annotations

import math

import numpy as np
import torch

from cerebtorch.physics.swings import SWING_END_S, SWING_START_S, paper_trajectory
from cerebtorch.physics.target import TargetParams
from cerebtorch.physics.window import good_window, state_space_good_region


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
