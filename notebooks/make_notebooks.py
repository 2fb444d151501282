"""Write the analysis notebooks (outputs stripped): ``python notebooks/make_notebooks.py``.

The notebooks are generated from this file so that their code stays reviewable as plain Python;
edit the cells here and re-run it. ``tests/test_notebooks.py`` executes every notebook and checks
that the committed copies carry no outputs.
"""

from __future__ import annotations

from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = Path(__file__).resolve().parent

KERNEL = {"kernelspec": {"display_name": "Python 3 (ipykernel)", "language": "python", "name": "python3"},
          "language_info": {"name": "python"}}


def md(text: str):
    return new_markdown_cell(text.strip("\n"))


def code(text: str, parameters: bool = False):
    cell = new_code_cell(text.strip("\n"))
    if parameters:
        cell.metadata["tags"] = ["parameters"]
    return cell


FIND_ROOT = '''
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
           "--run.root", str(run_root), "--run.name", name, "--run.figures", "false",
           # TensorBoard images, histograms and checkpoints only at the end: in a short run they
           # cost as much as the trials themselves (scalars keep the config's interval)
           "--model.figure_every_n_trials", str(n_trials), "--model.histogram_every_n_trials", str(n_trials),
           "--model.checkpoint_every_n_trials", str(n_trials), *extra]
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
        raise RuntimeError(f"{job['name']}: cerebtorch fit failed ({code}):\\n{text[-4000:]}")
    new = sorted(set(job["out"].glob("version_*")) - job["before"], key=lambda p: int(p.name.split("_")[1]))
    if not new:
        raise RuntimeError(f"{job['name']}: cerebtorch fit wrote no run directory:\\n{text[-4000:]}")
    print(f"{job['name']}: {job['size']} in {time.time() - job['t0']:.0f} s -> {new[-1]}")
    return new[-1]
'''


