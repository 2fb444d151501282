# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 04 — Comparators
#
# The paper's model against its ablations and against learners that are not a cerebellum, each run
# through the real CLI with the same number of learners and trials:
#
# | condition | config | what differs |
# |---|---|---|
# | cerebellum | `configs/compare/cerebellum.yaml` | the paper's model: AB–PF LTP, CF discards a miss's learning |
# | cf_ltd | `configs/compare/cf_ltd.yaml` | classic Marr–Albus: no AB LTP, the CF depresses the fibres active at a miss |
# | no_cf_forgetting | `configs/compare/no_cf_forgetting.yaml` | AB LTP kept from every throw (CF ignored) |
# | gradient | `configs/compare/gradient.yaml` | a network trained by backpropagation through the throw |
# | reinforce | `configs/compare/reinforce.yaml` | a policy trained by REINFORCE on hit / miss |
# | surrogate | `configs/compare/surrogate.yaml` | the same spiking release PC, trained end to end by BPTT with a surrogate spike derivative on the expected miss |
# | surrogate_cf | `configs/compare/surrogate_cf.yaml` | the same spiking release PC, BPTT of a REINFORCE loss on hit / miss only |
#
# Learning curves (hit rate vs trial, mean and range over learners) and a table: trials to 50 %
# hits, final hit rate, final target window and gain, all from `trials.csv`.
#
# **Parameters.** With `COMPARE_ROOT = None` each condition is run here in a temporary folder
# (`N_LEARNERS` × `N_TRIALS`, a few minutes at most on 2 CPU cores; a condition whose config is not
# in the checkout is skipped with a note). For the paper-sized comparison set `N_TRIALS = 1000`,
# `N_LEARNERS = 32` (long), or run the configs yourself
# (`cerebtorch fit --config configs/compare/<name>.yaml --run.root runs/compare --run.name <name>`)
# and set `COMPARE_ROOT = "runs/compare"`: the notebook then reads the newest
# `<COMPARE_ROOT>/<name>/version_*` of each condition.

# %% tags=["parameters"]
COMPARE_ROOT = None     # folder holding <name>/version_*/trials.csv; None: run the conditions here
N_TRIALS = 40           # used only when COMPARE_ROOT is None
N_LEARNERS = 4
CONDITIONS = ["cerebellum", "cf_ltd", "no_cf_forgetting", "gradient", "reinforce", "surrogate", "surrogate_cf"]
MAX_PARALLEL = 2        # runs at a time when running them here (each uses one core)
RUN_ROOT = None         # where runs made here go; None: a temporary folder, removed with the kernel

# %%
# %matplotlib inline
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from IPython.display import display

from cerebtorch.analysis.script_figures import figures_to_files
from cerebtorch.physics import good_window
from cerebtorch.runfiles.run import load_trials
from cerebtorch.analysis.comparison import (CRITERION_WINDOW, hit_matrix, median_iqr, release_cell,
                                            release_vs_window, trials_to_criterion)
from cerebtorch.runfiles.run import load_snapshots
from cerebtorch.studies.compare import latest_run

# As a script (python notebooks/04_comparators.py) the figures are saved to files, each path printed.
display = figures_to_files(globals().get("__file__"), display)



def find_repo_root() -> Path:
    """The cerebtorch checkout: walk up from the working directory to its pyproject.toml
    (falling back to the installed package's location, for a copy of the notebook elsewhere)."""
    import cerebtorch

    starts = [Path.cwd().resolve(), Path(cerebtorch.__file__).resolve().parent]
    for start in starts:
        for d in (start, *start.parents):
            toml = d / "pyproject.toml"
            if toml.is_file() and 'name = "cerebtorch"' in toml.read_text() and (d / "configs").is_dir():
                return d
    raise FileNotFoundError("cannot find the cerebtorch repository (pyproject.toml and configs/); "
                            "start the notebook inside the checkout")


