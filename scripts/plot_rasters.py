"""Spike rasters of one learner of the paper's model: granule and stellate samples and the six PCs.

Everything comes from the model itself (a :class:`~cerebtorch.task.throwing.ThrowingTask` with
the default config): the Purkinje spikes before any trial and after ``--trials`` trials of the
task (``snapshot``), the granule and stellate spikes from the learner's own encoder over the
trained learner's swing. Each state PC's row carries, as a grey line, the AB signal it is taught
(its variable scaled to its range), so its learned firing can be read against it. Usage::

    .venv/bin/python scripts/plot_rasters.py [--trials 300] [--seed 0] [--out docs/figures/rasters.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import torch  # noqa: E402

from cerebtorch.task.throwing import ThrowingConfig, ThrowingTask, snapshot  # noqa: E402


def sample_active(spikes: torch.Tensor, n: int) -> tuple[torch.Tensor, int]:
    """(T, n_cells) spikes -> (T, <= n) evenly spaced cells among those that fire, by first spike,
    and how many fire. A swing is one curve through each pair's plane, so most cells stay silent."""
    active = spikes[:, spikes.any(0)]                                       # (T, n_active)
    pick = torch.linspace(0, active.shape[1] - 1, min(n, active.shape[1])).round().long()
    chosen = active[:, pick]
    return chosen[:, chosen.argmax(0).argsort()], active.shape[1]


def raster(ax, spikes: torch.Tensor, t_ms: torch.Tensor, title: str, colour: str, labels=None) -> None:
    """(T, n) spikes -> a tick at (time, cell) for each spike."""
    steps, cells = torch.nonzero(spikes, as_tuple=True)
    many = spikes.shape[1] > 20
    ax.scatter(t_ms[steps], cells, s=2 if many else 10, marker="." if many else "|", color=colour, linewidths=1.2)
    ax.set_title(title, fontsize=9, loc="left")
    ax.set_ylim(-0.5, spikes.shape[1] - 0.5)
    ax.set_ylabel("cell")
    if labels is not None:
        ax.set_yticks(range(len(labels)), labels, fontsize=7)
        ax.set_ylabel("Purkinje cell")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/figures/rasters.png"))
    parser.add_argument("--trials", type=int, default=300, help="trials of the task before the trained rasters")
    parser.add_argument("--seed", type=int, default=0, help="the learner's seed")
    parser.add_argument("--n-granule", type=int, default=200, help="granule cells shown")
    args = parser.parse_args(argv)

    config = ThrowingConfig()
    task = ThrowingTask(config, n_learners=1, seed=args.seed)
    before = snapshot(task)                                                 # zero weights
    for _ in range(args.trials):
        task.trial()
    after = snapshot(task)
    batch = task.swing_batch()                                              # the trained learner's swing
    pf_spikes = task.learner.encoder.spikes(batch.mossy.to(config.torch_dtype))[0]   # (T, n_pf)
    n_gc = config.encoding.n_granule
    gc, gc_active = sample_active(pf_spikes[:, :n_gc], args.n_granule)
    sc, sc_active = sample_active(pf_spikes[:, n_gc:], 100)

    labels = ["release"] + [name + (f" +{lead * 1e3:.0f} ms" if lead else "") for name, lead in after["state_cells"]]
    t_ms = after["t_s"] * 1e3
    alpha_before, alpha_after = float(before["alpha_per_s"][0]), float(after["alpha_per_s"][0])
    fig, axes = plt.subplots(4, 1, figsize=(8, 9.5), sharex=True, gridspec_kw={"height_ratios": [3, 1.6, 1.2, 1.2]})
    raster(axes[0], gc, t_ms, f"granule cells: {gc.shape[1]} of the {gc_active} that fire in this swing "
           f"({n_gc} in all), by first spike", "k")
    raster(axes[1], sc, t_ms, f"stellate cells: {sc.shape[1]} of the {sc_active} that fire "
           f"({config.encoding.n_stellate} in all)", "tab:blue")
    raster(axes[2], after["spikes"][0], t_ms, f"Purkinje cells after {after['trial']} trials "
           f"(α = {alpha_after:.2f} /s); grey: each state PC's AB signal; dashed: most likely release",
           "tab:red", labels)
    for j in range(after["state_ab"].shape[-1]):
        axes[2].plot(t_ms, j + 0.6 + 0.8 * after["state_ab"][0, :, j], color="0.6", lw=0.8, zorder=0)
    axes[2].axvline(float(t_ms[after["release_probability"][0].argmax()]), color="0.4", lw=0.8, ls="--")
    raster(axes[3], before["spikes"][0], t_ms, f"Purkinje cells before training (zero weights, "
           f"α = {alpha_before:g} /s): release PC silent, state PCs tonic at their bias", "tab:red", labels)
    axes[-1].set_xlabel("time in swing (ms; 0 = arm vertical)")
    fig.suptitle(f"Spike rasters of one learner (seed {args.seed}), granule and stellate over the swing "
                 f"at α = {alpha_after:.2f} /s, dt = {config.dt_s * 1e3:g} ms", fontsize=10)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=130)
    rates = after["spikes"][0].sum(0) / (t_ms.numel() * config.dt_s)
    print(f"wrote {args.out}: PC rates after {after['trial']} trials (Hz): "
          + ", ".join(f"{name} {float(r):.0f}" for name, r in zip(labels, rates)))


if __name__ == "__main__":
    main()
