"""Compiled twins of :mod:`cerebtorch.network.adaptive_threshold`: the adaptive-threshold step over
time, for one population, for column blocks of several, and fused with what a swing's granule and
stellate layer does next (the PF trace filter and the spike lists, or the separable field drive).

Every kernel steps a cell with :func:`neuron_step` (or its row form :func:`cells_step`), the
arithmetic of :func:`cerebtorch.network.adaptive_threshold.adaptive_threshold_step` in the
arrays' dtype: ``v d_m + u (1 - d_m)``, ``rest + (theta - rest) d_th``, the comparison, the jump.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numba
import numpy as np

from cerebtorch.network.kernels.receptive_fields import GridLayout
from cerebtorch.network.kernels.runtime import Decay, SpikeLists, compile_kernel, list_fired, pick


class Constants(NamedTuple):
    """One population's per-step constants in the kernel's dtype (``reset`` a bool)."""

    d_m: float                    # exp(-dt / tau_m)
    one_minus_d_m: float          # 1 - d_m, rounded once
    d_th: float                   # exp(-dt / tau_threshold)
    rest: float                   # resting threshold
    jump: float                   # threshold step at a spike
    reset: bool
    v_reset: float


class ProductDrive(NamedTuple):
    """A population's drive as per-axis factors (B, T, K0) and (B, T, K1), the peak drive g and
    the least drive the neuron step is given (:func:`cerebtorch.network.adaptive_threshold.drive_floor`)."""

    row: np.ndarray
    column: np.ndarray
    gain: float
    floor: float


@numba.njit(inline="always", fastmath=False)
def neuron_step(v, thr, drive, c):
    """One step of one cell: returns (v, threshold, spiked, margin before the jump)."""
    vb = v * c.d_m + drive * c.one_minus_d_m
    th = c.rest + (thr - c.rest) * c.d_th
    margin = vb - th
    spiked = vb >= th
    if spiked:
        th = th + c.jump
        if c.reset:
            vb = c.v_reset
    return vb, th, spiked, margin


@numba.njit(fastmath=False, cache=True)
def cells_step(x, v, thr, fired, c, zero, one):
    """One step of a row of cells under drive ``x`` (N,), in place on their ``v`` and ``thr``:
    :func:`neuron_step`'s arithmetic, branch-free (the jump is added as ``th + J * spike``; adding
    J * 0 leaves th as it is, bit for bit), and ``fired[n]`` = 1 where cell n fired, else 0
    (``fired`` may be longer than the row).

    A function of its own, called once per step by the swing kernels: compiled alone, its loop
    vectorises, which LLVM does not do for the same loop written inside a kernel's loops over
    learners and steps."""
    d_m, one_minus_d_m, d_th, rest, jump, reset, v_reset = c
    for n in range(x.shape[0]):
        vb = v[n] * d_m + x[n] * one_minus_d_m
        th = rest + (thr[n] - rest) * d_th
        spiked = vb >= th
        thr[n] = th + jump * (one if spiked else zero)
        v[n] = v_reset if (reset and spiked) else vb
        fired[n] = 1 if spiked else 0


@numba.njit(fastmath=False, cache=True)
def trace_step(fired, acc, out, decay):
    """The cells' spike traces one step on, ``acc <- d acc + (1 - d) spike`` in float64 (``acc``),
    stored into ``out`` in its dtype; ``fired`` as :func:`cells_step` leaves it. A function of its
    own for the same reason."""
    d, one_minus_d = decay
    for n in range(acc.shape[0]):
        a = d * acc[n] + one_minus_d * (1.0 if fired[n] else 0.0)
        acc[n] = a
        out[n] = a


# ---------------------------------------------------------------------------- over time
@numba.njit(inline="always")
def _run_learner(x, v, thr, spikes, margin, b, record, c):
    """One learner's cells over its (T, N) drive ``x``; ``margin`` is the whole (B, T, N) array."""
    T, N = x.shape
    if N == 1:                             # one cell (the release PC): its state in registers
        vb, th = v[0], thr[0]
        for t in range(T):
            vb, th, spiked, m = neuron_step(vb, th, x[t, 0], c)
            if record:
                margin[b, t, 0] = m
            spikes[t, 0] = 1.0 if spiked else 0.0
        v[0] = vb
        thr[0] = th
        return
    for t in range(T):
        for n in range(N):
            vb, th, spiked, m = neuron_step(v[n], thr[n], x[t, n], c)
            if record:
                margin[b, t, n] = m
            spikes[t, n] = 1.0 if spiked else 0.0
            v[n] = vb
            thr[n] = th


