r"""The benchmark's reference network, built from cerebtorch's own modules (issue 5).

4280 Poisson inputs (20 Hz) -> 6 adaptive-threshold cells, dense weights, 500 steps of 1 ms, and
a trace-based Hebbian update after each trial; B independent learners (own weights, own inputs).
The same network is given to Brian2 and BindsNET in :mod:`cerebtorch.bench.peers`.

Per learner ``b``, input ``i``, cell ``j`` and step ``t``:

.. math::

    u_j(t) = g \sum_i s_i(t)\, w_{ij}, \qquad
    x_i(t) = d_x x_i(t-1) + (1 - d_x) s_i(t),

the cells are :func:`cerebtorch.network.neurons.adaptive_threshold_step` neurons driven by ``u``,
and after the trial each weight moves toward the presynaptic trace seen at the cell's spikes
(post-gated instar Hebbian rule, bounded in [0, 1]):

.. math::  \Delta w_{ij} = \eta \sum_t z_j(t)\,\big(x_i(t) - w_{ij}\big), \quad
           w \leftarrow \mathrm{clip}(w + \Delta w, 0, 1).

Two paths give the same spikes: :func:`run_eager` (dense torch, one op sequence per step: the
straightforward batched torch of the issue's table) and :func:`run_fast` (event-driven numba:
an input spike adds one weight row, so the work scales with the ~2 % of input-steps that spike).

Inputs are drawn as events from a per-learner seed (:func:`trial_seeds`): fibre by fibre, the
silent runs between spikes are geometric, drawn by an exact inverse-CDF table
(:func:`gap_table`) from splitmix64 uniforms, so every input-step spikes i.i.d. with
probability rate x dt, in O(spikes) rather than O(inputs x steps) and with no logarithm per
spike. :func:`run_fast` draws them inside its kernel; :func:`input_spikes` and
:func:`poisson_events` give the same events to the eager path and to the tests.

Per learner the fast kernel makes three passes over its ~43 000 input spikes, all in cache:
draw them (fibre-major), add each spike's weight row into the (T, n_cells) drive, and, after the
cells have run, add each spike's row of the anti-causal post-spike filter into its fibre's
Hebbian sum, updating the fibre's weight row as soon as its spikes are summed.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numba  # noqa: F401 - the kernels below are numba code
import numpy as np
import torch

from cerebtorch.network.compiled import compile_kernel, pick_kernel, kernel_thread_budget
from cerebtorch.network.neurons import (AdaptiveThresholdParams, AdaptiveThresholdState, adaptive_threshold_step,
                                        neuron_step)
from cerebtorch.validation import ConfigError, check_int, check_positive, check_range


MAX_INPUT_STEPS = 100_000_000
"""input-steps per learner-trial at most (the per-learner spike buffers grow with it)"""


@dataclass(frozen=True)
class ReferenceParams:
    """The issue's reference network."""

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


def trial_seeds(n_learners: int, generator: torch.Generator) -> np.ndarray:
    """One seed per learner for this trial's inputs, drawn from ``generator``."""
    return torch.randint(0, 2**62, (n_learners,), generator=generator).numpy()


_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
GAP_OUTCOMES = 256
"""outcomes of one gap draw: 0..254 silent input-steps then a spike, or 255: 255 silent input-steps
and draw again"""
GAP_CELLS_LOG2 = 14
"""the inverse-CDF lookup table has 2**14 cells (16 kB of uint8)"""
_CELL_SHIFT = np.uint64(64 - GAP_CELLS_LOG2)


@functools.lru_cache(maxsize=16)
def gap_table(p_spike: float) -> tuple[np.ndarray, np.ndarray]:
    r"""Inverse-CDF table of the silent run before the next input spike, ``(cells, cum)``.

    Input-steps spike i.i.d. with probability :math:`p`, so the number of silent input-steps
    before the next spike is geometric, :math:`P(r) = p q^r`, :math:`q = 1 - p`. The table holds
    outcomes :math:`r = 0 \ldots K-1` (:math:`K = 255`) with those probabilities and an overflow
    outcome :math:`K` (probability :math:`q^K`) meaning "K silent steps, then draw again": by
    memorylessness that is exactly the geometric law, with a bounded table.

    ``cum`` (K + 2,) uint64 holds the cumulative masses in units of :math:`2^{-64}`:
    outcome r takes the uniform 64-bit integers :math:`u` with ``cum[r] <= u < cum[r + 1]``
    (a bound of :math:`2^{64}` is stored as :math:`2^{64} - 1`; the last is never compared). The masses
    are the exact probabilities of the float ``p_spike`` (rational arithmetic) rounded to
    multiples of :math:`2^{-64}`, so each outcome is within :math:`2^{-56}` of the closed form.
    ``cells`` (2**14,) uint8 gives the outcome of the lowest ``u`` of each cell of the top 14
    bits, so a draw is one table read and (for the ~1 % of cells a boundary crosses) a step or
    two along ``cum``: no logarithm, and no unpredictable branch.
    """
    from fractions import Fraction

    if not 0.0 < p_spike < 1.0:
        raise ValueError(f"gap_table: p_spike must be in (0, 1), got {p_spike!r}")
    K = GAP_OUTCOMES - 1
    p = Fraction(p_spike)
    q = 1 - p
    exact = [p * q**r for r in range(K)] + [q**K]
    total = 1 << 64
    mass = [int(round(x * total)) for x in exact]
    mass[0] += total - sum(mass)                      # rounding residue (< 2^-56) to the likeliest
    cum = [0]
    for m in mass:
        cum.append(cum[-1] + m)
    shift = 64 - GAP_CELLS_LOG2
    cells, r = [], 0
    for c in range(1 << GAP_CELLS_LOG2):
        while cum[r + 1] <= c << shift:
            r += 1
        cells.append(r)
    # bounds of 2^64 (the last, and outcomes that round to zero mass) stored as 2^64 - 1: at most
    # 2^-64 moves to such an outcome, within the 2^-56 above
    cum = [min(c, total - 1) for c in cum]
    return np.array(cells, np.uint8), np.array(cum, np.uint64)


