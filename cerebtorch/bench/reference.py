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
Inputs are drawn as events (geometric gaps between spikes: exactly i.i.d. Bernoulli(rate dt) per
input-step, in O(spikes) rather than O(inputs x steps)) from a per-learner seed
(:func:`trial_seeds`); :func:`run_fast` draws them inside its kernel, :func:`poisson_events`
gives the same events to the eager path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba  # noqa: F401 - the kernels below are numba code
import numpy as np
import torch

from cerebtorch.network.fast import _compile, _pick, _torch_thread_budget, neuron_step
from cerebtorch.network.neurons import AdaptiveThresholdParams, AdaptiveThresholdState, adaptive_threshold_step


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

    @property
    def p_spike(self) -> float:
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


@numba.njit(cache=True)
def _draw_positions(seed, p, size, out):
    """Spike positions on the flattened (T, n_inputs) grid of one learner: geometric gaps, so
    each position spikes i.i.d. with probability p. Returns the count (-1: ``out`` too small).

    Uniforms from splitmix64 (a counter hashed; 64-bit state, passes BigCrush): a few ns a draw,
    against ~30 ns for numba's Mersenne-Twister ``np.random.geometric``, which was most of a
    learner-trial.
    """
    state = np.uint64(seed)
    inv_log_q = 1.0 / np.log1p(-p)
    pos, k = -1, 0
    while True:
        state = state + _GOLDEN
        z = state
        z = (z ^ (z >> np.uint64(30))) * _MIX1
        z = (z ^ (z >> np.uint64(27))) * _MIX2
        z = z ^ (z >> np.uint64(31))
        u = 1.0 - (z >> np.uint64(11)) * (1.0 / 9007199254740992.0)      # (0, 1]
        pos += int(np.log(u) * inv_log_q) + 1
        if pos >= size:
            return k
        if k == out.shape[0]:
            return -1
        out[k] = pos
        k += 1


def _capacity(params: ReferenceParams) -> int:
    mean = params.n_steps * params.n_inputs * params.p_spike
    return int(mean + 12 * math.sqrt(mean) + 64)        # exceeded with probability < 1e-30


def poisson_events(params: ReferenceParams, seeds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One trial's input spikes of B learners as CSR over (learner, step): ``(ptr, index)``,
    ptr (B * T + 1,), fibres ``index[ptr[b T + t]:ptr[b T + t + 1]]`` spike at step t of learner b.
    The same draws as :func:`run_fast` makes inside its kernel."""
    T, n = params.n_steps, params.n_inputs
    buf = np.empty(_capacity(params), np.int64)
    ptrs, idx = [np.zeros(1, np.int64)], []
    for seed in seeds:
        k = _draw_positions(int(seed), params.p_spike, T * n, buf)
        if k < 0:
            raise RuntimeError("poisson_events: spike buffer too small")
        pos = buf[:k].copy()
        ptrs.append(ptrs[-1][-1] + np.cumsum(np.bincount(pos // n, minlength=T)))
        idx.append(pos % n)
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


def _fast_kernel_py(seeds, p_spike, capacity, w, T, gain, d_x, d_m, one_minus_d_m, d_th, rest, jump, reset,
                    v_reset, eta, spikes):
    B, n_in, n_cells = w.shape
    for b in numba.prange(B):
        positions = np.empty(capacity, np.int64)      # this learner's input spikes, drawn here
        k = _draw_positions(seeds[b], p_spike, T * n_in, positions)
        if k < 0:
            raise RuntimeError("spike buffer too small")
        ptr = np.zeros(T + 1, np.int64)
        index = np.empty(k, np.int64)
        for m in range(k):
            ptr[positions[m] // n_in + 1] += 1
            index[m] = positions[m] % n_in
        for t in range(T):
            ptr[t + 1] += ptr[t]
        y = np.zeros(n_cells)                       # float64 summed spiking weight (exact for f32 w)
        v = np.zeros(n_cells, w.dtype)
        thr = np.full(n_cells, rest, w.dtype)
        drive = np.empty(n_cells, w.dtype)
        for t in range(T):
            for j in range(n_cells):
                y[j] = 0.0
            for p in range(ptr[t], ptr[t + 1]):
                i = index[p]
                for j in range(n_cells):
                    y[j] += w[b, i, j]
            for j in range(n_cells):
                drive[j] = gain * y[j]
                vb, th, spiked, _ = neuron_step(v[j], thr[j], drive[j], d_m, one_minus_d_m, d_th, rest,
                                                jump, reset, v_reset)
                spikes[b, t, j] = 1.0 if spiked else 0.0
                v[j] = vb
                thr[j] = th
        # sum_t x_i(t) z_j(t) = (1 - d) sum_{spikes of i at s} Q_j(s), Q_j(s) = sum_{t >= s} d^(t-s) z_j(t):
        # an anti-causal filter of the post spikes, then one row per input spike
        q = np.zeros((T + 1, n_cells))
        post = np.zeros(n_cells)
        for t in range(T - 1, -1, -1):
            for j in range(n_cells):
                q[t, j] = d_x * q[t + 1, j] + spikes[b, t, j]
                post[j] += spikes[b, t, j]
        hebb = np.zeros((n_in, n_cells))
        for t in range(T):
            for p in range(ptr[t], ptr[t + 1]):
                i = index[p]
                for j in range(n_cells):
                    hebb[i, j] += q[t, j]
        for i in range(n_in):
            for j in range(n_cells):
                nw = w[b, i, j] + eta * ((1.0 - d_x) * hebb[i, j] - post[j] * w[b, i, j])
                w[b, i, j] = min(1.0, max(0.0, nw))


_fast_kernel = _compile(_fast_kernel_py)


def run_fast(params: ReferenceParams, w: torch.Tensor, seeds: np.ndarray) -> torch.Tensor:
    """One trial, event-driven numba, drawing the inputs of :func:`poisson_events` (``seeds``)
    inside the kernel: same spikes as :func:`run_eager` on those inputs; updates ``w`` in place."""
    B = w.shape[0]
    p = params.neuron
    d_m, d_th = p.decays(params.dt_s)
    cast = {torch.float32: np.float32, torch.float64: np.float64}[w.dtype]
    spikes = torch.empty(B, params.n_steps, params.n_cells, dtype=w.dtype)
    with _torch_thread_budget():
        _pick(_fast_kernel, B)(np.asarray(seeds, np.int64), float(params.p_spike), _capacity(params), w.numpy(), params.n_steps, float(params.drive_gain),
                     math.exp(-params.dt_s / params.trace_tau_s), cast(d_m), cast(1.0 - d_m), cast(d_th),
                     cast(p.threshold_rest), cast(p.threshold_jump), bool(p.reset), cast(p.v_reset),
                     float(params.learning_rate), spikes.numpy())
    return spikes
