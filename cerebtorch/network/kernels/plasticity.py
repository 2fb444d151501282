"""Compiled twins of :mod:`cerebtorch.network.plasticity`: AB-PF LTP and its commit in one pass
over every learner of a trial, and the weights' finiteness check.

The LTP kernel runs :func:`~cerebtorch.network.plasticity.instar_update` then
:func:`~cerebtorch.network.plasticity.commit` for the fibres that spike on each learner's swing
(a silent fibre's synapses do not change), with the same arithmetic in the weights' dtype and one
pass over the weights instead of a dozen temporaries. It reads each swing's traces, G and A where
they lie, by address (a cached swing's ``A`` is a transposed view; copying it, or the traces end
to end, would cost more than the kernel's reads of them).
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np
from numba.core import types
from numba.cpython.unsafe.tuple import tuple_setitem
from numba.extending import intrinsic

from cerebtorch.network.kernels.purkinje import LearnerSwings, Weights, end_to_end, touch_rows
from cerebtorch.network.kernels.runtime import compile_kernel, pick


class LtpPopulation(NamedTuple):
    """One PF population's LTP inputs on S swings: where each swing's arrays lie and their
    element strides, and the swings' active fibres end to end."""

    traces_at: np.ndarray         # (S,) int64 addresses of contiguous (R, n_active) traces
    active: np.ndarray            # every swing's active fibres, end to end, int64
    active_start: np.ndarray      # (S + 1,)
    G_at: np.ndarray              # (S,) addresses of G (n,), and (S, 3) its element strides and extent
    G_strides: np.ndarray
    A_at: np.ndarray              # (S,) addresses of A (n, n_state), and (S, 3) strides and extent
    A_strides: np.ndarray


class LtpSwings(NamedTuple):
    """Several swings' LTP inputs for one kernel call (:func:`pack_ltp_swings`); ``held`` keeps the
    arrays whose addresses they hold alive."""

    granule: LtpPopulation
    stellate: LtpPopulation
    n_rows: np.ndarray            # (S,) R, the trace rows of each swing
    held: tuple


class Windows(NamedTuple):
    """Each learner's release window on its swing: ``rows`` (n, L) into its swing's traces and
    the release command ``e`` (n, L) there (0 off the swing)."""

    learners: np.ndarray          # (n,) int64
    swing_of: np.ndarray          # (n,) int64
    rows: np.ndarray
    e: np.ndarray


class LtpConstants(NamedTuple):
    """The rule's rates (n_pc,), which PCs keep their change (B, n_pc) and its scalars, in the
    weights' dtype."""

    rate_exc: np.ndarray
    rate_inh: np.ndarray
    keep: np.ndarray
    a0: float                     # the spontaneous AB level
    one_minus_a0: float
    dt: float
    tiny: float                   # the dtype's smallest normal number: G's floor as a divisor
    zero: float
    one: float


def element_strides(x: np.ndarray) -> tuple[int, int, int]:
    """(s0, s1, extent) of a 1-D or 2-D array, in elements, as the kernel's ``_strided_view`` reads it."""
    st = [s // x.itemsize for s in x.strides] + [0] * (2 - x.ndim)
    extent = 0 if x.size == 0 else 1 + sum((n - 1) * s for n, s in zip(x.shape, st))
    return st[0], st[1], extent


def pack_ltp_swings(swings) -> LtpSwings:
    """Lay out ``swings``, a sequence of ``(act_e, tr_e, act_i, tr_i, G_exc, A_exc, G_inh,
    A_inh)`` (int64 active fibres, their contiguous (R, n_active) traces, G (n,), A (n, n_state),
    one dtype), for one :func:`ltp_commit` call."""
    held, cols = [], {"granule": ([], [], [], [], [], []), "stellate": ([], [], [], [], [], [])}
    n_rows = []
    for act_e, tr_e, act_i, tr_i, G_exc, A_exc, G_inh, A_inh in swings:
        if tr_e.shape[0] != tr_i.shape[0] or tr_e.shape[1] != len(act_e) or tr_i.shape[1] != len(act_i):
            raise ValueError("ltp_commit: traces (R, n_active) must match the active fibres and each other's R")
        held += [tr_e, tr_i, G_exc, A_exc, G_inh, A_inh]
        n_rows.append(tr_e.shape[0])
        for name, act, tr, G, A in (("granule", act_e, tr_e, G_exc, A_exc), ("stellate", act_i, tr_i, G_inh, A_inh)):
            for column, value in zip(cols[name], (tr.ctypes.data, act, G.ctypes.data, element_strides(G),
                                                  A.ctypes.data, element_strides(A))):
                column.append(value)

    def population(traces_at, active, G_at, G_strides, A_at, A_strides) -> LtpPopulation:
        def strides(v):
            return np.array(v, np.int64).reshape(len(v), 3)
        return LtpPopulation(np.array(traces_at, np.int64), *end_to_end(active), np.array(G_at, np.int64),
                             strides(G_strides), np.array(A_at, np.int64), strides(A_strides))

    return LtpSwings(population(*cols["granule"]), population(*cols["stellate"]), np.array(n_rows, np.int64),
                     tuple(held))


@intrinsic
def _pointer_like(typingctx, address, like):
    """Inside a kernel: the int64 ``address`` as a pointer to elements of ``like``'s dtype. Lets one
    call read several swings' arrays of different shapes in place (``numba.carray``), where they
    lie, instead of copying them end to end; the caller keeps them alive through the call."""
    pointer = types.CPointer(like.dtype)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(pointer))
    return pointer(address, like), codegen