# ----------------------------------------------------------------------------------------- 01
def notebook_01():
    cells = [
        md("""
# 01 — The arm, the swing and the good release region

The paper's throw: a one-link arm (a catapult, 0.5 m, 1 kg) swings through
θ(t) = 90° + 90°·tanh(αt) for t from −250 to +250 ms; at the release the ball leaves with the tip's
position and velocity and flies under gravity to a wall 5 m away, where the target is a disc of
0.5 m diameter centred 3 m up. Everything here is exact physics from `cerebtorch.physics` (no
learning): Fig. 3A (the swing and its torque), the ballistic throw, Fig. 3B (the good region in
state space) and how the window of good release times widens as the torque gain α is lowered.

Runs in well under a minute on 2 CPU cores. The parameter cell below only adds target heights to
the window-vs-gain comparison; nothing here needs scaling up for the paper run.
"""),
        code("""
TARGET_HEIGHTS_M = [3.0]   # target centres for the window-vs-gain sweep; e.g. [2.5, 3.0, 3.5]
""", parameters=True),
        code("""
%matplotlib inline
import math

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import torch
from IPython.display import display

from cerebtorch.analysis import figures
from cerebtorch.physics import (ArmParams, Outcome, SerialArm, TargetParams, classify, flight_to_wall,
                                good_window, max_height_at_wall, outcome_names, paper_torque,
                                paper_trajectory, plot_good_region, release_state,
                                state_space_good_region, swing_times, throw_from_release, window_sweep)

DEG = 180 / math.pi
ALPHA0 = 30.0                  # the initial torque gain (1/s)
ALPHA10 = 30.0 * 0.95**10      # after the paper's ten 5 % cuts
target = TargetParams()        # wall at 5 m, centre 3 m, diameter 0.5 m
"""),
        md("""
## 1. The arm

One revolute link described by a Denavit–Hartenberg row (a = L, α = 0, d = 0, θ = q). The angle θ
is measured from the horizontal pointing *away* from the target, so the tip is at
(−L cos θ, L sin θ): it starts behind the pivot (θ = 0), goes over the top (θ = 90°, t = 0) and
comes down in front (θ = 180°). The target is on the +x side.
"""),
        code("""
arm = SerialArm(ArmParams())
print(arm.params.links[0])
print("DH rows (a, alpha, d, theta_offset):", arm.dh_table().tolist())

t = swing_times(0.001)                          # (500,) step start times of the swing (s)
theta, theta_dot, theta_ddot = paper_trajectory(t, ALPHA0)

fig, ax = plt.subplots(figsize=(7, 3))
for k in range(0, len(t), 20):
    joints = arm.joint_positions(theta[k:k + 1])          # (2, 2): pivot and tip
    ax.plot(joints[:, 0], joints[:, 1], "-", color=plt.cm.viridis(k / len(t)), lw=1.5)
tip = arm.forward_kinematics(theta[:, None])              # (500, 2)
ax.plot(tip[:, 0], tip[:, 1], "k:", lw=1, label="tip path")
ax.plot(0, 0, "ko")
ax.set_aspect("equal"); ax.set_xlabel("x (m), target to the right"); ax.set_ylabel("y (m)")
ax.set_title(f"the arm every 20 ms of the swing (α = {ALPHA0:g} 1/s), dark = early")
ax.legend(); plt.show()
"""),
        md("""
## 2. The swing and its torque (Fig. 3A)

θ(t) = π/2 + π/2·tanh(αt); the torque that makes the rod follow it is its inverse dynamics,
τ = mL²θ̈/3 + mgL cos θ/2. α, the *torque gain*, sets the speed, the torque and the tip speed
together. Two checks against the general arm code: the recursive Newton–Euler torque equals the
paper's formula, and integrating the paper's torque (RK4, 1 ms) gives back the swing.
"""),
        code("""
tau = paper_torque(theta, theta_ddot)
tau_rnea = arm.inverse_dynamics(theta[:, None], theta_dot[:, None], theta_ddot[:, None])[:, 0]
print(f"RNEA vs paper torque: max relative error {((tau_rnea - tau).abs().max() / tau.abs().max()):.1e}")


def desired_torque(t_s, q, qd):
    th, _, thdd = paper_trajectory(t_s, ALPHA0)
    return paper_torque(th, thdd).expand_as(q)


q, qd = arm.rollout(theta[:1], theta_dot[:1], desired_torque, 0.001, t0_s=float(t[0]), n_steps=len(t))
t_edges = torch.cat([t, t[-1:] + 0.001])
print(f"integrated swing vs θ(t): max error {(q[:, 0] - paper_trajectory(t_edges, ALPHA0)[0]).abs().max():.1e} rad")

fig, axes = plt.subplots(1, 4, figsize=(13, 2.8), layout="constrained")
for alpha, ls in ((ALPHA0, "-"), (ALPHA10, "--")):
    th, thd, thdd = paper_trajectory(t, alpha)
    for ax, y, name in zip(axes, (th * DEG, thd * DEG, thdd * DEG, paper_torque(th, thdd)),
                           ("θ (deg)", "θ̇ (deg/s)", "θ̈ (deg/s²)", "τ (N m)")):
        ax.plot(t * 1e3, y, ls, color="k", label=f"α = {alpha:.1f}")
        ax.set_title(name); ax.set_xlabel("t (ms)")
axes[0].legend(); plt.show()
"""),
        md("The package's Fig. 3A panel (the same variables, scaled onto one axis):"),
        code("""
display(figures.fig_3a((ALPHA0, ALPHA10)))
"""),
        md("""
## 3. The ballistic throw

Releasing at time t, the ball has the tip's state (`release_state`) and flies
x = x₀ + v_x t, y = y₀ + v_y t − gt²/2 (`flight_to_wall`); `classify` judges the crossing
height at the wall: hit (2.75–3.25 m), too high, too low, short (lands first) or away.
"""),
        code("""
t_release = torch.tensor([-0.120, -0.060, -0.033, -0.011, 0.000, 0.030, 0.100], dtype=torch.float64)
pos, vel, th_r, thd_r = release_state(t_release, ALPHA0)
flight = flight_to_wall(pos, vel, target.distance_m)
codes = classify(flight, target.height_m, target.radius_m)
display(pd.DataFrame({
    "release (ms)": t_release.numpy() * 1e3, "θ (deg)": th_r.numpy() * DEG, "θ̇ (deg/s)": thd_r.numpy() * DEG,
    "x0 (m)": pos[:, 0].numpy(), "y0 (m)": pos[:, 1].numpy(), "vx (m/s)": vel[:, 0].numpy(),
    "vy (m/s)": vel[:, 1].numpy(), "height at wall (m)": flight.height_at_wall_m.numpy(),
    "outcome": [outcome_names()[c] for c in codes.tolist()]}).round(3))
"""),
        md("""
Height at the wall as a function of the release time. At α = 30 1/s the curve overshoots the
target, so only two slivers of the swing (green) hit: one on the way up, one on the way down.
After ten 5 % cuts the peak just fits inside the target and the window is one wide interval.
"""),
        code("""
t_fine = torch.linspace(-0.25, 0.25, 5001, dtype=torch.float64)
fig, axes = plt.subplots(1, 2, figsize=(12, 3.2), layout="constrained")
for ax, alpha, xlim in ((axes[0], ALPHA0, (-250, 250)), (axes[1], ALPHA10, (-80, 0))):
    h = throw_from_release(t_fine, alpha, target).height_at_wall_m
    ax.plot(t_fine * 1e3, h, "k", lw=1)
    ax.axhspan(target.bottom_m, target.top_m, color="tab:red", alpha=0.3, label="target")
    for t0, t1 in good_window(alpha, target).intervals_ms:
        ax.axvspan(t0, t1, color="tab:green", alpha=0.4)
    ax.set_xlim(*xlim); ax.set_ylim(0, 7)
    ax.set_xlabel("release time (ms)"); ax.set_ylabel("height at wall (m)")
    ax.set_title(f"α = {alpha:.2f} 1/s (0: did not reach the wall)")
axes[0].legend(); plt.show()
"""),
        md("Fig. 4A: the throws released every 2 ms that come near the target, at the initial gain."),
        code("""
display(figures.fig_4ab(ALPHA0, target, None, t.numpy(), "throws at 2 ms intervals"))
"""),
        md("""
## 4. The good release window, exactly

`good_window(α)` brackets every crossing of the target's edges (and of reachability) on a 20 µs
grid and refines each root with Brent's method, so the window is exact to 10⁻¹⁰ s.
"""),
        code("""
for alpha in (ALPHA0, ALPHA10):
    w = good_window(alpha, target)
    print(f"α = {alpha:7.4f} 1/s: {w.width_ms:.4f} ms in {len(w.intervals_s)} interval(s): "
          + ", ".join(f"[{t0:.3f}, {t1:.3f}] ms" for t0, t1 in w.intervals_ms))
"""),
        md("""
## 5. The good region in state space (Fig. 3B)

Which arm states (θ, θ̇) would hit if the ball were let go there, whatever the swing:
`state_space_good_region` evaluates the throw on a grid. A swing is a curve through this plane;
its good window is where the curve crosses the gray band. Lowering α moves the curve down onto a
longer stretch of the band.
"""),
        code("""
th_grid = torch.linspace(0, math.pi, 300, dtype=torch.float64)
thd_grid = torch.linspace(0, 1.1 * math.pi / 2 * ALPHA0, 300, dtype=torch.float64)
good = state_space_good_region(th_grid, thd_grid, target)          # (300, 300) bool
print(f"{good.float().mean():.1%} of this (θ, θ̇) box hits")

fig, ax = plt.subplots(figsize=(6.5, 4.5))
ax.pcolormesh(th_grid * DEG, thd_grid * DEG, good.T.double(), cmap="Greys", vmin=0, vmax=2.5, shading="auto")
for alpha, ls in ((ALPHA0, "-"), (ALPHA10, "--")):
    th, thd, _ = paper_trajectory(t_fine, alpha)
    ax.plot(th * DEG, thd * DEG, ls, color="k", label=f"swing, α = {alpha:.1f}")
    for t0, t1 in good_window(alpha, target).intervals_s:        # the window, on the swing
        seg = (t_fine >= t0) & (t_fine <= t1)
        ax.plot(th[seg] * DEG, thd[seg] * DEG, color="tab:green", lw=5)
ax.set_xlabel("θ (deg)"); ax.set_ylabel("θ̇ (deg/s)"); ax.legend(loc="upper right"); plt.show()
"""),
        md("The package draws the same figure (used for the run figures, and by `cerebtorch window --plot`):"),
        code("""
display(plot_good_region(None, (ALPHA0, ALPHA10), target))
"""),
        md("""
## 6. Window width vs gain

The paper's curriculum lowers α by 5 % after each too-high throw. Along α_k = 30·0.95^k the window
grows from 2.35 ms (under the paper's "less than 4 ms") to 14.5 ms at k = 10, where the highest
possible crossing (`max_height_at_wall`) drops below the target's top, so no throw can be too
high any more and the gain stops falling. One more cut and the swing can barely reach the target.
The paper reports 16 ms; see `docs/model.md` for the comparison.
"""),
        code("""
rows = []
for height in TARGET_HEIGHTS_M:
    tgt = TargetParams(height_m=height)
    for k, w in enumerate(window_sweep(30.0, 0.95, 14, tgt)):
        h_max = max_height_at_wall(w.alpha_per_s, tgt)
        rows.append({"target_m": height, "k": k, "alpha_per_s": w.alpha_per_s, "window_ms": w.width_ms,
                     "intervals": len(w.intervals_s), "max_height_at_wall_m": h_max,
                     "can_go_too_high": h_max > tgt.top_m})
sweep = pd.DataFrame(rows)
display(sweep.round(4))
"""),
        code("""
fig, ax = plt.subplots(figsize=(7, 3.5))
for height, part in sweep.groupby("target_m"):
    ax.plot(part.alpha_per_s, part.window_ms, "o-", label=f"target at {height:g} m")
    for _, r in part[part.target_m == 3.0].iterrows():
        ax.annotate(str(int(r.k)), (r.alpha_per_s, r.window_ms), textcoords="offset points", xytext=(0, 5),
                    fontsize=7, ha="center")
ax.axhline(4, color="0.6", ls=":", label="paper: start < 4 ms")
ax.axhline(16, color="0.3", ls=":", label="paper: 16 ms")
ax.invert_xaxis()
ax.set_xlabel("torque gain α (1/s), lowered to the right (labels: number of 5 % cuts)")
ax.set_ylabel("good window (ms)"); ax.legend(fontsize=8); plt.show()
"""),
    ]
    return cells


