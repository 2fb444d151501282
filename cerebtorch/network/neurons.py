r"""Adaptive-threshold spiking neurons, after Nelson & Paulin (1995).

Every unit in the model (granule, stellate and Purkinje cells) is one of these. The membrane is
a leaky integrator of a *drive* :math:`u(t)` expressed in the units of the membrane itself (a
constant drive :math:`u` holds the membrane at :math:`v = u`), and the threshold jumps at each
spike and relaxes back to rest:

.. math::

    \tau_m \dot v = -v + u(t), \qquad
    \tau_\vartheta \dot\vartheta = -(\vartheta - \vartheta_0), \qquad
    v \ge \vartheta \;\Rightarrow\; \text{spike},\; \vartheta \leftarrow \vartheta + J
    \;(\text{and } v \leftarrow v_r \text{ if ``reset``}).

Discretisation (exact for a drive held constant over a step of ``dt_s``), per step::

    v     <- v * d_m + u * (1 - d_m)              d_m = exp(-dt / tau_m)
    theta <- theta_0 + (theta - theta_0) * d_th   d_th = exp(-dt / tau_theta)
    spike  = v >= theta
    theta <- theta + J * spike;  v <- v_r where spike (only if reset)

At most one spike per step, so the rate is bounded by ``1 / dt`` and no input, however large,
can overflow the state: the threshold grows by at most ``J`` per step and decays geometrically.

Closed forms used by the tests (no reset, constant drive :math:`u > \vartheta_0`): the membrane
settles at :math:`u`, and between spikes the threshold decays from :math:`u + J` back to
:math:`u`, so the continuous-time inter-spike interval is

.. math::  T = \tau_\vartheta \ln\frac{u + J - \vartheta_0}{u - \vartheta_0},

and the rheobase is :math:`u = \vartheta_0`. With reset, :math:`T` solves
:math:`u(1 - e^{-T/\tau_m}) = \vartheta_0 + (\vartheta^+ - \vartheta_0) e^{-T/\tau_\vartheta}` with
:math:`\vartheta^+` the post-spike threshold of the periodic orbit (a one-dimensional root).

Two implementations give the same spikes, side by side in this module:
:func:`adaptive_threshold_step` (pure torch, any device, the reference) looped by
:meth:`AdaptiveThresholdModel.run`, and its compiled CPU twin (numba, :func:`neuron_step` inside
:func:`adaptive_threshold_run_cpu`, and the fused neurons + trace filter + spike lists kernel
:func:`swing_traces_cpu` the encoder uses on the ``compiled`` backend). Both run the same
per-step arithmetic in the tensor's dtype (no fused multiply-add); the tests hold them to the
same spikes bit for bit.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numba
import numpy as np
import torch

from cerebtorch.network.backend import Backend
from cerebtorch.network.compiled import compile_kernel, numpy_dtype, pick_kernel, kernel_thread_budget
from cerebtorch.network.cell_step import cells_step, trace_step
from cerebtorch.network.events import SpikeEvents, list_fired
from cerebtorch.network.field_swings import product_swing_spikes_cpu
from cerebtorch.network.neuron_model import NeuronModel, NeuronParams, NeuronPopulation
from cerebtorch.validation import ConfigError, check_finite, check_positive


@dataclass(frozen=True)
class AdaptiveThresholdParams(NeuronParams):
    """Parameters of one population of adaptive-threshold neurons (physical units)."""

    model: ClassVar[NeuronModel]            # AdaptiveThresholdModel(), set below

    tau_membrane_s: float = 0.005
    """membrane time constant (s)"""
    tau_threshold_s: float = 0.020
    """time constant of the threshold's relaxation back to rest (s)"""
    threshold_rest: float = 1.0
    """resting threshold, in drive units; also the rheobase"""
    threshold_jump: float = 0.5
    """step added to the threshold at each spike, in drive units"""
    reset: bool = False
    """reset the membrane to ``v_reset`` at a spike (False: the threshold alone ends a spike)"""
    v_reset: float = 0.0
    """membrane value after a spike when ``reset`` is on"""

    def __post_init__(self) -> None:
        check_positive("tau_membrane_s", self.tau_membrane_s, upper=10.0)
        check_positive("tau_threshold_s", self.tau_threshold_s, upper=10.0)
        check_positive("threshold_rest", self.threshold_rest, upper=1e6)
        check_positive("threshold_jump", self.threshold_jump, upper=1e6, allow_zero=True)
        check_finite("v_reset", self.v_reset)
        if not isinstance(self.reset, bool):
            raise ConfigError(f"reset must be true or false, got {self.reset!r}")

    def check_dt(self, dt_s: float, name: str = "dt_s") -> None:
        """Raise unless ``dt_s`` resolves both time constants (dt <= min(tau) / 2)."""
        limit = 0.5 * min(self.tau_membrane_s, self.tau_threshold_s)
        check_positive(name, dt_s, upper=limit, upper_reason="half the shortest neuron time constant")

    def decays(self, dt_s: float) -> tuple[float, float]:
        """Per-step decay factors ``(d_m, d_th)`` for step ``dt_s``."""
        return math.exp(-dt_s / self.tau_membrane_s), math.exp(-dt_s / self.tau_threshold_s)