def start_fit(config: Path, run_root: Path, name: str, n_trials: int, n_learners: int, *extra: str) -> dict:
    """Start ``cerebtorch fit`` (the real CLI) in a subprocess; its output goes to <run_root>/<name>.log."""
    out = Path(run_root) / name
    out.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, "-m", "cerebtorch", "fit", "--config", str(config),
           "--model.n_trials", str(n_trials), "--model.n_learners", str(n_learners),
           "--run.root", str(run_root), "--run.name", name, "--run.figures", "false", *extra]
    # what the run logs and saves is the config's trainer.callbacks (their intervals, 100 trials
    # and more, fire at most at the end of a short run; the checkpoint and snapshots at its end)
    # one torch thread per run: these tensors are small, and a thread pool spinning on a busy
    # CPU costs more than it gains
    env = {"OMP_NUM_THREADS": "1", **os.environ, "PYTHONWARNINGS": "ignore"}
    log = open(Path(run_root) / f"{name}.log", "w")
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=log, stderr=subprocess.STDOUT, text=True)
    return {"name": name, "proc": proc, "log": log, "out": out, "before": set(out.glob("version_*")),
            "t0": time.time(), "size": f"{n_learners} learners x {n_trials} trials"}


def finish_fit(job: dict) -> Path:
    """Wait for a run started by :func:`start_fit`; returns its run directory."""
    code = job["proc"].wait()
    job["log"].close()
    text = Path(job["log"].name).read_text()
    if code != 0:
        raise RuntimeError(f"{job['name']}: cerebtorch fit failed ({code}):\n{text[-4000:]}")
    new = sorted(set(job["out"].glob("version_*")) - job["before"], key=lambda p: int(p.name.split("_")[1]))
    if not new:
        raise RuntimeError(f"{job['name']}: cerebtorch fit wrote no run directory:\n{text[-4000:]}")
    print(f"{job['name']}: {job['size']} in {time.time() - job['t0']:.0f} s -> {new[-1]}")
    return new[-1]


REPO = find_repo_root()
run_dirs = {}
if COMPARE_ROOT is None:
    _tmp = tempfile.TemporaryDirectory(prefix="cerebtorch-nb04-") if RUN_ROOT is None else None
    root = Path(RUN_ROOT if RUN_ROOT is not None else _tmp.name)
    todo = []
    for name in CONDITIONS:
        config = REPO / "configs" / "compare" / f"{name}.yaml"
        if config.is_file():
            todo.append((name, config))
        else:
            print(f"{name}: skipped, {config.relative_to(REPO)} is not in this checkout")
    running = []
    while todo or running:               # MAX_PARALLEL runs at a time, collected in order
        while todo and len(running) < MAX_PARALLEL:
            running.append(start_fit(todo[0][1], root, todo[0][0], N_TRIALS, N_LEARNERS))
            todo.pop(0)
        job = running.pop(0)
        run_dirs[job["name"]] = finish_fit(job)
else:
    root = Path(COMPARE_ROOT)
    if not root.is_absolute() and not root.exists():
        root = REPO / root
    for name in CONDITIONS:
        found = latest_run(root, name)
        if found is None:
            print(f"{name}: skipped, no {root / name}/version_*/trials.csv")
            continue
        run_dirs[name] = found
print(f"{len(run_dirs)} condition(s):", ", ".join(run_dirs) or "none")

# %% [markdown]
# ## 1. The trials
#
# All conditions' `trials.csv` in one table, with a `condition` column. `hit` is the real target;
# `window_hit` the learner's own (shrinking) target window, the judgement that decides whether a
# trial's learning is kept.

# %%
order = list(run_dirs)
frames = [load_trials(d).assign(condition=name) for name, d in run_dirs.items()]
trials = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(
    columns=["condition", "learner", "trial", "hit", "window_hit", "too_high", "alpha_per_s",
             "gain_level", "window_half_width_m", "height_at_wall_m"])
trials["condition"] = pd.Categorical(trials.condition, categories=order, ordered=True)
display(trials.groupby("condition", observed=True).agg(
    learners=("learner", "nunique"), trials=("trial", "nunique"), hit_rate=("hit", "mean"),
    window_hit_rate=("window_hit", "mean"), too_high_rate=("too_high", "mean")).round(3))