# ----------------------------------------------------------------------------------------- 02
def notebook_02():
    cells = [
        md("""
# 02 — One trial by hand

One learner, one throw, step by step and without Lightning, with the package's own objects:
the arm's state on the mossy fibres → granule and stellate cells → Purkinje-cell (PC) drive and
spikes → the release time drawn from the release PC's spike probability → the throw → the
climbing-fibre (CF) decision → the weight change. Then the paper's key rule: learning during an
accurate throw is kept, a miss leaves the release PC's weights bit for bit as they were.

One learner, a handful of trials: about half a minute on 2 CPU cores.
"""),
        code("""
SEED = 0          # the learner's random stream
MAX_TRIALS = 50   # trials to run while waiting for both a kept and a discarded trial
""", parameters=True),
        code("""
%matplotlib inline
import math

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import torch
from IPython.display import display

from cerebtorch.network.cerebellum import sample_release_step
from cerebtorch.physics import flight_to_wall, good_window, outcome_names, release_state
from cerebtorch.task.throwing import ThrowingConfig, ThrowingTask

DEG = 180 / math.pi
config = ThrowingConfig()                          # the paper's model, default parameters
task = ThrowingTask(config, n_learners=1, seed=SEED)
learner = task.learner                             # CerebellarLearner: weights (B, n_pf, n_pc)
print(f"{config.encoding.n_granule} granule + {config.encoding.n_stellate} stellate parallel fibres, "
      f"{config.purkinje.n_purkinje} Purkinje cells; weights {tuple(learner.w_exc.shape)} (excitatory), "
      f"{tuple(learner.w_inh.shape)} (inhibitory), all zero before training")
print(f"gain α = {float(task.alpha_per_s[0]):g} 1/s, target window ±{float(task.half_width_m[0]):g} m "
      f"around {config.target.height_m:g} m")
"""),
        md("""
## 1. Mossy fibres: the arm's state

The mossy fibres carry θ, θ̇, θ̈ and the motor command τ along the swing (1 ms steps).
`task.swing_batch()` builds them for each learner's current gain.
"""),
        code("""
batch = task.swing_batch()
t_ms = batch.t_s.numpy() * 1e3
names = task.mossy_names()
fig, axes = plt.subplots(1, len(names), figsize=(13, 2.6), layout="constrained")
for j, (ax, name) in enumerate(zip(axes, names)):
    ax.plot(t_ms, batch.mossy[0, :, j], "k")
    ax.set_title(name); ax.set_xlabel("t (ms)")
plt.show()
"""),
        md("""
## 2. Granule and stellate cells

Each granule cell (GC) has a 2-D Gaussian receptive field over a pair of mossy variables and is
an adaptive-threshold spiking neuron; stellate cells (SC) are the same on coarser grids. One swing
is a curve through each plane, so only a fraction of the cells fire, each for a short stretch of
the swing: the parallel fibres form a basis over time and state. The PCs see each fibre through
its trace (spikes low-pass filtered), `Swing.granule` / `Swing.stellate`.
"""),
        code("""
p0, ctx = learner.release_probability(batch)         # runs the whole network once (no learning)
swing = ctx.groups[0][0]                              # the Swing of this gain level (cached)
spikes_pf = learner.encoder.spikes(batch.mossy.to(config.torch_dtype))[0]   # (T, n_pf) raw spikes
n_gc = config.encoding.n_granule
fig, axes = plt.subplots(1, 3, figsize=(14, 3.6), layout="constrained")
for ax, part, name in ((axes[0], spikes_pf[:, :n_gc], "granule"), (axes[1], spikes_pf[:, n_gc:], "stellate")):
    active = torch.nonzero(part.sum(0) > 0).squeeze(1)
    order = active[torch.argsort(part[:, active].argmax(0))]   # sort by first spike
    tt, cell = torch.nonzero(part[:, order], as_tuple=True)
    ax.plot(t_ms[tt], cell, "|", ms=2, color="k")
    ax.set_title(f"{name} spikes: {len(active)} of {part.shape[1]} cells fire")
    ax.set_xlabel("t (ms)"); ax.set_ylabel("active cells, by first spike")
active_gc = torch.nonzero(swing.granule.amax(0) > 0).squeeze(1)
order_gc = active_gc[torch.argsort(swing.granule[:, active_gc].argmax(0))]   # by time of peak trace
im = axes[2].imshow(swing.granule[:, order_gc].T, aspect="auto", cmap="Greys", interpolation="nearest",
                    origin="lower", extent=(t_ms[0], t_ms[-1], 0, len(order_gc)))
axes[2].set_title("their traces x(t), the PF input to the PCs"); axes[2].set_xlabel("t (ms)")
fig.colorbar(im, ax=axes[2]); plt.show()
"""),
        md("""
## 3. Purkinje cells: drive and spikes

PC j's drive is the normalised excitatory (GC) input minus the normalised inhibitory (SC) input
plus a bias, in threshold units; the PCs are adaptive-threshold neurons too. PC 0 is the
*release PC*; PCs 1–5 are *state PCs* that learn θ, θ̇, θ̈, τ and τ 20 ms ahead. With all weights
zero the release PC sits at its bias, below threshold, and is silent; the state PCs fire
tonically at their bias.
"""),
        code("""
drive = learner.drive(ctx.groups)                      # (B, T, n_pc)
pc_names = ["release"] + [c.variable + (f" +{c.lead_s * 1e3:g} ms" if c.lead_s else "")
                          for c in config.purkinje.state_cells]
fig, axes = plt.subplots(1, 2, figsize=(13, 3), layout="constrained")
for j, name in enumerate(pc_names):
    axes[0].plot(t_ms, drive[0, :, j], label=name)
    st = torch.nonzero(ctx.spikes[0, :, j]).squeeze(1)
    axes[1].plot(t_ms[st], np.full(len(st), j), "|", ms=8, color="k")
axes[0].axhline(config.purkinje.neuron.threshold_rest, color="k", ls=":", label="resting threshold")
axes[0].set_title("PC drive before learning"); axes[0].set_xlabel("t (ms)"); axes[0].legend(fontsize=7)
axes[1].set_yticks(range(len(pc_names)), pc_names); axes[1].set_xlabel("t (ms)")
axes[1].set_title(f"PC spikes (release PC: {int(ctx.spikes[0, :, 0].sum())} spikes)"); plt.show()
"""),
        md("""
## 4. Release sampling

The release time is drawn from the release PC's spike probability over the swing (escape noise
on the membrane's distance to threshold, `ctx.margin`), mixed with a small uniform floor. A silent
PC gives the uniform distribution: before training any release time is as likely as any other
(paper Fig. 4A). `sample_release_step` is inverse-CDF sampling; the task feeds it one uniform per
learner from that learner's own random stream, and adds a uniform position within the 1 ms step.
"""),
        code("""
demo = sample_release_step(p0.expand(5000, -1), torch.rand(5000, dtype=torch.float64))
fig, axes = plt.subplots(1, 2, figsize=(12, 2.8), layout="constrained")
axes[0].plot(t_ms, ctx.margin[0, :, 0], "k"); axes[0].set_title("release PC: v − threshold (margin)")
axes[1].plot(t_ms, p0[0], "k", label="p(release in step)")
axes[1].hist(t_ms[demo], bins=50, weights=np.full(len(demo), 1 / len(demo) * 50 / len(t_ms)),
             color="0.7", label="5000 draws (rescaled)")
axes[1].set_ylim(0, 3 * float(p0.max())); axes[1].set_title("release distribution before learning")
for ax in axes: ax.set_xlabel("t (ms)")
axes[1].legend(fontsize=8); plt.show()
"""),
        md("""
## 5. The throw

`task.trial()` does the rest in one call: draw the release, throw, judge, let the learner learn,
update the curriculum. We keep copies of the weights and the target window to see what changed.
"""),
        code("""
def run_one_trial(task):
    swing_now = task.learner.groups(task.swing_batch())[0][0]       # this trial's swing (cached)
    before = {"swing": swing_now, "w_exc": task.learner.w_exc.clone(), "w_inh": task.learner.w_inh.clone(),
              "half_width_m": task.half_width_m.clone(), "gain_level": task.gain_level.clone()}
    result = task.trial()
    after = {"w_exc": task.learner.w_exc.clone(), "w_inh": task.learner.w_inh.clone(),
             "half_width_m": task.half_width_m.clone(), "gain_level": task.gain_level.clone()}
    return result, before, after


def describe(result):
    return {"trial": result.trial, "release (ms)": float(result.release_time_s[0]) * 1e3,
            "α (1/s)": float(result.alpha_per_s[0]),
            "height at wall (m)": float(result.height_at_wall_m[0]),
            "outcome": outcome_names()[int(result.outcome[0])],
            "window ± (m)": float(result.window_half_width_m[0]), "inside window": bool(result.window_hit[0])}


def draw_throw(ax, result, label):
    alpha = result.alpha_per_s[0]
    pos, vel, _, _ = release_state(result.release_time_s[:1], alpha)
    flight = flight_to_wall(pos, vel, config.target.distance_m)
    tt = np.linspace(0, float(flight.time_to_wall_s[0]), 200)           # drawing only
    x = float(pos[0, 0]) + float(vel[0, 0]) * tt
    y = float(pos[0, 1]) + float(vel[0, 1]) * tt - 0.5 * 9.81 * tt**2
    ax.plot(x, y, label=label)
    ax.plot([0, float(pos[0, 0])], [0, float(pos[0, 1])], "k-", lw=3)     # the arm at release


trials = []                                    # (result, before, after) of every trial run here
result, before, after = run_one_trial(task)
trials.append((result, before, after))
display(pd.DataFrame([describe(result)]).round(3))
fig, ax = plt.subplots(figsize=(7, 3.5))
draw_throw(ax, result, f"trial {result.trial}")
D, tgt = config.target.distance_m, config.target
w = float(result.window_half_width_m[0])
ax.plot([D, D], [0, 7], color="0.3", lw=3)
ax.plot([D, D], [tgt.height_m - w, tgt.height_m + w], color="tab:orange", lw=8, alpha=0.5, label="target window")
ax.plot([D, D], [tgt.bottom_m, tgt.top_m], color="tab:red", lw=8, label="target")
ax.set_xlim(-1, D + 0.5); ax.set_ylim(0, 7); ax.set_aspect("equal"); ax.legend(fontsize=8); plt.show()
"""),
        md("""
## 6. The climbing-fibre decision

The throw is judged twice: against the real target (the `hit` column of `trials.csv`) and
against the learner's own *target window*, which starts large (±2.5 m) and tightens as the
learner improves. Outside the window the release PC's CF fires (an error): that trial's learning
is forgotten and the window grows by 10 %. Inside it the CF is silent, the learning is kept and
the window shrinks. A throw above the real target also lowers the torque gain by 5 %.
"""),
        code("""
def cf_report(result, before, after):
    inside = bool(result.window_hit[0])
    print(f"trial {result.trial}: height {float(result.height_at_wall_m[0]):.2f} m, window "
          f"{config.target.height_m:g} ± {float(before['half_width_m'][0]):.3f} m -> "
          f"{'inside: CF silent, learning KEPT' if inside else 'outside: CF error, learning DISCARDED'}")
    print(f"  window ±{float(before['half_width_m'][0]):.3f} m -> ±{float(after['half_width_m'][0]):.3f} m;"
          f" gain level {int(before['gain_level'][0])} -> {int(after['gain_level'][0])}")


cf_report(*trials[0])
"""),
        md("""
## 7. The weight change

Ascending-branch (AB) – parallel-fibre LTP: during the swing each PC's AB input carries what that
PC should learn (for the release PC, the release command: a 2 ms burst at the release time, over a
small spontaneous level), and every PF–PC synapse moves toward the AB level seen while its fibre
was active (a bounded instar rule). The state PCs' CFs are silent, so they learn on every trial;
the release PC keeps its change only when its CF was silent. Each GC is plotted at the time its
trace peaks on this swing.
"""),
        code("""
def plot_weight_change(result, before, after, ax, title):
    dw = (after["w_exc"] - before["w_exc"])[0]                  # (n_gc, n_pc)
    peak = before["swing"].granule.argmax(0)
    ax.plot(t_ms[peak], dw[:, 0], ".", ms=3, color="k", label="release PC")
    ax.plot(t_ms[peak], dw[:, 1:].mean(1), ".", ms=2, color="0.7", label="state PCs (mean)")
    ax.axvline(float(result.release_time_s[0]) * 1e3, color="tab:red", ls="--", label="release time")
    ax.set_xlabel("time of the GC's peak activity (ms)"); ax.set_ylabel("Δw (excitatory)")
    ax.set_title(title); ax.legend(fontsize=7)


def change_summary(result, before, after):
    d0 = (after["w_exc"] - before["w_exc"])[0, :, 0]
    return {**describe(result),
            "release PC weights bit-for-bit unchanged": bool(torch.equal(after["w_exc"][..., 0], before["w_exc"][..., 0])
                                                             and torch.equal(after["w_inh"][..., 0], before["w_inh"][..., 0])),
            "release PC synapses changed": int((d0 != 0).sum()), "max |Δw| release PC": float(d0.abs().max()),
            "state PC synapses changed": int(((after["w_exc"] - before["w_exc"])[0, :, 1:] != 0).sum())}


fig, ax = plt.subplots(figsize=(7, 3))
plot_weight_change(*trials[0], ax, f"trial {trials[0][0].trial}")
plt.show()
display(pd.DataFrame([change_summary(*trials[0])]).T)
"""),
        md("""
## 8. Kept vs discarded

Run trials until we have seen both a throw inside the window (learning kept) and one outside it
(learning discarded). On the miss the release PC's weights are *bit-for-bit* what they were
(`torch.equal`), while the state PCs still learn the arm's trajectory.
"""),
        code("""
def kind(result):
    return "kept" if bool(result.window_hit[0]) else "discarded"


while len({kind(r) for r, _, _ in trials}) < 2 and len(trials) < MAX_TRIALS:
    trials.append(run_one_trial(task))
examples = {}
for rec in trials:
    examples.setdefault(kind(rec[0]), rec)
assert set(examples) == {"kept", "discarded"}, f"only {set(examples)} in {len(trials)} trials"
print(f"{len(trials)} trials run")
display(pd.DataFrame([change_summary(*rec) for rec in trials]).set_index("trial").round(4))
assert torch.equal(examples["discarded"][2]["w_exc"][..., 0], examples["discarded"][1]["w_exc"][..., 0])
"""),
        code("""
fig, axes = plt.subplots(1, 2, figsize=(13, 3), layout="constrained", sharey=True)
for ax, name in zip(axes, ("kept", "discarded")):
    plot_weight_change(*examples[name], ax, f"trial {examples[name][0].trial}: {name} "
                       f"({outcome_names()[int(examples[name][0].outcome[0])]})")
plt.show()
for name in ("kept", "discarded"):
    cf_report(*examples[name])
"""),
        md("""
## 9. What one kept trial did to the release

After the committed trial(s) the release PC is excited by the fibres active around the kept
release times, so it fires there and the release distribution is no longer uniform: the next
throws are drawn mostly from near the releases that were inside the window. That is the whole
learning loop; `03_analyse_a_run.ipynb` follows it over many trials and learners.
"""),
        code("""
p1, ctx1 = learner.release_probability(task.swing_batch())
kept_ms = [float(r.release_time_s[0]) * 1e3 for r, _, _ in trials if bool(r.window_hit[0])]
fig, axes = plt.subplots(1, 2, figsize=(13, 3), layout="constrained")
axes[0].plot(t_ms, learner.drive(ctx1.groups)[0, :, 0], "k", label="drive now")
axes[0].plot(t_ms, drive[0, :, 0], "0.6", label="drive before")
axes[0].axhline(config.purkinje.neuron.threshold_rest, color="k", ls=":")
axes[0].set_title(f"release PC drive ({int(ctx1.spikes[0, :, 0].sum())} spikes now)")
axes[1].plot(t_ms, p0[0], "0.6", label="before"); axes[1].plot(t_ms, p1[0], "k", label="now")
for k, ms in enumerate(kept_ms):
    for ax in axes:
        ax.axvline(ms, color="tab:red", ls="--", lw=1, label="kept releases" if k == 0 else None)
alpha_now = float(task.alpha_per_s[0])
for t0, t1 in good_window(alpha_now, config.target).intervals_ms:
    axes[1].axvspan(t0, t1, color="tab:green", alpha=0.3)
axes[1].set_title(f"release distribution (green: good window at α = {alpha_now:.1f})")
for ax in axes: ax.set_xlabel("t (ms)"); ax.legend(fontsize=7)
plt.show()
"""),
    ]
    return cells


