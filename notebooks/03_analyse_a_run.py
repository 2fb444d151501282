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
# # 03 — Analyse a run
#
# Reads a finished `cerebtorch fit` run directory: `trials.csv` (one row per learner and trial),
# the TensorBoard scalars, `snapshots.pt` (the network before, half-way and after training) and
# the resolved `config.yaml`; reproduces the paper's Figs. 3C–F and 4A–D with
# `cerebtorch.analysis.figures`, and compares the learners.
#
# **Parameters.** With `RUN_DIR = None` the notebook first makes a small run itself through the
# real CLI (`configs/tiny.yaml`, `N_LEARNERS` learners × `N_TRIALS` trials, about a minute on 2 CPU
# cores) in a temporary folder. For the paper run, point `RUN_DIR` at the directory
# `bash scripts/main.sh` wrote (e.g. `"runs/paper/version_0"`, 32 learners × 1000 trials), or set
# `CONFIG = "configs/paper.yaml"`, `N_TRIALS = 1000`, `N_LEARNERS = 32` to make it here (minutes).
# A `CEREBTORCH_RUN_DIR` environment variable (the command `cerebtorch fit` prints at the end)
# stands for `RUN_DIR` when that is None.

# %% tags=["parameters"]
RUN_DIR = None          # a run directory (holding trials.csv); None: make a run here
N_TRIALS = 60           # used only when RUN_DIR is None
N_LEARNERS = 4
CONFIG = "configs/tiny.yaml"   # relative to the repository root
RUN_ROOT = None         # where a run made here goes; None: a temporary folder, removed with the kernel

# %%
# %matplotlib inline
import copy
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import torch
from IPython.display import display

from cerebtorch.analysis import figures
from cerebtorch.analysis.good_region import plot_good_region
from cerebtorch.analysis.script_figures import figures_to_files
from cerebtorch.physics import good_window
from cerebtorch.runfiles.run import load_config, load_scalars, load_snapshots, load_trials
from cerebtorch.training.callbacks import DEFAULT_CALLBACKS

# As a script (python notebooks/03_analyse_a_run.py) the figures are saved to files, each path printed.
display = figures_to_files(globals().get("__file__"), display)


RUN_DIR = RUN_DIR or os.environ.get("CEREBTORCH_RUN_DIR")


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


def end_only(n_trials: int) -> list[dict]:
    """The default logging callbacks, with images, histograms and the checkpoint at the last trial."""
    listed = copy.deepcopy(DEFAULT_CALLBACKS)
    for c in listed:
        if c["class_path"].rsplit(".", 1)[1] in ("FigureImages", "WeightHistograms", "RunCheckpoint"):
            c["init_args"]["every_n_trials"] = n_trials
    return listed


def start_fit(config: Path, run_root: Path, name: str, n_trials: int, n_learners: int, *extra: str) -> dict:
    """Start ``cerebtorch fit`` (the real CLI) in a subprocess; its output goes to <run_root>/<name>.log."""
    out = Path(run_root) / name
    out.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, "-m", "cerebtorch", "fit", "--config", str(config),
           "--model.n_trials", str(n_trials), "--model.n_learners", str(n_learners),
           "--run.root", str(run_root), "--run.name", name, "--run.figures", "false",
           # TensorBoard images, histograms and checkpoints only at the end: in a short run they
           # cost as much as the trials themselves (scalars keep the config's interval)
           "--trainer.callbacks", json.dumps(end_only(n_trials)), *extra]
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
if RUN_DIR is None:
    _tmp = None
    if RUN_ROOT is None:
        _tmp = tempfile.TemporaryDirectory(prefix="cerebtorch-nb03-")
    root = Path(RUN_ROOT if RUN_ROOT is not None else _tmp.name)
    run_dir = finish_fit(start_fit(REPO / CONFIG, root, "notebook", N_TRIALS, N_LEARNERS))
else:
    run_dir = Path(RUN_DIR)
    if not run_dir.is_absolute() and not run_dir.exists():
        run_dir = REPO / run_dir
print("run directory:", run_dir)

# %% [markdown]
# ## 1. The trial table
#
# `load_trials` gives `trials.csv` as a DataFrame: for every learner and trial the gain, the
# release time and arm state, the height at the wall, the outcome against the real target (`hit`)
# and against the learner's target window (`window_hit`, which decides whether the trial's
# learning is kept), and how often the release PC fired.

# %%
df = load_trials(run_dir)
config = load_config(run_dir)
snaps = load_snapshots(run_dir)
target = config.target
n_learners, n_trials = df.learner.nunique(), df.trial.nunique()
print(f"{n_learners} learners x {n_trials} trials; snapshots: "
      + ", ".join(f"{k} (trial {v['trial']})" for k, v in snaps.items()))
display(df.head())
display(pd.crosstab(df.learner, df.outcome, normalize="index").round(2))

# %% [markdown]
# ## 2. TensorBoard scalars
#
# `load_scalars` reads the event files: {tag: (steps, values)}, x = trial. Means over learners and
# over the trials since the previous point.

# %%
scalars = load_scalars(run_dir)
print(sorted(scalars))
tags = ["accuracy/hit_rate", "accuracy/window_hit_rate", "accuracy/too_high_rate", "window/half_width_m",
        "arm/gain_alpha_per_s", "release/time_sd_ms"]
fig, axes = plt.subplots(1, len(tags), figsize=(16, 2.6), layout="constrained")
for ax, tag in zip(axes, tags):
    if tag in scalars:
        ax.plot(*scalars[tag], "k.-")
    ax.set_title(tag, fontsize=9); ax.set_xlabel("trial")
plt.show()

