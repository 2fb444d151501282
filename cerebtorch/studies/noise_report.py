"""Noise study report: the figures, the Markdown table, the study's files, and merging runs.

A study is the dict :func:`cerebtorch.studies.noise_conditions.assemble` returns plus the run's
metadata (command, sizes, CPU time); it is written as ``noise_study.json`` (strict JSON: NaN and
infinities as null), ``noise_table.md``, ``noise_summary.png`` and ``noise_edge_distance.png``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from cerebtorch.studies.noise_conditions import KINDS, UNITS
from cerebtorch.studies.study_cli import portable
from cerebtorch.validation import ConfigError


def plot(study: dict, out_dir: Path) -> list[Path]:
    """``noise_summary.png`` (hit rate, spreads, gain per kind and level) and
    ``noise_edge_distance.png`` (measured vs uniform edge distance); median and IQR bars."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rows = [("hit_rate", "hit rate, last trials"), ("release_time_sd_ms", "sd release time (ms)"),
            ("release_theta_dot_sd_deg_s", "sd release θ̇ (deg/s)"), ("final_alpha_per_s", "final gain α (1/s)")]
    kinds = list(dict.fromkeys(r["kind"] for r in study["results"]))

    def series(kind, key):
        rs = [r for r in study["results"] if r["kind"] == kind]
        x = np.array([r["level"] for r in rs])
        num = lambda v: math.nan if v is None else float(v)                    # None: no value (JSON)
        s = [{k: num(v) for k, v in r["summary"][key].items()} for r in rs]
        med = np.array([v["median"] for v in s])
        err = np.array([[v["median"] - v["q25"] for v in s], [v["q75"] - v["median"] for v in s]])
        return x, med, err

    paths = []
    fig = Figure(figsize=(3.2 * len(kinds), 2.3 * len(rows)), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(rows), len(kinds), squeeze=False)
    for j, kind in enumerate(kinds):
        for i, (key, label) in enumerate(rows):
            x, med, err = series(kind, key)
            axes[i, j].errorbar(x, med, yerr=err, marker="o", capsize=3)
            axes[i, j].set_ylabel(label)
            if i == len(rows) - 1:
                axes[i, j].set_xlabel(f"{kind} noise ({UNITS[kind]})")
        axes[0, j].set_title(kind)
        axes[0, j].set_ylim(-0.02, 1.02)
    paths.append(out_dir / "noise_summary.png")
    fig.savefig(paths[-1], dpi=110)

    fig = Figure(figsize=(3.2 * len(kinds), 2.8), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(kinds), squeeze=False)[0]
    for j, kind in enumerate(kinds):
        for key, label in (("edge_distance_inside_ms", "learned releases (inside)"),
                           ("uniform_edge_distance_ms", "uniform over the window")):
            x, med, err = series(kind, key)
            axes[j].errorbar(x, med, yerr=err, marker="o", capsize=3, label=label)
        axes[j].set_xlabel(f"{kind} noise ({UNITS[kind]})")
        axes[j].set_ylabel("distance to window edge (ms)")
        axes[j].set_title(kind)
    axes[0].legend(fontsize=7)
    paths.append(out_dir / "noise_edge_distance.png")
    fig.savefig(paths[-1], dpi=110)
    return paths


TABLE_COLUMNS = (("hit_rate", "hit rate", "{:.2f}"), ("release_time_sd_ms", "sd t_rel (ms)", "{:.2f}"),
                 ("release_theta_sd_deg", "sd θ (deg)", "{:.2f}"),
                 ("release_theta_dot_sd_deg_s", "sd θ̇ (deg/s)", "{:.1f}"),
                 ("inside_window", "inside good window", "{:.2f}"),
                 ("edge_distance_inside_ms", "edge dist. inside (ms)", "{:.2f}"),
                 ("uniform_edge_distance_ms", "uniform (ms)", "{:.2f}"),
                 ("edge_distance_ratio", "ratio", "{:.2f}"), ("final_alpha_per_s", "final α (1/s)", "{:.1f}"),
                 ("final_window_ms", "window W (ms)", "{:.1f}"))


def markdown_table(study: dict) -> str:
    """The study's summary as a Markdown table: median [IQR] across learners per (kind, level)."""
    head = "| noise | level | " + " | ".join(label for _, label, _ in TABLE_COLUMNS) + " |"
    lines = [head, "|" + " --- |" * (2 + len(TABLE_COLUMNS))]
    for r in study["results"]:
        cells = []
        for key, _, fmt in TABLE_COLUMNS:
            v = r["summary"][key]
            if v["median"] is None or (isinstance(v["median"], float) and math.isnan(v["median"])):
                cells.append("–")
            else:
                cells.append(f"{fmt.format(v['median'])} [{fmt.format(v['q25'])}, {fmt.format(v['q75'])}]")
        lines.append(f"| {r['kind']} | {r['level']:g} {r['unit']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def combine(parts: list[Path]) -> dict:
    """One study from several runs' ``noise_study.json`` (e.g. one process per noise kind run side
    by side): same learners, trials, ``last`` and seed required; their results are concatenated,
    CPU times added. Each part ran the noise-free level itself; ``zero_levels_identical`` says
    whether those runs gave the same numbers (they must: same config, same seeds)."""
    studies = [json.loads((Path(p) / "noise_study.json").read_text()) for p in parts]
    keys = ("learners", "trials", "last", "seed")
    for key in keys:
        values = {st[key] for st in studies}
        if len(values) != 1:
            raise ConfigError(f"--combine: the runs differ in {key} ({sorted(values)})")
    results, windows = [], {}
    for st in studies:
        results += st["results"]
        windows.update(st["windows_ms"])
    results.sort(key=lambda r: (KINDS.index(r["kind"]), r["level"]))
    zeros = [r["learners"] for r in results if r["level"] == 0]
    combined = {key: studies[0][key] for key in keys}
    combined.update({
        "results": results, "windows_ms": windows,
        "levels": {k: sorted({r["level"] for r in results if r["kind"] == k}) for k in KINDS
                   if any(r["kind"] == k for r in results)},
        "zero_levels_identical": all(z == zeros[0] for z in zeros),
        "parts": [{"command": " ".join(st["command"].split()[:3] + portable(st["command"].split()[3:])),
                   "cpu_s": st["cpu_s"], "wall_s": st["wall_s"],
                   "torch_threads": st["torch_threads"], "load_average_at_end": st["load_average_at_end"]}
                  for st in studies],
        "cpu_s": float(sum(st["cpu_s"] for st in studies)), "wall_s": float(max(st["wall_s"] for st in studies)),
        "torch": studies[0]["torch"], "python": studies[0]["python"],
    })
    return combined


def write_study(study: dict, out_dir: Path) -> None:
    """noise_study.json, noise_table.md and the figures into ``out_dir``."""
    study = _strict(study)
    plot(study, out_dir)
    (out_dir / "noise_table.md").write_text(markdown_table(study))
    (out_dir / "noise_study.json").write_text(json.dumps(study, indent=1, allow_nan=False))


def _strict(value):
    """JSON-safe copy: NaN and infinities become None (strict JSON has no NaN)."""
    if isinstance(value, dict):
        return {k: _strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_strict(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
