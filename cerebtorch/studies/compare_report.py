"""The comparison's report: its table, learning curves and what each learner learned, from the
runs' ``trials.csv`` and ``snapshots.pt`` and the side-by-side benchmark
(:mod:`cerebtorch.studies.compare` runs them; the measures are :mod:`cerebtorch.analysis.comparison`'s).

The generated part of the page sits between the ``<!-- results -->`` markers; the prose around it
is kept.
"""

from __future__ import annotations

import json
import os
import textwrap
import time
from pathlib import Path

import numpy as np

from cerebtorch.analysis.comparison import (BIN, FINAL_TRIALS, good_intervals_ms, median_iqr, release_cell,
                                            release_vs_window, summarise)
from cerebtorch.studies.pages import write_block

OBSERVED = {"cf_error": "CF error", "too_high": "too high", "height_at_wall_m": "height at wall",
            "window_centre_m": "target height", "window_half_width_m": "window width"}


def _figure(n_rows: int, n_cols: int, size):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt, *plt.subplots(n_rows, n_cols, figsize=size, dpi=110, squeeze=False)


def plot_curves(rows: dict, labels: dict, path: Path) -> None:
    plt, fig, ax = _figure(1, 1, (8, 4.5))
    ax = ax[0, 0]
    for name, row in rows.items():
        curve = row["curve"]                                                      # (B, n_bins)
        x = (np.arange(curve.shape[1]) + 0.5) * BIN
        q25, q75 = np.percentile(curve, [25, 75], axis=0)
        line, = ax.plot(x, curve.mean(0), label=f"{labels[name]} (B={row['learners']})")
        ax.fill_between(x, q25, q75, color=line.get_color(), alpha=0.12, linewidth=0)
    ax.set(xlabel="trial", ylabel=f"hit rate, real target ({BIN}-trial bins)", ylim=(-0.02, 1.02),
           title="mean over learners; band: 25th-75th percentile of learners")
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(alpha=0.3)
    _save(plt, fig, path)


def plot_releases(learned: dict, labels: dict, path: Path) -> None:
    """Per model: the last trials' release times relative to the good window's centre."""
    n = len(learned)
    plt, fig, axes = _figure(1, n, (2.3 * n, 2.6))
    bins = np.arange(-30, 30.5, 1.0)
    for ax, (name, r) in zip(axes[0], learned.items()):
        half = 0.5 * float(np.median(r["window_ms"]))
        ax.axvspan(-half, half, color="tab:green", alpha=0.25, linewidth=0)
        ax.hist(np.clip(r["relative_ms"], bins[0], bins[-1]), bins=bins, color="k", density=True)
        ax.set_title(textwrap.fill(labels[name], 24), fontsize=7)
        ax.set_xlabel("release - window centre (ms)", fontsize=7)
        ax.tick_params(labelsize=6)
    _save(plt, fig, path)


def plot_release_cells(cells: dict, labels: dict, path: Path) -> None:
    """Per spiking model: the release PC's rate across the swing (relative to the window) and its
    excitatory weight distribution after training."""
    plt, fig, axes = _figure(len(cells), 2, (9, 2.3 * len(cells)))
    for (ax_rate, ax_w), (name, c) in zip(axes, cells.items()):
        rel, rate = c["relative_t_ms"], c["rate_hz"]
        for b in range(rate.shape[0]):
            ax_rate.plot(rel[b], rate[b], color="k", alpha=0.15, lw=0.7)
        half = 0.5 * float(np.median(c["window_ms"]))
        ax_rate.axvspan(-half, half, color="tab:green", alpha=0.25, linewidth=0)
        ax_rate.set(xlim=(-60, 60), ylabel="rate (Hz)")
        ax_rate.set_title(f"{labels[name]}: release PC after training", fontsize=8)
        ax_w.hist(c["w_exc"], bins=50, range=(0, 1), color="k", log=True)
        ax_w.set_ylabel("count")
        ax_w.set_title(f"{labels[name]}: excitatory PF weights (all learners)", fontsize=8)
    axes[-1][0].set_xlabel("time - good window centre (ms)")
    axes[-1][1].set_xlabel("weight")
    _save(plt, fig, path)


