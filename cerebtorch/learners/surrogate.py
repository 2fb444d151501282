r"""Surrogate-gradient comparator: the cerebellar learner's spiking release cell, trained end to
end by backpropagation through time.

The release distribution is made exactly as the cerebellar learner's release PC makes it: the
swing -> mossy fibres -> granule/stellate traces (:class:`~cerebtorch.learners.granule_swings.GranuleSwings`,
the same encoder and cache; nothing is differentiated there) -> the PC drive

.. math::  u_b(t) = g^E_b \frac{x(t) \cdot w_b}{\epsilon + \sum_i x_i(t)}
                  - g^I_b \frac{y(t) \cdot v_b}{\epsilon + \sum_k y_k(t)} + c_b

-> the adaptive-threshold release PC (``purkinje.neuron``) from its settled state -> the escape-noise
spike probability :math:`\min(1, e^{m_b(t)/\beta})` of its margins, normalised with the uniform
floor (:func:`~cerebtorch.network.release.release_distribution`). The weights
:math:`w_b` (B, n_gc) and :math:`v_b` (B, n_sc) start at 0 (uniform release, as the untrained
PC) and are parameters; with ``learn_gains`` so are :math:`g^E_b, g^I_b, c_b` (B,).

Learning: after each throw, Adam (``learning_rate``) on :math:`\sum_b L_b`, backpropagated
through the T steps of the swing with the spike's derivative replaced by a surrogate
(:mod:`cerebtorch.learners.surrogate_spike`), the loss being the gradient comparator's expected
soft squared miss under the release distribution,
:math:`L_b = \sum_t p_b(t) (D\tanh((h_b(t) - c)/D))^2` (:mod:`cerebtorch.learners.gradient`:
the arm's tip state at each step through the differentiable arm and ballistics). After each step
the weights are projected back to [0, 1], the cerebellar learner's range (``clamp_weights``),
so excitatory fibres stay excitatory. Only the release PC exists here: the state PCs of the
cerebellar learner take no part in the release and are not trained.

What it is told: the gradient comparator's rich signal (``observes``: the target's height, and
a model of its own arm and the ball's flight). :mod:`cerebtorch.learners.surrogate_cf` is the
same network told only the CF error and too-high.

Batching: the parameters are (B, ...) tensors, learners on the same swing share one
(T, n) @ (n, n_g) product, every loss is a sum over learners and Adam is element-wise, so a
learner's run does not depend on its batch. Adam's state travels in ``get_extra_state``.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import NamedTuple

import torch

from cerebtorch.learners.base import Learner, LearnerParams, TaskSpec
from cerebtorch.learners.gradient import expected_squared_miss, release_heights, soft_squared_miss
from cerebtorch.learners.granule_swings import GranuleSwings
from cerebtorch.learners.surrogate_spike import SURROGATES, release_pc_run
from cerebtorch.network.backend import choose_backend
from cerebtorch.network.purkinje import PurkinjeParams
from cerebtorch.network.release import release_distribution, spike_probability
from cerebtorch.network.mossy_fibres import MossyFibreEncoder
from cerebtorch.network.adaptive_threshold import AdaptiveThresholdParams
from cerebtorch.physics.arm import SerialArm
from cerebtorch.validation import ConfigError, check_choice, check_int, check_positive


@dataclass(frozen=True)
class SurrogateParams(LearnerParams):
    """The surrogate-gradient comparator told the rich signal (module docstring)."""

    purkinje: PurkinjeParams = field(default_factory=PurkinjeParams)
    """the release PC's neuron, gains, bias, escape noise and floor (the cerebellar learner's
    defaults; its state cells are not used)"""
    surrogate: str = "fast_sigmoid"
    """the spike's surrogate derivative: 'fast_sigmoid' (SuperSpike) or 'arctan' (snnTorch atan)"""
    steepness: float = 10.0
    """k of the surrogate, per threshold unit: fast sigmoid 1/(1 + k|m|)^2, arctan
    (k/2)/(1 + (pi k m / 2)^2)"""
    learning_rate: float = 0.03
    """Adam learning rate on the weights (in [0, 1]); how 0.03 was chosen: docs/comparators.md"""
    learn_gains: bool = False
    """also train the release PC's excitatory and inhibitory gains (kept >= 0) and its bias, per learner"""
    clamp_weights: bool = True
    """project the PF weights back to [0, 1] after every step (False: unbounded, any sign)"""
    miss_scale_m: float = 3.0
    """D of the soft squared miss (D tanh(d / D))^2 (as the gradient comparator's)"""
    updates_per_trial: int = 1
    """optimiser steps per trial"""

    def __post_init__(self) -> None:
        check_choice("learner.surrogate", self.surrogate, SURROGATES)
        check_positive("learner.steepness", self.steepness, upper=1e4)
        check_positive("learner.learning_rate", self.learning_rate, upper=10.0)
        check_positive("learner.miss_scale_m", self.miss_scale_m, upper=1000.0)
        check_int("learner.updates_per_trial", self.updates_per_trial, 1, 1000)
        for name in ("learn_gains", "clamp_weights"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"learner.{name} must be true or false, got {getattr(self, name)!r}")
        if not isinstance(self.purkinje.neuron, AdaptiveThresholdParams):
            raise ConfigError("learner.purkinje.neuron: the surrogate comparator differentiates the "
                              f"adaptive-threshold neuron, got {type(self.purkinje.neuron).__name__}")

    def check_task(self, task: TaskSpec) -> None:
        self.purkinje.neuron.check_dt(task.dt_s, "dt_s (release Purkinje cell)")
        if task.n_joints != 1:
            raise ConfigError(f"learner {type(self).__name__} differentiates the paper's one-link swing; "
                              f"arm.links has {task.n_joints} links (use CerebellarParams or ReinforceParams)")