class AdaptiveThresholdState(NamedTuple):
    v: torch.Tensor
    """membrane, drive units, (..., N)"""
    threshold: torch.Tensor
    """current threshold, drive units, (..., N)"""


def initial_state(shape: tuple[int, ...], params: AdaptiveThresholdParams,
                  dtype: torch.dtype = torch.float32, device=None) -> AdaptiveThresholdState:
    """Resting state: membrane at 0, threshold at rest."""
    return AdaptiveThresholdState(
        v=torch.zeros(shape, dtype=dtype, device=device),
        threshold=torch.full(shape, params.threshold_rest, dtype=dtype, device=device),
    )


def adaptive_threshold_step(drive: torch.Tensor, state: AdaptiveThresholdState,
                            params: AdaptiveThresholdParams, dt_s: float
                            ) -> tuple[torch.Tensor, AdaptiveThresholdState]:
    """One step for any batch shape: ``drive`` (..., N) -> (spikes (..., N) in {0, 1}, state)."""
    d_m, d_th = params.decays(dt_s)
    v = state.v * d_m + drive * (1.0 - d_m)
    threshold = params.threshold_rest + (state.threshold - params.threshold_rest) * d_th
    spikes = (v >= threshold).to(drive.dtype)
    threshold = threshold + params.threshold_jump * spikes
    if params.reset:
        v = torch.where(spikes > 0, torch.full_like(v, params.v_reset), v)
    return spikes, AdaptiveThresholdState(v, threshold)


def adaptive_threshold_margin(drive: torch.Tensor, state: AdaptiveThresholdState,
                              params: AdaptiveThresholdParams, dt_s: float) -> torch.Tensor:
    """``v - threshold`` at the spike decision of :func:`adaptive_threshold_step` (before the
    jump), by the step's own arithmetic: (..., N)."""
    d_m, d_th = params.decays(dt_s)
    return (state.v * d_m + drive * (1.0 - d_m)) - (
        params.threshold_rest + (state.threshold - params.threshold_rest) * d_th)


# ---------------------------------------------------------------------------- compiled twin (CPU)
@numba.njit(inline="always", fastmath=False)
def neuron_step(v, thr, drive, d_m, one_minus_d_m, d_th, rest, jump, reset, v_reset):
    """One adaptive-threshold step for one cell, the arithmetic of ``adaptive_threshold_step``:
    returns (v, threshold, spiked, margin before the jump). Shared by every compiled kernel."""
    vb = v * d_m + drive * one_minus_d_m
    th = rest + (thr - rest) * d_th
    margin = vb - th
    spiked = vb >= th
    if spiked:
        th = th + jump
        if reset:
            vb = v_reset
    return vb, th, spiked, margin


def _run_kernel_py(drive, v, thr, spikes, margin, record, d_m, one_minus_d_m, d_th, rest, jump, reset,
                   v_reset):
    for b in numba.prange(drive.shape[0]):
        _run_learner(drive[b], v[b], thr[b], spikes[b], margin, b, record, d_m, one_minus_d_m, d_th, rest,
                     jump, reset, v_reset)