def _save(plt, fig, path: Path) -> None:
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


def _release_cell(run_dir: Path, target) -> dict | None:
    """The release PC's measures from a run's ``snapshots.pt`` 'after', or None (not spiking)."""
    from cerebtorch.runfiles.run import load_snapshots

    path = run_dir / "snapshots.pt"
    if not path.exists():
        return None
    after = load_snapshots(path).get("after")
    if after is None or "spikes" not in after or "w_exc_release" not in after:
        return None
    t_ms = after["t_s"].double().numpy() * 1e3
    windows = [good_intervals_ms(a, target) for a in after["alpha_per_s"].tolist()[: after["spikes"].shape[0]]]
    cell = release_cell(after, t_ms, windows)
    centres = np.array([0.5 * (iv[0][0] + iv[-1][1]) if iv else np.nan for iv in windows])
    cell["relative_t_ms"] = t_ms[None, :] - centres[:, None]
    cell["window_ms"] = np.array([sum(hi - lo for lo, hi in iv) for iv in windows])
    return cell


def _cost(bench: dict | None, name: str) -> tuple[str, str]:
    if not bench or name not in bench:
        return "n/a", "n/a"
    b = bench[name]
    memory = "n/a" if b.get("marginal_mib_per_learner") is None else f"{b['marginal_mib_per_learner']:.2f}"
    return f"{b['cpu_ms_per_learner_trial']:.2f}", f"{memory} ({b['state_kib_per_learner']:.0f} KiB)"


def table(models, rows: dict, learned: dict, bench: dict | None) -> str:
    head = ("| model | observes | trials to 50 % hits, median [IQR] | never | final hit rate (last 100), "
            "median [IQR] | mean ± sd | releases in the good window (last 100) | median release − window "
            "centre (ms) | release-time IQR (ms) | final gain α (1/s) | CPU ms / learner-trial | "
            "memory / learner, MiB (checkpointed state) | run CPU s / 1000 trials |")
    lines = [head, "|" + " --- |" * 13]
    for m in models:
        r, w = rows[m.name], learned[m.name]
        f = r["final_hit"]
        cpu_ms, memory = _cost(bench, m.name)
        run_cpu = "n/a" if r["cpu_s_per_1000"] is None else f"{r['cpu_s_per_1000']:.0f}"
        observes = ", ".join(OBSERVED.get(o, o) for o in m.observes)
        lines.append(
            f"| {m.label} | {observes} | {median_iqr(r['to50'], '{:.0f}')} | {r['never']}/{r['learners']} | "
            f"{median_iqr(f, '{:.2f}')} | {f.mean():.2f} ± {f.std(ddof=1) if f.size > 1 else 0:.2f} | "
            f"{median_iqr(w['inside'], '{:.2f}')} | {median_iqr(w['offset_ms'], '{:+.1f}')} | "
            f"{median_iqr(r['release_iqr_ms'], '{:.1f}')} | {median_iqr(r['final_alpha_per_s'], '{:.1f}')} | "
            f"{cpu_ms} | {memory} | {run_cpu} |")
    return "\n".join(lines)


def cell_table(models, cells: dict) -> str:
    lines = ["| spiking model | release PC rate in the good window (Hz) | outside it (Hz) | peak rate − window "
             "centre (ms) | silent cells | excitatory weights: median | share > 0.5 | share = 0 |", "|" + " --- |" * 8]
    for m in models:
        c = cells.get(m.name)
        if c is None:
            continue
        w = c["w_exc"]
        lines.append(f"| {m.label} | {median_iqr(c['rate_inside_hz'], '{:.0f}')} | "
                     f"{median_iqr(c['rate_outside_hz'], '{:.1f}')} | {median_iqr(c['peak_offset_ms'], '{:+.0f}')} | "
                     f"{c['silent']}/{len(c['peak_offset_ms'])} | "
                     f"{np.median(w):.3f} | {np.mean(w > 0.5):.3f} | {np.mean(w == 0):.3f} |")
    return "\n".join(lines)