def _run_kernel_py(drive, v, thr, spikes, margin, record, c):
    for b in numba.prange(drive.shape[0]):
        _run_learner(drive[b], v[b], thr[b], spikes[b], margin, b, record, c)


_run_kernel = compile_kernel(_run_kernel_py)


def run(drive: np.ndarray, v: np.ndarray, thr: np.ndarray, c: Constants, record_margin: bool):
    """Cells from state ``v``, ``thr`` (B, N), updated in place, under ``drive`` (B, T, N):
    ``(spikes, margin)``, (B, T, N) each (margin a (1, 1, 1) placeholder unless recorded)."""
    spikes = np.empty_like(drive)
    margin = np.empty_like(drive) if record_margin else np.empty((1, 1, 1), dtype=drive.dtype)
    pick(_run_kernel, drive.shape[0])(drive, v, thr, spikes, margin, bool(record_margin), c)
    return spikes, margin


class Blocks(NamedTuple):
    """Column blocks of one drive, each a population with its own constants (:func:`block_layout`)."""

    starts: np.ndarray            # (n_blocks + 1,) int64 column starts
    constants: np.ndarray         # (n_blocks, 6) Constants but ``reset``, in the kernel's dtype
    resets: np.ndarray            # (n_blocks,) bool


def _settled_blocks_kernel_py(drive, spikes, margin, blocks):
    starts, constants, resets = blocks
    for b in numba.prange(drive.shape[0]):
        for k in range(starts.shape[0] - 1):
            n0, n1 = starts[k], starts[k + 1]
            x = drive[b, :, n0:n1]
            v = x[0].copy()                   # settled: the membrane at the first drive, threshold at rest
            thr = np.empty_like(v)
            thr[:] = constants[k, 3]
            c = Constants(constants[k, 0], constants[k, 1], constants[k, 2], constants[k, 3], constants[k, 4],
                          resets[k], constants[k, 5])
            _run_learner(x, v, thr, spikes[b, :, n0:n1], margin[:, :, n0:n1], b, True, c)


_settled_blocks_kernel = compile_kernel(_settled_blocks_kernel_py)


@functools.lru_cache(maxsize=64)
def block_layout(blocks: tuple, n_columns: int) -> Blocks:
    """:class:`Blocks` for ``blocks`` ((Constants, first column, end column), ...), checked to
    cover the ``n_columns`` end to end; made once per layout, read-only."""
    starts = np.array([blocks[0][1]] + [end for _, _, end in blocks], np.int64)
    if (starts[0] != 0 or starts[-1] != n_columns or np.any(np.diff(starts) < 0)
            or any(start != starts[k] for k, (_, start, _) in enumerate(blocks))):
        raise ValueError(f"settled blocks must cover the {n_columns} columns end to end, got "
                         f"{[(start, end) for _, start, end in blocks]}")
    cast = type(blocks[0][0].d_m)
    constants = np.array([c[:5] + c[6:] for c, _, _ in blocks], dtype=cast).reshape(len(blocks), 6)
    resets = np.array([c.reset for c, _, _ in blocks], np.bool_)
    for a in (starts, constants, resets):
        a.flags.writeable = False
    return Blocks(starts, constants, resets)


def settled_blocks(drive: np.ndarray, blocks: Blocks):
    """Each block's cells from the settled state (membrane at its first drive, threshold at rest)
    over ``drive`` (B, T, N): ``(spikes, margin)``, (B, T, N) each. A cell's steps are
    :func:`run`'s; only the order in which cells are visited differs, and cells do not interact."""
    spikes, margin = np.empty_like(drive), np.empty_like(drive)
    pick(_settled_blocks_kernel, drive.shape[0])(drive, spikes, margin, blocks)
    return spikes, margin


