"""The robustness study's figure: a panel per grid, conditions down, final hit rate across; per
mechanism a labelled marker at the median with its inter-quartile bar and a dot at the worst
learner; the baseline shaded and the thresholds drawn as labelled lines."""

from __future__ import annotations

from pathlib import Path

THRESHOLDS = ((0.90, "every condition ≥ 0.90: the robustness target", "tab:red"),
              (0.85, "every target height ≥ 0.85", "tab:orange"))
"""(hit rate, what the line stands for, colour) of each dotted line"""
MARKERS = "os^Dv<>p"


def figure(rows: list[dict], grids: list[dict], mechanisms: list[str], path: Path) -> None:
    """Draw ``rows`` (the study's runs) into ``path`` (PNG, written atomically)."""
    fig = build_figure(rows, grids, mechanisms)
    tmp = path.with_name(path.stem + ".tmp" + path.suffix)
    fig.savefig(tmp, dpi=150)
    tmp.replace(path)


def build_figure(rows: list[dict], grids: list[dict], mechanisms: list[str]):
    """The ``matplotlib.figure.Figure`` of ``rows``: a panel per grid that has runs."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    panels = [(g["name"], [r for r in rows if r["grid"] == g["name"]]) for g in grids]
    panels = [(name, mine) for name, mine in panels if mine]
    longest = max(len(dict.fromkeys(r["condition"] for r in mine)) for _, mine in panels)
    fig = Figure(figsize=(6.5 * len(panels) + 2.5, 0.26 * longest + 2.0), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    for ax, (name, mine) in zip(axes, panels):
        conditions = list(dict.fromkeys(r["condition"] for r in mine))
        by = {(r["condition"], r["mechanism"]): r for r in mine}
        for k, mech in enumerate(mechanisms):
            ys, xs, lo, hi, worst = [], [], [], [], []
            for i, c in enumerate(conditions):
                r = by.get((c, mech))
                if r is None or not r.get("metrics"):
                    continue
                f = r["metrics"]["final_hit"]
                ys.append(i + (k - (len(mechanisms) - 1) / 2) * 0.25)
                xs.append(f["median"])
                lo.append(f["median"] - f["q25"])
                hi.append(f["q75"] - f["median"])
                worst.append(f["min"])
            if not xs:
                continue
            bars = ax.errorbar(xs, ys, xerr=[lo, hi], fmt=MARKERS[k % len(MARKERS)], ms=5, capsize=2,
                               label=f"{mech}: median, IQR")
            ax.plot(worst, ys, ".", ms=3, color=bars[0].get_color(), label=f"{mech}: worst learner")
        shaded = False
        for i, c in enumerate(conditions):
            if any(by[(c, m)].get("baseline") for m in mechanisms if (c, m) in by):
                ax.axhspan(i - 0.5, i + 0.5, color="0.88", zorder=0, label=None if shaded else "baseline (defaults)")
                shaded = True
        for value, text, colour in THRESHOLDS:
            ax.axvline(value, color=colour, ls=":", lw=1, label=f"{value:.2f}: {text}")
        ax.set_yticks(range(len(conditions)), conditions, fontsize=6.5)
        ax.set_ylim(len(conditions) - 0.5, -0.5)
        ax.set_xlim(-0.02, 1.02)
        ax.set_xlabel("final hit rate (last 100 trials; over the condition's learners)")
        ax.set_title(f"grid {name}: one change at a time", fontsize=9)
    handles, labels = axes[0].get_legend_handles_labels()
    for ax in axes[1:]:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    fig.legend(handles, labels, loc="outside right upper", fontsize=7, title="mechanism and lines")
    return fig
