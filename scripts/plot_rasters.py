"""Spike rasters of one learner over one swing: granule and stellate samples and the six PCs.

The swing is the paper's at alpha = 30 /s (dt 1 ms). The Purkinje layer is shown twice: with its
untrained (zero) weights, and with a hand-made "trained" set, one instar update committed from a
trial whose release command was at t = -0.05 s (state PCs taught their variables through their
AB inputs, as in the task). Usage::

    .venv/bin/python scripts/plot_rasters.py [--out docs/figures/rasters.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import torch  # noqa: E402

from cerebtorch.network.cerebellum import PurkinjeParams, purkinje_drive, release_ab  # noqa: E402
from cerebtorch.network.encoding import EncodingParams, MossyFibreEncoder  # noqa: E402
from cerebtorch.network.neurons import AdaptiveThresholdState, adaptive_threshold_run  # noqa: E402
from cerebtorch.network.plasticity import PlasticityParams, ab_pf_ltp, commit  # noqa: E402
from cerebtorch.physics.trajectory import paper_torque, paper_trajectory, swing_times  # noqa: E402

DT_S = 0.001
ALPHA_PER_S = 30.0
RELEASE_TIME_S = -0.05


def swing_mossy(t_s: torch.Tensor, alpha_per_s: float) -> torch.Tensor:
    """(T,) times -> (T, 4) mossy values: theta, theta_dot, theta_ddot, torque (the encoder's order)."""
    theta, theta_dot, theta_ddot = paper_trajectory(t_s, alpha_per_s)
    return torch.stack([theta, theta_dot, theta_ddot, paper_torque(theta, theta_ddot)], dim=-1)


def state_ab(t_s, alpha_per_s, enc: EncodingParams, pc: PurkinjeParams) -> torch.Tensor:
    """AB inputs of the state PCs, (T, n_state): a0 + (1 - a0) * variable(t + lead) scaled to its range."""
    names = [v.name for v in enc.variables]
    cols = []
    for cell in pc.state_cells:
        ahead = swing_mossy(torch.clamp(t_s + cell.lead_s, max=float(t_s[-1])), alpha_per_s)
        var = enc.variables[names.index(cell.variable)]
        nu = ((ahead[:, names.index(cell.variable)] - var.low) / (var.high - var.low)).clamp(0, 1)
        cols.append(pc.ab_spontaneous + (1 - pc.ab_spontaneous) * nu)
    return torch.stack(cols, dim=-1)


def pc_spikes(drive: torch.Tensor, pc: PurkinjeParams) -> torch.Tensor:
    """(1, T, n_pc) drive -> spikes, membrane starting at the equilibrium of the first drive."""
    start = AdaptiveThresholdState(drive[:, 0].clone(), torch.full_like(drive[:, 0], pc.neuron.threshold_rest))
    spikes, _ = adaptive_threshold_run(drive, pc.neuron, DT_S, start)[:2]
    return spikes


def raster(ax, spikes: torch.Tensor, t_ms: torch.Tensor, title: str, colour: str, labels=None) -> None:
    """spikes (T, n) -> dots at (time, cell)."""
    steps, cells = torch.nonzero(spikes, as_tuple=True)
    ax.scatter(t_ms[steps], cells, s=2 if spikes.shape[1] > 20 else 8, marker="|" if spikes.shape[1] <= 20 else ".",
               color=colour, linewidths=1.2)
    ax.set_title(title, fontsize=9, loc="left")
    ax.set_ylim(-0.5, spikes.shape[1] - 0.5)
    if labels is not None:
        ax.set_yticks(range(len(labels)), labels, fontsize=7)
    ax.axvline(RELEASE_TIME_S * 1e3, color="0.6", lw=0.8, ls="--")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/figures/rasters.png"))
    parser.add_argument("--n-granule", type=int, default=200, help="granule cells shown")
    args = parser.parse_args(argv)

    enc_p, pc_p, pl_p = EncodingParams(), PurkinjeParams(), PlasticityParams()
    encoder = MossyFibreEncoder(enc_p, DT_S)
    t = swing_times(DT_S)                                                  # (T,) s
    mossy = swing_mossy(t, ALPHA_PER_S).float()[None]                      # (1, T, 4)
    spikes = encoder.spikes(mossy)                                         # (1, T, n_pf)
    traces = encoder.traces(mossy)
    n_gc = enc_p.n_granule
    gran, stel = traces[..., :n_gc].contiguous(), traces[..., n_gc:].contiguous()

    n_pc = pc_p.n_purkinje
    w_exc = torch.zeros(1, n_gc, n_pc)
    w_inh = torch.zeros(1, enc_p.n_stellate, n_pc)
    untrained = pc_spikes(purkinje_drive(gran, stel, w_exc, w_inh, pc_p), pc_p)

    ab = torch.cat([release_ab(t, torch.tensor([RELEASE_TIME_S], dtype=torch.float64), pc_p)[..., None],
                    state_ab(t, ALPHA_PER_S, enc_p, pc_p)[None]], dim=-1).float()   # (1, T, n_pc)
    rate = torch.tensor([pl_p.release_rate_per_s] + [pl_p.state_rate_per_s] * (n_pc - 1))
    keep = torch.ones(1, n_pc, dtype=torch.bool)
    commit(w_exc, ab_pf_ltp(gran, ab, w_exc, rate, DT_S), keep)
    commit(w_inh, ab_pf_ltp(stel, ab, w_inh, rate * pl_p.inhibitory_rate_scale, DT_S, complement=True), keep)
    trained = pc_spikes(purkinje_drive(gran, stel, w_exc, w_inh, pc_p), pc_p)

    # samples: evenly spaced over the cells active in this swing (a swing is a curve through each
    # pair's plane, so most cells, tuned to other gains, stay silent), ordered by first spike
    def sample(cells: torch.Tensor, n: int) -> torch.Tensor:
        active = cells[:, cells.any(0)]                                     # (T, n_active)
        pick = torch.linspace(0, active.shape[1] - 1, min(n, active.shape[1])).round().long()
        chosen = active[:, pick]
        return chosen[:, chosen.argmax(0).argsort()], active.shape[1]

    gc_sample, gc_active = sample(spikes[0, :, :n_gc], args.n_granule)
    sc_sample, sc_active = sample(spikes[0, :, n_gc:], 100)

    labels = ["release"] + [c.variable + (f" +{c.lead_s * 1e3:.0f} ms" if c.lead_s else "") for c in pc_p.state_cells]
    t_ms = t * 1e3
    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True,
                             gridspec_kw={"height_ratios": [3, 1.6, 1, 1]})
    raster(axes[0], gc_sample, t_ms, f"granule cells: {gc_sample.shape[1]} of the {gc_active} active in this swing "
           f"({n_gc} in all), by first spike", "k")
    raster(axes[1], sc_sample, t_ms, f"stellate cells: {sc_sample.shape[1]} of the {sc_active} active "
           f"({enc_p.n_stellate} in all)", "tab:blue")
    raster(axes[2], untrained[0], t_ms, "Purkinje cells, untrained (zero weights)", "tab:red", labels)
    raster(axes[3], trained[0], t_ms,
           f"Purkinje cells after one committed update (release at {RELEASE_TIME_S * 1e3:.0f} ms, dashed)",
           "tab:red", labels)
    axes[-1].set_xlabel("time in swing (ms)")
    fig.suptitle(f"one learner, alpha = {ALPHA_PER_S:g} /s, dt = {DT_S * 1e3:g} ms", fontsize=10)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=130)
    print(f"wrote {args.out}: release PC spikes untrained {int(untrained[0, :, 0].sum())}, "
          f"trained {int(trained[0, :, 0].sum())}")


if __name__ == "__main__":
    main()