@numba.njit(inline="always")
def _strided_view(address, strides, like):
    """A 1-D or 2-D array at ``address`` with element strides ``strides`` = (s0, s1, extent), as a
    flat run of ``extent`` elements: element (i, j) is ``view[i * s0 + j * s1]``."""
    return numba.carray(_pointer_like(address, like), (strides[2],))


@numba.njit(inline="always")
def _shared_buffers(n, n_pc, like):
    return np.empty(n, like.dtype), np.empty((n, n_pc), like.dtype), np.empty((n, n_pc), like.dtype)


@numba.njit(inline="always")
def _shared_terms(act, G_view, A_view, rate, tiny, one, n_pc, out):
    """Per active fibre ``act[a]``, into ``out`` = (g (n,), kap (n, n_pc), tgt (n, n_pc)): G,
    kappa and, column 0 the divisor max(G, tiny), columns 1.. the state PCs' targets A / max(G,
    tiny). ``G_view`` and ``A_view`` are (flat view, element strides) pairs (:func:`_strided_view`)."""
    g, kap, tgt = out
    G, G_strides = G_view
    A, A_strides = A_view
    gs, s0, s1 = G_strides[0], A_strides[0], A_strides[1]
    for a in range(act.shape[0]):
        i = act[a]
        Gi = G[i * gs]
        g[a] = Gi
        divisor = max(Gi, tiny)
        tgt[a, 0] = divisor
        for j in range(n_pc):
            kap[a, j] = min(rate[j] * Gi, one)
        for j in range(1, n_pc):
            tgt[a, j] = A[i * s0 + (j - 1) * s1] / divisor


@numba.njit(inline="always")
def _population_terms(pop, sw, rate, tiny, one, n_pc, like, out):
    """:func:`_shared_terms` of swing ``sw`` of population ``pop`` (:class:`LtpPopulation`)."""
    lo, hi = pop.active_start[sw], pop.active_start[sw + 1]
    g, kap, tgt = out
    G = (_strided_view(pop.G_at[sw], pop.G_strides[sw], like), pop.G_strides[sw])
    A = (_strided_view(pop.A_at[sw], pop.A_strides[sw], like), pop.A_strides[sw])
    _shared_terms(pop.active[lo:hi], G, A, rate, tiny, one, n_pc, (g[lo:hi], kap[lo:hi], tgt[lo:hi]))


