"""The paper's figures 3A–3F and 4A–4D, regenerated from a run directory.

``cerebtorch figures RUN_DIR [--out DIR]`` (:mod:`cerebtorch.commands.figures`) reads ``trials.csv``, ``snapshots.pt`` (the network
before, during and after training) and ``config.yaml``, and writes one PNG per panel. Nothing
here feeds back into training. :func:`release_rate_figure` and :func:`height_figure`, which the
trainer also draws live in TensorBoard, live in :mod:`cerebtorch.runfiles.plots`.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import torch
from matplotlib.figure import Figure

from cerebtorch.physics.target import TargetParams
from cerebtorch.physics.swings import paper_trajectory
from cerebtorch.analysis.formats import FORMATS
from cerebtorch.analysis.good_region import plot_good_region
from cerebtorch.physics.window import good_window, release_state
from cerebtorch.runfiles.plots import (final_alpha, height_figure, new_figure, release_rate_figure, shade_window,
                                       smoothed_rate_hz)
from cerebtorch.runfiles.run import load_config, load_snapshots, load_trials
from cerebtorch.runfiles.trials import RunFileError
from cerebtorch.validation import check_choice

__all__ = ["FORMATS", "height_figure", "paper_figures", "release_rate_figure", "representative_learner", "r_squared",
           "run_figures", "smoothed_rate_hz", "write_paper_figures"]

DEG = 180.0 / math.pi


# ----------------------------------------------------------------------- individual panels
def fig_3a(alphas: tuple[float, float]) -> Figure:
    fig, ax = new_figure(6.5, 3.5)
    ax = ax[0, 0]
    t = torch.linspace(-0.25, 0.25, 1001, dtype=torch.float64)
    for alpha, ls in zip(alphas, ("-", "--")):
        th, thd, thdd = paper_trajectory(t, alpha)
        ms = t.numpy() * 1e3
        ax.plot(ms, th.numpy() * DEG, ls, color="k", label=f"angle (deg), α = {alpha:.1f} 1/s")
        ax.plot(ms, thd.numpy() * DEG / 10, ls, color="0.4", label="angular velocity / 10 (deg/s)")
        ax.plot(ms, thdd.numpy() * DEG / 100, ls, color="0.7", label="acceleration / 100 (deg/s²)")
    ax.set_xlabel("time (ms)")
    ax.set_title("3A: arm trajectory (solid: initial gain, dashed: final)")
    ax.set_ylabel("value (units in legend)")
    ax.legend(fontsize=7, ncol=2)
    return fig


def fig_3c(after: dict, learner: int, target: TargetParams) -> Figure:
    fig, ax = new_figure(6.5, 3.5)
    ax = ax[0, 0]
    ms = after["t_s"].numpy() * 1e3
    exc = after["release_excitatory_current"][learner].numpy()
    inh = after["release_inhibitory_current"][learner].numpy()
    ax.plot(ms, exc, color="k", label="excitatory (granule)")
    ax.plot(ms, -inh, color="0.6", label="inhibitory (stellate)")
    ax.plot(ms, exc - inh + after["release_bias"], color="tab:red", label="net drive incl. bias")
    ax.axhline(1.0, color="tab:red", ls=":", lw=1, label="resting threshold")
    shade_window(ax, float(after["alpha_per_s"][learner]), target)
    ax.set_xlabel("time in swing (ms)")
    ax.set_ylabel("synaptic drive (threshold units)")
    ax.set_title(f"3C: synaptic drive of the release PC after training (learner {learner})", fontsize=10)
    ax.legend(fontsize=7)
    return fig


def fig_3d(after: dict) -> Figure:
    fig, ax = new_figure(6.5, 3.5)
    ax = ax[0, 0]
    bins = np.linspace(0, 1, 41)
    for key, color, label in (("w_exc_release", "k", "excitatory (granule)"),
                              ("w_inh_release", "0.6", "inhibitory (stellate)")):
        w = after[key].reshape(-1).double().numpy()
        ax.hist(w, bins=bins, weights=np.full(w.size, 1.0 / w.size), histtype="step", lw=2,
                color=color, label=label)
    ax.set_yscale("log")
    ax.set_xlabel("synaptic weight")
    ax.set_ylabel("fraction of synapses")
    ax.set_title("3D: release-PC weight distributions after training")
    ax.legend(fontsize=8)
    return fig


def fig_3f(after: dict, learner: int) -> Figure:
    cells = after["state_cells"]
    fig, axes = new_figure(6.5, 1.6 * len(cells), rows=len(cells))
    ms = after["t_s"].numpy() * 1e3
    rate = smoothed_rate_hz(after["spikes"][learner, :, 1:].T, after["dt_s"])      # (n_state, T)
    for j, (variable, lead) in enumerate(cells):
        ax = axes[j, 0]
        ab = after["state_ab"][learner, :, j].numpy()
        r = rate[j]
        r2 = r_squared(r, ab)
        ax.plot(ms, (ab - ab.min()) / max(np.ptp(ab), 1e-9), color="0.6", lw=3,
                label=f"{variable}{' +%g ms' % (lead * 1e3) if lead else ''} (AB, scaled)")
        ax.plot(ms, (r - r.min()) / max(np.ptp(r), 1e-9), color="k", lw=1, label=f"PC rate, R² = {r2:.2f}")
        ax.legend(fontsize=7, loc="upper left")
        ax.set_yticks([0, 1])
        ax.set_ylim(-0.05, 1.35)                # room for the legend above the traces
        ax.set_ylabel("scaled", fontsize=8)
    axes[-1, 0].set_xlabel("time in swing (ms)")
    fig.supylabel("each trace scaled to 0–1", fontsize=9)
    axes[0, 0].set_title("3F: state PCs estimate and predict the arm's variables")
    return fig


def r_squared(rate: np.ndarray, variable: np.ndarray) -> float:
    """R² of the least-squares line rate ~ a + b * variable."""
    if np.ptp(variable) == 0 or np.ptp(rate) == 0:
        return 0.0
    c = np.corrcoef(rate, variable)[0, 1]
    return float(c * c)


def fig_4ab(alpha: float, target: TargetParams, probability: np.ndarray | None, t_s: np.ndarray,
            title: str) -> Figure:
    """Throws at 2 ms intervals; with ``probability`` (T,), only the likely ones, shaded by it."""
    fig, ax = new_figure(6.5, 4.0)
    ax = ax[0, 0]
    releases = np.arange(-0.25, 0.25, 0.002)
    if probability is not None:
        p2 = np.interp(releases, t_s, probability)
        keep = p2 >= 0.02 * p2.max()
        releases, shade = releases[keep], p2[keep] / p2.max()
    else:
        shade = np.ones_like(releases)
    pos, vel, _, _ = release_state(torch.tensor(releases), torch.tensor(alpha, dtype=torch.float64))
    g, D = 9.81, target.distance_m
    for (x0, y0), (vx, vy), s in zip(pos.numpy(), vel.numpy(), shade):
        if vx <= 0:
            continue
        t = np.linspace(0, (D - x0) / vx, 100)
        x, y = x0 + vx * t, y0 + vy * t - 0.5 * g * t * t
        ok = y >= 0
        if probability is None and not (abs(y[-1] - target.height_m) < 1.5 and ok.all()):
            continue                            # 4A plots only the throws near the target
        ax.plot(x[ok], y[ok], color="k", alpha=float(0.15 + 0.85 * s), lw=0.8)
    ax.plot([D, D], [0, 2 * target.height_m], color="0.3", lw=3)
    ax.plot([D, D], [target.bottom_m, target.top_m], color="tab:red", lw=6)
    ax.set_xlim(-1, D + 0.5)
    ax.set_ylim(0, 2 * target.height_m)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{title}\nα = {alpha:.1f} 1/s, good window {good_window(alpha, target).width_ms:.1f} ms", fontsize=10)
    return fig


def _first_last(df, n: int = 100) -> tuple[int, int, int]:
    """(k, first, last): the first and last ``k`` trials, k = min(n, half the run), 0-based ends."""
    total = int(df.trial.max()) + 1
    k = max(1, min(n, total // 2))
    return k, k - 1, total - k


REACHED_WALL = ("hit", "too_high", "too_low")
"""outcomes of throws that cross the wall plane (a short or away throw has no height there)"""


def fig_4d(df, target: TargetParams) -> Figure:
    """Heights at the wall of the throws that reached it, first and last trials; the legend gives
    each part's share of short and away throws (which have no height and are not drawn)."""
    fig, ax = new_figure(6.5, 3.5)
    ax = ax[0, 0]
    k, first_end, last_start = _first_last(df)
    total = int(df.trial.max()) + 1
    top = 2 * target.height_m + 1
    for part, color, trials in ((df[df.trial <= first_end], "0.6", f"trials 1–{k}"),
                                (df[df.trial >= last_start], "k", f"trials {last_start + 1}–{total}")):
        reached = part[part.outcome.isin(REACHED_WALL)]
        h = reached.height_at_wall_m.clip(0, top)
        missed = 1.0 - len(reached) / max(len(part), 1)
        ax.hist(h, bins=60, range=(0, top), histtype="step", lw=2, color=color,
                label=f"{trials} ({missed:.0%} short or away, not drawn)",
                weights=np.full(len(h), 1.0 / max(len(part), 1)))
    ax.axvspan(target.bottom_m, target.top_m, color="tab:green", alpha=0.3, label="target")
    ax.set_xlabel("height at wall (m)")
    ax.set_ylabel("fraction of all throws")
    ax.set_title("4D: heights at the wall, first and last trials")
    ax.legend(fontsize=8)
    return fig