# ----------------------------------------------------------------------------------------- 03
def notebook_03():
    cells = [
        md("""
# 03 — Analyse a run

Reads a finished `cerebtorch fit` run directory: `trials.csv` (one row per learner and trial),
the TensorBoard scalars, `snapshots.pt` (the network before, half-way and after training) and
the resolved `config.yaml`; reproduces the paper's Figs. 3C–F and 4A–D with
`cerebtorch.analysis.figures`, and compares the learners.

**Parameters.** With `RUN_DIR = None` the notebook first makes a small run itself through the
real CLI (`configs/tiny.yaml`, `N_LEARNERS` learners × `N_TRIALS` trials, about a minute on 2 CPU
cores) in a temporary folder. For the paper run, point `RUN_DIR` at the directory
`bash scripts/main.sh` wrote (e.g. `"runs/paper/version_0"`, 32 learners × 1000 trials), or set
`CONFIG = "configs/paper.yaml"`, `N_TRIALS = 1000`, `N_LEARNERS = 32` to make it here (minutes).
"""),
        code("""
RUN_DIR = None          # a run directory (holding trials.csv); None: make a run here
N_TRIALS = 60           # used only when RUN_DIR is None
N_LEARNERS = 4
CONFIG = "configs/tiny.yaml"   # relative to the repository root
RUN_ROOT = None         # where a run made here goes; None: a temporary folder, removed with the kernel
""", parameters=True),
        code("""
%matplotlib inline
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
from cerebtorch.runfiles.run import load_config, load_scalars, load_snapshots, load_trials
from cerebtorch.physics import good_window, plot_good_region
""" + FIND_ROOT + """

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
"""),
        md("""
## 1. The trial table

`load_trials` gives `trials.csv` as a DataFrame: for every learner and trial the gain, the
release time and arm state, the height at the wall, the outcome against the real target (`hit`)
and against the learner's target window (`window_hit`, which decides whether the trial's
learning is kept), and how often the release PC fired.
"""),
        code("""
df = load_trials(run_dir)
config = load_config(run_dir)
snaps = load_snapshots(run_dir)
target = config.target
n_learners, n_trials = df.learner.nunique(), df.trial.nunique()
print(f"{n_learners} learners x {n_trials} trials; snapshots: "
      + ", ".join(f"{k} (trial {v['trial']})" for k, v in snaps.items()))
display(df.head())
display(pd.crosstab(df.learner, df.outcome, normalize="index").round(2))
"""),
        md("""
## 2. TensorBoard scalars

`load_scalars` reads the event files: {tag: (steps, values)}, x = trial. Means over learners and
over the trials since the previous point.
"""),
        code("""
scalars = load_scalars(run_dir)
print(sorted(scalars))
tags = ["throw/hit_rate", "throw/window_hit_rate", "throw/too_high_rate", "window/half_width_m",
        "arm/gain_alpha_per_s", "release/time_sd_ms"]
fig, axes = plt.subplots(1, len(tags), figsize=(16, 2.6), layout="constrained")
for ax, tag in zip(axes, tags):
    if tag in scalars:
        ax.plot(*scalars[tag], "k.-")
    ax.set_title(tag, fontsize=9); ax.set_xlabel("trial")
plt.show()
"""),
        md("""
## 3. The paper's figures

The same panels `cerebtorch figures RUN_DIR` writes, drawn for the median learner (by hit rate
over the last 100 trials). Note that `tiny.yaml` logs only a few learners' snapshots
(`model.snapshot_learners`); panels that need the network use the first of those when the
median learner was not kept.
"""),
        code("""
before, after = snaps["before"], snaps.get("after", snaps.get("during"))
learner = min(figures.representative_learner(df), after["spikes"].shape[0] - 1)
alpha_start = float(torch.as_tensor(before["alpha_per_s"]).double().median())
alpha_end = float(after["alpha_per_s"][learner])
print(f"learner {learner}: α {alpha_start:.2f} -> {alpha_end:.2f} 1/s, good window "
      f"{good_window(alpha_start, target).width_ms:.2f} -> {good_window(alpha_end, target).width_ms:.2f} ms")
"""),
        md("""
**Fig. 3A–B**: the swing at the first and the final gain, and the good region in state space
(see `01_physics_and_good_region.ipynb`).
"""),
        code("""
display(figures.fig_3a((alpha_start, alpha_end)))
display(plot_good_region(None, (alpha_start, alpha_end), target))
"""),
        md("""
**Fig. 3C**: the release PC's synaptic currents after training. Excitation from the granule cells
rises where the committed releases happened, so the net drive crosses threshold in (or near) the
good window (green).
"""),
        code("""
display(figures.fig_3c(after, learner, target))
"""),
        md("""
**Fig. 3D**: the release PC's weight distributions. Most synapses stay at the spontaneous AB
level; the few active at kept releases are potentiated (excitatory) or released from inhibition.
"""),
        code("""
display(figures.fig_3d(after))
"""),
        md("""
**Fig. 3E**: the release PC's firing over the swing before, half-way and after training, mean
over the learners kept in the snapshots: silent at first, concentrated in the good window later.
"""),
        code("""
display(figures.release_rate_figure(snaps, config))
"""),
        md("""
**Fig. 3F**: the state PCs learn to estimate the arm's variables (θ, θ̇, θ̈, τ) and to predict the
torque 20 ms ahead: their firing rate follows their AB signal (R² in the legend).
"""),
        code("""
display(figures.fig_3f(after, learner))
"""),
        md("""
**Fig. 4A–B**: the throws released every 2 ms at the first gain (all release times equally likely
before training), and after training, each throw shaded by its release probability.
"""),
        code("""
display(figures.fig_4ab(alpha_start, target, None, before["t_s"].numpy(),
                        "4A: throws at 2 ms intervals before training"))
display(figures.fig_4ab(alpha_end, target, after["release_probability"][learner].numpy(), after["t_s"].numpy(),
                        "4B: after training, shaded by release probability"))
"""),
        md("""
**Fig. 4C–D**: the height at the wall trial by trial (all learners faint, the median one black)
and its histogram early vs late (the first and the last 100 trials; in a run this short the
two overlap).
"""),
        code("""
heights = torch.tensor(df.pivot(index="trial", columns="learner", values="height_at_wall_m").to_numpy())
display(figures.height_figure(heights, target, learner=int(sorted(df.learner.unique()).index(learner))))
display(figures.fig_4d(df, target))
"""),
        md("""
## 4. Comparing learners

Every learner is an independent replication (own weights, arm, window, gain and random stream),
so the spread over learners is the spread over seeds. Per learner: hit rate early and late, how
often the gain was lowered, the final window and gain; then the learning curve, the gain and the
window trajectories, and the release times trial by trial.
"""),
        code("""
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
"""),
        code("""
smooth = max(n_trials // 10, 5)
fig, axes = plt.subplots(1, 4, figsize=(17, 3.2), layout="constrained")
for b, part in df.groupby("learner"):
    part = part.sort_values("trial")
    axes[0].plot(part.trial, part.hit.rolling(smooth, min_periods=1).mean(), lw=1, label=f"learner {b}")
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
axes[0].legend(fontsize=7, ncol=2); plt.show()
"""),
    ]
    return cells