@numba.njit(inline="always")
def _run_learner(x, v, thr, spikes, margin, b, record, d_m, one_minus_d_m, d_th, rest, jump, reset, v_reset):
    """One learner's cells over its (T, N) drive ``x``; ``margin`` is the whole (B, T, N) array."""
    T, N = x.shape
    if N == 1:                             # one cell (the release PC): its state in registers
        vb, th = v[0], thr[0]
        for t in range(T):
            vb, th, spiked, m = neuron_step(vb, th, x[t, 0], d_m, one_minus_d_m, d_th, rest, jump, reset,
                                            v_reset)
            if record:
                margin[b, t, 0] = m
            spikes[t, 0] = 1.0 if spiked else 0.0
        v[0] = vb
        thr[0] = th
        return
    for t in range(T):
        for n in range(N):
            vb, th, spiked, m = neuron_step(v[n], thr[n], x[t, n], d_m, one_minus_d_m, d_th, rest, jump,
                                            reset, v_reset)
            if record:
                margin[b, t, n] = m
            spikes[t, n] = 1.0 if spiked else 0.0
            v[n] = vb
            thr[n] = th


_run_kernel = compile_kernel(_run_kernel_py)


def _settled_blocks_kernel_py(drive, spikes, margin, starts, constants, resets):
    for b in numba.prange(drive.shape[0]):
        for k in range(starts.shape[0] - 1):
            n0, n1 = starts[k], starts[k + 1]
            x = drive[b, :, n0:n1]
            v = x[0].copy()                   # settled: the membrane at the first drive, threshold at rest
            thr = np.empty_like(v)
            thr[:] = constants[k, 3]
            _run_learner(x, v, thr, spikes[b, :, n0:n1], margin[:, :, n0:n1], b, True, constants[k, 0],
                         constants[k, 1], constants[k, 2], constants[k, 3], constants[k, 4], resets[k],
                         constants[k, 5])


_settled_blocks_kernel = compile_kernel(_settled_blocks_kernel_py)


def settled_blocks_run_cpu(drive: torch.Tensor, blocks, dt_s: float) -> tuple[torch.Tensor, torch.Tensor]:
    """:meth:`AdaptiveThresholdModel.compiled_settled_blocks`: each block's cells from the settled
    state, in one pass over the (B, T, N) drive. A cell's steps are :func:`neuron_step`'s, in the
    drive's dtype, as :func:`adaptive_threshold_run_cpu` takes them; only the order in which cells
    are visited differs, and cells do not interact."""
    x = drive.detach().contiguous()
    key = (tuple(tuple(b) for b in blocks), x.shape[-1], float(dt_s), numpy_dtype(drive.dtype))
    try:
        starts, constants, resets = _block_layout(*key)
    except TypeError:                   # params that do not hash: laid out for this call only
        starts, constants, resets = _block_layout.__wrapped__(*key)
    spikes, margin = torch.empty_like(x), torch.empty_like(x)
    with kernel_thread_budget():
        pick_kernel(_settled_blocks_kernel, x.shape[0])(x.numpy(), spikes.numpy(), margin.numpy(), starts,
                                                        constants, resets)
    return spikes, margin


@functools.lru_cache(maxsize=64)
def _block_layout(blocks: tuple, n_columns: int, dt_s: float, cast) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`settled_blocks_run_cpu`'s kernel arguments for ``blocks``, checked, made once per
    layout: column starts (n_blocks + 1,), constants (n_blocks, 6) in the kernel's dtype (the
    :func:`_kernel_constants` but ``reset``), ``reset`` per block. Read-only arrays."""
    starts = np.array([blocks[0][1]] + [end for _, _, end in blocks], np.int64)
    if (starts[0] != 0 or starts[-1] != n_columns or np.any(np.diff(starts) < 0)
            or any(start != starts[k] for k, (_, start, _) in enumerate(blocks))):
        raise ValueError(f"settled_blocks_run_cpu: blocks must cover the {n_columns} columns end to end, got "
                         f"{[(start, end) for _, start, end in blocks]}")
    consts = [_kernel_constants(params, dt_s, cast) for params, _, _ in blocks]
    constants = np.array([c[:5] + c[6:] for c in consts], dtype=cast).reshape(len(blocks), 6)
    resets = np.array([c[5] for c in consts], np.bool_)
    for a in (starts, constants, resets):
        a.flags.writeable = False
    return starts, constants, resets


def _kernel_constants(params: AdaptiveThresholdParams, dt_s: float, cast) -> tuple:
    """(d_m, 1 - d_m, d_th, rest, jump, reset, v_reset) cast to the kernel's dtype."""
    d_m, d_th = params.decays(dt_s)
    return (cast(d_m), cast(1.0 - d_m), cast(d_th), cast(params.threshold_rest),
            cast(params.threshold_jump), bool(params.reset), cast(params.v_reset))


