"""Medians over repeated benchmark runs made in one invocation (``cerebtorch bench --repeat N``).

On a shared host one run's ratio moves with the load between its two timings; the same command
repeated, alternating the settings it compares, and reduced to medians, moves much less.
"""

from __future__ import annotations

import statistics

ROW_NUMBERS = ("ms_per_trial", "ms_per_learner_trial", "learner_trials_per_s", "cpu_ms_per_learner_trial",
               "peak_mem_mb", "peak_mem_mb_per_learner", "swing_cache_fill_s", "first_trial_s")
"""the numbers of a paper-model row that :func:`median_rows` reduces"""


def _median(values):
    values = [v for v in values if v is not None]
    return statistics.median(values) if values else None


def median_rows(runs: list[dict]) -> dict:
    """Repeated runs of one (B, threads) worker -> one row: the first run's fields, each number of
    :data:`ROW_NUMBERS` replaced by its median over the runs without an error, the per-run
    ``ms_per_trial`` kept under ``runs_ms_per_trial``; an error row if every run failed."""
    good = [r for r in runs if not r.get("error")]
    if not good:
        return runs[-1]
    row = dict(good[0])
    for key in ROW_NUMBERS:
        row[key] = _median(r.get(key) for r in good)
    row["runs_ms_per_trial"] = [r["ms_per_trial"] for r in good]
    row["repeats"] = len(good)
    return row


def relative_to_best(rows: list[dict]) -> dict:
    """{B: {threads setting: ms_per_trial / the best ms_per_trial at that B}} over rows without error."""
    out: dict = {}
    for r in rows:
        if r.get("ms_per_trial"):
            out.setdefault(r["B"], {})[r["threads_requested"]] = r["ms_per_trial"]
    return {B: {k: v / min(row.values()) for k, v in row.items()} for B, row in out.items()}


def median_peers(runs: list[dict]) -> dict:
    """Repeated :func:`cerebtorch.bench.peers.run_peers` reports -> one report whose ms per
    learner-trial and ratios are the medians over the runs (the ratio's median, not the ratio of
    medians: each ratio is taken within one run, where load hurts both sides alike), with every
    run's ratios kept under ``runs_ratio_to_cerebtorch``."""
    first = runs[0]
    out = dict(first)
    out["ms_per_learner_trial"] = {name: {B: _median(r["ms_per_learner_trial"][name].get(B) for r in runs)
                                          for B in first["batch_sizes"]}
                                   for name in first["ms_per_learner_trial"]}
    out["ratio_to_cerebtorch"] = {name: {B: _median(r["ratio_to_cerebtorch"][name].get(B) for r in runs)
                                         for B in first["batch_sizes"]}
                                  for name in first["ratio_to_cerebtorch"]}
    out["runs_ratio_to_cerebtorch"] = [r["ratio_to_cerebtorch"] for r in runs]
    out["repeats"] = len(runs)
    errors: dict = {}
    for r in runs:
        for name, err in r["errors"].items():
            errors.setdefault(name, err)
    out["errors"] = errors
    return out
