r"""The compiled twins of :mod:`cerebtorch.learners.release_matching`: the PSP filter, and the
self-timed release rule's release-PC learning
(:meth:`cerebtorch.learners.rules_self_timed.SelfTimedRelease.errors`,
``SelfTimedRelease._commit_group`` and the excitability
step) one learner per iteration: the teacher in its window, the uncertainty and the signed rate,
the error over the swing and its support, the sums :math:`D_j = \sum_t e(t)\,\psi_j(t)` of the
error with the PSP of each fibre live in that support (the swing's active fibres only: a silent
fibre's PSP is zero), the margin change they give at the release step, the rate capped there, the
weights clamped to [0, 1], and the excitability offset. Sums accumulate in float64 and ``exp`` /
``log`` are libm's, where the torch path uses matrix products in the weights' dtype and torch's
own functions, so the two agree to rounding (tests/learners/test_self_timed_rule.py holds them
together).
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from cerebtorch.network.kernels.runtime import compile_kernel, pick


class ActiveFeatures(NamedTuple):
    """One swing's PSP features of its active fibres: indices (n,) int64 ascending, PSPs (T, n),
    and each fibre's live steps ``[first, last]`` (n,) int64, outside which its PSP is below
    the dtype's epsilon times its own peak (:func:`cerebtorch.learners.release_matching.live_steps`)."""

    granule: np.ndarray
    psi_granule: np.ndarray
    granule_first: np.ndarray
    granule_last: np.ndarray
    stellate: np.ndarray
    psi_stellate: np.ndarray
    stellate_first: np.ndarray
    stellate_last: np.ndarray


class Trial(NamedTuple):
    """The trial's inputs of every learner: the swing's step times ``t_s`` (T,) float64, the release
    PC's own normalised output (B, T) float64, the margins (B, T, n_pc), the release times (B,)
    float64 and the climbing-fibre error (B,) bool."""

    t_s: np.ndarray
    output: np.ndarray
    margin: np.ndarray
    release_s: np.ndarray
    cf_error: np.ndarray


class Rule(NamedTuple):
    """The rule's constants (:class:`~cerebtorch.learners.rules_self_timed.SelfTimedParams` and the
    release PC's): ``half`` the teacher window's half-width in steps, ``cf`` whether a CF error
    turns the change into CF LTD, ``peak_margin`` = -h beta, ``tolerance`` the support's."""

    dt_s: float
    sigma_s: float
    half: int
    mix: float
    rate: float
    uncertainty_gain: float
    miss_rate: float
    miss_uncertainty_gain: float
    beta: float
    cap_nats: float
    peak_margin: float
    excitability_rate: float
    tolerance: float
    cf: bool


class Gains(NamedTuple):
    """``scale`` = beta / k_bar of the swing and the release PC's excitatory and inhibitory gains."""

    scale: float
    excitatory: float
    inhibitory: float


def _learn_kernel_py(features, trial, rule, gains, learners, w_exc, w_inh, excitability, finite):
    gE, gI, s = gains.excitatory, gains.inhibitory, gains.scale
    T = trial.output.shape[1]
    for k in numba.prange(learners.shape[0]):
        b = learners[k]
        error, rate, r, room = _teaching(trial, rule, b, T)
        lo, hi = _support(error, rule.tolerance)
        finite[k] = True
        if hi > lo:
            at_e, d_e = _sums(error, lo, hi, features.psi_granule, features.granule_first, features.granule_last)
            at_i, d_i = _sums(error, lo, hi, features.psi_stellate, features.stellate_first, features.stellate_last)
            rise = s * (gE * gE * _dot(features.psi_granule[r], at_e, d_e)
                        + gI * gI * _dot(features.psi_stellate[r], at_i, d_i))
            if rate > 0 and rise > 0:              # margin change at the release per unit rate: capped there
                rate = min(rate, room / rise)
            check = _commit(w_exc[b], features.granule, at_e, d_e, rate * s * gE)
            check += _commit(w_inh[b], features.stellate, at_i, d_i, -rate * s * gI)
            finite[k] = check == 0
        if rule.excitability_rate > 0:
            peak = float(trial.margin[b, 0, 0])
            for t in range(1, T):
                peak = max(peak, float(trial.margin[b, t, 0]))
            excitability[b] = min(max(excitability[b] + rule.excitability_rate * (rule.peak_margin - peak), -10.0),
                                  10.0)


_learn_kernel = compile_kernel(_learn_kernel_py)


