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
# # 02 — One trial by hand
#
# One learner, one throw, step by step and without Lightning, with the package's own objects:
# the arm's state on the mossy fibres → granule and stellate cells → Purkinje-cell (PC) drive and
# spikes → the release time drawn from the release PC's spike probability → the throw → the
# climbing-fibre (CF) decision → the weight change. Then the paper's key rule: learning during an
# accurate throw is kept, a miss leaves the release PC's weights bit for bit as they were.
#
# One learner, a handful of trials: about half a minute on 2 CPU cores.

# %% tags=["parameters"]
SEED = 0          # the learner's random stream
MAX_TRIALS = 50   # trials to run while waiting for both a kept and a discarded trial

# %%
# %matplotlib inline
import math

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import torch
from IPython.display import display

from cerebtorch.analysis.script_figures import figures_to_files
from cerebtorch.network.release import sample_release_step
from cerebtorch.physics import flight_to_wall, good_window, outcome_names, release_state
from cerebtorch.task.throwing import ThrowingConfig, ThrowingTask

# As a script (python notebooks/02_one_trial_by_hand.py) the figures are saved to files, each path printed.
display = figures_to_files(globals().get("__file__"), display)


DEG = 180 / math.pi
config = ThrowingConfig()                          # the paper's model, default parameters
task = ThrowingTask(config, n_learners=1, seed=SEED)
learner = task.learner                             # CerebellarLearner: weights (B, n_pf, n_pc)
print(f"{config.encoding.n_granule} granule + {config.encoding.n_stellate} stellate parallel fibres, "
      f"{config.learner.purkinje.n_purkinje} Purkinje cells; weights {tuple(learner.w_exc.shape)} (excitatory), "
      f"{tuple(learner.w_inh.shape)} (inhibitory), all zero before training")
print(f"gain α = {float(task.alpha_per_s[0]):g} 1/s, target window ±{float(task.half_width_m[0]):g} m "
      f"around {config.target.height_m:g} m")

# %% [markdown]
# ## 1. Mossy fibres: the arm's state
#
# The mossy fibres carry θ, θ̇, θ̈ and the motor command τ along the swing (1 ms steps).
# `task.swing_batch()` builds them for each learner's current gain.

# %%
batch = task.swing_batch()
t_ms = batch.t_s.numpy() * 1e3
names = task.mossy_names()
fig, axes = plt.subplots(1, len(names), figsize=(13, 2.6), layout="constrained")
for j, (ax, name) in enumerate(zip(axes, names)):
    ax.plot(t_ms, batch.mossy[0, :, j], "k")
    ax.set_title(name); ax.set_xlabel("t (ms)")
plt.show()

# %% [markdown]
# ## 2. Granule and stellate cells
#
# Each granule cell (GC) has a 2-D Gaussian receptive field over a pair of mossy variables and is
# an adaptive-threshold spiking neuron; stellate cells (SC) are the same on coarser grids. One swing
# is a curve through each plane, so only a fraction of the cells fire, each for a short stretch of
# the swing: the parallel fibres form a basis over time and state. The PCs see each fibre through
# its trace (spikes low-pass filtered), `Swing.granule` / `Swing.stellate`.

# %%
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

# %% [markdown]
# ## 3. Purkinje cells: drive and spikes
#
# PC j's drive is the normalised excitatory (GC) input minus the normalised inhibitory (SC) input
# plus a bias, in threshold units; the PCs are adaptive-threshold neurons too. PC 0 is the
# *release PC*; PCs 1–5 are *state PCs* that learn θ, θ̇, θ̈, τ and τ 20 ms ahead. With all weights
# zero the release PC sits at its bias, below threshold, and is silent; the state PCs fire
# tonically at their bias.

# %%
drive = learner.drive(ctx.groups)                      # (B, T, n_pc)
pc_names = ["release"] + [c.variable + (f" +{c.lead_s * 1e3:g} ms" if c.lead_s else "")
                          for c in config.learner.purkinje.state_cells]
fig, axes = plt.subplots(1, 2, figsize=(13, 3), layout="constrained")
for j, name in enumerate(pc_names):
    axes[0].plot(t_ms, drive[0, :, j], label=name)
    st = torch.nonzero(ctx.spikes[0, :, j]).squeeze(1)
    axes[1].plot(t_ms[st], np.full(len(st), j), "|", ms=8, color="k")
axes[0].axhline(config.learner.purkinje.neuron.threshold_rest, color="k", ls=":", label="resting threshold")
axes[0].set_title("PC drive before learning"); axes[0].set_xlabel("t (ms)"); axes[0].legend(fontsize=7)
axes[1].set_yticks(range(len(pc_names)), pc_names); axes[1].set_xlabel("t (ms)")
axes[1].set_title(f"PC spikes (release PC: {int(ctx.spikes[0, :, 0].sum())} spikes)"); plt.show()