# %% [markdown]
# ## 3. The paper's figures
#
# The same panels `cerebtorch figures RUN_DIR` writes, drawn for the median learner (by hit rate
# over the last 100 trials). Note that `tiny.yaml` logs only a few learners' snapshots
# (the `learners` of its `Snapshots` callback); panels that need the network use the first of those when the
# median learner was not kept.

# %%
before, after = snaps["before"], snaps.get("after", snaps.get("during"))
learner = min(figures.representative_learner(df), after["spikes"].shape[0] - 1)
alpha_start = float(torch.as_tensor(before["alpha_per_s"]).double().median())
alpha_end = float(after["alpha_per_s"][learner])
print(f"learner {learner}: α {alpha_start:.2f} -> {alpha_end:.2f} 1/s, good window "
      f"{good_window(alpha_start, target).width_ms:.2f} -> {good_window(alpha_end, target).width_ms:.2f} ms")

# %% [markdown]
# **Fig. 3A–B**: the swing at the first and the final gain, and the good region in state space
# (see `01_physics_and_good_region.ipynb`).

# %%
display(figures.fig_3a((alpha_start, alpha_end)))
display(plot_good_region(None, (alpha_start, alpha_end), target))

# %% [markdown]
# **Fig. 3C**: the release PC's synaptic currents after training. Excitation from the granule cells
# rises where the committed releases happened, so the net drive crosses threshold in (or near) the
# good window (green).

# %%
display(figures.fig_3c(after, learner, target))

# %% [markdown]
# **Fig. 3D**: the release PC's weight distributions. Most synapses stay at the spontaneous AB
# level; the few active at kept releases are potentiated (excitatory) or released from inhibition.

# %%
display(figures.fig_3d(after))

# %% [markdown]
# **Fig. 3E**: the release PC's firing over the swing before, half-way and after training, mean
# over the learners kept in the snapshots: silent at first, concentrated in the good window later.

# %%
display(figures.release_rate_figure(snaps, config))

# %% [markdown]
# **Fig. 3F**: the state PCs learn to estimate the arm's variables (θ, θ̇, θ̈, τ) and to predict the
# torque 20 ms ahead: their firing rate follows their AB signal (R² in the legend).

# %%
display(figures.fig_3f(after, learner))

# %% [markdown]
# **Fig. 4A–B**: the throws released every 2 ms at the first gain (all release times equally likely
# before training), and after training, each throw shaded by its release probability.

# %%
display(figures.fig_4ab(alpha_start, target, None, before["t_s"].numpy(),
                        "4A: throws at 2 ms intervals before training"))
display(figures.fig_4ab(alpha_end, target, after["release_probability"][learner].numpy(), after["t_s"].numpy(),
                        "4B: after training, shaded by release probability"))

# %% [markdown]
# **Fig. 4C–D**: the height at the wall trial by trial (all learners faint, the median one black)
# and its histogram early vs late (the first and the last 100 trials; in a run this short the
# two overlap).

# %%
heights = torch.tensor(df.pivot(index="trial", columns="learner", values="height_at_wall_m").to_numpy())
display(figures.height_figure(heights, target, learner=int(sorted(df.learner.unique()).index(learner))))
display(figures.fig_4d(df, target))

# %% [markdown]
# ## 4. Comparing learners
#
# Every learner is an independent replication (own weights, arm, window, gain and random stream),
# so the spread over learners is the spread over seeds. Per learner: hit rate early and late, how
# often the gain was lowered, the final window and gain; then the learning curve, the gain and the
# window trajectories, and the release times trial by trial.

# %%
late = max(df.trial.max() + 1 - max(n_trials // 4, 1), 0)
last = df.sort_values("trial").groupby("learner").tail(1).set_index("learner")
table = pd.DataFrame({
    "hit rate (all)": df.groupby("learner").hit.mean(),
    f"hit rate (trials >= {late})": df[df.trial >= late].groupby("learner").hit.mean(),
    "window-hit rate": df.groupby("learner").window_hit.mean(),
    "too high": df.groupby("learner").too_high.sum(),
    "final gain level": last.gain_level, "final α (1/s)": last.alpha_per_s,
    "final window ± (m)": last.window_half_width_m,
    "final good window (ms)": [good_window(float(a), target).width_ms for a in last.alpha_per_s],
})
display(table.round(3))
print("mean ± sd over learners:")
display(table.agg(["mean", "std"]).round(3))

# %%
smooth = max(n_trials // 10, 5)
fig, axes = plt.subplots(1, 4, figsize=(17, 3.2), layout="constrained")
for b, part in df.groupby("learner"):
    part = part.sort_values("trial")
    axes[0].plot(part.trial, part.hit.rolling(smooth, min_periods=1).mean(), lw=0.8, alpha=0.5,
                 label=f"each of {df.learner.nunique()} learners" if b == df.learner.min() else None)
    axes[1].plot(part.trial, part.alpha_per_s, lw=1)
    axes[2].plot(part.trial, part.window_half_width_m, lw=1)
    axes[3].plot(part.trial, part.release_time_ms, ".", ms=3)
mean_curve = df.groupby("trial").hit.mean().rolling(smooth, min_periods=1).mean()
axes[0].plot(mean_curve.index, mean_curve, "k", lw=2.5, label="mean")
axes[0].set_title(f"hit rate (running mean over {smooth} trials)"); axes[0].set_ylim(0, 1)
axes[1].set_title("torque gain α (1/s)"); axes[2].set_title("target window half-width (m)")
axes[2].axhline(target.radius_m, color="k", ls=":", lw=1); axes[2].set_yscale("log")
axes[3].set_title("release time (ms)"); axes[3].set_ylim(-250, 250)
for ax in axes: ax.set_xlabel("trial")
axes[0].legend(fontsize=7, loc="lower right"); plt.show()