_DRAW_BLOCK = 256
"""uniforms hashed per block: splitmix64 is a hashed counter, so a block is one vectorised loop"""


@numba.njit(cache=True)
def draw_input_spikes(seed, cells, cum, n_in, T, fibres, times, starts):
    """One learner's input spikes, fibre-major: spike ``m`` is fibre ``fibres[m]`` at step
    ``times[m]``, sorted by fibre, then step; fibre i's spikes are ``starts[i]:starts[i + 1]``
    (starts (n_in + 1,)). Walks the flattened (n_in, T) grid by silent runs drawn from
    :func:`gap_table`, so each input-step spikes i.i.d. with probability p.
    Returns the spike count (-1: the buffers are too small).

    Uniform n (n = 1, 2, ...) is splitmix64's output for ``seed + n * golden`` (a counter hashed;
    passes BigCrush): one per spike and one per 255 silent input-steps.
    """
    K = cum.shape[0] - 2
    base = np.uint64(seed)
    uniforms = np.empty(_DRAW_BLOCK, np.uint64)
    pos, k = -1, 0
    total = n_in * T
    inv_T = 1.0 / T
    starts[:] = 0
    walking = True
    while walking:
        for m in range(_DRAW_BLOCK):
            z = base + np.uint64(m + 1) * _GOLDEN
            z = (z ^ (z >> np.uint64(30))) * _MIX1
            z = (z ^ (z >> np.uint64(27))) * _MIX2
            uniforms[m] = z ^ (z >> np.uint64(31))
        base = base + np.uint64(_DRAW_BLOCK) * _GOLDEN
        for m in range(_DRAW_BLOCK):
            u = uniforms[m]
            r = np.int64(cells[np.int64(u >> _CELL_SHIFT)])
            while r < K and u >= cum[r + 1]:
                r += 1
            if r == K:
                pos += K
                continue
            pos += r + 1
            if pos >= total:
                walking = False
                break
            if k == times.shape[0]:
                return -1
            i = np.int64(pos * inv_T)              # pos // T without an integer division
            t = pos - i * T
            if t >= T:
                i += 1
                t -= T
            elif t < 0:
                i -= 1
                t += T
            fibres[k] = i
            times[k] = t
            k += 1
            starts[i + 1] = k                      # the last write for fibre i is its end
    for i in range(n_in):                          # fibres without spikes end where the last one did
        starts[i + 1] = max(starts[i + 1], starts[i])
    return k


def _capacity(params: ReferenceParams) -> int:
    mean = params.n_steps * params.n_inputs * params.p_spike
    return int(mean + 12 * math.sqrt(mean) + 64)        # exceeded with probability < 1e-30