# ----------------------------------------------------------------------- a whole run
def representative_learner(df) -> int:
    """The learner whose hit rate over the last 100 trials (or last half, if shorter) is the median."""
    _, _, last_start = _first_last(df)
    last = df[df.trial >= last_start].groupby("learner").hit.mean().sort_values()
    return int(last.index[len(last) // 2])


PNG_DPI = 200


def write_paper_figures(run_dir: str | Path, out_dir: str | Path | None = None, format: str = "png",
                        skipped: list[str] | None = None) -> list[Path]:
    """Write fig_3a … fig_4d for a finished run as ``format`` (one of :data:`FORMATS`: PNG at
    200 dpi, 1300 px wide; SVG or PDF, vector); returns the paths: those whose data the run has
    (:func:`run_figures`), the notes on the others appended to ``skipped`` when it is given."""
    check_choice("format", format, FORMATS)
    out = Path(out_dir) if out_dir is not None else Path(run_dir) / "figures"
    figures, notes = run_figures(run_dir)
    if skipped is not None:
        skipped.extend(notes)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fig in figures.items():
        path = out / f"{name}.{format}"
        fig.savefig(path, dpi=PNG_DPI if format == "png" else "figure", format=format)
        paths.append(path)
    return paths


def is_paper_task(config) -> bool:
    """True for the paper's task (one link, one target), which every figure panel assumes."""
    return config.n_joints == 1 and not config.targets.draws


RELEASE_CELL, STATE_CELLS = "has no spiking release cell", "has no state Purkinje cells"
NEEDS = {"fig_3c": (("release_excitatory_current", "release_inhibitory_current", "release_bias"), RELEASE_CELL),
         "fig_3d": (("w_exc_release", "w_inh_release"), RELEASE_CELL),
         "fig_3f": (("state_cells", "spikes", "state_ab"), STATE_CELLS)}
"""the snapshot entries a figure draws from beyond those every learner's snapshot holds (the
release distribution, swing times, gains), and what a learner without them lacks"""
PAPER_TASK_ONLY = ("fig_3a", "fig_3b", "fig_3c", "fig_4a", "fig_4b", "fig_4c", "fig_4d")
"""figures that assume the paper's one link and one target"""


def paper_figures(run_dir: str | Path) -> dict[str, Figure]:
    """The paper's figures that a finished run has the data for, ``{"fig_3a": Figure, …}``
    (:func:`run_figures`)."""
    return run_figures(run_dir)[0]


def run_figures(run_dir: str | Path) -> tuple[dict[str, Figure], list[str]]:
    """The paper's figures whose data the run has, and one note per reason for those it skips.

    A learner without spiking cells (a comparator) has no release-PC currents, weights or state
    PCs: 3C, 3D and 3F are skipped, 3E shows its release distribution as a rate. A run of another
    task (a two-link arm, several target heights) gets the panels that do not assume the paper's
    single link and single target: 3D, 3E (with its own arm's good window when it has one
    target) and 3F.
    """
    run_dir = Path(run_dir)
    config = load_config(run_dir)
    df = load_trials(run_dir)
    snaps = load_snapshots(run_dir / "snapshots.pt")
    before, after = snaps.get("before"), snaps.get("after", snaps.get("during"))
    if before is None or after is None:
        raise RunFileError(f"{run_dir / 'snapshots.pt'}: needs the 'before' and 'after' snapshots "
                           "(is the run finished?)")
    target, paper = config.target, is_paper_task(config)
    learner = min(representative_learner(df), after["release_probability"].shape[0] - 1)
    a0, a1 = final_alpha(before), float(after["alpha_per_s"][learner])
    draw = {
        "fig_3a": lambda: fig_3a((a0, a1)),
        "fig_3b": lambda: plot_good_region(None, (a0, a1), target),
        "fig_3c": lambda: fig_3c(after, learner, target),
        "fig_3d": lambda: fig_3d(after),
        "fig_3e": lambda: release_rate_figure(snaps, config),
        "fig_3f": lambda: fig_3f(after, learner),
        "fig_4a": lambda: fig_4ab(a0, target, None, before["t_s"].numpy(), "4A: throws at 2 ms intervals before training"),
        "fig_4b": lambda: fig_4ab(a1, target, after["release_probability"][learner].numpy(), after["t_s"].numpy(),
                                  "4B: after training, shaded by release probability"),
        "fig_4c": lambda: height_figure(torch.tensor(df.pivot(index="trial", columns="learner",
                                                              values="height_at_wall_m").to_numpy()),
                                        target, learner=int(df.learner.unique().tolist().index(learner))),
        "fig_4d": lambda: fig_4d(df, target),
    }
    skipped: dict[str, list[str]] = {}
    learner_name = type(config.learner).__name__
    for name in list(draw):
        if not paper and name in PAPER_TASK_ONLY:
            skipped.setdefault("they assume the paper's one link and one target", []).append(name)
        elif name in NEEDS and any(key not in after for key in NEEDS[name][0]):
            skipped.setdefault(f"the learner ({learner_name}) {NEEDS[name][1]}", []).append(name)
    figures = {name: make() for name, make in draw.items() if not any(name in v for v in skipped.values())}
    notes = [f"{', '.join(n[4:].upper() for n in names)}: {why}" for why, names in skipped.items()]
    return figures, notes