def report(models, runs: dict, bench: dict | None, docs: Path, figures: Path, command: str,
           checkout: Path | None) -> str:
    """Read each run, plot, and write the results block of ``docs``; returns the block."""
    import pandas as pd

    from cerebtorch.runfiles.run import load_config

    labels = {m.name: m.label for m in models}
    rows, learned, cells, sources = {}, {}, {}, []
    for m in models:
        run_dir = runs[m.name]
        timing_path = run_dir / "compare_timing.json"
        timing = json.loads(timing_path.read_text()) if timing_path.exists() else None
        df = pd.read_csv(run_dir / "trials.csv")
        target = load_config(run_dir).target
        rows[m.name], learned[m.name] = summarise(df, timing), release_vs_window(df, target)
        cell = _release_cell(run_dir, target)
        if cell is not None:
            cells[m.name] = cell
        load = "" if timing is None else f", load average {timing.get('load_average_at_end', float('nan')):.1f} at its end"
        sources.append(f"- `{m.name}` ({_rel(m.config, checkout)}): `{_rel(run_dir, checkout)}/trials.csv`{load}")
    plot_curves(rows, labels, figures / "comparators_learning_curves.png")
    plot_releases(learned, labels, figures / "comparators_releases.png")
    if cells:
        plot_release_cells(cells, labels, figures / "comparators_release_pc.png")
    link = lambda name: os.path.relpath(figures / name, docs.parent)
    first = next(iter(rows.values()))
    cond = (bench or {}).get("_conditions", {})
    bench_note = ("no benchmark" if not cond else
                  f"CPU ms / learner-trial: one side-by-side benchmark (`python -m cerebtorch.bench.learners`), "
                  f"{cond['n_learners']} learners per model, median of {cond['repeats']} repeats of "
                  f"{cond['n_trials']} trials, one torch thread, load average {cond['load_average']:.1f}; memory: "
                  f"growth of the peak resident set over the first trial from 1 to {cond.get('memory_learners')} "
                  "learners, per extra learner (what learners share, a swing's PF traces, counted once)")
    block = "\n".join([
        f"Generated by `{command}` on {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}: "
        f"{first['learners']} learners (seeds 0..{first['learners'] - 1}) x {first['trials']} trials per model.",
        "", f"![learning curves]({link('comparators_learning_curves.png')})", "",
        table(models, rows, learned, bench), "",
        f"Trials to 50 % hits: over the learners that got there; 'never' counts those that did not. Releases "
        f"in the good window: the share of each learner's last {FINAL_TRIALS} releases inside the exact good "
        "window at its final gain; median release − window centre: where they sit in it (negative: early). "
        f"{bench_note}. Run CPU s: the whole `cerebtorch fit` subprocess, start-up included.", "",
        "What each learned: the last releases against the good window (green; all learners pooled), "
        "and for the spiking learners the release PC after training (the rates of Fig. 3E, the weights of "
        "Fig. 3D; from `snapshots.pt`).", "",
        f"![release times]({link('comparators_releases.png')})", "",
        *([cell_table(models, cells), "", f"![release PC]({link('comparators_release_pc.png')})", ""] if cells else []),
        "Runs:", *sources,
    ])
    write_block(docs, block, "Comparators and ablations")
    return block


def _rel(path: Path, checkout: Path | None) -> str:
    try:
        return str(Path(path).resolve().relative_to(checkout)) if checkout else str(path)
    except ValueError:
        return str(path)