def swing_states(batch, task: TaskSpec) -> tuple[torch.Tensor, torch.Tensor]:
    """(θ, θ̇) (B, T) at the middle of each step of each learner's swing (the arm's real path
    under motor noise), as the gradient comparator's ``swing_states``."""
    if batch.actual is not None:
        mid = 0.5 * (batch.actual[:, :-1] + batch.actual[:, 1:])                    # (B, T, 2)
        return mid[..., 0], mid[..., 1]
    q, qd, _ = task.swing.joints(batch.t_s + 0.5 * task.dt_s, batch.alpha_per_s[:, None])  # (B, T, 1)
    return q[..., 0], qd[..., 0]


class SurrogateContext(NamedTuple):
    """What :meth:`SurrogateLearner.release_probability` hands on to :meth:`SurrogateLearner.learn`."""

    groups: list                  # [(Swing, learner indices)]
    spikes: torch.Tensor          # (B, T, 1) release-PC spikes, detached
    probs: torch.Tensor           # (B, T) float64 release distribution, in its autograd graph


class SurrogateLearner(Learner):
    """B spiking release PCs trained by BPTT with a surrogate spike derivative (module docstring)."""

    observes = ("cf_error", "too_high", "height_at_wall_m", "window_centre_m")
    """the gradient comparator's signal: more than the CF (see :mod:`cerebtorch.learners.gradient`)"""

    def __init__(self, params: SurrogateParams, task: TaskSpec, n_learners: int, seed: int = 0,
                 device: str | torch.device = "cpu"):
        super().__init__(params, task, n_learners, seed, device)
        p, B, dtype = params.purkinje, n_learners, task.dtype
        self.purkinje = p
        self.encoder = MossyFibreEncoder(task.encoding, task.dt_s).to(device)
        self.swings = GranuleSwings(self.encoder, p, task, dtype)
        enc = task.encoding
        self.w_exc = torch.nn.Parameter(torch.zeros(B, enc.n_granule, dtype=dtype, device=device))
        self.w_inh = torch.nn.Parameter(torch.zeros(B, enc.n_stellate, dtype=dtype, device=device))
        gains = [torch.full((B,), value, dtype=dtype, device=device)
                 for value in (p.release_excitatory_gain, p.release_inhibitory_gain, p.release_bias)]
        if params.learn_gains:
            self.gain_exc, self.gain_inh, self.bias = (torch.nn.Parameter(g) for g in gains)
        else:
            for name, g in zip(("gain_exc", "gain_inh", "bias"), gains):
                self.register_buffer(name, g, persistent=False)
        self.optimizer = torch.optim.Adam([q for q in self.parameters()], lr=params.learning_rate)
        self.arm = SerialArm(task.arm)

    @property
    def device(self) -> torch.device:
        return self.w_exc.device

    def clear_cache(self) -> None:
        self.swings.clear()

    def groups(self, batch):
        """[(Swing, learner indices)] of this trial's swings (cached per key)."""
        self.swings.backend = choose_backend(self.device, self.task_spec.backend)
        return self.swings.groups(batch, self.device)

    # ------------------------------------------------------------------ network
    def currents(self, groups) -> tuple[torch.Tensor, torch.Tensor]:
        """Normalised excitatory and inhibitory PF currents before the gains, (B, T) each."""
        parts_e, parts_i, order = [], [], []
        for swing, idx in groups:
            e = swing.granule @ self.w_exc[idx].T                                   # (T, n_g)
            i = swing.stellate @ self.w_inh[idx].T
            if self.purkinje.normalise:
                e, i = e * swing.inv_norm_granule[:, None], i * swing.inv_norm_stellate[:, None]
            parts_e.append(e.T)
            parts_i.append(i.T)
            order.append(idx)
        order = torch.cat(order)
        inverse = torch.empty_like(order)
        inverse[order] = torch.arange(order.numel(), device=order.device)
        exc, inh = torch.cat(parts_e)[inverse], torch.cat(parts_i)[inverse]      # (B, T) in learner order
        return exc, inh

    def drive(self, groups) -> torch.Tensor:
        """Release-PC drive (B, T), differentiable in the weights (and gains)."""
        exc, inh = self.currents(groups)
        return self.gain_exc[:, None] * exc - self.gain_inh[:, None] * inh + self.bias[:, None]

    def forward_release(self, groups) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(release distribution (B, T) float64, spikes (B, T), drive (B, T)), in the autograd
        graph when grad is enabled."""
        p = self.params
        drive = self.drive(groups)
        spikes, margin = release_pc_run(drive, self.purkinje.neuron, self.task_spec.dt_s, p.surrogate, p.steepness)
        probs = release_distribution(spike_probability(margin.to(torch.float64), self.purkinje.release_noise_beta),
                                     self.purkinje.release_floor)
        return probs, spikes, drive

    def release_probability(self, batch) -> tuple[torch.Tensor, SurrogateContext]:
        """The release distribution (B, T), detached; the context keeps its autograd graph, so the
        first update of :meth:`learn` (the parameters unchanged since) needs no second forward pass."""
        groups = self.groups(batch)
        with torch.enable_grad():
            probs, spikes, _ = self.forward_release(groups)
        return probs.detach(), SurrogateContext(groups, spikes.detach()[..., None], probs)

    # ------------------------------------------------------------------ learning
    def loss(self, batch, probs: torch.Tensor, release_time_s: torch.Tensor, feedback) -> torch.Tensor:
        """(B,) per-learner loss to minimise: the expected soft squared miss."""
        theta, theta_dot = swing_states(batch, self.task_spec)
        task = self.task_spec
        h = release_heights(self.arm, theta, theta_dot, task.target.distance_m, task.arm.gravity_m_s2)
        cost = soft_squared_miss(h, feedback.window_centre_m[:, None], self.params.miss_scale_m)  # (B, T)
        return expected_squared_miss(probs.log(), cost)

    def learn(self, batch, context: SurrogateContext, release_time_s: torch.Tensor, feedback) -> None:
        """Adam step(s) on the summed loss, BPTT through the swing (under ``torch.enable_grad``)."""
        with torch.enable_grad():
            for update in range(self.params.updates_per_trial):
                self.optimizer.zero_grad(set_to_none=True)
                probs = context.probs if update == 0 else self.forward_release(context.groups)[0]
                self.loss(batch, probs, release_time_s, feedback).sum().backward()  # a sum: each its own
                self.optimizer.step()
                with torch.no_grad():
                    if self.params.clamp_weights:
                        self.w_exc.clamp_(0.0, 1.0)
                        self.w_inh.clamp_(0.0, 1.0)
                    if self.params.learn_gains:     # gains are magnitudes: excitation stays excitation
                        self.gain_exc.clamp_(min=0.0)
                        self.gain_inh.clamp_(min=0.0)
        self.after_learning(feedback)

    def after_learning(self, feedback) -> None:
        """What a subclass updates after the optimiser's steps (default: nothing)."""

    def get_extra_state(self) -> dict:
        return {"optimizer": self.optimizer.state_dict()}

    def set_extra_state(self, state: dict) -> None:
        # a deep copy, so that an in-memory state_dict is not shared with the learner it came from
        self.optimizer.load_state_dict(copy.deepcopy(state["optimizer"]))

    # ------------------------------------------------------------------ what the loggers read
    def trial_spikes(self, context: SurrogateContext) -> torch.Tensor:
        return context.spikes

    def cell_names(self) -> list[str]:
        return ["release"]

    def weight_histograms(self) -> dict[str, torch.Tensor]:
        return {"release_excitatory": self.w_exc.detach(), "release_inhibitory": self.w_inh.detach()}

    def synaptic_weights(self) -> list[torch.Tensor]:
        return [self.w_exc.detach(), self.w_inh.detach()]

    @torch.no_grad()
    def snapshot(self, batch, learners: int) -> dict:
        """The release PC's currents, drive, spikes, release distribution and weights (Fig. 3C–E)."""
        groups = self.groups(batch)
        exc, inh = self.currents(groups)
        probs, spikes, drive = self.forward_release(groups)
        per_learner = {"release_excitatory_current": self.gain_exc[:, None] * exc,
                       "release_inhibitory_current": self.gain_inh[:, None] * inh, "drive": drive[..., None],
                       "spikes": spikes[..., None], "release_probability": probs,
                       "w_exc_release": self.w_exc, "w_inh_release": self.w_inh}
        out = {k: v[:learners].detach().cpu() for k, v in per_learner.items()}
        out["release_bias"] = float(self.bias[0])
        return out


SurrogateParams.learner_class = SurrogateLearner