def input_spikes(params: ReferenceParams, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """One learner's input spikes, ``(fibres, times)`` (n_spikes,) int32 each, sorted by fibre
    then step: the draws :func:`run_fast` makes inside its kernel."""
    cells, cum = gap_table(params.p_spike)
    fibres = np.empty(_capacity(params), np.int32)
    times = np.empty(_capacity(params), np.int32)
    starts = np.empty(params.n_inputs + 1, np.int64)
    k = draw_input_spikes(int(seed), cells, cum, params.n_inputs, params.n_steps, fibres, times, starts)
    if k < 0:
        raise RuntimeError("input_spikes: spike buffer too small")
    return fibres[:k].copy(), times[:k].copy()


def poisson_events(params: ReferenceParams, seeds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One trial's input spikes of B learners as CSR over (learner, step): ``(ptr, index)``,
    ptr (B * T + 1,), fibres ``index[ptr[b T + t]:ptr[b T + t + 1]]`` spike at step t of learner b.
    The same draws as :func:`run_fast` makes inside its kernel (:func:`input_spikes`)."""
    T = params.n_steps
    ptrs, idx = [np.zeros(1, np.int64)], []
    for seed in seeds:
        fibres, times = input_spikes(params, int(seed))
        order = np.argsort(times, kind="stable")                 # by step, then fibre
        ptrs.append(ptrs[-1][-1] + np.cumsum(np.bincount(times, minlength=T)))
        idx.append(fibres[order].astype(np.int64))
    return np.concatenate(ptrs), np.concatenate(idx) if idx else np.zeros(0, np.int64)


def dense_inputs(params: ReferenceParams, events, dtype=torch.float32) -> torch.Tensor:
    """The events as a dense (B, T, n_inputs) 0/1 tensor (for the eager path)."""
    ptr, index = events
    T = params.n_steps
    B = (ptr.shape[0] - 1) // T
    rows = np.repeat(np.arange(B * T), np.diff(ptr))
    out = torch.zeros(B * T, params.n_inputs, dtype=dtype)
    out[torch.from_numpy(rows), torch.from_numpy(index)] = 1.0
    return out.reshape(B, T, params.n_inputs)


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
# ``cell_lanes`` is a tuple of n_cells zeros: numba compiles one kernel per n_cells, with the loops
# over cells of constant length (unrolled), ~1.6x faster per input spike than a loop of unknown length.
@numba.njit(inline="always")
def drive_pass(wb, fibres, times, k, y, cell_lanes):
    """Adds each input spike's weight row into the (T, n_cells) float64 drive ``y`` (zeroed by the
    caller): fibre-major spikes read one cache-resident row per fibre, ``y`` (24 kB) stays in cache."""
    n_cells = len(cell_lanes)
    for m in range(k):
        yr = y[times[m]]
        wr = wb[fibres[m]]
        for j in range(n_cells):
            yr[j] += wr[j]


@numba.njit(inline="always")
def cells_pass(y, gain, d_m, one_minus_d_m, d_th, rest, jump, reset, v_reset, spikes_b, cell_lanes):
    """The adaptive-threshold cells on drive ``gain * y`` from rest; spikes into ``spikes_b`` (T, n_cells)."""
    n_cells = len(cell_lanes)
    v = np.zeros(n_cells, spikes_b.dtype)
    thr = np.full(n_cells, rest, spikes_b.dtype)
    drive = np.empty(n_cells, spikes_b.dtype)
    for t in range(y.shape[0]):
        for j in range(n_cells):
            drive[j] = gain * y[t, j]
            vb, th, spiked, _ = neuron_step(v[j], thr[j], drive[j], d_m, one_minus_d_m, d_th, rest,
                                            jump, reset, v_reset)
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
    hebb = np.empty(n_cells)
    for i in range(wb.shape[0]):
        for j in range(n_cells):
            hebb[j] = 0.0
        for m in range(starts[i], starts[i + 1]):
            qr = q[times[m]]
            for j in range(n_cells):
                hebb[j] += qr[j]
        wr = wb[i]
        for j in range(n_cells):
            nw = wr[j] + eta * ((1.0 - d_x) * hebb[j] - post[j] * wr[j])
            wr[j] = min(1.0, max(0.0, nw))


def _fast_kernel_py(seeds, cells, cum, capacity, w, T, gain, d_x, d_m, one_minus_d_m, d_th, rest, jump,
                    reset, v_reset, eta, spikes, cell_lanes):
    B, n_in, _ = w.shape
    n_cells = len(cell_lanes)
    for b in numba.prange(B):
        fibres = np.empty(capacity, np.int32)        # this learner's input spikes, drawn here
        times = np.empty(capacity, np.int32)
        starts = np.empty(n_in + 1, np.int64)
        k = draw_input_spikes(seeds[b], cells, cum, n_in, T, fibres, times, starts)
        if k < 0:
            raise RuntimeError("spike buffer too small")
        y = np.zeros((T, n_cells))
        drive_pass(w[b], fibres, times, k, y, cell_lanes)
        cells_pass(y, gain, d_m, one_minus_d_m, d_th, rest, jump, reset, v_reset, spikes[b], cell_lanes)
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
    with kernel_thread_budget():
        pick_kernel(_fast_kernel, w.shape[0])(*args)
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
    return (np.asarray(seeds, np.int64), cells, cum, _capacity(params), w.numpy(), params.n_steps,
            float(params.drive_gain), math.exp(-params.dt_s / params.trace_tau_s), cast(d_m), cast(1.0 - d_m),
            cast(d_th), cast(p.threshold_rest), cast(p.threshold_jump), bool(p.reset), cast(p.v_reset),
            float(params.learning_rate), spikes.numpy(), (0,) * params.n_cells)
