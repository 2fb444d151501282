"""The robustness study's outputs, from its record alone (:func:`cerebtorch.studies.robustness.run`):
``robustness.json``, a CSV of every (grid, condition, mechanism), the Markdown report (per grid: a
summary per mechanism and a row per condition and mechanism, every column explained) and the
figure (a panel per grid, a labelled marker per mechanism, the thresholds labelled).

With a docs page the report replaces the page's generated part (:mod:`cerebtorch.studies.pages`)
and the figure and CSV go to ``figures/`` beside it; the hand-written text stays.
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from statistics import median
from pathlib import Path

from cerebtorch.studies.pages import write_block
from cerebtorch.studies.robustness_figure import THRESHOLDS, figure

COLUMNS = ["grid", "condition", "mechanism", "learners", "trials", "seed", "final_hit_median", "final_hit_q25",
           "final_hit_q75", "final_hit_min", "trials_to_50_median", "never_reached_50", "final_alpha_median",
           "drift_ms_median", "abs_drift_ms_median", "release_spikes_per_trial_median",
           "min_height_final_hit_median", "cost_ms_per_learner_trial", "cost_ratio", "wall_s", "cpu_s", "refused"]
MEANING = (
    "Columns: **final hit** — each learner's hit rate on the real target over its last 100 trials (the last half of a shorter run); the "
    "median over the condition's learners, its inter-quartile range [25 %, 75 %] and the worst learner (min). "
    "**trials to 50 %** — the first trial at which a learner's trailing-50-trial hit rate reaches 0.5, median "
    "over the learners that got there (n/B: how many did). **drift** — ms per kept trial: after a kept trial, "
    "the centre of the next release distribution within 20 ms of the kept release minus that release "
    "(`cerebtorch/task/drift.py`); each learner's median over the second half of its run, then the median over "
    "learners; a drift of one sign walks the releases off the window. **cost** — CPU ms of the trial loop per "
    "learner-trial, measured in the condition's own single-thread process, and its ratio to the first "
    "mechanism's cost on the same condition. *refused*: the model rejects the config itself.")


def _num(v, fmt: str, empty: str = "—") -> str:
    return empty if v is None or (isinstance(v, float) and math.isnan(v)) else fmt.format(v)


def with_cost_ratios(study: dict) -> list[dict]:
    """The study's rows, each with ``cost_ratio``: its cost over the first mechanism's on the same
    grid and condition (None where either is missing)."""
    first = study["mechanisms"][0]
    base = {(r["grid"], r["condition"]): r.get("cost_ms_per_learner_trial")
            for r in study["runs"] if r["mechanism"] == first}
    out = []
    for r in study["runs"]:
        b, c = base.get((r["grid"], r["condition"])), r.get("cost_ms_per_learner_trial")
        out.append({**r, "cost_ratio": c / b if b and c else None})
    return out


def flat(row: dict) -> dict:
    """One CSV row (empty measures for a config the model refused)."""
    out = {c: "" for c in COLUMNS}
    out.update({k: row.get(k) for k in ("grid", "condition", "mechanism", "learners", "trials", "seed", "wall_s",
                                        "cpu_s", "cost_ms_per_learner_trial", "cost_ratio")})
    out["refused"] = row.get("refused") or ""
    m = row.get("metrics")
    if m is None:
        return out
    heights = m.get("final_hit_per_height") or {}
    out.update({"final_hit_median": m["final_hit"]["median"], "final_hit_q25": m["final_hit"]["q25"],
                "final_hit_q75": m["final_hit"]["q75"], "final_hit_min": m["final_hit"]["min"],
                "trials_to_50_median": m["trials_to_50"]["median"], "never_reached_50": m["never_reached_50"],
                "final_alpha_median": m["final_alpha_per_s"]["median"], "drift_ms_median": m["drift_ms"]["median"],
                "abs_drift_ms_median": m["abs_drift_ms"]["median"],
                "release_spikes_per_trial_median": (m.get("release_spikes_per_trial") or {}).get("median", math.nan),
                "min_height_final_hit_median": min((h["median"] for h in heights.values()), default=math.nan)})
    return out


def write_csv(rows: list[dict], path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(flat(r) for r in rows)
    tmp.replace(path)


def _final(m: dict) -> str:
    f = m["final_hit"]
    text = f"{f['median']:.2f} [{f['q25']:.2f}, {f['q75']:.2f}]"
    heights = m.get("final_hit_per_height")
    if heights:
        text += " · per height " + " / ".join(f"{k} m {v['median']:.2f}" for k, v in heights.items())
    return text


def summary_table(rows: list[dict], mechanisms: list[str]) -> list[str]:
    """Per mechanism: coverage at the thresholds, the worst condition, speed and cost."""
    lines = ["| mechanism | conditions run (refused) | final hit ≥ 0.90 | ≥ 0.85 | worst condition: median (min) | "
             "median final hit | trials to 50 %: defaults / median over conditions | cost ms / learner-trial "
             "at the defaults (ratio to the first) |", "| --- " * 8 + "|"]
    for mech in mechanisms:
        mine = [r for r in rows if r["mechanism"] == mech]
        ran = [r for r in mine if r.get("metrics")]
        if not ran:
            continue
        finals = [r["metrics"]["final_hit"]["median"] for r in ran]
        worst = min(ran, key=lambda r: r["metrics"]["final_hit"]["median"])
        base = next((r for r in ran if r.get("baseline")), None)
        speed = [r["metrics"]["trials_to_50"]["median"] for r in ran
                 if not math.isnan(r["metrics"]["trials_to_50"]["median"])]
        mid = median(speed) if speed else math.nan
        fmed = median(finals)
        cost = "—" if base is None else (f"{_num(base.get('cost_ms_per_learner_trial'), '{:.2f}')} "
                                         f"({_num(base.get('cost_ratio'), '{:.2f}×')})")
        lines.append(
            f"| {mech} | {len(ran)} ({len(mine) - len(ran)}) | {sum(f >= 0.90 for f in finals)} of {len(ran)} | "
            f"{sum(f >= 0.85 for f in finals)} of {len(ran)} | {worst['condition']}: "
            f"{worst['metrics']['final_hit']['median']:.2f} ({worst['metrics']['final_hit']['min']:.2f}) | "
            f"{fmed:.2f} | {_num(base['metrics']['trials_to_50']['median'] if base else None, '{:.0f}')} / "
            f"{_num(mid, '{:.0f}')} | {cost} |")
    return lines


def condition_table(rows: list[dict]) -> list[str]:
    lines = ["| condition | mechanism | final hit median [IQR] | min | trials to 50 % (n/B) | drift ms / kept trial | "
             "cost ms / learner-trial (ratio) |", "| --- " * 7 + "|"]
    for r in rows:
        m = r.get("metrics")
        if m is None:
            lines.append(f"| {r['condition']} | {r['mechanism']} | refused: {r.get('refused') or 'not run'} | | | | |")
            continue
        t = m["trials_to_50"]
        lines.append(
            f"| {r['condition']} | {r['mechanism']} | {_final(m)} | {m['final_hit']['min']:.2f} | "
            f"{_num(t['median'], '{:.0f}')} ({r['learners'] - m['never_reached_50']}/{r['learners']}) | "
            f"{_num(m['drift_ms']['median'], '{:+.2f}')} | {_num(r.get('cost_ms_per_learner_trial'), '{:.2f}')} "
            f"({_num(r.get('cost_ratio'), '{:.2f}×')}) |")
    return lines


def markdown(study: dict, figure_link: str) -> str:
    """The report: what ran, the figure, and per grid a summary and a row per condition and mechanism."""
    rows = with_cost_ratios(study)
    cpu = sum(r.get("cpu_s") or 0.0 for r in rows)
    lines = [f"Generated by `{study['command']}` on {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; "
             f"{len(rows)} runs, {cpu:.0f} CPU s of conditions in all (stored results included).", "",
             f"![final hit rate per condition, a panel per grid]({figure_link})", "",
             "Markers: the median final hit rate over a condition's learners, bars its inter-quartile range, a "
             "small dot its worst learner; shaded: the grid's baseline (the defaults); dotted lines: "
             + ", ".join(f"{v:.2f} ({text})" for v, text, _ in THRESHOLDS) + ".", ""]
    for grid in study["grids"]:
        mine = [r for r in rows if r["grid"] == grid["name"]]
        if not mine:
            continue
        n_cond = len(dict.fromkeys(r["condition"] for r in mine))
        seeds = f"seeds {grid['seed']}–{grid['seed'] + grid['learners'] - 1}"
        lines += [f"### Grid `{grid['name']}`", "",
                  f"{n_cond} conditions × {len(dict.fromkeys(r['mechanism'] for r in mine))} mechanisms; each "
                  f"{grid['learners']} learners ({seeds}) × {grid['trials']} trials.", "",
                  *summary_table(mine, study["mechanisms"]), "", *condition_table(mine), ""]
    lines.append(MEANING)
    return "\n".join(lines) + "\n"


def write_report(study: dict, out: Path, docs: Path | None = None) -> None:
    """robustness.json/.csv/.md/.png into ``out``; with ``docs``, also its generated part and
    ``figures/robustness.png`` and ``.csv`` beside it."""
    out.mkdir(parents=True, exist_ok=True)
    rows = with_cost_ratios(study)
    tmp = out / "robustness.json.tmp"
    tmp.write_text(json.dumps(study, indent=1))
    tmp.replace(out / "robustness.json")
    write_csv(rows, out / "robustness.csv")
    figure(rows, study["grids"], study["mechanisms"], out / "robustness.png")
    (out / "robustness.md").write_text("# Robustness study\n\n" + markdown(study, "robustness.png"))
    if docs is not None:
        figures = docs.parent / "figures"
        figures.mkdir(parents=True, exist_ok=True)
        figure(rows, study["grids"], study["mechanisms"], figures / "robustness.png")
        write_csv(rows, figures / "robustness.csv")
        write_block(docs, markdown(study, os.path.relpath(figures / "robustness.png", docs.parent)),
                    "Robustness: does learning hold when a setting moves?")