# ---------------------------------------------------------------------------- a swing's layer, fused
@numba.njit(inline="always")
def _fired_flags(n):
    """One step's spike flags for ``n`` cells, zero past them, and their uint64 view: the spike
    lists are collected 8 cells a word (:func:`~cerebtorch.network.kernels.runtime.list_fired`)."""
    fired = np.zeros(8 * ((n + 7) // 8), np.uint8)
    return fired, fired.view(np.uint64)


def _swing_kernel_py(drive, v, thr, traces, lists, c, decay):
    B, T, N = drive.shape
    ptr, index = lists
    zero, one = np.zeros(1, drive.dtype)[0], np.ones(1, drive.dtype)[0]   # in the drive's dtype
    for b in numba.prange(B):
        acc = np.zeros(N)                          # float64 trace state, cast on store
        vb_n = v[b]
        th_n = thr[b]
        fired, fired_words = _fired_flags(N)
        p = 0
        ptr[b, 0] = 0
        for t in range(T):
            cells_step(drive[b, t], vb_n, th_n, fired, c, zero, one)
            trace_step(fired, acc, traces[b, t], decay)
            p = list_fired(fired, fired_words, index[b], p)
            ptr[b, t + 1] = p


_swing_kernel = compile_kernel(_swing_kernel_py)


def swing_traces(drive: np.ndarray, v: np.ndarray, thr: np.ndarray, traces: np.ndarray, lists: SpikeLists,
                 c: Constants, decay: Decay) -> None:
    """Cells from ``v``, ``thr`` (B, N) under ``drive`` (B, T, N): their PF traces into ``traces``
    (B, T, N) (float64 recursion, cast on store) and their spikes into ``lists``, in one pass."""
    pick(_swing_kernel, drive.shape[0])(drive, v, thr, traces, lists, c, decay)


def _product_swing_kernel_py(factors, grids, v, thr, lists, c):
    f0, f1, gain, floor = factors
    off0, off1, n0s, n1s, starts = grids
    ptr, index = lists
    B, N = v.shape
    T = f0.shape[1]
    zero, one = np.zeros(1, v.dtype)[0], np.ones(1, v.dtype)[0]
    for b in numba.prange(B):
        x = np.empty(N, f0.dtype)                  # this step's drive
        vb_n = v[b]
        th_n = thr[b]
        fired, fired_words = _fired_flags(N)
        p = 0
        ptr[b, 0] = 0
        for t in range(T):
            r0 = f0[b, t]
            r1 = f1[b, t]
            for g in range(n0s.shape[0]):          # the drive row: one product per cell
                n1 = n1s[g]
                col = r1[off1[g]:off1[g] + n1]
                for i in range(n0s[g]):
                    a = gain * r0[off0[g] + i]
                    row = x[starts[g] + i * n1:starts[g] + (i + 1) * n1]
                    for j in range(n1):
                        y = a * col[j]
                        row[j] = floor if y < floor else y
            cells_step(x, vb_n, th_n, fired, c, zero, one)
            p = list_fired(fired, fired_words, index[b], p)
            ptr[b, t + 1] = p


_product_swing_kernel = compile_kernel(_product_swing_kernel_py)


def product_swing_spikes(factors: ProductDrive, grids: GridLayout, v: np.ndarray, thr: np.ndarray,
                         lists: SpikeLists, c: Constants) -> None:
    """Cells from ``v``, ``thr`` (B, N) under the drive ``factors`` stand for, made one step at a
    time (cell ``start + i n1 + j`` of a grid: ``max((g row[offset0 + i]) column[offset1 + j],
    floor)``): their spikes into ``lists``; nothing of size (B, T, N) is written."""
    pick(_product_swing_kernel, v.shape[0])(factors, grids, v, thr, lists, c)
