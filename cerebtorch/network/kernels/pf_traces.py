"""Compiled twins of :mod:`cerebtorch.network.pf_traces`: the PF trace filter by its recursion, and
a swing's traces and trace sums from its spike lists alone.

Every trace value is summed in float64 and stored in the output's dtype (rounded to nearest, as
torch's ``.to()`` rounds).
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from cerebtorch.network.kernels.runtime import Decay, compile_kernel, pick


class TraceSums(NamedTuple):
    """S swings' trace sums (:func:`trace_sums`)."""

    total: np.ndarray             # (S, n) dt sum_t y_t
    weighted: np.ndarray          # (S, n, K) dt sum_t y_t w_t
    per_step: np.ndarray          # (S, T) sum_n y_t


def _filter_kernel_py(x, y, decay):
    d, one_minus_d = decay
    B, T, N = x.shape
    for b in numba.prange(B):
        acc = np.zeros(N)                          # float64 state, cast on store
        for t in range(T):
            for n in range(N):
                acc[n] = d * acc[n] + one_minus_d * x[b, t, n]
                y[b, t, n] = acc[n]


_filter_kernel = compile_kernel(_filter_kernel_py)


def exponential_filter(x: np.ndarray, y: np.ndarray, decay: Decay) -> None:
    """``y_t = d y_{t-1} + (1 - d) x_t`` along dim 1 of ``x`` (B, T, N), into ``y``."""
    pick(_filter_kernel, x.shape[0])(x, y, decay)


def _event_sums_kernel_py(ptr, index, weights, decay, scale_total, scale_weighted, out):
    d, one_minus_d = decay
    total, weighted, per_step = out
    S, T, K = weights.shape
    n = total.shape[1]
    tail = np.empty(T)
    remaining = 1.0                         # d^(T - s), from s = T down
    for s in range(T - 1, -1, -1):
        remaining *= d
        tail[s] = 1.0 - remaining           # sum_{t >= s} (1 - d) d^(t - s)
    for q in numba.prange(S):
        w = weights[q]
        later = np.zeros((T + 1, K))        # later[s] = sum_{t >= s} d^(t - s) weights[t]
        for s in range(T - 1, -1, -1):
            for k in range(K):
                later[s, k] = w[s, k] + d * later[s + 1, k]
        acc = np.zeros(n)                   # this swing's sums in float64, scaled and cast at the end
        acc_w = np.zeros((n, K))
        level = 0.0
        for s in range(T):
            for p in range(ptr[q, s], ptr[q, s + 1]):
                f = index[p]
                acc[f] += tail[s]
                for k in range(K):
                    acc_w[f, k] += later[s, k]
            level = d * level + (1.0 - d) * (ptr[q, s + 1] - ptr[q, s])
            per_step[q, s] = level
        for f in range(n):                  # stored in the outputs' dtype, rounded to nearest as torch's .to()
            total[q, f] = acc[f] * scale_total
            for k in range(K):
                weighted[q, f, k] = acc_w[f, k] * scale_weighted


_event_sums_kernel = compile_kernel(_event_sums_kernel_py)


def trace_sums(ptr: np.ndarray, index: np.ndarray, weights: np.ndarray, decay: Decay, dt_s: float,
               out: TraceSums) -> None:
    """Into ``out``: the sums of S swings' traces, from their spikes (swing q's fibres
    ``index[ptr[q, t]:ptr[q, t + 1]]`` fired at step t; ``ptr`` offsets into the one ``index``) and
    the float64 ``weights`` (S, T, K). A spike at step s adds ``1 - d^(T - s)`` to its fibre's
    total and ``(1 - d) sum_{t >= s} d^(t - s) w_t`` to its weighted sum; scaled by dt at the end."""
    pick(_event_sums_kernel, weights.shape[0])(ptr, index, weights, decay, float(dt_s),
                                               float(dt_s * decay.one_minus_decay), out)


@numba.njit(cache=True)
def _traces_at_kernel(ptr, index, rows, fibres, n_fibres, decay, out):
    d, one_minus_d = decay
    T = ptr.shape[0] - 1
    weight = np.empty(T)                    # (1 - d) d^k, k steps after a spike
    w = one_minus_d
    for k in range(T):
        weight[k] = w
        w *= d
    acc = np.zeros(n_fibres)
    for r in range(rows.shape[0]):
        t = rows[r]
        acc[:] = 0.0
        for s in range(t + 1):              # every spike up to t, in time order
            w = weight[t - s]
            for p in range(ptr[s], ptr[s + 1]):
                acc[index[p]] += w
        for f in range(fibres.shape[0]):    # cast to out's dtype as torch's .to() rounds: to nearest
            out[r, f] = acc[fibres[f]]


def traces_at(ptr: np.ndarray, index: np.ndarray, rows: np.ndarray, fibres: np.ndarray, n_fibres: int,
              decay: Decay, out: np.ndarray) -> None:
    """Into ``out`` (L, F): one swing's traces at steps ``rows`` (L,) of fibres ``fibres`` (F,) of
    its ``n_fibres``, each the float64 sum of ``(1 - d) d^(t - s)`` over the fibre's spikes."""
    _traces_at_kernel(ptr, index, rows, fibres, n_fibres, decay, out)