def _ltp_commit_kernel_py(granule, stellate, n_rows, windows, weights, k, out, zeros):
    learners, swing_of, rows, e = windows
    w_exc, w_inh = weights
    rate_exc, rate_inh, keep, a0, one_minus_a0, dt, tiny, zero, one = k
    touched, finite = out
    n_pc = len(zeros)                              # a compile-time constant: the cell loops unroll
    L = rows.shape[1]
    S = n_rows.shape[0]
    # what every learner of a swing shares, per active fibre: kappa_j = min(rate_j G, 1), the
    # divisor max(G, tiny) and the state PCs' targets A_j / max(G, tiny); every swing's, end to end
    shared_e = _shared_buffers(granule.active_start[S], n_pc, w_exc)
    shared_i = _shared_buffers(stellate.active_start[S], n_pc, w_exc)
    for sw in numba.prange(S):
        _population_terms(granule, sw, rate_exc, tiny, one, n_pc, w_exc, shared_e)
        _population_terms(stellate, sw, rate_inh, tiny, one, n_pc, w_exc, shared_i)
    for q in numba.prange(learners.shape[0]):
        b, sw = learners[q], swing_of[q]
        act_e = granule.active[granule.active_start[sw]:granule.active_start[sw + 1]]
        act_i = stellate.active[stellate.active_start[sw]:stellate.active_start[sw + 1]]
        touched[q] = touch_rows(w_exc[b], act_e) + touch_rows(w_inh[b], act_i)
        check = zeros                              # per PC, in registers: x - x over the weights written
        for pop in range(2):
            act = act_e if pop == 0 else act_i
            n = act.shape[0]
            lo = granule.active_start[sw] if pop == 0 else stellate.active_start[sw]
            at = granule.traces_at[sw] if pop == 0 else stellate.traces_at[sw]
            traces = numba.carray(_pointer_like(at, w_exc), (n_rows[sw], n))
            g_all, kap_all, tgt_all = shared_e if pop == 0 else shared_i
            gs, kap, tgt = g_all[lo:lo + n], kap_all[lo:lo + n], tgt_all[lo:lo + n]
            w = w_exc[b] if pop == 0 else w_inh[b]
            burst = np.empty(n, traces.dtype)      # sum_l e_l x_a(t_l) over the window
            r, el = traces[rows[q, 0]], e[q, 0]
            for a in range(n):
                burst[a] = r[a] * el
            for m in range(1, L):
                r, el = traces[rows[q, m]], e[q, m]
                for a in range(n):
                    burst[a] += el * r[a]
            for a in range(n):
                g = gs[a]
                bi = dt * burst[a]
                release = a0 * g + one_minus_a0 * bi if pop == 0 else one_minus_a0 * (g - bi)
                first = release / tgt[a, 0]
                wr, ka, ta = w[act[a]], kap[a], tgt[a]
                for j in range(n_pc):
                    old = wr[j]
                    new = min(max(old + ka[j] * ((first if j == 0 else ta[j]) - old), zero), one)
                    new = new if keep[b, j] else old
                    wr[j] = new
                    check = tuple_setitem(check, j, check[j] + (new - new))   # 0, or NaN once one is not finite
        finite[q] = True
        for j in range(n_pc):
            finite[q] = finite[q] and check[j] == 0


_ltp_commit_kernel = compile_kernel(_ltp_commit_kernel_py)


def ltp_commit(swings: LtpSwings, windows: Windows, weights: Weights, k: LtpConstants) -> np.ndarray:
    """The AB-PF instar change of the learners of ``windows``, learner ``learners[q]`` on swing
    ``swing_of[q]`` of ``swings``, committed in place where ``k.keep`` (B, n_pc): a synapse whose
    PC does not keep is written back unchanged. Returns (n,) bool: True where every weight written
    for that learner is finite (checked as it is written)."""
    out = (np.empty(len(windows.learners)), np.empty(len(windows.learners), np.bool_))
    zeros = (weights.exc.dtype.type(0.0),) * weights.exc.shape[2]
    pick(_ltp_commit_kernel, len(windows.learners))(swings.granule, swings.stellate, swings.n_rows, windows,
                                                    weights, k, out, zeros)
    return out[1]


def _all_finite_kernel_py(w, out):
    for b in numba.prange(w.shape[0]):
        row = w[b]
        bad = 0
        for i in range(row.shape[0]):      # no early exit: an integer OR the compiler vectorises
            x = row[i]
            bad |= 1 if x - x != 0 else 0   # NaN and +-inf give NaN, which is != 0
        out[b] = out[b] and bad == 0


_all_finite_kernel = compile_kernel(_all_finite_kernel_py)


def all_finite(*weights: np.ndarray) -> np.ndarray:
    """(B,) True where every entry of each (B, m) array is finite; one pass, no temporaries."""
    out = np.ones(weights[0].shape[0], dtype=np.bool_)
    for w in weights:
        pick(_all_finite_kernel, w.shape[0])(w, out)
    return out
