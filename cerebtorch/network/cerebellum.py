r"""The Purkinje-cell layer: PF weights per learner, AB teaching, CF gating, release sampling.

Each learner has ``n_purkinje`` PCs (default 6). PC 0 is the *release PC*; PCs 1.. are *state
PCs*, each taught through its ascending branch (AB) one mossy variable, optionally shifted ahead
in time so that it learns to predict it (default: θ, θ̇, θ̈, τ, and τ 20 ms ahead; paper Fig. 3F).

PC drive (threshold units), for learner ``b``, cell ``j``:

.. math::

    u_j(t) = g^E_j \frac{\sum_i w_{ij} x_i(t)}{\epsilon + \sum_i x_i(t)}
           - g^I_j \frac{\sum_k v_{kj} y_k(t)}{\epsilon + \sum_k y_k(t)} + b_j

with :math:`x` the granule (excitatory PF) traces, :math:`y` the stellate (inhibitory PF) traces,
:math:`w, v \in [0, 1]` the learned weights. The division by the population's instantaneous
activity is feed-forward shunting inhibition in its mean-field form; it makes the drive a
weighted *average* of the weights of the active fibres, so that with the instar rule of
:mod:`cerebtorch.network.plasticity` a state PC's drive becomes a kernel-regression estimate of
its AB variable (set ``normalise=False`` for the plain weighted sum). The drive feeds
neurons of the configured model (adaptive-threshold by default, :mod:`cerebtorch.network.neurons`;
:func:`purkinje_spikes`).

Ascending-branch inputs (all in [0, 1]):

- state PC: :math:`a(t) = a_0 + (1 - a_0)\,\nu(t + \text{lead})`, with :math:`\nu` the variable
  scaled to its encoder range and :math:`a_0` the AB's spontaneous level;
- release PC: :math:`a(t) = a_0 + (1 - a_0)\exp(-(t - t_r)^2 / 2\sigma^2)`: the release command
  (an efference copy around the release time :math:`t_r` of this trial) on top of the same
  spontaneous level.

The climbing fibre of the release PC signals a miss; a miss discards that PC's pending change.
State PCs have no CF error in this task (their CF is silent) and commit every trial.

Release: "the spike probability distribution of the release PC". The PC is the noise-free
adaptive-threshold neuron above, read with escape noise: its probability of firing at step t is
:math:`\min(1, e^{(v_t - \vartheta_t)/\beta})`. That, normalised over the swing and mixed with a
small uniform floor, is the release-time distribution. Each trial the membrane starts at the
equilibrium of its initial drive, so an untrained release PC (all weights zero, drive = bias)
has the same probability at every step: the uniform distribution.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

from cerebtorch.network.backend import Backend
from cerebtorch.network.fast import join_last_cpu, split_last_cpu
from cerebtorch.network.neuron_model import NeuronParams, as_neuron_params
from cerebtorch.network.neurons import AdaptiveThresholdParams
from cerebtorch.validation import ConfigError, check_positive, check_range


@dataclass(frozen=True)
class StateCell:
    """A state PC: which mossy variable its AB carries and how far ahead (s)."""

    variable: str
    """mossy-fibre variable name"""
    lead_s: float = 0.0
    """how far ahead the AB carries the variable (0: estimate, > 0: predict)"""

    def __post_init__(self) -> None:
        check_range(f"state cell {self.variable!r} lead_s", self.lead_s, 0.0, 0.25)


def _default_state_cells() -> list[StateCell]:
    return [StateCell("theta"), StateCell("theta_dot"), StateCell("theta_ddot"),
            StateCell("torque"), StateCell("torque", 0.02)]


@dataclass(frozen=True)
class PurkinjeParams:
    """Purkinje layer: cells, drive gains, AB signals, release sampling."""

    state_cells: list[StateCell] = field(default_factory=_default_state_cells)
    """the state PCs (the release PC is cell 0 and is always present)"""
    neuron: NeuronParams = AdaptiveThresholdParams(
        tau_membrane_s=0.005, tau_threshold_s=0.020, threshold_jump=1.0)
    """release-PC neuron model and its parameters (any :class:`~cerebtorch.network.neuron_model.NeuronParams`;
    in YAML ``class_path`` + ``init_args``, or the adaptive-threshold fields alone)"""
    state_neuron: NeuronParams = AdaptiveThresholdParams(
        tau_membrane_s=0.002, tau_threshold_s=0.005, threshold_jump=1.0)
    """state-PC neuron parameters: faster threshold recovery, so that the rate follows the drive
    rather than its derivative (with a slow threshold an adapting cell signals change)"""
    release_excitatory_gain: float = 4.0
    """g^E of the release PC (threshold units)"""
    release_inhibitory_gain: float = 0.5
    """g^I of the release PC"""
    release_bias: float = 0.5
    """b of the release PC; below threshold, so an untrained release PC is silent"""
    state_excitatory_gain: float = 1.2
    """g^E of the state PCs"""
    state_inhibitory_gain: float = 0.2
    """g^I of the state PCs"""
    state_bias: float = 1.15
    """b of the state PCs"""
    normalise: bool = True
    """divide each PF population's drive by its instantaneous total activity"""
    ab_spontaneous: float = 0.02
    """a_0: spontaneous AB level during the swing"""
    release_ab_sigma_s: float = 0.002
    """width of the release command on the release PC's AB (s)"""
    release_ab_lead_s: float = 0.0
    """how long before the release the release command on the AB is centred (s; the paper: 0).
    A release learned at time t recurs a little off t, by an amount that depends on the swing; the
    paper's swing learns at 0, the two-link swing drifts late and needs 3 ms (docs/extensions.md)"""
    release_floor: float = 0.02
    """probability mass of the uniform floor mixed into the release distribution"""
    release_noise_beta: float = 0.05
    """escape-noise width of the release PC (threshold units): its spike probability per step is
    min(1, exp((v - threshold) / beta)); the release distribution is that, normalised"""

    def __post_init__(self) -> None:
        for name in ("neuron", "state_neuron"):             # a mapping from a run's config.yaml
            object.__setattr__(self, name, as_neuron_params(getattr(self, name), f"purkinje.{name}",
                                                            AdaptiveThresholdParams))
        if not isinstance(self.state_cells, (list, tuple)) or not all(
                isinstance(c, StateCell) for c in self.state_cells):
            raise ConfigError("purkinje.state_cells must be a list of {variable, lead_s}")
        for name in ("release_excitatory_gain", "release_inhibitory_gain", "state_excitatory_gain",
                     "state_inhibitory_gain"):
            check_positive(f"purkinje.{name}", getattr(self, name), upper=1e3, allow_zero=True)
        check_range("purkinje.release_bias", self.release_bias, -1e3, 1e3)
        check_range("purkinje.state_bias", self.state_bias, -1e3, 1e3)
        check_range("purkinje.ab_spontaneous", self.ab_spontaneous, 0.0, 1.0, upper_open=True)
        check_positive("purkinje.release_ab_sigma_s", self.release_ab_sigma_s, upper=0.1)
        check_range("purkinje.release_ab_lead_s", self.release_ab_lead_s, -0.05, 0.05)
        check_range("purkinje.release_floor", self.release_floor, 0.0, 1.0)
        check_positive("purkinje.release_noise_beta", self.release_noise_beta, upper=100.0)

    @property
    def n_purkinje(self) -> int:
        return 1 + len(self.state_cells)

    def gains(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(g^E, g^I, b), each (n_pc,), release PC first."""
        n = len(self.state_cells)
        gE = torch.tensor([self.release_excitatory_gain] + [self.state_excitatory_gain] * n)
        gI = torch.tensor([self.release_inhibitory_gain] + [self.state_inhibitory_gain] * n)
        bias = torch.tensor([self.release_bias] + [self.state_bias] * n)
        return gE, gI, bias


NORMALISATION_EPS = 1e-3
"""added to a population's total trace before dividing by it (keeps silent moments finite)"""


def inverse_norm(traces: torch.Tensor) -> torch.Tensor:
    """1 / (eps + total trace): (..., T, n) -> (..., T)."""
    return 1.0 / (NORMALISATION_EPS + traces.sum(-1))


def normalised(traces: torch.Tensor) -> torch.Tensor:
    """Traces divided by the population's instantaneous total: (B, T, n) -> (B, T, n)."""
    return traces * inverse_norm(traces)[..., None]


def purkinje_drive(granule: torch.Tensor, stellate: torch.Tensor, w_exc: torch.Tensor,
                   w_inh: torch.Tensor, params: PurkinjeParams) -> torch.Tensor:
    """PC drive (B, T, n_pc) from traces (B, T, n_gc), (B, T, n_sc) and weights (B, n, n_pc)."""
    gE, gI, bias = (g.to(granule.dtype).to(granule.device) for g in params.gains())
    if params.normalise:
        granule, stellate = normalised(granule), normalised(stellate)
    return gE * torch.bmm(granule, w_exc) - gI * torch.bmm(stellate, w_inh) + bias


BLOCK_KERNEL_ROWS = 8192
"""(B T) rows from which :func:`purkinje_spikes` splits and joins its populations by kernel"""


def purkinje_spikes(drive: torch.Tensor, params: PurkinjeParams, dt_s: float, backend: Backend
                    ) -> tuple[torch.Tensor, torch.Tensor]:
    """PC drive (B, T, n_pc) -> (spikes, margin), both (B, T, n_pc): the release PC (cell 0) runs
    ``params.neuron``, the state PCs ``params.state_neuron``, each through its model's
    :meth:`~cerebtorch.network.neuron_model.NeuronModel.run` on ``backend``.

    Each trial starts from rest (the arm rests between throws): the membrane settled at the
    swing's first drive, adaptation at rest
    (:meth:`~cerebtorch.network.neuron_model.NeuronModel.settled_state`). On the compiled backend,
    two populations of one model that has a
    :meth:`~cerebtorch.network.neuron_model.NeuronModel.compiled_settled_blocks` kernel run in one
    call on the drive as it lies (no split, no join); the same values.
    """
    neuron, state_neuron = params.neuron, params.state_neuron
    if (backend is Backend.COMPILED and drive.device.type == "cpu" and drive.dtype in (torch.float32, torch.float64)
            and neuron.model is state_neuron.model):
        # both populations of one model: one kernel call over the drive's column blocks, where the model has one
        neuron.check_dt(dt_s)
        state_neuron.check_dt(dt_s)
        out = neuron.model.compiled_settled_blocks(drive, [(neuron, 0, 1), (state_neuron, 1, drive.shape[-1])], dt_s)
        if out is not None:
            return out
    # on the compiled backend, for many rows, the column blocks are split and joined by a kernel:
    # torch copies a block of 1 or 5 columns at ~6 ns per row (~2.5 ms of a 256-learner trial; the
    # kernels ~0.9). For a few learners torch's four ops cost less than three kernel calls.
    compiled = (backend is Backend.COMPILED and drive.device.type == "cpu" and drive.shape[-1] > 1
                and drive.dtype in (torch.float32, torch.float64) and drive[..., 0].numel() >= BLOCK_KERNEL_ROWS)
    parts = split_last_cpu(drive, 1) if compiled else (drive[..., :1].contiguous(), drive[..., 1:].contiguous())
    out = []
    for neuron, part in zip((params.neuron, params.state_neuron), parts):
        start = neuron.model.settled_state(neuron, part[:, 0])
        spikes, _, margin = neuron.model.run(part, neuron, dt_s, start, backend, record_margin=True)
        out.append((spikes, margin))
    return tuple(join_last_cpu(a, b) if compiled and a.dtype == b.dtype and a.device.type == "cpu"
                 else torch.cat([a, b], -1) for a, b in zip(out[0], out[1]))


def release_ab(t_s: torch.Tensor, release_time_s: torch.Tensor, params: PurkinjeParams) -> torch.Tensor:
    """Release PC's AB input: (T,) swing times, (B,) release times -> (B, T) in [a_0, 1]."""
    z = (t_s[None, :] - release_time_s[:, None]) / params.release_ab_sigma_s
    a0 = params.ab_spontaneous
    return a0 + (1.0 - a0) * torch.exp(-0.5 * z * z)


def spike_probability(margin: torch.Tensor, beta: float) -> torch.Tensor:
    r"""Per-step spike probability under escape noise: :math:`\min(1, e^{(v - \vartheta)/\beta})`.

    ``margin`` (B, T) is :math:`v - \vartheta` of the noise-free neuron at each step's decision
    (:func:`purkinje_spikes`); ``beta``
    is the noise width in threshold units. Where the PC fires the probability is 1; below
    threshold it falls off exponentially, so the distribution covers the whole excited stretch of
    the swing (and a little around it) rather than only the first threshold crossing.
    """
    scaled = margin / beta
    if scaled.requires_grad:
        return torch.exp(torch.clamp(scaled, max=0.0))
    return scaled.clamp_(max=0.0).exp_()             # the same arithmetic in place: no (B, T) temporaries


def release_distribution(release_spikes: torch.Tensor, floor: float) -> torch.Tensor:
    """(B, T) release-PC spikes -> (B, T) probabilities over the swing's time steps.

    ``p = (1 - floor) * s / sum(s) + floor / T``, and uniform where the PC did not fire. ``s`` may
    also be graded (a firing probability per step); it is normalised by its own total either way.
    """
    return _release_distribution(release_spikes, floor, keep_output=False)[0]


def release_distribution_and_output(release_spikes: torch.Tensor, floor: float) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`release_distribution` and the normalised ``s / sum(s)`` it mixes the floor into (the
    release PC's own output, (B, T); uniform where the PC did not fire), the same values."""
    return _release_distribution(release_spikes, floor, keep_output=True)


def _release_distribution(release_spikes, floor, keep_output):
    uniform = 1.0 / release_spikes.shape[-1]
    total = release_spikes.sum(-1, keepdim=True)
    # clamp only guards the division where total == 0 (that branch is discarded by the where)
    learned = release_spikes / total.clamp(min=torch.finfo(release_spikes.dtype).tiny)
    if learned.requires_grad or keep_output:
        mixed = (1.0 - floor) * learned + floor * uniform
    else:                                            # the same arithmetic in place
        mixed = learned.mul_(1.0 - floor).add_(floor * uniform)
    fired = total > 0
    output = torch.where(fired, learned, uniform) if keep_output else None
    return torch.where(fired, mixed, uniform), output


def sample_release_step(probabilities: torch.Tensor, uniforms: torch.Tensor) -> torch.Tensor:
    """Inverse-CDF sampling: (B, T) probabilities, (B,) uniforms in [0, 1) -> (B,) step index.

    The uniforms come from each learner's own generator, so a learner's draw does not depend on
    which other learners share its batch.
    """
    cdf = probabilities.cumsum(-1)
    cdf = cdf / cdf[:, -1:]
    u = uniforms.to(cdf.dtype).reshape(-1, 1).contiguous()                      # (B, 1)
    idx = torch.searchsorted(cdf.contiguous(), u, right=True).squeeze(-1)
    return idx.clamp(max=probabilities.shape[-1] - 1)