def adaptive_threshold_run_cpu(drive: torch.Tensor, params: AdaptiveThresholdParams, dt_s: float,
                               state: AdaptiveThresholdState, record_margin: bool = False):
    """``drive`` (B, T, N) on the CPU -> spikes (B, T, N), final state (, margin); as the torch loop."""
    cast = numpy_dtype(drive.dtype)
    drive_np = drive.detach().contiguous().numpy()
    v = state.v.detach().clone().contiguous()
    thr = state.threshold.detach().clone().contiguous()
    spikes = torch.empty_like(drive)
    margin = torch.empty_like(drive) if record_margin else torch.empty((1, 1, 1), dtype=drive.dtype)
    with kernel_thread_budget():
        pick_kernel(_run_kernel, drive_np.shape[0])(drive_np, v.numpy(), thr.numpy(), spikes.numpy(),
                                                    margin.numpy(), bool(record_margin),
                                                    *_kernel_constants(params, dt_s, cast))
    state = AdaptiveThresholdState(v, thr)
    return (spikes, state, margin) if record_margin else (spikes, state)


def _swing_kernel_py(drive, v, thr, traces, ptr, index, d_m, one_minus_d_m, d_th, rest, jump, reset,
                     v_reset, decay, one_minus_decay, zero, one):
    B, T, N = drive.shape
    words = (N + 7) // 8
    for b in numba.prange(B):
        acc = np.zeros(N)                          # float64 trace state, cast on store
        vb_n = v[b]
        th_n = thr[b]
        fired = np.zeros(8 * words, np.uint8)      # this step's spikes, scanned 8 cells a word
        fired_words = fired.view(np.uint64)
        p = 0
        ptr[b, 0] = 0
        for t in range(T):
            cells_step(drive[b, t], vb_n, th_n, fired, d_m, one_minus_d_m, d_th, rest, jump, reset, v_reset, zero,
                       one)
            trace_step(fired, acc, traces[b, t], decay, one_minus_decay)
            p = list_fired(fired, fired_words, index[b], p)
            ptr[b, t + 1] = p


_swing_kernel = compile_kernel(_swing_kernel_py)


def swing_traces_cpu(drive: torch.Tensor, params: AdaptiveThresholdParams, dt_s: float,
                     trace_tau_s: float) -> tuple[torch.Tensor, list[SpikeEvents]]:
    r"""Neurons from rest under ``drive`` (B, T, N) -> their PF traces (B, T, N) and, per swing,
    their spikes as :class:`~cerebtorch.network.events.SpikeEvents`.

    One pass doing what :func:`adaptive_threshold_run_cpu` (from the resting state),
    :func:`~cerebtorch.network.traces.exponential_filter_cpu` and
    :func:`~cerebtorch.network.events.spike_events` do in three: the same :func:`neuron_step`, the
    same float64 trace recursion cast to the drive's dtype on store, the same spike lists, without
    writing the (B, T, N) spike array and reading it back twice.
    """
    np_dtype = numpy_dtype(drive.dtype)
    decay = math.exp(-dt_s / trace_tau_s)
    x = drive.detach().contiguous().numpy()
    B, T, N = x.shape
    v = np.zeros((B, N), dtype=np_dtype)
    thr = np.full((B, N), params.threshold_rest, dtype=np_dtype)
    traces = torch.empty_like(drive)
    ptr = np.empty((B, T + 1), dtype=np.int64)
    index = np.empty((B, T * N), dtype=np.int64)   # pages are touched only as spikes are written
    with kernel_thread_budget():
        pick_kernel(_swing_kernel, B)(x, v, thr, traces.numpy(), ptr, index,
                                      *_kernel_constants(params, dt_s, np_dtype),
                                      float(decay), float(1.0 - decay), np_dtype(0.0), np_dtype(1.0))
    return traces, [SpikeEvents(ptr[b].copy(), index[b, : ptr[b, -1]].copy()) for b in range(B)]


