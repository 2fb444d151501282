r"""The benchmark's reference network, built from cerebtorch's own modules.

4280 Poisson inputs (20 Hz) -> 6 adaptive-threshold cells, dense weights, 500 steps of 1 ms, and
a trace-based Hebbian update after each trial; B independent learners (own weights, own inputs).
The same network is given to Brian2 and BindsNET in :mod:`cerebtorch.bench.peers`.

Per learner ``b``, input ``i``, cell ``j`` and step ``t``:

.. math::

    u_j(t) = g \sum_i s_i(t)\, w_{ij}, \qquad
    x_i(t) = d_x x_i(t-1) + (1 - d_x) s_i(t),

the cells are :func:`cerebtorch.network.adaptive_threshold.adaptive_threshold_step` neurons driven by ``u``,
and after the trial each weight moves toward the presynaptic trace seen at the cell's spikes
(post-gated instar Hebbian rule, bounded in [0, 1]):

.. math::  \Delta w_{ij} = \eta \sum_t z_j(t)\,\big(x_i(t) - w_{ij}\big), \quad
           w \leftarrow \mathrm{clip}(w + \Delta w, 0, 1).

Two paths give the same spikes: :func:`run_eager` (dense torch, one op sequence per step: the
straightforward batched torch) and :func:`run_fast` (event-driven numba:
an input spike adds one weight row, so the work scales with the ~2 % of input-steps that spike).

Inputs are drawn as events from a per-learner seed (:func:`trial_seeds`): fibre by fibre, the
silent runs between spikes are geometric, drawn by an exact inverse-CDF table
(:func:`gap_table`) from splitmix64 uniforms, so every input-step spikes i.i.d. with
probability rate x dt, in O(spikes) rather than O(inputs x steps) and with no logarithm per
spike. :func:`run_fast` draws them inside its kernel; :func:`input_spikes` and
:func:`poisson_events` give the same events to the eager path and to the tests.

Per learner the fast kernel makes two passes over its ~43 000 input spikes, all in cache: draw
them (fibre-major), adding each spike's weight row into the (T, n_cells) drive as it is drawn
(the fibre's row is at hand), and, after the cells have run, add each spike's row of the
anti-causal post-spike filter into its fibre's Hebbian sum, updating the fibre's weight row as
soon as its spikes are summed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numba  # noqa: F401 - the kernels below are numba code
import numpy as np
import torch

# the inputs' generator; its public names stay reachable here, where the network's users look
from cerebtorch.bench.reference_inputs import (GAP_CELLS_LOG2, GAP_OUTCOMES, _capacity,  # noqa: F401
                                              dense_inputs, draw_input_spikes, gap_table, input_spikes,
                                              poisson_events, trial_seeds)
from cerebtorch.bench.lanes import sum_rows
from cerebtorch.network.adaptive_threshold import (AdaptiveThresholdParams, AdaptiveThresholdState,
                                                   adaptive_threshold_step)
from cerebtorch.network.backend import kernel_thread_budget
from cerebtorch.network.kernels.adaptive_threshold import Constants, neuron_step
from cerebtorch.network.kernels.runtime import compile_kernel, pick
from cerebtorch.validation import ConfigError, check_int, check_positive, check_range


MAX_INPUT_STEPS = 100_000_000
"""input-steps per learner-trial at most (the per-learner spike buffers grow with it)"""


@dataclass(frozen=True)
class ReferenceParams:
    """The reference network: inputs, cells, weights, learning rule and trial length."""

    n_inputs: int = 4280
    """Poisson input fibres"""
    n_cells: int = 6
    """adaptive-threshold output cells"""
    rate_hz: float = 20.0
    """input rate (Hz)"""
    n_steps: int = 500
    """steps per trial"""
    dt_s: float = 0.001
    """step (s)"""
    drive_gain: float = 1.5 / (4280 * 20.0 * 0.001 * 0.5)
    """g: drive per unit of summed spiking weight (mean drive 1.5 thresholds at w ~ U(0, 1))"""
    trace_tau_s: float = 0.020
    """presynaptic trace time constant (s)"""
    learning_rate: float = 0.002
    """eta of the Hebbian rule, per post spike"""
    neuron: AdaptiveThresholdParams = field(default_factory=lambda: AdaptiveThresholdParams(
        tau_membrane_s=0.010, tau_threshold_s=0.050, threshold_jump=1.0))
    """output cells"""

    def __post_init__(self) -> None:
        check_int("reference.n_inputs", self.n_inputs, 1, 1_000_000)
        check_int("reference.n_cells", self.n_cells, 1, 64)
        check_int("reference.n_steps", self.n_steps, 1, 1_000_000)
        if self.n_inputs * self.n_steps > MAX_INPUT_STEPS:
            raise ConfigError(f"reference.n_inputs x reference.n_steps must be at most {MAX_INPUT_STEPS:.0e} "
                              f"(the spike buffers), got {self.n_inputs} x {self.n_steps}")
        check_positive("reference.dt_s", self.dt_s, upper=0.01)
        check_positive("reference.rate_hz", self.rate_hz, upper=0.5 / self.dt_s,
                       upper_reason="an input spikes in at most half of its steps")
        check_positive("reference.drive_gain", self.drive_gain, upper=1e6)
        check_positive("reference.trace_tau_s", self.trace_tau_s, upper=10.0)
        check_range("reference.learning_rate", self.learning_rate, 0.0, 1.0)
        if not isinstance(self.neuron, AdaptiveThresholdParams):
            raise ConfigError(f"reference.neuron must be AdaptiveThresholdParams, got {self.neuron!r}")
        self.neuron.check_dt(self.dt_s, "reference.dt_s")

    @property
    def p_spike(self) -> float:
        """probability that an input spikes in a step (rate x dt)"""
        return self.rate_hz * self.dt_s


def initial_weights(params: ReferenceParams, n_learners: int, seed: int = 0,
                    dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """(B, n_inputs, n_cells) weights ~ U(0, 1), learner b from seed + b."""
    return torch.stack([torch.rand(params.n_inputs, params.n_cells, generator=torch.Generator().manual_seed(seed + b),
                                   dtype=dtype) for b in range(n_learners)])


def run_eager(params: ReferenceParams, w: torch.Tensor, inputs: torch.Tensor) -> torch.Tensor:
    """One trial, dense torch: inputs (B, T, n_in) -> output spikes (B, T, n_cells); updates ``w`` in place."""
    B, T, n_in = inputs.shape
    p = params.neuron
    d_x = math.exp(-params.dt_s / params.trace_tau_s)
    state = AdaptiveThresholdState(torch.zeros(B, params.n_cells, dtype=w.dtype),
                                   torch.full((B, params.n_cells), p.threshold_rest, dtype=w.dtype))
    trace = torch.zeros(B, n_in, dtype=torch.float64)
    hebb = torch.zeros(B, n_in, params.n_cells, dtype=torch.float64)                # sum_t x z
    post = torch.zeros(B, params.n_cells, dtype=torch.float64)                      # sum_t z
    spikes = torch.empty(B, T, params.n_cells, dtype=w.dtype)
    w64 = w.to(torch.float64)
    for t in range(T):
        s = inputs[:, t].to(torch.float64)                                          # (B, n_in)
        drive = (params.drive_gain * torch.bmm(s[:, None, :], w64)[:, 0]).to(w.dtype)   # (B, n_cells)
        z, state = adaptive_threshold_step(drive, state, p, params.dt_s)
        trace = d_x * trace + (1.0 - d_x) * s
        hebb += trace[:, :, None] * z.to(torch.float64)[:, None, :]
        post += z.to(torch.float64)
        spikes[:, t] = z
    dw = params.learning_rate * (hebb - post[:, None, :] * w64)
    w.copy_((w64 + dw).clamp(0.0, 1.0).to(w.dtype))
    return spikes


# ---------------------------------------------------------------------------- the fast kernel's passes
# ``cell_lanes`` is a tuple of n_cells float zeros: numba compiles one kernel per n_cells, with the
# loops over cells of constant length (unrolled), which run faster per input spike than loops of unknown
# length; the Hebbian pass starts its per-fibre sums from it.
@numba.njit(inline="always")
def cells_pass(y, gain, c, spikes_b, cell_lanes):
    """The adaptive-threshold cells (constants ``c``) on drive ``gain * y`` from rest; spikes into
    ``spikes_b`` (T, n_cells)."""
    n_cells = len(cell_lanes)
    v = np.zeros(n_cells, spikes_b.dtype)
    thr = np.full(n_cells, c.rest, spikes_b.dtype)
    drive = np.empty(n_cells, spikes_b.dtype)
    for t in range(y.shape[0]):
        for j in range(n_cells):
            drive[j] = gain * y[t, j]
            vb, th, spiked, _ = neuron_step(v[j], thr[j], drive[j], c)
            spikes_b[t, j] = 1.0 if spiked else 0.0
            v[j] = vb
            thr[j] = th


@numba.njit(inline="always")
def post_filter(spikes_b, d_x, q, post, cell_lanes):
    """Q_j(s) = sum_{t >= s} d^(t - s) z_j(t) into ``q`` (T + 1, n_cells), and the spike counts ``post``."""
    n_cells = len(cell_lanes)
    for j in range(n_cells):
        q[spikes_b.shape[0], j] = 0.0
        post[j] = 0.0
    for t in range(spikes_b.shape[0] - 1, -1, -1):
        for j in range(n_cells):
            q[t, j] = d_x * q[t + 1, j] + spikes_b[t, j]
            post[j] += spikes_b[t, j]


@numba.njit(inline="always")
def hebbian_pass(wb, times, starts, q, post, eta, d_x, cell_lanes):
    r"""The instar update of every weight row, in place: :math:`\sum_t x_i(t) z_j(t) = (1 - d)
    \sum_{\text{spikes of } i \text{ at } s} Q_j(s)`, one cache-resident ``q`` row per input
    spike, and a fibre's row updated as soon as its spikes are summed."""
    n_cells = len(cell_lanes)
    for i in range(wb.shape[0]):
        hebb = sum_rows(q, times, starts[i], starts[i + 1], cell_lanes)   # in vector registers, lane by lane in order
        wr = wb[i]
        for j in range(n_cells):
            nw = wr[j] + eta * ((1.0 - d_x) * hebb[j] - post[j] * wr[j])
            wr[j] = min(1.0, max(0.0, nw))


