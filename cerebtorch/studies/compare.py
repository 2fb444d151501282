r"""Run the cerebellar model, its two ablations and the two comparators on the same seeds, and
write the comparison into ``docs/comparators.md``.

    python -m cerebtorch.studies.compare                 # all five, 32 learners x 1000 trials
    python -m cerebtorch.studies.compare --jobs 2        # two runs at a time
    python -m cerebtorch.studies.compare --report-only   # re-write the report from the runs

Each model is the real entry point, ``cerebtorch fit --config configs/compare/<name>.yaml``, in a
subprocess (so each run is exactly what a user gets, with its own TensorBoard events,
``trials.csv`` and checkpoint under ``<root>/<name>/version_<N>``); its wall and CPU time are kept
in ``compare_timing.json`` next to ``trials.csv``. The report is made from ``trials.csv`` alone:

- learning curves: the hit rate on the real target per 10-trial bin, mean over learners and the
  band between the 25th and 75th percentile of the learners, all models on one plot;
- per learner: trials to 50 % hits (the first trial at which the hit rate of the trailing 50
  trials is >= 0.5; 'never' counted), final hit rate (the last 100 trials), final window
  half-width and torque gain (the last trial's), and the spread of its release times over the
  last 100 trials (IQR, ms: robust to the uniform floor's outliers); each as median [IQR] over
  learners;
- wall and CPU time per 1000 trials of the batched run (one number per run, not per learner).

The generated part of ``docs/comparators.md`` sits between the ``<!-- results -->`` markers; the
prose around it is kept.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

MODELS = ("cerebellum", "cf_ltd", "no_cf_forgetting", "gradient", "reinforce")
"""config names under configs/compare, in report order"""
LABELS = {"cerebellum": "cerebellum (full model)", "cf_ltd": "CF-LTD only (Marr-Albus)",
          "no_cf_forgetting": "AB LTP, no CF forgetting", "gradient": "gradient (backprop, sees miss)",
          "reinforce": "REINFORCE (sees CF only)"}
OBSERVES = {"cerebellum": "CF error, too high", "cf_ltd": "CF error, too high",
            "no_cf_forgetting": "CF error, too high",
            "gradient": "CF error, too high, height at wall, target height + arm/ballistics model",
            "reinforce": "CF error, too high"}
ROOT = Path(__file__).resolve().parents[2]
BEGIN, END = "<!-- results -->", "<!-- /results -->"
CRITERION_WINDOW, CRITERION_LEVEL, BIN = 50, 0.5, 10


# ---------------------------------------------------------------------- metrics (pure)
def hit_matrix(df) -> np.ndarray:
    """trials.csv frame -> (B, N) real-target hits, learners by id, trials in order."""
    table = df.pivot(index="learner", columns="trial", values="hit").sort_index()
    return table.to_numpy(dtype=np.float64)


def trials_to_criterion(hits: np.ndarray, window: int = CRITERION_WINDOW, level: float = CRITERION_LEVEL
                        ) -> np.ndarray:
    """(B, N) hits -> (B,) the first trial number (1-based) at which the mean of the trailing
    ``window`` trials is >= ``level``; NaN where it never is (or fewer than ``window`` trials)."""
    B, N = hits.shape
    out = np.full(B, np.nan)
    if N < window:
        return out
    c = np.cumsum(np.concatenate([np.zeros((B, 1)), hits], axis=1), axis=1)
    trailing = (c[:, window:] - c[:, :-window]) / window              # (B, N - window + 1): ends at trial window..N
    reached = trailing >= level - 1e-12
    first = reached.argmax(axis=1)
    ok = reached.any(axis=1)
    out[ok] = first[ok] + window
    return out


def binned(hits: np.ndarray, width: int = BIN) -> np.ndarray:
    """(B, N) -> (B, N // width) mean per bin of ``width`` trials."""
    B, N = hits.shape
    n = N // width
    return hits[:, :n * width].reshape(B, n, width).mean(-1)


def median_iqr(values: np.ndarray, fmt: str = "{:.3g}") -> str:
    """'median [q25, q75]' of the finite values (or 'n/a')."""
    v = values[np.isfinite(values)]
    if v.size == 0:
        return "n/a"
    q25, q50, q75 = np.percentile(v, [25, 50, 75])
    return f"{fmt.format(q50)} [{fmt.format(q25)}, {fmt.format(q75)}]"


def summarise(df, timing: dict | None = None) -> dict:
    """One model's row of the table from its trials.csv frame (and its timing)."""
    hits = hit_matrix(df)
    B, N = hits.shape
    to50 = trials_to_criterion(hits)
    final = hits[:, max(0, N - 100):].mean(1)
    last = df[df.trial == df.trial.max()].sort_values("learner")
    late = df[df.trial > df.trial.max() - 100]
    spread = late.groupby("learner").release_time_ms.quantile([0.25, 0.75]).unstack().sort_index()
    release_iqr = (spread[0.75] - spread[0.25]).to_numpy(np.float64)    # robust to the floor's outliers
    per_1000 = lambda s: None if timing is None else s * 1000.0 / N
    return {
        "learners": B, "trials": N,
        "to50": to50, "never": int(np.isnan(to50).sum()),
        "final_hit": final,
        "final_half_width_m": last.window_half_width_m.to_numpy(np.float64),
        "final_alpha_per_s": last.alpha_per_s.to_numpy(np.float64),
        "release_iqr_ms": release_iqr,
        "wall_s_per_1000": per_1000(timing["wall_s"]) if timing else None,
        "cpu_s_per_1000": per_1000(timing["cpu_s"]) if timing else None,
        "curve": binned(hits),
    }


# ---------------------------------------------------------------------- runs
def run_model(name: str, root: Path, n_learners: int, n_trials: int, seed: int) -> Path:
    """``cerebtorch fit --config configs/compare/<name>.yaml`` in a subprocess -> its run dir."""
    cmd = [sys.executable, "-m", "cerebtorch", "fit", "--config", str(ROOT / "configs" / "compare" / f"{name}.yaml"),
           "--run.root", str(root), "--model.n_learners", str(n_learners), "--model.n_trials", str(n_trials),
           "--model.seed", str(seed)]
    # one thread per run unless told otherwise: on a small shared CPU torch's thread pool
    # spinning against other work costs far more than it gains for these small tensors
    env = {"OMP_NUM_THREADS": "1", **os.environ, "PYTHONWARNINGS": "ignore"}
    commit = subprocess.run(["git", "describe", "--always", "--dirty"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip() or None
    start = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    out = proc.stdout.read()
    _, status, usage = os.wait4(proc.pid, 0)            # reap it ourselves: its own CPU time
    proc.returncode = os.waitstatus_to_exitcode(status)
    proc.stdout.close()
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise RuntimeError(f"{name}: cerebtorch fit failed ({proc.returncode}):\n{out[-4000:]}")
    match = re.search(r"run directory: (.+)", out)
    if not match:
        raise RuntimeError(f"{name}: no run directory in the output:\n{out[-4000:]}")
    run_dir = Path(match.group(1).strip())
    cpu = usage.ru_utime + usage.ru_stime
    (run_dir / "compare_timing.json").write_text(json.dumps(
        {"wall_s": wall, "cpu_s": cpu, "omp_num_threads": env["OMP_NUM_THREADS"], "git": commit,
         "n_learners": n_learners, "n_trials": n_trials, "seed": seed, "load_average_at_end": os.getloadavg()[0], "command": " ".join(cmd[1:])}, indent=1))
    print(f"{name}: {wall:.0f} s wall -> {run_dir}", flush=True)
    return run_dir


def latest_run(root: Path, name: str) -> Path | None:
    """The highest ``version_<N>`` under ``root/name`` that holds a trials.csv."""
    versions = sorted((int(p.name.split("_")[1]), p) for p in (root / name).glob("version_*")
                      if p.name.split("_")[1].isdigit() and (p / "trials.csv").exists())
    return versions[-1][1] if versions else None


# ---------------------------------------------------------------------- report
def plot_curves(rows: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=120)
    for name, row in rows.items():
        curve = row["curve"]                                                      # (B, n_bins)
        x = (np.arange(curve.shape[1]) + 0.5) * BIN
        q25, q75 = np.percentile(curve, [25, 75], axis=0)
        line, = ax.plot(x, curve.mean(0), label=f"{LABELS.get(name, name)} (B={row['learners']})")
        ax.fill_between(x, q25, q75, color=line.get_color(), alpha=0.15, linewidth=0)
    ax.set_xlabel("trial")
    ax.set_ylabel(f"hit rate, real target ({BIN}-trial bins)")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title("mean over learners; band: 25th-75th percentile of learners")
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


def table(rows: dict) -> str:
    head = ("| model | observes | trials to 50 % hits, median [IQR] | never | final hit rate (last 100), "
            "median [IQR] | mean ± sd | final window half-width (m) | final gain α (1/s) | "
            "release-time IQR, last 100 (ms) | wall s / 1000 trials | CPU s / 1000 trials |")
    lines = [head, "|" + " --- |" * 11]
    for name, r in rows.items():
        f = r["final_hit"]
        wall = "n/a" if r["wall_s_per_1000"] is None else f"{r['wall_s_per_1000']:.0f}"
        cpu = "n/a" if r["cpu_s_per_1000"] is None else f"{r['cpu_s_per_1000']:.0f}"
        lines.append(
            f"| {LABELS.get(name, name)} | {OBSERVES.get(name, '?')} | {median_iqr(r['to50'], '{:.0f}')} | "
            f"{r['never']}/{r['learners']} | {median_iqr(f, '{:.2f}')} | {f.mean():.2f} ± {f.std(ddof=1) if f.size > 1 else 0:.2f} | "
            f"{median_iqr(r['final_half_width_m'], '{:.3f}')} | {median_iqr(r['final_alpha_per_s'], '{:.1f}')} | "
            f"{median_iqr(r['release_iqr_ms'], '{:.1f}')} | {wall} | {cpu} |")
    return "\n".join(lines)


def report(runs: dict, docs: Path, figure: Path, command: str) -> str:
    """Read each run's trials.csv, plot, and write the results block of ``docs``; returns it."""
    import pandas as pd

    rows, sources = {}, []
    for name, run_dir in runs.items():
        timing_path = run_dir / "compare_timing.json"
        timing = json.loads(timing_path.read_text()) if timing_path.exists() else None
        rows[name] = summarise(pd.read_csv(run_dir / "trials.csv"), timing)
        load = "" if timing is None else f", load average {timing.get('load_average_at_end', float('nan')):.1f} at its end"
        sources.append(f"- `{name}`: `{_rel(run_dir)}/trials.csv`{load}")
    plot_curves(rows, figure)
    first = next(iter(rows.values()))
    block = "\n".join([
        BEGIN,
        f"Generated by `{command}` on {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}: "
        f"{first['learners']} learners (seeds 0..{first['learners'] - 1}) x {first['trials']} trials per model "
        "(each run's own command, thread count and load are in its `compare_timing.json`).",
        "",
        f"![learning curves]({os.path.relpath(figure, docs.parent)})",
        "",
        table(rows),
        "",
        "Trials to 50 % hits: over the learners that got there; 'never' counts those that did not within "
        "the run. Final window and gain: the last trial's. Times: the whole batched run "
        f"({first['learners']} learners at once) in a `cerebtorch fit` subprocess, start-up included, "
        "on a shared 2-core CPU machine (other work was running; compare across rows with care).",
        "",
        "Runs:",
        *sources,
        END,
    ])
    text = docs.read_text() if docs.exists() else "# Comparators and ablations\n\n"
    if BEGIN in text and END in text:
        text = text[:text.index(BEGIN)] + block + text[text.index(END) + len(END):]
    else:
        text = text.rstrip() + "\n\n## Results\n\n" + block + "\n"
    docs.parent.mkdir(parents=True, exist_ok=True)
    docs.write_text(text)
    return block


def _rel(path: Path) -> str:
    try:
        return str(Path(path).resolve().relative_to(ROOT))
    except ValueError:
        return str(path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cerebtorch.studies.compare", description=__doc__.split("\n\n")[0])
    parser.add_argument("--models", nargs="+", default=list(MODELS), choices=MODELS)
    parser.add_argument("--root", type=Path, default=ROOT / "runs" / "compare", help="run.root of the runs")
    parser.add_argument("--n-learners", type=int, default=32)
    parser.add_argument("--n-trials", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0, help="learner b gets seed + b, in every model")
    parser.add_argument("--jobs", type=int, default=1, help="runs at a time")
    parser.add_argument("--docs", type=Path, default=ROOT / "docs" / "comparators.md")
    parser.add_argument("--figure", type=Path, default=ROOT / "docs" / "figures" / "comparators_learning_curves.png")
    parser.add_argument("--report-only", action="store_true", help="no runs: report the latest run of each model")
    args = parser.parse_args(argv)
    if args.n_learners < 32 and not args.report_only:
        print("note: fewer than 32 learners per model", file=sys.stderr)
    if args.report_only:
        runs = {m: latest_run(args.root, m) for m in args.models}
        missing = [m for m, r in runs.items() if r is None]
        if missing:
            print(f"no finished run under {args.root} for {missing}", file=sys.stderr)
            return 1
    else:
        with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            futures = {m: pool.submit(run_model, m, args.root, args.n_learners, args.n_trials, args.seed)
                       for m in args.models}
            runs = {m: f.result() for m, f in futures.items()}
    command = "python -m cerebtorch.studies.compare " + " ".join(argv if argv is not None else sys.argv[1:])
    print(report(runs, args.docs, args.figure, command.strip()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