# ---------------------------------------------------------------------------- the model
class AdaptiveThresholdModel(NeuronModel):
    """The adaptive-threshold neuron as a :class:`~cerebtorch.network.neuron_model.NeuronModel`."""

    name = "adaptive_threshold"
    step = staticmethod(adaptive_threshold_step)
    margin = staticmethod(adaptive_threshold_margin)

    def initial_state(self, params, shape, dtype=torch.float32, device=None) -> AdaptiveThresholdState:
        return initial_state(shape, params, dtype, device)

    def settled_state(self, params, drive) -> AdaptiveThresholdState:
        """Membrane at the drive (a constant drive holds ``v = u``), threshold at rest."""
        return AdaptiveThresholdState(drive.clone(), torch.full_like(drive, params.threshold_rest))

    def constant_drive_interval_s(self, params, drive: float) -> float | None:
        r"""Without reset, :math:`\tau_\vartheta \ln((u + J - \vartheta_0)/(u - \vartheta_0))`
        (module docstring); with reset the interval is a root, not a closed form: None."""
        excess = drive - params.threshold_rest
        if params.reset or excess <= 0 or params.threshold_jump == 0:
            return None
        return params.tau_threshold_s * math.log((excess + params.threshold_jump) / excess)

    def compiled_run(self, drive, params, dt_s, state, record_margin):
        out = adaptive_threshold_run_cpu(drive, params, dt_s, state, record_margin)
        return out if record_margin else (*out, None)

    def compiled_settled_blocks(self, drive, blocks, dt_s):
        return settled_blocks_run_cpu(drive, blocks, dt_s)

    def compiled_swing_traces(self, drive, params, dt_s, trace_tau_s):
        return swing_traces_cpu(drive, params, dt_s, trace_tau_s)

    def compiled_product_swing_spikes(self, factors, params, dt_s):
        cast = numpy_dtype(factors.row.dtype)
        return product_swing_spikes_cpu(factors.row, factors.column, factors.gain, factors.layout, factors.n_cells,
                                        _kernel_constants(params, dt_s, cast), params.threshold_rest)


AdaptiveThresholdParams.model = AdaptiveThresholdModel()


def adaptive_threshold_run(drive: torch.Tensor, params: AdaptiveThresholdParams, dt_s: float,
                           state: AdaptiveThresholdState | None = None, backend: Backend = Backend.REFERENCE,
                           record_margin: bool = False):
    """Run over time: ``drive`` (B, T, N) -> spikes (B, T, N), final state (B, N) (, margin).

    ``params.model.run(drive, params, dt_s, state, backend, record_margin)`` with the margin
    returned only when ``record_margin`` (``spikes, state, margin``). Raises naming ``dt_s`` unless
    ``dt_s <= min(tau) / 2``.
    """
    spikes, state, margin = params.model.run(drive, params, dt_s, state, backend, record_margin)
    return (spikes, state, margin) if record_margin else (spikes, state)


class AdaptiveThresholdNeurons(NeuronPopulation):
    """A population of ``n`` adaptive-threshold neurons for ``batch`` learners, owning its state
    (buffers ``v`` and ``threshold``); :meth:`forward` advances one step in place."""

    def __init__(self, n: int, params: AdaptiveThresholdParams, dt_s: float, batch: int = 1,
                 dtype: torch.dtype = torch.float32):
        super().__init__(n, params, dt_s, batch, dtype)

    @torch.no_grad()
    def run(self, drive: torch.Tensor, backend: Backend = Backend.REFERENCE) -> torch.Tensor:  # (B, T, n) -> (B, T, n)
        """:meth:`run_steps` on ``backend``."""
        return self.run_steps(drive, backend)