# ----------------------------------------------------------------------------------------- 04
def notebook_04():
    cells = [
        md("""
# 04 — Comparators

The paper's model against its ablations and against learners that are not a cerebellum, each run
through the real CLI with the same number of learners and trials:

| condition | config | what differs |
|---|---|---|
| cerebellum | `configs/compare/cerebellum.yaml` | the paper's model: AB–PF LTP, CF discards a miss's learning |
| cf_ltd | `configs/compare/cf_ltd.yaml` | classic Marr–Albus: no AB LTP, the CF depresses the fibres active at a miss |
| no_cf_forgetting | `configs/compare/no_cf_forgetting.yaml` | AB LTP kept from every throw (CF ignored) |
| gradient | `configs/compare/gradient.yaml` | a network trained by backpropagation through the throw |
| reinforce | `configs/compare/reinforce.yaml` | a policy trained by REINFORCE on hit / miss |

Learning curves (hit rate vs trial, mean and range over learners) and a table: trials to 50 %
hits, final hit rate, final target window and gain, all from `trials.csv`.

**Parameters.** With `COMPARE_ROOT = None` each condition is run here in a temporary folder
(`N_LEARNERS` × `N_TRIALS`, a few minutes at most on 2 CPU cores; a condition whose config is not
in the checkout is skipped with a note). For the paper-sized comparison set `N_TRIALS = 1000`,
`N_LEARNERS = 32` (long), or run the configs yourself
(`cerebtorch fit --config configs/compare/<name>.yaml --run.root runs/compare --run.name <name>`)
and set `COMPARE_ROOT = "runs/compare"`: the notebook then reads the newest
`<COMPARE_ROOT>/<name>/version_*` of each condition.
"""),
        code("""
COMPARE_ROOT = None     # folder holding <name>/version_*/trials.csv; None: run the conditions here
N_TRIALS = 40           # used only when COMPARE_ROOT is None
N_LEARNERS = 4
CONDITIONS = ["cerebellum", "cf_ltd", "no_cf_forgetting", "gradient", "reinforce"]
MAX_PARALLEL = 2        # runs at a time when running them here (each uses one core)
RUN_ROOT = None         # where runs made here go; None: a temporary folder, removed with the kernel
""", parameters=True),
        code("""
%matplotlib inline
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

from cerebtorch.runfiles.run import load_trials
from cerebtorch.studies.compare import (CRITERION_WINDOW, hit_matrix, latest_run, median_iqr,
                                            trials_to_criterion)
from cerebtorch.physics import good_window
""" + FIND_ROOT + """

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
"""),
        md("""
## 1. The trials

All conditions' `trials.csv` in one table, with a `condition` column. `hit` is the real target;
`window_hit` the learner's own (shrinking) target window, the judgement that decides whether a
trial's learning is kept.
"""),
        code("""
order = list(run_dirs)
frames = [load_trials(d).assign(condition=name) for name, d in run_dirs.items()]
trials = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(
    columns=["condition", "learner", "trial", "hit", "window_hit", "too_high", "alpha_per_s",
             "gain_level", "window_half_width_m", "height_at_wall_m"])
trials["condition"] = pd.Categorical(trials.condition, categories=order, ordered=True)
display(trials.groupby("condition", observed=True).agg(
    learners=("learner", "nunique"), trials=("trial", "nunique"), hit_rate=("hit", "mean"),
    window_hit_rate=("window_hit", "mean"), too_high_rate=("too_high", "mean")).round(3))
"""),
        md("""
## 2. Learning curves

Each learner's hit rate over a trailing window of trials (50 trials in a long run; an eighth of
the run, at least 5, in a short one), then the mean over learners (line) and the band between
their 25th and 75th percentiles. Left: the real target; right: the learner's own target window.
"""),
        code("""
n_trials = int(trials.trial.max()) + 1 if len(trials) else N_TRIALS
WINDOW = min(CRITERION_WINDOW, max(5, n_trials // 8))   # trailing window of the hit rate (trials)
FINAL = min(100, max(n_trials // 4, 1))        # the "final" hit rate: the last FINAL trials


def trailing_rate(trials: pd.DataFrame, window: int, column: str = "hit") -> pd.DataFrame:
    \"\"\"Adds `rate`: each learner's mean of `column` over its trailing `window` trials
    (NaN until it has `window` trials).\"\"\"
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
"""),
        md("""
## 3. The table

Per learner: **trials to 50 % hits**, the first trial at which its hit rate over the trailing
window above reaches 50 % (missing where it never does); its **final hit rate** over the last
quarter of the trials (the last 100 in a long run); and its target **window** and torque **gain**
after the last trial, with the good window that gain gives. The metrics are the comparison's own
(`cerebtorch.studies.compare`, as in `docs/comparators.md`: 50-trial window, last 100 trials)
for runs of 400 trials or more; shorter runs scale the window down. Then per
condition: the median [25th, 75th percentile] over learners, and how many learners reached 50 %.
"""),
        code("""
def per_learner_table(trials: pd.DataFrame, window: int, final: int) -> pd.DataFrame:
    # one row per (condition, learner), with the comparison's own metrics
    # (cerebtorch.studies.compare: hit_matrix, trials_to_criterion)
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
"""),
    ]
    return cells


NOTEBOOKS = {
    "01_physics_and_good_region.ipynb": notebook_01,
    "02_one_trial_by_hand.ipynb": notebook_02,
    "03_analyse_a_run.ipynb": notebook_03,
    "04_comparators.ipynb": notebook_04,
}


def main() -> None:
    for name, build in NOTEBOOKS.items():
        cells = build()
        for i, cell in enumerate(cells):
            cell.id = f"cell-{i:02d}"            # stable ids: regenerating changes nothing
        nb = new_notebook(cells=cells, metadata=KERNEL)
        nbformat.validate(nb)
        path = HERE / name
        nbformat.write(nb, path)
        print("wrote", path)


if __name__ == "__main__":
    main()
