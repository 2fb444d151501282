r"""The Purkinje-cell layer: its parameters, the PC drive from the PF traces, and the PCs' spikes.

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
neurons of the configured model (adaptive-threshold by default,
:mod:`cerebtorch.network.adaptive_threshold`; :func:`purkinje_spikes`). Its compiled twin reads
the PF spike lists instead of the traces (:func:`event_drive`, one weight row per spike).

Ascending-branch inputs (all in [0, 1]):

- state PC: :math:`a(t) = a_0 + (1 - a_0)\,\nu(t + \text{lead})`, with :math:`\nu` the variable
  scaled to its encoder range and :math:`a_0` the AB's spontaneous level;
- release PC: :math:`a(t) = a_0 + (1 - a_0)\exp(-(t - t_r)^2 / 2\sigma^2)`: the release command
  (an efference copy around the release time :math:`t_r` of this trial) on top of the same
  spontaneous level.

The climbing fibre of the release PC signals a miss; a miss discards that PC's pending change.
State PCs have no CF error in this task (their CF is silent) and commit every trial.

The release PC's AB command and the release-time distribution are in :mod:`cerebtorch.network.release`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

from cerebtorch.network.adaptive_threshold import AdaptiveThresholdParams
from cerebtorch.network.backend import Backend, kernel_thread_budget, kernels
from cerebtorch.network.neuron_model import NeuronParams, as_neuron_params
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
        if len(self.state_cells) == 0:
            raise ConfigError("purkinje.state_cells must hold at least one {variable, lead_s} (the state PCs "
                              "beside the release PC; the paper has 5), got []")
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
    # on the compiled backend, for many rows, the column blocks are split and joined by a kernel
    # (torch's strided copy of a block of a few columns is slow per row); for a few learners
    # torch's four ops cost less than three kernel calls (docs/performance.md)
    compiled = (backend is Backend.COMPILED and drive.device.type == "cpu" and drive.shape[-1] > 1
                and drive.dtype in (torch.float32, torch.float64) and drive[..., 0].numel() >= BLOCK_KERNEL_ROWS)
    parts = split_columns(drive, 1) if compiled else (drive[..., :1].contiguous(), drive[..., 1:].contiguous())
    out = []
    for neuron, part in zip((params.neuron, params.state_neuron), parts):
        start = neuron.model.settled_state(neuron, part[:, 0])
        spikes, _, margin = neuron.model.run(part, neuron, dt_s, start, backend, record_margin=True)
        out.append((spikes, margin))
    return tuple(join_columns(a, b) if compiled and a.dtype == b.dtype and a.device.type == "cpu"
                 else torch.cat([a, b], -1) for a, b in zip(out[0], out[1]))


# ---------------------------------------------------------------------------- the compiled twins (CPU)
def pack_swing_events(swings):
    """Lay out ``swings``, a sequence of ``(granule, stellate, active_granule, active_stellate,
    inv_norm_granule, inv_norm_stellate)`` (:class:`~cerebtorch.network.pf_traces.SpikeEvents`,
    ascending int64 tensors of the fibres that spike, (T,) tensors), for :func:`event_drive`:
    a :class:`cerebtorch.network.kernels.purkinje.SwingEvents`. All must have the same T."""
    k = kernels().purkinje
    granule, stellate, act_g, act_s, inv_g, inv_s = zip(*swings)
    if len({e.ptr.shape[0] for e in granule + stellate}) != 1:
        raise ValueError("pack_swing_events: the swings must have the same number of steps")

    def population(events, active, inv_norm):
        return k.pack_population([e.ptr for e in events], [e.index for e in events],
                                 [a.contiguous().numpy() for a in active], [x.contiguous().numpy() for x in inv_norm])
    return k.SwingEvents(population(granule, act_g, inv_g), population(stellate, act_s, inv_s))


def event_drive(swings, who, weights, gains, trace_decay: float, normalise: bool, out: torch.Tensor) -> None:
    r"""PC drive of the learners ``who`` = (learners, swing_of) (int64), learner ``learners[k]``
    on swing ``swing_of[k]`` of ``swings`` (:func:`pack_swing_events`), written into ``out``
    (B, T, n_pc): one kernel call for every swing of the trial. ``weights`` = (w_exc, w_inh) and
    ``gains`` = (g^E, g^I, b) are the learners' (:func:`purkinje_drive`'s).

    The PF trace is a linear filter of the spikes, :math:`x_t = d x_{t-1} + (1 - d) s_t`, so the
    dense product :math:`\sum_i x_i(t) w_{ij}` equals :math:`y_t = d\,y_{t-1} + (1-d)\sum_{i \in
    s_t} w_{ij}`: one weight row per spike instead of ``n_pf`` multiply-adds per step. ``y`` runs
    in float64 and is cast to the network dtype where the dense product would round, then
    normalised and gained as in :func:`purkinje_drive`; the same value to rounding.
    """
    k = kernels().purkinje
    who = k.check_learner_swings(*who, swings.granule.ptr.shape[0], "event_drive")
    gain_exc, gain_inh, bias = (g.contiguous().numpy() for g in gains)
    with kernel_thread_budget():
        k.event_drive(swings, who, k.Weights(weights[0].numpy(), weights[1].numpy()),
                      k.DriveConstants(float(trace_decay), float(1.0 - trace_decay), gain_exc, gain_inh, bias,
                                       bool(normalise)), out.numpy())


def split_columns(x: torch.Tensor, k: int) -> tuple[torch.Tensor, torch.Tensor]:
    """``x[..., :k].contiguous(), x[..., k:].contiguous()`` of a (B, T, n) CPU tensor, in one
    parallel pass."""
    x = x.contiguous()
    n = x.shape[-1]
    left = torch.empty(x.shape[:-1] + (k,), dtype=x.dtype)
    right = torch.empty(x.shape[:-1] + (n - k,), dtype=x.dtype)
    with kernel_thread_budget():
        kernels().purkinje.column_blocks(x.view(-1, n).numpy(), left.view(-1, k).numpy(),
                                         right.view(-1, n - k).numpy(), True, x.shape[0])
    return left, right


def join_columns(left: torch.Tensor, right: torch.Tensor) -> torch.Tensor:
    """``torch.cat([left, right], -1)`` of two (B, T, .) CPU tensors of one dtype, in one pass."""
    left, right = left.contiguous(), right.contiguous()
    k, m = left.shape[-1], right.shape[-1]
    out = torch.empty(left.shape[:-1] + (k + m,), dtype=left.dtype)
    with kernel_thread_budget():
        kernels().purkinje.column_blocks(out.view(-1, k + m).numpy(), left.view(-1, k).numpy(),
                                         right.view(-1, m).numpy(), False, out.shape[0])
    return out
