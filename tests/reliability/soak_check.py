"""Checks of a (possibly partial) soak run directory; prints the numbers docs/reliability.md quotes.

    python tests/reliability/soak_check.py RUN_DIR      # e.g. runs/soak/version_0

Works on a run still in progress or stopped early (it checks the trials done so far, up to the
last checkpoint), so a prefix of the soak can be reported for exactly what ran.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pandas as pd
import torch

from cerebtorch.runfiles.run import load_scalars, load_trials
from cerebtorch.runfiles.safe_load import safe_torch_load

NUMERIC = ("alpha_per_s", "release_time_ms", "release_angle_deg", "release_velocity_deg_s",
           "height_at_wall_m", "window_half_width_m")


def check_soak(run_dir: str | Path, n_learners: int = 64) -> dict:
    """Assert the soak's guarantees on ``run_dir``; return the measured numbers."""
    run_dir = Path(run_dir)
    ckpt = safe_torch_load(run_dir / "checkpoints" / "last.ckpt", "checkpoint")     # data only, never code
    state = ckpt["state_dict"]
    trials = int(state["task.trial_count"])
    weights = {k: v for k, v in state.items() if k.startswith("task.learner.w_")}
    for k, w in weights.items():
        assert torch.isfinite(w).all(), f"{k} has non-finite values at trial {trials}"
        assert float(w.min()) >= 0.0 and float(w.max()) <= 1.0, f"{k} outside [0, 1]: {float(w.min())}..{float(w.max())}"
    widths = state["task.half_widths_m"] if "task.half_widths_m" in state else state["task.half_width_m"]
    assert torch.isfinite(widths).all()
    extra = state["task._extra_state"]
    assert bool(extra["active"].all()) and not extra["nonfinite_events"], extra["nonfinite_events"]

    df = load_trials(run_dir)
    df = df[df.trial < trials]
    assert len(df) == trials * n_learners, (len(df), trials, n_learners)
    for column in NUMERIC:
        assert df[column].map(math.isfinite).all(), f"trials.csv: non-finite {column}"
    per_trial = df.groupby("trial").size()
    assert (per_trial == n_learners).all() and list(per_trial.index) == list(range(trials))

    scalars = load_scalars(run_dir)
    for tag, (steps, values) in scalars.items():
        assert all(math.isfinite(v) for v in values), f"TensorBoard {tag} has non-finite points"
    steps, rss = scalars["health/rss_mb"]
    _, peak = scalars["health/peak_rss_mb"]
    _, active = scalars["health/active_learners"]
    _, wmin = scalars["health/weight_min"]
    _, wmax = scalars["health/weight_max"]
    assert min(active) == n_learners and min(wmin) >= 0.0 and max(wmax) <= 1.0
    tenth = next(i for i, s in enumerate(steps) if s >= steps[-1] / 10)
    growth_mb = rss[-1] - rss[tenth]
    assert growth_mb < 0.1 * rss[tenth] + 50, f"RSS grew {growth_mb:.0f} MB after the first tenth"
    events = sum(p.stat().st_size for p in run_dir.glob("events.out.tfevents.*"))
    assert events < 200 * trials + 5e6, f"TensorBoard events {events} bytes for {trials} trials"
    return {"trials": trials, "learners": n_learners, "rows": len(df),
            "rss_mb_first": rss[0], "rss_mb_at_tenth": rss[tenth], "rss_mb_last": rss[-1],
            "peak_rss_mb_first": peak[0], "peak_rss_mb_last": peak[-1], "rss_growth_mb": growth_mb,
            "weight_min": min(wmin), "weight_max": max(wmax),
            "hit_rate_last_point": scalars["accuracy/hit_rate"][1][-1],
            "events_bytes": events, "events_bytes_per_trial": events / trials,
            "trials_csv_bytes": (run_dir / "trials.csv").stat().st_size}


def main(argv: list[str]) -> int:
    numbers = check_soak(argv[0], int(argv[1]) if len(argv) > 1 else 64)
    for key, value in numbers.items():
        if value is not None:
            print(f"{key:24s} {value:.6g}" if isinstance(value, float) else f"{key:24s} {value}")
    print("soak checks passed")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