class Draw(NamedTuple):
    """What a learner's input spikes are drawn from: its seed, the gap table, the buffer size."""

    seeds: np.ndarray             # (B,) int64
    cells: np.ndarray             # the gap table (:func:`gap_table`)
    cum: np.ndarray
    capacity: int                 # input spikes a learner's buffer holds


class Trial(NamedTuple):
    """The trial's length, the drive's gain, the trace decay and the learning rate."""

    n_steps: int
    gain: float
    d_x: float
    eta: float


def _fast_kernel_py(draw, trial, c, w, spikes, cell_lanes, drawn):
    # no raise inside the loop: a second exit from a prange makes numba run it serially (and say so
    # only in a NumbaPerformanceWarning); the spike count goes out through ``drawn``
    seeds, cells, cum, capacity = draw
    T, gain, d_x, eta = trial
    B, n_in, _ = w.shape
    n_cells = len(cell_lanes)
    for b in numba.prange(B):
        times = np.empty(capacity, np.int32)         # this learner's input spikes, drawn here
        starts = np.empty(n_in + 1, np.int64)
        y = np.zeros((T, n_cells))                   # and their drive, added as they are drawn
        drawn[b] = draw_input_spikes(seeds[b], cells, cum, n_in, T, times[:0], times, starts, w[b], y, cell_lanes)
        if drawn[b] >= 0:                            # -1: the spike buffer was too small
            cells_pass(y, gain, c, spikes[b], cell_lanes)
            q = np.empty((T + 1, n_cells))
            post = np.empty(n_cells)
            post_filter(spikes[b], d_x, q, post, cell_lanes)
            hebbian_pass(w[b], times, starts, q, post, eta, d_x, cell_lanes)


