r"""Compiled CPU twin of the self-timed release rule's commit
(:meth:`cerebtorch.learners.rules_self_timed.SelfTimedRelease._commit_group`).

Per learner, over its own error support only and over the swing's active fibres only (a silent
fibre's PSP is zero, so its synapse does not change): the sums :math:`D_j = \sum_t e(t)\,\psi_j(t)`
of the error with each fibre's PSP, the margin change they give at the release step, the rate
capped there, and the weights clamped to [0, 1], in one pass. The sums accumulate in float64; the
torch path forms the same sums as matrix products in the weights' dtype, so the two agree to
rounding (tests/learners/test_self_timed_rule.py holds them together).
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np
import torch

from cerebtorch.network.compiled import compile_kernel, kernel_thread_budget, pick_kernel


class ActiveFeatures(NamedTuple):
    """One swing's PSP features of its active fibres: indices (n,) int64 ascending and PSPs (T, n)."""

    granule: np.ndarray
    psi_granule: np.ndarray
    stellate: np.ndarray
    psi_stellate: np.ndarray


class Teaching(NamedTuple):
    """What each learner of the batch learns (B, ...): the error (B, T) float64, the release step
    (B,) int64, the signed rate and the room at the release (B,) float64."""

    error: np.ndarray
    step: np.ndarray
    rate: np.ndarray
    room: np.ndarray


class Gains(NamedTuple):
    """``scale`` = beta / k_bar of the swing, the release PC's excitatory and inhibitory gains, and
    the support tolerance (:func:`cerebtorch.network.release_matching.learner_supports`)."""

    scale: float
    excitatory: float
    inhibitory: float
    tolerance: float


def _commit_kernel_py(features, teach, gains, learners, w_exc, w_inh, finite):
    act_e, psi_e, act_i, psi_i = features
    gE, gI, s = gains.excitatory, gains.inhibitory, gains.scale
    T = teach.error.shape[1]
    for k in numba.prange(learners.shape[0]):
        b = learners[k]
        r = teach.step[b]
        row = teach.error[b]
        largest = 0.0
        for t in range(T):
            largest = max(largest, abs(row[t]))
        lo, hi = 0, 0
        for t in range(T):
            if abs(row[t]) >= gains.tolerance * largest and abs(row[t]) > 0:
                if hi == 0:
                    lo = t
                hi = t + 1
        finite[k] = True
        if hi <= lo:
            continue
        d_e = np.zeros(act_e.shape[0])
        d_i = np.zeros(act_i.shape[0])
        for t in range(lo, hi):
            e = teach.error[b, t]
            row_e, row_i = psi_e[t], psi_i[t]
            for j in range(d_e.shape[0]):
                d_e[j] += e * row_e[j]
            for j in range(d_i.shape[0]):
                d_i[j] += e * row_i[j]
        rise_e, rise_i = 0.0, 0.0
        for j in range(d_e.shape[0]):
            rise_e += psi_e[r, j] * d_e[j]
        for j in range(d_i.shape[0]):
            rise_i += psi_i[r, j] * d_i[j]
        rise = s * (gE * gE * rise_e + gI * gI * rise_i)          # margin change at the release per unit rate
        rate = teach.rate[b]
        if rate > 0 and rise > 0:
            rate = min(rate, teach.room[b] / rise)
        c_e, c_i = rate * s * gE, -rate * s * gI
        check = 0.0
        for j in range(d_e.shape[0]):
            i = act_e[j]
            new = min(max(w_exc[b, i, 0] + c_e * d_e[j], 0.0), 1.0)
            w_exc[b, i, 0] = new
            check += new - new
        for j in range(d_i.shape[0]):
            i = act_i[j]
            new = min(max(w_inh[b, i, 0] + c_i * d_i[j], 0.0), 1.0)
            w_inh[b, i, 0] = new
            check += new - new
        finite[k] = check == 0


_commit_kernel = compile_kernel(_commit_kernel_py)


def _membrane_kernel_py(x, out, decay, one_minus_decay):
    T, n = x.shape
    for j in numba.prange(n):
        acc = x[0, j]
        out[0, j] = acc
        for t in range(1, T):
            acc = decay * acc + one_minus_decay * x[t, j]
            out[t, j] = acc


_membrane_kernel = compile_kernel(_membrane_kernel_py)


def membrane_features_cpu(traces: torch.Tensor, decay: float) -> torch.Tensor:
    r"""The PSPs (T, n) of PF inputs (T, n), ``psi_t = d psi_{t-1} + (1 - d) x_t`` from
    ``psi_0 = x_0``: the compiled twin of :func:`cerebtorch.network.release_matching.membrane_features`
    (float64 state, cast on store)."""
    x = traces.detach().contiguous()
    out = torch.empty_like(x)
    with kernel_thread_budget():
        pick_kernel(_membrane_kernel, x.shape[1] // 64)(x.numpy(), out.numpy(), float(decay), float(1.0 - decay))
    return out


def commit_cpu(features: ActiveFeatures, teach: Teaching, gains: Gains, learners: np.ndarray,
               w_exc: torch.Tensor, w_inh: torch.Tensor) -> np.ndarray:
    """The self-timed change of learners ``learners`` (n,) on one swing, committed in place into
    the release PC's column of ``w_exc`` (B, n_gc, n_pc) and ``w_inh`` (B, n_sc, n_pc). Returns
    (n,) bool: True where every weight written is finite. The weights are written through NumPy
    views, so their version counters are advanced here, as a torch op's would be."""
    finite = np.empty(len(learners), np.bool_)
    try:
        with kernel_thread_budget():
            pick_kernel(_commit_kernel, len(learners))(features, teach, gains, learners, w_exc.numpy(),
                                                       w_inh.numpy(), finite)
    finally:
        torch.autograd.graph.increment_version(w_exc)
        torch.autograd.graph.increment_version(w_inh)
    return finite
