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
# # 01 — The arm, the swing and the good release region
#
# The paper's throw: a one-link arm (a catapult, 0.5 m, 1 kg) swings through
# θ(t) = 90° + 90°·tanh(αt) for t from −250 to +250 ms; at the release the ball leaves with the tip's
# position and velocity and flies under gravity to a wall 5 m away, where the target is a disc of
# 0.5 m diameter centred 3 m up. Everything here is exact physics from `cerebtorch.physics` (no
# learning): Fig. 3A (the swing and its torque), the ballistic throw, Fig. 3B (the good region in
# state space) and how the window of good release times widens as the torque gain α is lowered.
#
# Runs in well under a minute on 2 CPU cores. The parameter cell below only adds target heights to
# the window-vs-gain comparison; nothing here needs scaling up for the paper run.

# %% tags=["parameters"]
TARGET_HEIGHTS_M = [3.0]   # target centres for the window-vs-gain sweep; e.g. [2.5, 3.0, 3.5]

# %%
# %matplotlib inline
import math

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import torch
from IPython.display import display

from cerebtorch.analysis import figures
from cerebtorch.analysis.good_region import plot_good_region
from cerebtorch.analysis.script_figures import figures_to_files
from cerebtorch.physics import (ArmParams, Outcome, SerialArm, TargetParams, classify, flight_to_wall,
                                good_window, max_height_at_wall, outcome_names, paper_torque,
                                paper_trajectory, release_state, state_space_good_region, swing_times,
                                throw_from_release, window_sweep)

# As a script (python notebooks/01_physics_and_good_region.py) the figures are saved to files, each path printed.
display = figures_to_files(globals().get("__file__"), display)


DEG = 180 / math.pi
ALPHA0 = 30.0                  # the initial torque gain (1/s)
ALPHA10 = 30.0 * 0.95**10      # after the paper's ten 5 % cuts
target = TargetParams()        # wall at 5 m, centre 3 m, diameter 0.5 m

# %% [markdown]
# ## 1. The arm
#
# One revolute link described by a Denavit–Hartenberg row (a = L, α = 0, d = 0, θ = q). The angle θ
# is measured from the horizontal pointing *away* from the target, so the tip is at
# (−L cos θ, L sin θ): it starts behind the pivot (θ = 0), goes over the top (θ = 90°, t = 0) and
# comes down in front (θ = 180°). The target is on the +x side.

# %%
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

# %% [markdown]
# ## 2. The swing and its torque (Fig. 3A)
#
# θ(t) = π/2 + π/2·tanh(αt); the torque that makes the rod follow it is its inverse dynamics,
# τ = mL²θ̈/3 + mgL cos θ/2. α, the *torque gain*, sets the speed, the torque and the tip speed
# together. Two checks against the general arm code: the recursive Newton–Euler torque equals the
# paper's formula, and integrating the paper's torque (RK4, 1 ms) gives back the swing.

# %%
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

# %% [markdown]
# The package's Fig. 3A panel (the same variables, scaled onto one axis):

# %%
display(figures.fig_3a((ALPHA0, ALPHA10)))

# %% [markdown]
# ## 3. The ballistic throw
#
# Releasing at time t, the ball has the tip's state (`release_state`) and flies
# x = x₀ + v_x t, y = y₀ + v_y t − gt²/2 (`flight_to_wall`); `classify` judges the crossing
# height at the wall: hit (2.75–3.25 m), too high, too low, short (lands first) or away.

# %%
t_release = torch.tensor([-0.120, -0.060, -0.033, -0.011, 0.000, 0.030, 0.100], dtype=torch.float64)
pos, vel, th_r, thd_r = release_state(t_release, ALPHA0)
flight = flight_to_wall(pos, vel, target.distance_m)
codes = classify(flight, target.height_m, target.radius_m)
display(pd.DataFrame({
    "release (ms)": t_release.numpy() * 1e3, "θ (deg)": th_r.numpy() * DEG, "θ̇ (deg/s)": thd_r.numpy() * DEG,
    "x0 (m)": pos[:, 0].numpy(), "y0 (m)": pos[:, 1].numpy(), "vx (m/s)": vel[:, 0].numpy(),
    "vy (m/s)": vel[:, 1].numpy(), "height at wall (m)": flight.height_at_wall_m.numpy(),
    "outcome": [outcome_names()[c] for c in codes.tolist()]}).round(3))

# %% [markdown]
# Height at the wall as a function of the release time. At α = 30 1/s the curve overshoots the
# target, so only two slivers of the swing (green) hit: one on the way up, one on the way down.
# After ten 5 % cuts the peak just fits inside the target and the window is one wide interval.

# %%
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

# %% [markdown]
# Fig. 4A: the throws released every 2 ms that come near the target, at the initial gain.

# %%
display(figures.fig_4ab(ALPHA0, target, None, t.numpy(), "throws at 2 ms intervals"))

# %% [markdown]
# ## 4. The good release window, exactly
#
# `good_window(α)` brackets every crossing of the target's edges (and of reachability) on a 20 µs
# grid and refines each root with Brent's method, so the window is exact to 10⁻¹⁰ s.

# %%
for alpha in (ALPHA0, ALPHA10):
    w = good_window(alpha, target)
    print(f"α = {alpha:7.4f} 1/s: {w.width_ms:.4f} ms in {len(w.intervals_s)} interval(s): "
          + ", ".join(f"[{t0:.3f}, {t1:.3f}] ms" for t0, t1 in w.intervals_ms))

# %% [markdown]
# ## 5. The good region in state space (Fig. 3B)
#
# Which arm states (θ, θ̇) would hit if the ball were let go there, whatever the swing:
# `state_space_good_region` evaluates the throw on a grid. A swing is a curve through this plane;
# its good window is where the curve crosses the gray band. Lowering α moves the curve down onto a
# longer stretch of the band.

# %%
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

# %% [markdown]
# The package draws the same figure (used for the run figures, and by `cerebtorch window --plot`):

# %%
display(plot_good_region(None, (ALPHA0, ALPHA10), target))

# %% [markdown]
# ## 6. Window width vs gain
#
# The paper's curriculum lowers α by 5 % after each too-high throw. Along α_k = 30·0.95^k the window
# grows from 2.35 ms (under the paper's "less than 4 ms") to 14.5 ms at k = 10, where the highest
# possible crossing (`max_height_at_wall`) drops below the target's top, so no throw can be too
# high any more and the gain stops falling. One more cut and the swing can barely reach the target.
# The paper reports 16 ms; see `docs/model.md` for the comparison.

# %%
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

# %%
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
