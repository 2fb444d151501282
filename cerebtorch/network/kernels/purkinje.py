"""Compiled twins of :mod:`cerebtorch.network.purkinje`: the PC drive from the PF spike lists
(event-driven), and the column blocks of the PC layer's drive split and joined in one pass.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np
from numba.cpython.unsafe.tuple import tuple_setitem

from cerebtorch.network.kernels.runtime import compile_kernel, pick


class PopulationEvents(NamedTuple):
    """One PF population's spikes on several swings, end to end (:func:`pack_population`): swing
    g's spikes are ``index[ptr[g, t]:ptr[g, t + 1]]``, its active fibres
    ``active[active_start[g]:active_start[g + 1]]``."""

    ptr: np.ndarray               # (G, T + 1) int64
    index: np.ndarray             # (n_spikes,) int64, every swing's, end to end
    active: np.ndarray            # (n_active,) int64, every swing's, end to end
    active_start: np.ndarray      # (G + 1,) int64
    inv_norm: np.ndarray          # (G, T) 1 / (eps + the population's total trace)


class SwingEvents(NamedTuple):
    """Several swings' granule and stellate spikes, for one drive call over all their learners."""

    granule: PopulationEvents
    stellate: PopulationEvents


class LearnerSwings(NamedTuple):
    """Which swing each learner of a call is on: learner ``learners[k]`` on swing ``swing_of[k]``."""

    learners: np.ndarray          # (n,) int64
    swing_of: np.ndarray          # (n,) int64


class Weights(NamedTuple):
    """Every learner's PF -> PC weights, (B, n_gc, n_pc) and (B, n_sc, n_pc)."""

    exc: np.ndarray
    inh: np.ndarray


class DriveConstants(NamedTuple):
    """What turns the PF sums into the PC drive: ``g_E exc - g_I inh + b`` per PC (n_pc,)."""

    decay: float                  # the PF trace's per-step factor (float64)
    one_minus_decay: float
    gain_exc: np.ndarray
    gain_inh: np.ndarray
    bias: np.ndarray
    normalise: bool


def end_to_end(arrays) -> tuple[np.ndarray, np.ndarray]:
    """Per-swing int64 arrays laid end to end, and where each starts: (n + 1,), swing g's are
    ``out[start[g]:start[g + 1]]``."""
    start = np.cumsum([0] + [len(a) for a in arrays]).astype(np.int64)
    return (np.concatenate(arrays).astype(np.int64, copy=False) if arrays else np.zeros(0, np.int64)), start


def pack_population(ptrs, indices, actives, inv_norms) -> PopulationEvents:
    """One population's per-swing spike lists (``ptr`` (T + 1,), ``index``), active fibres and
    (T,) normalisers laid out as :class:`PopulationEvents`. All swings must have the same T."""
    index, start = end_to_end(indices)
    return PopulationEvents(np.stack(ptrs) + start[:-1, None], index, *end_to_end(actives), np.stack(inv_norms))


def check_learner_swings(learners, swing_of, n_swings: int, who: str) -> LearnerSwings:
    """``learners`` and ``swing_of`` as int64 arrays, checked: one swing per learner, each one of
    the ``n_swings`` laid out (the kernels index with them unchecked)."""
    learners = np.ascontiguousarray(learners, np.int64)
    swing_of = np.ascontiguousarray(swing_of, np.int64)
    if learners.shape != swing_of.shape:
        raise ValueError(f"{who}: one swing per learner, got {learners.shape} and {swing_of.shape}")
    if len(swing_of) and not 0 <= swing_of.min() <= swing_of.max() < n_swings:
        raise ValueError(f"{who}: swing_of must index the {n_swings} swings")
    return LearnerSwings(learners, swing_of)


@numba.njit(inline="always")
def touch_rows(w, rows):
    """Reads the first and last entry of each weight row ``rows`` (ascending) and returns their sum.

    A learner's weights are out of cache when its turn comes, and the drive then reads the rows of
    spiking fibres in spike order, one cache miss at a time behind a chain of adds. Reading them
    first, in address order with nothing depending on the loads, lets the core keep many misses in
    flight and the prefetcher stream; the sum is written out so that the compiler keeps the reads."""
    s = 0.0
    last = w.shape[1] - 1
    for a in range(rows.shape[0]):
        s += w[rows[a], 0] + w[rows[a], last]
    return s