@numba.njit(inline="always")
def _teaching(trial, rule, b, T):
    """Learner ``b``'s error over the swing (T,) float64, signed rate, release step and room
    (:meth:`~cerebtorch.learners.rules_self_timed.SelfTimedRelease.errors`)."""
    p, t_s, release, dt = trial.output[b], trial.t_s, trial.release_s[b], rule.dt_s
    L = 2 * rule.half + 1
    centre = int(np.floor((release - t_s[0]) / dt))
    rows = np.empty(L, np.int64)
    e = np.zeros(L)
    total = 0.0
    for m in range(L):
        row = centre - rule.half + m
        rows[m] = min(max(row, 0), T - 1)
        if 0 <= row < T:
            z = ((t_s[rows[m]] + 0.5 * dt) - release) / rule.sigma_s
            e[m] = np.exp(-0.5 * z * z)
            total += e[m]
    tiny = np.finfo(np.float64).tiny
    gated_total, e_max = 0.0, 0.0
    for m in range(L):
        e[m] /= max(total, tiny)
        e_max = max(e_max, e[m])
        gated_total += e[m] * p[rows[m]]
    p_max = 0.0
    for t in range(T):
        p_max = max(p_max, p[t])
    u = max(0.0, np.log(e_max / max(p_max, tiny)))
    miss = rule.cf and trial.cf_error[b]
    error = np.empty(T)
    for t in range(T):
        error[t] = 0.0 if miss else -p[t]
    for m in range(L):
        q = e[m] if miss else rule.mix * e[m] + (1.0 - rule.mix) * (e[m] * p[rows[m]] / max(gated_total, tiny))
        error[rows[m]] += q
    rate = -(rule.miss_rate + rule.miss_uncertainty_gain * u) if miss else rule.rate + rule.uncertainty_gain * u
    step = rows[rule.half]
    room = max(0.0, -rule.cap_nats * rule.beta - trial.margin[b, step, 0])
    return error, rate, step, room


@numba.njit(inline="always")
def _support(error, tolerance):
    """``[lo, hi)``: the first and one past the last step whose |error| is at least ``tolerance``
    times the largest and above 0 (:func:`cerebtorch.learners.release_matching.learner_supports`)."""
    largest = 0.0
    for t in range(error.shape[0]):
        largest = max(largest, abs(error[t]))
    lo, hi = 0, 0
    for t in range(error.shape[0]):
        if abs(error[t]) >= tolerance * largest and abs(error[t]) > 0:
            if hi == 0:
                lo = t
            hi = t + 1
    return lo, hi


@numba.njit(inline="always")
def _sums(error, lo, hi, psi, first, last):
    """The fibres live somewhere in [lo, hi) (positions into the active set) and their sums
    ``sum_t error(t) psi(t)`` over those steps (float64)."""
    n = psi.shape[1]
    at = np.empty(n, np.int64)
    m = 0
    for j in range(n):
        if first[j] < hi and last[j] >= lo:
            at[m] = j
            m += 1
    d = np.zeros(m)
    for t in range(lo, hi):
        e = error[t]
        row = psi[t]
        for a in range(m):
            d[a] += e * row[at[a]]
    return at[:m], d


@numba.njit(inline="always")
def _dot(row, at, d):
    out = 0.0
    for a in range(at.shape[0]):
        out += row[at[a]] * d[a]
    return out


@numba.njit(inline="always")
def _commit(w, fibres, at, d, c):
    """``w[fibre, 0] = clamp(w + c d, 0, 1)`` for the live fibres; returns 0, or NaN if one is not finite."""
    check = 0.0
    for a in range(at.shape[0]):
        i = fibres[at[a]]
        new = min(max(w[i, 0] + c * d[a], 0.0), 1.0)
        w[i, 0] = new
        check += new - new
    return check


def _membrane_kernel_py(x, out, decay, one_minus_decay):
    T, n = x.shape
    for j in numba.prange(n):
        acc = x[0, j]
        out[0, j] = acc
        for t in range(1, T):
            acc = decay * acc + one_minus_decay * x[t, j]
            out[t, j] = acc


_membrane_kernel = compile_kernel(_membrane_kernel_py)


def membrane(x: np.ndarray, decay: float) -> np.ndarray:
    """The PSPs (T, n) of inputs ``x`` (T, n), ``psi_t = d psi_{t-1} + (1 - d) x_t`` from ``psi_0 = x_0``
    (float64 state, stored in ``x``'s dtype)."""
    out = np.empty_like(x)
    pick(_membrane_kernel, x.shape[1] // 64)(x, out, float(decay), float(1.0 - decay))
    return out


def learn(features: ActiveFeatures, trial: Trial, rule: Rule, gains: Gains, learners: np.ndarray,
          w_exc: np.ndarray, w_inh: np.ndarray, excitability: np.ndarray) -> np.ndarray:
    """The self-timed release-PC learning of learners ``learners`` (n,) on one swing, in place into
    the release PC's column of ``w_exc`` (B, n_gc, n_pc), ``w_inh`` (B, n_sc, n_pc) and into
    ``excitability`` (B,); (n,) bool: True where every weight written is finite."""
    finite = np.empty(len(learners), np.bool_)
    pick(_learn_kernel, len(learners))(features, trial, rule, gains, learners, w_exc, w_inh, excitability, finite)
    return finite