# %% [markdown]
# ## 2. Learning curves
#
# Each learner's hit rate over a trailing window of trials (50 trials in a long run; an eighth of
# the run, at least 5, in a short one), then the mean over learners (line) and the band between
# their 25th and 75th percentiles. Left: the real target; right: the learner's own target window.

# %%
n_trials = int(trials.trial.max()) + 1 if len(trials) else N_TRIALS
WINDOW = min(CRITERION_WINDOW, max(5, n_trials // 8))   # trailing window of the hit rate (trials)
FINAL = min(100, max(n_trials // 4, 1))        # the "final" hit rate: the last FINAL trials


def trailing_rate(trials: pd.DataFrame, window: int, column: str = "hit") -> pd.DataFrame:
    """Adds `rate`: each learner's mean of `column` over its trailing `window` trials
    (NaN until it has `window` trials)."""
    out = trials.sort_values(["condition", "learner", "trial"]).copy()
    out["rate"] = (out.groupby(["condition", "learner"], observed=True)[column]
                   .transform(lambda s: s.astype(float).rolling(window).mean()))
    return out


fig, axes = plt.subplots(1, 2, figsize=(14, 3.8), layout="constrained", sharey=True)
for ax, column in zip(axes, ("hit", "window_hit")):
    curves = trailing_rate(trials, WINDOW, column).dropna(subset=["rate"])
    for name, part in curves.groupby("condition", observed=True):
        stats = part.groupby("trial").rate.quantile([0.25, 0.75]).unstack()
        mean = part.groupby("trial").rate.mean()
        line, = ax.plot(mean.index + 1, mean, lw=2, label=f"{name} ({part.learner.nunique()} learners)")
        ax.fill_between(stats.index + 1, stats[0.25], stats[0.75], color=line.get_color(), alpha=0.2)
    ax.set_xlabel("trial"); ax.set_ylim(0, 1); ax.set_xlim(0, n_trials + 1)
    ax.set_title(f"{'real target' if column == 'hit' else 'target window'}: hit rate over the "
                 f"last {WINDOW} trials")
axes[0].set_ylabel("hit rate"); axes[0].axhline(0.5, color="k", ls=":", lw=1)
if len(run_dirs):
    axes[0].legend(fontsize=8)
plt.show()


# %% [markdown]
# ## 3. The table
#
# Per learner: **trials to 50 % hits**, the first trial at which its hit rate over the trailing
# window above reaches 50 % (missing where it never does); its **final hit rate** over the last
# quarter of the trials (the last 100 in a long run); and its target **window** and torque **gain**
# after the last trial, with the good window that gain gives. The metrics are the comparison's own
# (`cerebtorch.analysis.comparison`, as in `docs/comparators.md`: 50-trial window, last 100 trials)
# for runs of 400 trials or more; shorter runs scale the window down. Then per
# condition: the median [25th, 75th percentile] over learners, and how many learners reached 50 %.

# %%
def per_learner_table(trials: pd.DataFrame, window: int, final: int) -> pd.DataFrame:
    # one row per (condition, learner), with the comparison's own metrics
    # (cerebtorch.analysis.comparison: hit_matrix, trials_to_criterion)
    rows = []
    for name, part in trials.groupby("condition", observed=True):
        hits = hit_matrix(part)                                   # (B, N): learners by id, trials in order
        to50 = trials_to_criterion(hits, window=window)           # (B,) 1-based trial, NaN: never
        last = part[part.trial == part.trial.max()].sort_values("learner")
        for k, row in enumerate(last.itertuples()):
            rows.append({"condition": name, "learner": row.learner, "trials_to_50pct": to50[k],
                         "final_hit_rate": hits[k, -final:].mean(),
                         "final_window_half_width_m": row.window_half_width_m,
                         "final_alpha_per_s": row.alpha_per_s,
                         "final_good_window_ms": good_window(float(row.alpha_per_s)).width_ms})
    return pd.DataFrame(rows)


per_learner = per_learner_table(trials, WINDOW, FINAL)
if len(per_learner):
    g = per_learner.groupby("condition", observed=True)
    summary = pd.DataFrame({
        "learners": g.learner.count(),
        "reached 50 %": g.trials_to_50pct.count(),
        **{label: g[column].agg(lambda s: median_iqr(s.to_numpy(dtype=float)))
           for label, column in (("trials to 50 %", "trials_to_50pct"),
                                 (f"final hit rate (last {FINAL})", "final_hit_rate"),
                                 ("final window ± (m)", "final_window_half_width_m"),
                                 ("final α (1/s)", "final_alpha_per_s"),
                                 ("final good window (ms)", "final_good_window_ms"))},
    })
    print(f"{n_trials} trials per learner; trailing window {WINDOW} trials; median [25 %, 75 %] over learners")
    display(summary)
    display(per_learner.round(3))
else:
    print("no comparator runs to tabulate")


# %% [markdown]
# ## 4. What each learned
#
# Left: each condition's releases over its last quarter of trials (all learners pooled), relative
# to the centre of the exact good window at each learner's final gain (green: the median
# window). Right, for the spiking learners (those whose `snapshots.pt` holds spikes): the release
# PC's smoothed rate after training, one line per learner, against the same window (Fig. 3E), and
# the distribution of its excitatory PF weights (Fig. 3D).

# %%
learned = {name: release_vs_window(trials[trials.condition == name], last=FINAL) for name in order}
cells = {}
for name, run_dir in run_dirs.items():
    snap_path = Path(run_dir) / "snapshots.pt"
    after = load_snapshots(snap_path).get("after") if snap_path.is_file() else None
    if after is not None and "spikes" in after and "w_exc_release" in after:
        t_ms = after["t_s"].double().numpy() * 1e3
        # each learner's exact good window at its final gain (one or two intervals)
        windows = [good_window(float(a)).intervals_ms for a in after["alpha_per_s"].tolist()]
        windows = windows[: after["spikes"].shape[0]]
        cells[name] = (t_ms, windows, release_cell(after, t_ms, windows))

fig, axes = plt.subplots(1, max(len(learned), 1), figsize=(2.4 * max(len(learned), 1), 2.6),
                         layout="constrained", squeeze=False)
for ax, (name, r) in zip(axes[0], learned.items()):
    half = 0.5 * float(np.nanmedian(r["window_ms"])) if len(r["window_ms"]) else 0.0
    ax.axvspan(-half, half, color="tab:green", alpha=0.25, lw=0)
    ax.hist(np.clip(r["relative_ms"], -30, 30), bins=np.arange(-30, 30.5, 1.0), color="k", density=True)
    ax.set_title(name, fontsize=8); ax.set_xlabel("release - window centre (ms)", fontsize=7)
plt.show()
display(pd.DataFrame({name: {"releases in window": median_iqr(r["inside"], "{:.2f}"),
                             "median release - centre (ms)": median_iqr(r["offset_ms"], "{:+.1f}")}
                      for name, r in learned.items()}).T)

if cells:
    fig, axes = plt.subplots(len(cells), 2, figsize=(10, 2.4 * len(cells)), layout="constrained", squeeze=False)
    for (ax_rate, ax_w), (name, (t_ms, windows, cell)) in zip(axes, cells.items()):
        for b, iv in enumerate(windows):
            if iv:
                ax_rate.plot(t_ms - 0.5 * (iv[0][0] + iv[-1][1]), cell["rate_hz"][b], color="k", alpha=0.2, lw=0.7)
        half = 0.5 * float(np.nanmedian([sum(hi - lo for lo, hi in iv) for iv in windows]))
        ax_rate.axvspan(-half, half, color="tab:green", alpha=0.25, lw=0)
        ax_rate.set(xlim=(-100, 100), ylabel="rate (Hz)", title=f"{name}: release PC after training")
        ax_w.hist(cell["w_exc"], bins=50, range=(0, 1), color="k", log=True)
        ax_w.set(title="excitatory PF weights", ylabel="count")
    axes[-1][0].set_xlabel("time - good window centre (ms)"); axes[-1][1].set_xlabel("weight")
    plt.show()
else:
    print("no spiking condition with a snapshots.pt 'after' snapshot")