def _event_drive_kernel_py(swings, who, weights, k, out, touched, lanes):
    ptr_e_all, idx_e, act_e_all, act_e_start, inv_e_all = swings.granule
    ptr_i_all, idx_i, act_i_all, act_i_start, inv_i_all = swings.stellate
    learners, swing_of = who
    w_e, w_i = weights
    decay, one_minus_decay, gain_e, gain_i, bias, normalise = k
    T = ptr_e_all.shape[1] - 1
    n_pc = len(lanes)                              # a compile-time constant: the cell loops unroll
    for q in numba.prange(learners.shape[0]):
        b, g = learners[q], swing_of[q]
        ptr_e, ptr_i, inv_e, inv_i = ptr_e_all[g], ptr_i_all[g], inv_e_all[g], inv_i_all[g]
        act_e = act_e_all[act_e_start[g]:act_e_start[g + 1]]
        act_i = act_i_all[act_i_start[g]:act_i_start[g + 1]]
        wb_e, wb_i, ob = w_e[b], w_i[b], out[b]
        touched[q] = touch_rows(wb_e, act_e) + touch_rows(wb_i, act_i)
        y_e = lanes                                # float64 running traces . weights, in registers
        y_i = lanes
        exc = np.empty(n_pc, out.dtype)
        inh = np.empty(n_pc, out.dtype)
        for t in range(T):
            for j in range(n_pc):
                y_e = tuple_setitem(y_e, j, y_e[j] * decay)
                y_i = tuple_setitem(y_i, j, y_i[j] * decay)
            for p in range(ptr_e[t], ptr_e[t + 1]):
                wr = wb_e[idx_e[p]]
                for j in range(n_pc):
                    y_e = tuple_setitem(y_e, j, y_e[j] + one_minus_decay * wr[j])
            for p in range(ptr_i[t], ptr_i[t + 1]):
                wr = wb_i[idx_i[p]]
                for j in range(n_pc):
                    y_i = tuple_setitem(y_i, j, y_i[j] + one_minus_decay * wr[j])
            for j in range(n_pc):
                exc[j] = y_e[j]                    # cast to the network dtype, as the dense product
                inh[j] = y_i[j]
                if normalise:
                    exc[j] = exc[j] * inv_e[t]
                    inh[j] = inh[j] * inv_i[t]
                ob[t, j] = gain_e[j] * exc[j] - gain_i[j] * inh[j] + bias[j]


_event_drive_kernel = compile_kernel(_event_drive_kernel_py)


def event_drive(swings: SwingEvents, who: LearnerSwings, weights: Weights, k: DriveConstants,
                out: np.ndarray) -> None:
    """The PC drive of learners ``who`` into ``out`` (B, T, n_pc): per step the running sum
    ``y_t = d y_{t-1} + (1 - d) sum_{i in s_t} w_i`` (float64) over the PFs that spiked, cast to
    the network dtype, normalised and gained as the dense product is."""
    touched = np.empty(len(who.learners))
    pick(_event_drive_kernel, len(who.learners))(swings, who, weights, k, out, touched, (0.0,) * out.shape[2])


# rows of the flattened (B T, n) arrays; the block widths are compile-time constants (tuples of
# their length), so the per-row loops unroll to one row of a few floats per iteration
def _column_blocks_kernel_py(x, left, right, split, left_lanes, right_lanes):
    k, m = len(left_lanes), len(right_lanes)
    for r in numba.prange(x.shape[0]):
        xr, a, b = x[r], left[r], right[r]
        if split:                          # x -> (left, right)
            for j in range(k):
                a[j] = xr[j]
            for j in range(m):
                b[j] = xr[k + j]
        else:                              # (left, right) -> x
            for j in range(k):
                xr[j] = a[j]
            for j in range(m):
                xr[k + j] = b[j]


_column_blocks_kernel = compile_kernel(_column_blocks_kernel_py)


def column_blocks(x: np.ndarray, left: np.ndarray, right: np.ndarray, split: bool, n_learners: int) -> None:
    """Rows of ``x`` (R, k + m) <-> ``left`` (R, k) and ``right`` (R, m): split ``x`` into them, or
    (``split`` False) join them into ``x``; ``n_learners`` picks the parallel version."""
    k, m = left.shape[1], right.shape[1]
    pick(_column_blocks_kernel, n_learners)(x, left, right, split, (0,) * k, (0,) * m)
