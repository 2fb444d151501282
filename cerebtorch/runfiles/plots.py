"""Drawings of run data that both the trainer (live TensorBoard images) and the figures command use.

Fig. 3E (:func:`release_rate_figure`: release-PC rate over the swing, from snapshots) and Fig. 4C
(:func:`height_figure`: height at the wall vs trial) are drawn while a run trains and again from
its files afterwards, so they live here, below both ``training`` and ``analysis``. Each returns a
matplotlib :class:`~matplotlib.figure.Figure` on the Agg canvas (no display needed).
"""

from __future__ import annotations

import math

import numpy as np
import torch
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from cerebtorch.physics.target import TargetParams
from cerebtorch.physics.window import good_window
from cerebtorch.task.throwing import release_window


def new_figure(*size, rows=1, cols=1):
    """A constrained-layout figure of ``size`` inches on the Agg canvas and its (rows, cols) axes."""
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False)
    return fig, axes


def smoothed_rate_hz(spikes: torch.Tensor, dt_s: float, sigma_s: float = 0.004) -> np.ndarray:
    """Spike trains (..., T) -> rate (Hz) smoothed with a Gaussian of ``sigma_s``."""
    half = int(math.ceil(4 * sigma_s / dt_s))
    k = torch.exp(-0.5 * (torch.arange(-half, half + 1, dtype=torch.float64) * dt_s / sigma_s) ** 2)
    k = k / (k.sum() * dt_s)
    x = spikes.double().reshape(-1, 1, spikes.shape[-1])
    y = torch.nn.functional.conv1d(torch.nn.functional.pad(x, (half, half)), k.view(1, 1, -1))
    return y.reshape(spikes.shape).numpy()


def shade_window(ax, alpha_per_s: float, target: TargetParams, label: bool = True, config=None) -> None:
    """Shade the exact good window of the swing at ``alpha_per_s`` (``config``'s arm and swing when
    given: one link or two)."""
    if config is not None:
        w = release_window(config, alpha_per_s, target.height_m)
    else:
        w = good_window(alpha_per_s, target)
    for n, (t0, t1) in enumerate(w.intervals_s):
        ax.axvspan(t0 * 1e3, t1 * 1e3, color="tab:green", alpha=0.25, lw=0,
                   label=f"good window (α = {alpha_per_s:.1f} 1/s)" if label and n == 0 else None)


def final_alpha(snap: dict) -> float:
    """The median torque gain (1/s) over a snapshot's learners."""
    return float(torch.as_tensor(snap["alpha_per_s"]).double().median())


def release_rate_figure(snaps: dict, config) -> Figure:
    """Fig. 3E: release-PC firing rate over the swing, mean over learners, per snapshot."""
    fig, ax = new_figure(6.5, 3.5)
    ax = ax[0, 0]
    styles = {"before": ("tab:blue", ":"), "during": ("0.55", "-"), "after": ("k", "-")}
    last = None
    for name in ("before", "during", "after"):
        if name not in snaps:
            continue
        s = snaps[name]
        if "spikes" in s:
            rate = smoothed_rate_hz(s["spikes"][..., 0], s["dt_s"]).mean(0)
        else:                           # a comparator: its release distribution, as a rate
            rate = (s["release_probability"] / s["dt_s"]).mean(0).numpy()
        color, ls = styles[name]
        ax.plot(s["t_s"].numpy() * 1e3, rate, ls, color=color, label=f"{name} (trial {s['trial']})")
        last = s
    if last is not None and not config.targets.draws:   # several targets: no one window to shade
        shade_window(ax, final_alpha(last), config.target, config=config)
    ax.set_xlabel("time in swing (ms)")
    ax.set_ylabel("release PC rate (Hz)")
    ax.set_title("3E: release-PC firing rate over the swing (mean over learners)", fontsize=10)
    ax.legend(fontsize=8)
    return fig


def height_figure(heights: torch.Tensor, target: TargetParams, first_trial: int = 0,
                  learner: int = 0) -> Figure:
    """Fig. 4C: height at the wall (m) vs trial; (n_trials, B) heights, all learners faint."""
    fig, ax = new_figure(6.5, 3.5)
    ax = ax[0, 0]
    n, B = heights.shape
    trials = np.arange(first_trial, first_trial + n)
    ax.plot(np.repeat(trials, B), heights.reshape(-1).numpy(), ".", ms=1.5, color="0.7", label=f"all {B} learners")
    ax.plot(trials, heights[:, learner].numpy(), ".", ms=3, color="k", label=f"learner {learner}")
    ax.axhspan(target.bottom_m, target.top_m, color="tab:green", alpha=0.3, label="target")
    ax.set_ylim(0, 2 * target.height_m + 1)
    ax.set_xlabel("trial")
    ax.set_ylabel("height at wall (m)")
    ax.set_title("4C: height at the wall over training (0 m: short or away)", fontsize=10)
    ax.legend(fontsize=8, loc="upper right")
    return fig
