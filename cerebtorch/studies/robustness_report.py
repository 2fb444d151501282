"""The robustness study's outputs: a CSV and a Markdown table of every condition, and a figure of
the final hit rate per condition, one marker per mechanism, the baseline marked."""

from __future__ import annotations

import csv
import math
from pathlib import Path

COLUMNS = ["condition", "mechanism", "learners", "trials", "final_hit_median", "final_hit_q25", "final_hit_q75",
           "final_hit_min", "trials_to_50_median", "never_reached_50", "final_alpha_median", "drift_ms_median",
           "abs_drift_ms_median", "release_spikes_per_trial_median", "min_height_final_hit_median", "wall_s"]


def flat(row: dict) -> dict:
    """One CSV row of a condition's result (empty measures for a config the model refused)."""
    if row["metrics"] is None:
        return {**{c: "" for c in COLUMNS}, "condition": row["condition"], "mechanism": row["mechanism"],
                "learners": row["learners"], "trials": row["trials"], "wall_s": 0.0}
    m = row["metrics"]
    heights = m.get("final_hit_per_height") or {}
    return {"condition": row["condition"], "mechanism": row["mechanism"], "learners": row["learners"],
            "trials": row["trials"], "final_hit_median": m["final_hit"]["median"],
            "final_hit_q25": m["final_hit"]["q25"], "final_hit_q75": m["final_hit"]["q75"],
            "final_hit_min": m["final_hit"]["min"], "trials_to_50_median": m["trials_to_50"]["median"],
            "never_reached_50": m["never_reached_50"], "final_alpha_median": m["final_alpha_per_s"]["median"],
            "drift_ms_median": m["drift_ms"]["median"], "abs_drift_ms_median": m["abs_drift_ms"]["median"],
            "release_spikes_per_trial_median": (m.get("release_spikes_per_trial") or {}).get("median", math.nan),
            "min_height_final_hit_median": min((h["median"] for h in heights.values()), default=math.nan),
            "wall_s": row["wall_s"]}


def write_csv(rows: list[dict], path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(flat(r) for r in rows)
    tmp.replace(path)


def _cell(m: dict) -> str:
    f = m["final_hit"]
    text = f"{f['median']:.2f} [{f['q25']:.2f}, {f['q75']:.2f}] ({f['min']:.2f})"
    heights = m.get("final_hit_per_height")
    if heights:
        text += " · per height " + " / ".join(f"{k} m {v['median']:.2f}" for k, v in heights.items())
    return text


def markdown(rows: list[dict], mechanisms: list[str]) -> str:
    """Rows: conditions; per mechanism the final hit rate median [IQR] (min) and the drift."""
    conditions = list(dict.fromkeys(r["condition"] for r in rows))
    by = {(r["condition"], r["mechanism"]): r for r in rows}
    head = "| condition | " + " | ".join(f"{m}: final hit median [IQR] (min) | {m}: drift ms/kept trial"
                                        for m in mechanisms) + " |"
    lines = [head, "| --- " * (1 + 2 * len(mechanisms)) + "|"]
    for c in conditions:
        cells = []
        for m in mechanisms:
            r = by.get((c, m))
            if r is None or r["metrics"] is None:
                cells += ["refused: " + r["refused"] if r is not None else "—", "—"]
                continue
            d = r["metrics"]["drift_ms"]["median"]
            cells += [_cell(r["metrics"]), "—" if math.isnan(d) else f"{d:+.2f}"]
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def figure(rows: list[dict], mechanisms: list[str], path: Path) -> None:
    """Final hit rate (median, IQR bar) per condition, one marker per mechanism; baseline shaded."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    conditions = list(dict.fromkeys(r["condition"] for r in rows))
    by = {(r["condition"], r["mechanism"]): r for r in rows}
    fig = Figure(figsize=(8.5, 0.28 * len(conditions) + 1.6), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    markers = "os^Dv<>p"
    for k, m in enumerate(mechanisms):
        ys, xs, lo, hi = [], [], [], []
        for i, c in enumerate(conditions):
            r = by.get((c, m))
            if r is None or r["metrics"] is None:
                continue
            f = r["metrics"]["final_hit"]
            ys.append(i + (k - (len(mechanisms) - 1) / 2) * 0.25)
            xs.append(f["median"])
            lo.append(f["median"] - f["q25"])
            hi.append(f["q75"] - f["median"])
        ax.errorbar(xs, ys, xerr=[lo, hi], fmt=markers[k % len(markers)], ms=5, capsize=2, label=m)
    for i, c in enumerate(conditions):
        if any(by[(c, m)]["baseline"] for m in mechanisms if (c, m) in by):
            ax.axhspan(i - 0.5, i + 0.5, color="0.85", zorder=0)
    ax.axvline(0.85, color="tab:red", ls=":", lw=1, label="0.85")
    ax.set_yticks(range(len(conditions)), conditions, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlim(-0.02, 1.02)
    ax.set_xlabel("final hit rate (last 100 trials; median and IQR over learners)")
    ax.set_title("Robustness: one parameter changed at a time (baseline shaded)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, title="mechanism")
    tmp = path.with_name(path.stem + ".tmp" + path.suffix)
    fig.savefig(tmp, dpi=150)
    tmp.replace(path)