_fast_kernel = compile_kernel(_fast_kernel_py)


def run_fast(params: ReferenceParams, w: torch.Tensor, seeds: np.ndarray) -> torch.Tensor:
    """One trial, event-driven numba, drawing the inputs of :func:`poisson_events` (``seeds``)
    inside the kernel: same spikes as :func:`run_eager` on those inputs; updates ``w`` in place."""
    spikes = torch.empty(w.shape[0], params.n_steps, params.n_cells, dtype=w.dtype)
    args = kernel_args(params, w, seeds, spikes)
    drawn = np.empty(w.shape[0], np.int64)
    with kernel_thread_budget():
        pick(_fast_kernel, w.shape[0])(*args, drawn)
    if (drawn < 0).any():
        raise RuntimeError(f"run_fast: the input spike buffer ({_capacity(params)} spikes) was too small for "
                           f"learner(s) {np.flatnonzero(drawn < 0).tolist()}")
    return spikes


def kernel_args(params: ReferenceParams, w: torch.Tensor, seeds: np.ndarray, spikes: torch.Tensor) -> tuple:
    """The fast kernel's arguments (numpy views of ``w`` and ``spikes``, so it updates them in place)."""
    B = w.shape[0]
    if tuple(w.shape) != (B, params.n_inputs, params.n_cells) or not w.is_contiguous() or w.device.type != "cpu":
        raise ValueError(f"run_fast: w must be a contiguous CPU tensor (B, {params.n_inputs}, {params.n_cells}), "
                         f"got {tuple(w.shape)} on {w.device}")
    if w.dtype not in (torch.float32, torch.float64):
        raise ValueError(f"run_fast: w must be float32 or float64, got {w.dtype}")
    if len(seeds) != B:
        raise ValueError(f"run_fast: one seed per learner: {B} learners, {len(seeds)} seeds")
    p = params.neuron
    d_m, d_th = p.decays(params.dt_s)
    cast = {torch.float32: np.float32, torch.float64: np.float64}[w.dtype]
    cells, cum = gap_table(params.p_spike)
    return (Draw(np.asarray(seeds, np.int64), cells, cum, _capacity(params)),
            Trial(params.n_steps, float(params.drive_gain), math.exp(-params.dt_s / params.trace_tau_s),
                  float(params.learning_rate)),
            Constants(cast(d_m), cast(1.0 - d_m), cast(d_th), cast(p.threshold_rest), cast(p.threshold_jump),
                      bool(p.reset), cast(p.v_reset)),
            w.numpy(), spikes.numpy(), (0.0,) * params.n_cells)