# %% [markdown]
# ## 4. Release sampling
#
# The release time is drawn from the release PC's spike probability over the swing (escape noise
# on the membrane's distance to threshold, `ctx.margin`), mixed with a small uniform floor. A silent
# PC gives the uniform distribution: before training any release time is as likely as any other
# (paper Fig. 4A). `sample_release_step` is inverse-CDF sampling; the task feeds it one uniform per
# learner from that learner's own random stream, and adds a uniform position within the 1 ms step.

# %%
demo = sample_release_step(p0.expand(5000, -1), torch.rand(5000, dtype=torch.float64))
fig, axes = plt.subplots(1, 2, figsize=(12, 2.8), layout="constrained")
axes[0].plot(t_ms, ctx.margin[0, :, 0], "k"); axes[0].set_title("release PC: v − threshold (margin)")
axes[1].plot(t_ms, p0[0], "k", label="p(release in step)")
axes[1].hist(t_ms[demo], bins=50, weights=np.full(len(demo), 1 / len(demo) * 50 / len(t_ms)),
             color="0.7", label="5000 draws (rescaled)")
axes[1].set_ylim(0, 3 * float(p0.max())); axes[1].set_title("release distribution before learning")
for ax in axes: ax.set_xlabel("t (ms)")
axes[1].legend(fontsize=8); plt.show()


# %% [markdown]
# ## 5. The throw
#
# `task.trial()` does the rest in one call: draw the release, throw, judge, let the learner learn,
# update the curriculum. We keep copies of the weights and the target window to see what changed.

# %%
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


# %% [markdown]
# ## 6. The climbing-fibre decision
#
# The throw is judged twice: against the real target (the `hit` column of `trials.csv`) and
# against the learner's own *target window*, which starts large (±2.5 m) and tightens as the
# learner improves. Outside the window the release PC's CF fires (an error): that trial's learning
# is forgotten and the window grows by 10 %. Inside it the CF is silent, the learning is kept and
# the window shrinks. A throw above the real target also lowers the torque gain by 5 %.

# %%
def cf_report(result, before, after):
    inside = bool(result.window_hit[0])
    print(f"trial {result.trial}: height {float(result.height_at_wall_m[0]):.2f} m, window "
          f"{config.target.height_m:g} ± {float(before['half_width_m'][0]):.3f} m -> "
          f"{'inside: CF silent, learning KEPT' if inside else 'outside: CF error, learning DISCARDED'}")
    print(f"  window ±{float(before['half_width_m'][0]):.3f} m -> ±{float(after['half_width_m'][0]):.3f} m;"
          f" gain level {int(before['gain_level'][0])} -> {int(after['gain_level'][0])}")


cf_report(*trials[0])


# %% [markdown]
# ## 7. The weight change
#
# Ascending-branch (AB) – parallel-fibre LTP: during the swing each PC's AB input carries what that
# PC should learn (for the release PC, the release command: a 2 ms burst at the release time, over a
# small spontaneous level), and every PF–PC synapse moves toward the AB level seen while its fibre
# was active (a bounded instar rule). The state PCs' CFs are silent, so they learn on every trial;
# the release PC keeps its change only when its CF was silent. Each GC is plotted at the time its
# trace peaks on this swing.

# %%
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


# %% [markdown]
# ## 8. Kept vs discarded
#
# Run trials until we have seen both a throw inside the window (learning kept) and one outside it
# (learning discarded). On the miss the release PC's weights are *bit-for-bit* what they were
# (`torch.equal`), while the state PCs still learn the arm's trajectory.

# %%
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

# %%
fig, axes = plt.subplots(1, 2, figsize=(13, 3), layout="constrained", sharey=True)
for ax, name in zip(axes, ("kept", "discarded")):
    plot_weight_change(*examples[name], ax, f"trial {examples[name][0].trial}: {name} "
                       f"({outcome_names()[int(examples[name][0].outcome[0])]})")
plt.show()
for name in ("kept", "discarded"):
    cf_report(*examples[name])

# %% [markdown]
# ## 9. What one kept trial did to the release
#
# After the committed trial(s) the release PC is excited by the fibres active around the kept
# release times, so it fires there and the release distribution is no longer uniform: the next
# throws are drawn mostly from near the releases that were inside the window. That is the whole
# learning loop; `03_analyse_a_run.ipynb` follows it over many trials and learners.

# %%
p1, ctx1 = learner.release_probability(task.swing_batch())
kept_ms = [float(r.release_time_s[0]) * 1e3 for r, _, _ in trials if bool(r.window_hit[0])]
fig, axes = plt.subplots(1, 2, figsize=(13, 3), layout="constrained")
axes[0].plot(t_ms, learner.drive(ctx1.groups)[0, :, 0], "k", label="drive now")
axes[0].plot(t_ms, drive[0, :, 0], "0.6", label="drive before")
axes[0].axhline(config.learner.purkinje.neuron.threshold_rest, color="k", ls=":")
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
