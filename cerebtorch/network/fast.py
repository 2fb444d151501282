"""Compiled CPU kernels (numba) for the cerebellar learner's fast path, giving the reference's results.

A Python loop over 500 time steps costs several microseconds per torch op, which dominates a
trial for small batches. These kernels run the reference arithmetic in the tensors' own dtype
(see :mod:`cerebtorch.network.compiled`): the receptive-field drive, the event-driven PC drive,
the fused AB-PF LTP + commit and the finiteness check. The neuron kernels sit beside their
reference in the neuron model's module (:mod:`cerebtorch.network.neurons`), the trace filter's in
:mod:`cerebtorch.network.traces`.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np
import torch
from numba.core import types
from numba.cpython.unsafe.tuple import tuple_setitem
from numba.extending import intrinsic

from cerebtorch.network.compiled import compile_kernel, numpy_dtype, pick_kernel, kernel_thread_budget
from cerebtorch.network.events import SpikeEvents

__all__ = ["LtpSwings", "SwingEvents", "all_finite_cpu", "event_drive_cpu", "join_last_cpu", "learners_by_swing",
           "ltp_commit_cpu", "pack_ltp_swings", "pack_swing_events", "pair_drive_cpu", "split_last_cpu"]


# ---------------------------------------------------------------------------- receptive-field drive
def _pair_exponent_kernel_py(h0, h1, off0, off1, n0s, n1s, starts, floor, nan, out):
    R = out.shape[0]
    for r in numba.prange(R):
        for g in range(n0s.shape[0]):
            n1 = n1s[g]
            for i in range(n0s[g]):
                a = h0[r, off0[g] + i]
                base = starts[g] + i * n1
                for j in range(n1):
                    e = a + h1[r, off1[g] + j]
                    out[r, base + j] = e if e >= floor else nan


def _finish_fields_kernel_py(x, gain, zero):
    R, N = x.shape
    for r in numba.prange(R):
        for n in range(N):
            v = x[r, n]
            x[r, n] = zero if v != v else v * gain


_pair_exponent_kernel = compile_kernel(_pair_exponent_kernel_py)
_finish_fields_kernel = compile_kernel(_finish_fields_kernel_py)


def pair_drive_cpu(h0: torch.Tensor, h1: torch.Tensor, grids, n_cells: int, floor: float,
                   gain: float, out: torch.Tensor | None = None) -> torch.Tensor:
    r"""Drive of separable 2-D Gaussian fields, (R, n_cells), from their 1-D exponents.

    ``h0`` (R, sum n0) and ``h1`` (R, sum n1) hold :math:`-\tfrac12 d^2` along each grid's two axes
    (grids side by side); ``grids`` lists ``(offset in h0, offset in h1, n0, n1, first cell)``.
    Cell ``first + i n1 + j`` gets :math:`g \exp(h_{0i} + h_{1j})` where the exponent is at
    least ``floor`` and 0 elsewhere. The sum and the product by the gain are single
    operations in the tensors' dtype, as in torch; the ``exp`` is torch's own (its CPU kernel,
    so values are bit-identical to the torch expression), applied to NaN where the field is cut
    off (NaN is as cheap as any value, an exponent below the floor is not). ``out`` (R, n_cells),
    contiguous, receives the result if given (a buffer reused from call to call spares the page
    faults of a fresh multi-megabyte allocation, which cost as much as the kernel).
    """
    dtype = h0.dtype
    np_dtype = numpy_dtype(dtype)
    g = np.asarray(grids, dtype=np.int64).reshape(-1, 5)
    if out is None:
        out = torch.empty(h0.shape[0], n_cells, dtype=dtype)
    x = out.numpy()
    with kernel_thread_budget():
        pick_kernel(_pair_exponent_kernel, h0.shape[0] // 64)(
            h0.contiguous().numpy(), h1.contiguous().numpy(), g[:, 0].copy(), g[:, 1].copy(),
            g[:, 2].copy(), g[:, 3].copy(), g[:, 4].copy(), np_dtype(floor), np_dtype(np.nan), x)
        out.exp_()
        pick_kernel(_finish_fields_kernel, h0.shape[0] // 64)(x, np_dtype(gain), np_dtype(0.0))
    return out


# ---------------------------------------------------------------------------- event-driven PC drive
def _event_drive_kernel_py(ptr_e_all, idx_e, act_e_all, act_e_start, inv_e_all, w_e, ptr_i_all, idx_i, act_i_all,
                           act_i_start, inv_i_all, w_i, learners, swing_of, decay, one_minus_decay, gain_e, gain_i,
                           bias, normalise, out, touched, lanes):
    T = ptr_e_all.shape[1] - 1
    n_pc = len(lanes)                              # a compile-time constant: the cell loops unroll
    for k in numba.prange(learners.shape[0]):
        b, g = learners[k], swing_of[k]
        ptr_e, ptr_i, inv_e, inv_i = ptr_e_all[g], ptr_i_all[g], inv_e_all[g], inv_i_all[g]
        act_e = act_e_all[act_e_start[g]:act_e_start[g + 1]]
        act_i = act_i_all[act_i_start[g]:act_i_start[g + 1]]
        wb_e, wb_i, ob = w_e[b], w_i[b], out[b]
        touched[k] = _touch_rows(wb_e, act_e) + _touch_rows(wb_i, act_i)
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


@numba.njit(inline="always")
def _touch_rows(w, rows):
    """Reads the first and last entry of each weight row ``rows`` (ascending) and returns their sum.

    A learner's weights (~100 kB) are out of cache when its turn comes, and the drive then reads
    the rows of spiking fibres in spike order, one cache miss at a time behind a chain of adds
    (~half the kernel's time at B = 256). Reading them first, in address order with nothing
    depending on the loads, lets the core keep many misses in flight and the prefetcher stream;
    the sum is written out so that the compiler keeps the reads."""
    s = 0.0
    last = w.shape[1] - 1
    for a in range(rows.shape[0]):
        s += w[rows[a], 0] + w[rows[a], last]
    return s


_event_drive_kernel = compile_kernel(_event_drive_kernel_py)


class SwingEvents(NamedTuple):
    """Several swings' spikes, active fibres and normalisers laid end to end, for one kernel call
    over all their learners (:func:`pack_swing_events`; swing ``g``'s spikes are rows ``g`` of the
    pointer arrays, which index the concatenated spike lists)."""

    ptr_granule: np.ndarray       # (G, T + 1) int64
    index_granule: np.ndarray     # (n_spikes,) int64, every swing's, end to end
    active_granule: np.ndarray    # (n_active,) int64, every swing's, end to end
    active_granule_start: np.ndarray  # (G + 1,) int64: swing g's are active_granule[start[g]:start[g + 1]]
    inv_norm_granule: np.ndarray  # (G, T)
    ptr_stellate: np.ndarray
    index_stellate: np.ndarray
    active_stellate: np.ndarray
    active_stellate_start: np.ndarray
    inv_norm_stellate: np.ndarray


def _end_to_end(arrays) -> tuple[np.ndarray, np.ndarray]:
    """Per-swing int64 arrays (or tensors) laid end to end, and where each starts: (n + 1,), swing
    g's are ``out[start[g]:start[g + 1]]``."""
    arrays = [a.contiguous().numpy() if isinstance(a, torch.Tensor) else a for a in arrays]
    start = np.cumsum([0] + [len(a) for a in arrays]).astype(np.int64)
    return (np.concatenate(arrays).astype(np.int64, copy=False) if arrays else np.zeros(0, np.int64)), start


def _learner_swings(learners, swing_of, n_swings: int, who: str) -> tuple[np.ndarray, np.ndarray]:
    """``learners`` and ``swing_of`` as int64 arrays, checked: one swing per learner, each one of
    the ``n_swings`` laid out (the kernels index with them unchecked)."""
    learners = np.ascontiguousarray(learners, np.int64)
    swing_of = np.ascontiguousarray(swing_of, np.int64)
    if learners.shape != swing_of.shape:
        raise ValueError(f"{who}: one swing per learner, got {learners.shape} and {swing_of.shape}")
    if len(swing_of) and not 0 <= swing_of.min() <= swing_of.max() < n_swings:
        raise ValueError(f"{who}: swing_of must index the {n_swings} swings")
    return learners, swing_of


def learners_by_swing(groups, positions=None) -> tuple[np.ndarray, np.ndarray]:
    """The learners of ``groups`` [(swing, learner indices)] end to end and, for each, where its
    swing lies in the kernel's layout (``positions[g]`` for group g; default g), as int64 arrays:
    the compiled kernels' one-call layout."""
    positions = np.arange(len(groups), dtype=np.int64) if positions is None else np.asarray(positions, np.int64)
    if len(groups) == 1:
        learners = groups[0][1].cpu().numpy().astype(np.int64, copy=False)
        return learners, np.full(len(learners), positions[0], np.int64)
    learners = np.concatenate([idx.cpu().numpy() for _, idx in groups]).astype(np.int64, copy=False)
    return learners, np.repeat(positions, [len(idx) for _, idx in groups])


def pack_swing_events(swings) -> SwingEvents:
    """Lay out ``swings``, a sequence of ``(granule, stellate, active_granule, active_stellate,
    inv_norm_granule, inv_norm_stellate)`` (:class:`SpikeEvents`, ascending int64 tensors of the
    fibres that spike, (T,) tensors), for :func:`event_drive_cpu`. All must have the same T."""
    def population(events, active, inv_norm):
        index, start = _end_to_end([e.index for e in events])
        return (np.stack([e.ptr for e in events]) + start[:-1, None], index, *_end_to_end(active),
                np.stack([x.contiguous().numpy() for x in inv_norm]))

    granule, stellate, act_g, act_s, inv_g, inv_s = zip(*swings)
    if len({e.ptr.shape[0] for e in granule + stellate}) != 1:
        raise ValueError("pack_swing_events: the swings must have the same number of steps")
    return SwingEvents(*population(granule, act_g, inv_g), *population(stellate, act_s, inv_s))


def event_drive_cpu(swings: SwingEvents, learners: np.ndarray, swing_of: np.ndarray, w_exc: torch.Tensor,
                    w_inh: torch.Tensor, trace_decay: float, gain_exc: torch.Tensor, gain_inh: torch.Tensor,
                    bias: torch.Tensor, normalise: bool, out: torch.Tensor) -> None:
    r"""PC drive of the learners ``learners`` (int64), learner ``learners[k]`` on swing
    ``swing_of[k]`` of ``swings`` (:func:`pack_swing_events`), written into ``out`` (B, T, n_pc):
    one kernel call for every swing of the trial, its parallel loop over all their learners.

    The PF trace is a linear filter of the spikes, :math:`x_t = d x_{t-1} + (1 - d) s_t`, so the
    dense product :math:`\sum_i x_i(t) w_{ij}` equals :math:`y_t = d\,y_{t-1} + (1-d)\sum_{i \in
    s_t} w_{ij}`: one weight row per spike (spikes are ~0.2 % of fibre-steps) instead of
    ``n_pf`` multiply-adds per step. ``y`` runs in float64 and is cast to the network dtype where
    the dense product would round, then normalised and gained as in
    :meth:`cerebtorch.learners.cerebellar.CerebellarLearner.drive`; same value to rounding.
    The weight rows of each swing's active fibres (those that spike,
    :meth:`~cerebtorch.learners.granule_swings.Swing.active_fibres`) are read first
    (:func:`_touch_rows`).
    """
    learners, swing_of = _learner_swings(learners, swing_of, swings.ptr_granule.shape[0], "event_drive_cpu")
    touched = np.empty(len(learners))
    with kernel_thread_budget():
        pick_kernel(_event_drive_kernel, len(learners))(
            swings.ptr_granule, swings.index_granule, swings.active_granule, swings.active_granule_start,
            swings.inv_norm_granule, w_exc.numpy(), swings.ptr_stellate, swings.index_stellate,
            swings.active_stellate, swings.active_stellate_start, swings.inv_norm_stellate, w_inh.numpy(),
            learners, swing_of, float(trace_decay), float(1.0 - trace_decay), gain_exc.contiguous().numpy(),
            gain_inh.contiguous().numpy(), bias.contiguous().numpy(), bool(normalise), out.numpy(), touched,
            (0.0,) * out.shape[2])


# ---------------------------------------------------------------------------- fused AB-PF LTP + commit
@intrinsic
def _pointer_like(typingctx, address, like):
    """Inside a kernel: the int64 ``address`` as a pointer to elements of ``like``'s dtype. Lets one
    call read several swings' arrays of different shapes in place (``numba.carray``), where they
    lie, instead of copying them end to end; the caller keeps them alive through the call."""
    pointer = types.CPointer(like.dtype)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(pointer))
    return pointer(address, like), codegen


def _ltp_commit_kernel_py(tr_e_at, tr_i_at, n_rows, act_e_all, act_e_start, act_i_all, act_i_start, G_e_at,
                          G_e_strides, A_e_at, A_e_strides, G_i_at, G_i_strides, A_i_at, A_i_strides, learners,
                          swing_of, rows, e, w_exc, w_inh, rate_exc, rate_inh, keep, a0, one_minus_a0, dt, tiny,
                          zero, one, touched, finite, zeros, lanes):
    n_pc = len(lanes)                              # a compile-time constant: the cell loops unroll
    L = rows.shape[1]
    S = n_rows.shape[0]
    # what every learner of a swing shares, per active fibre: kappa_j = min(rate_j G, 1), the
    # divisor max(G, tiny) and the state PCs' targets A_j / max(G, tiny); every swing's, end to end
    g_e, kap_e, tgt_e = _shared_buffers(act_e_start[S], n_pc, w_exc)
    g_i, kap_i, tgt_i = _shared_buffers(act_i_start[S], n_pc, w_exc)
    for sw in numba.prange(S):
        lo, hi = act_e_start[sw], act_e_start[sw + 1]
        _shared_terms(act_e_all[lo:hi], _strided_view(G_e_at[sw], G_e_strides[sw], w_exc), G_e_strides[sw],
                      _strided_view(A_e_at[sw], A_e_strides[sw], w_exc), A_e_strides[sw], rate_exc, tiny, one,
                      n_pc, g_e[lo:hi], kap_e[lo:hi], tgt_e[lo:hi])
        lo, hi = act_i_start[sw], act_i_start[sw + 1]
        _shared_terms(act_i_all[lo:hi], _strided_view(G_i_at[sw], G_i_strides[sw], w_exc), G_i_strides[sw],
                      _strided_view(A_i_at[sw], A_i_strides[sw], w_exc), A_i_strides[sw], rate_inh, tiny, one,
                      n_pc, g_i[lo:hi], kap_i[lo:hi], tgt_i[lo:hi])
    for k in numba.prange(learners.shape[0]):
        b, sw = learners[k], swing_of[k]
        act_e = act_e_all[act_e_start[sw]:act_e_start[sw + 1]]
        act_i = act_i_all[act_i_start[sw]:act_i_start[sw + 1]]
        touched[k] = _touch_rows(w_exc[b], act_e) + _touch_rows(w_inh[b], act_i)
        check = zeros                              # per PC, in registers: x - x over the weights written
        for pop in range(2):
            act = act_e if pop == 0 else act_i
            n = act.shape[0]
            lo = act_e_start[sw] if pop == 0 else act_i_start[sw]
            traces = numba.carray(_pointer_like(tr_e_at[sw] if pop == 0 else tr_i_at[sw], w_exc), (n_rows[sw], n))
            gs = (g_e if pop == 0 else g_i)[lo:lo + n]
            kap = (kap_e if pop == 0 else kap_i)[lo:lo + n]
            tgt = (tgt_e if pop == 0 else tgt_i)[lo:lo + n]
            w = w_exc[b] if pop == 0 else w_inh[b]
            burst = np.empty(n, traces.dtype)      # sum_l e_l x_a(t_l) over the window
            r, el = traces[rows[k, 0]], e[k, 0]
            for a in range(n):
                burst[a] = r[a] * el
            for m in range(1, L):
                r, el = traces[rows[k, m]], e[k, m]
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
        finite[k] = True
        for j in range(n_pc):
            finite[k] = finite[k] and check[j] == 0


@numba.njit(inline="always")
def _shared_buffers(n, n_pc, like):
    return np.empty(n, like.dtype), np.empty((n, n_pc), like.dtype), np.empty((n, n_pc), like.dtype)


@numba.njit(inline="always")
def _strided_view(address, strides, like):
    """A 1-D or 2-D array at ``address`` with element strides ``strides`` = (s0, s1, extent), as a
    flat run of ``extent`` elements: element (i, j) is ``view[i * s0 + j * s1]``."""
    return numba.carray(_pointer_like(address, like), (strides[2],))


@numba.njit(inline="always")
def _shared_terms(act, G, G_strides, A, A_strides, rate, tiny, one, n_pc, g, kap, tgt):
    """Per active fibre ``act[a]``, into ``g`` (n,), ``kap`` (n, n_pc), ``tgt`` (n, n_pc): G, kappa
    and, column 0 the divisor max(G, tiny), columns 1.. the state PCs' targets A / max(G, tiny)."""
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


_ltp_commit_kernel = compile_kernel(_ltp_commit_kernel_py)


class LtpSwings(NamedTuple):
    """Several swings' LTP inputs for one kernel call (:func:`pack_ltp_swings`): the addresses,
    row counts and element strides of their traces, G and A, which the kernel reads where they
    lie, and their active fibres end to end. ``held`` keeps those tensors alive."""

    traces_granule_at: np.ndarray     # (S,) int64 addresses of contiguous (R, n_active) traces
    traces_stellate_at: np.ndarray
    n_rows: np.ndarray                # (S,) R
    active_granule: np.ndarray        # every swing's, end to end, int64
    active_granule_start: np.ndarray  # (S + 1,)
    active_stellate: np.ndarray
    active_stellate_start: np.ndarray
    G_exc_at: np.ndarray              # (S,) addresses, and (S, 3) element strides and extent
    G_exc_strides: np.ndarray
    A_exc_at: np.ndarray
    A_exc_strides: np.ndarray
    G_inh_at: np.ndarray
    G_inh_strides: np.ndarray
    A_inh_at: np.ndarray
    A_inh_strides: np.ndarray
    held: tuple


def _strides(x: torch.Tensor) -> tuple[int, int, int]:
    """(s0, s1, extent) of a 1-D or 2-D tensor, in elements, for :func:`_strided_view`."""
    st = list(x.stride()) + [0] * (2 - x.dim())
    extent = 0 if x.numel() == 0 else 1 + sum((n - 1) * s for n, s in zip(x.shape, x.stride()))
    return st[0], st[1], extent


def pack_ltp_swings(swings, dtype: torch.dtype) -> LtpSwings:
    """Lay out ``swings``, a sequence of ``(act_e, tr_e, act_i, tr_i, G_exc, A_exc, G_inh, A_inh)``
    (see :func:`ltp_commit_cpu`), for one kernel call; their floats must be CPU ``dtype``."""
    held, cols = [], {name: [] for name in LtpSwings._fields[:-1]}
    for act_e, tr_e, act_i, tr_i, G_exc, A_exc, G_inh, A_inh in swings:
        tr_e, tr_i = tr_e.contiguous(), tr_i.contiguous()
        if any(x.dtype != dtype or x.device.type != "cpu" for x in (tr_e, tr_i, G_exc, A_exc, G_inh, A_inh)):
            raise ValueError(f"ltp_commit_cpu: a swing's traces, G and A must be CPU {dtype}, like the weights")
        if tr_e.shape[0] != tr_i.shape[0] or tr_e.shape[1] != len(act_e) or tr_i.shape[1] != len(act_i):
            raise ValueError("ltp_commit_cpu: traces (R, n_active) must match the active fibres and each other's R")
        held += [tr_e, tr_i, G_exc, A_exc, G_inh, A_inh]
        cols["traces_granule_at"].append(tr_e.data_ptr())
        cols["traces_stellate_at"].append(tr_i.data_ptr())
        cols["n_rows"].append(tr_e.shape[0])
        cols["active_granule"].append(act_e)
        cols["active_stellate"].append(act_i)
        for name, x in (("G_exc", G_exc), ("A_exc", A_exc), ("G_inh", G_inh), ("A_inh", A_inh)):
            cols[name + "_at"].append(x.data_ptr())
            cols[name + "_strides"].append(_strides(x))
    out = {}
    for name, values in cols.items():
        if name in ("active_granule", "active_stellate"):
            out[name], out[name + "_start"] = _end_to_end(values)
        elif not name.endswith("_start"):
            out[name] = np.array(values, np.int64).reshape((len(values), 3) if name.endswith("strides") else -1)
    return LtpSwings(**out, held=tuple(held))


def ltp_commit_cpu(swings: LtpSwings, learners, swing_of, rows, e, w_exc, w_inh, rate_exc, rate_inh, keep,
                   a0: float, dt_s: float) -> torch.Tensor:
    r"""The AB-PF instar change of the learners ``learners`` (n,), learner ``learners[k]`` on swing
    ``swing_of[k]`` of ``swings`` (:func:`pack_ltp_swings`), committed in place where ``keep``
    (B, n_pc); one kernel call for all the trial's swings.

    Fuses :meth:`cerebtorch.learners.cerebellar.CerebellarLearner._pending_fast`,
    :func:`cerebtorch.network.plasticity.instar_update` and
    :func:`cerebtorch.network.plasticity.commit` (same arithmetic in the weights' dtype, one pass
    over the weights instead of a dozen temporaries). A swing is ``(act_e, tr_e, act_i, tr_i,
    G_exc, A_exc, G_inh, A_inh)``. Only the active fibres take part: ``act_e`` and ``act_i``
    (ascending int64) are the fibres with ``G > 0`` (a silent one's synapses do not change) and
    ``tr_e`` (R, n_act_e), ``tr_i`` (R, n_act_i) their traces
    (:meth:`~cerebtorch.learners.granule_swings.Swing.active_traces`). ``rows`` (n, L) index the
    rows of each learner's release window in its swing's traces and ``e`` (n, L) is the release
    command there (0 off the swing). A synapse whose learner does not keep is written back
    unchanged, so a discarded change leaves it bit-for-bit as it was. The swings' arrays are read
    where they lie, by address (a held swing's ``A`` is a transposed view; copying it, or the
    traces end to end, cost more than the kernel reads of them).

    Returns (n,) bool: True where every weight the kernel wrote for that learner is finite
    (checked as it writes them, ~0.5 us per learner, instead of a scan of all ~26 MB at B = 256).
    The weights are written through NumPy views, so their version counters are advanced here, as
    a torch op's would be: :meth:`~cerebtorch.learners.cerebellar.CerebellarLearner.finite` keys
    its memo on them.
    """
    np_dtype = numpy_dtype(w_exc.dtype)
    learners, swing_of = _learner_swings(learners, swing_of, len(swings.n_rows), "ltp_commit_cpu")
    if rows.shape != e.shape or rows.shape[0] != len(learners):
        raise ValueError(f"ltp_commit_cpu: one window per learner, got {len(learners)} learners, rows "
                         f"{tuple(rows.shape)}, e {tuple(e.shape)}")
    if swings.held and swings.held[0].dtype != w_exc.dtype:
        raise ValueError(f"ltp_commit_cpu: the swings were laid out for {swings.held[0].dtype}, the weights are "
                         f"{w_exc.dtype}")
    finite = np.empty(len(learners), np.bool_)
    try:
        with kernel_thread_budget():
            pick_kernel(_ltp_commit_kernel, len(learners))(
                *swings[:-1], learners, swing_of, rows.contiguous().numpy(),
                e.contiguous().numpy(), w_exc.numpy(), w_inh.numpy(), rate_exc.contiguous().numpy(),
                rate_inh.contiguous().numpy(), keep.contiguous().numpy(), np_dtype(a0), np_dtype(1.0 - a0),
                np_dtype(dt_s), np_dtype(torch.finfo(w_exc.dtype).tiny), np_dtype(0.0), np_dtype(1.0),
                np.empty(len(learners)), finite, (np_dtype(0.0),) * w_exc.shape[2], (0,) * w_exc.shape[2])
    finally:                              # written, or partly written if the kernel raised
        torch.autograd.graph.increment_version(w_exc)
        torch.autograd.graph.increment_version(w_inh)
    return torch.from_numpy(finite)


def _all_finite_kernel_py(w, out):
    for b in numba.prange(w.shape[0]):
        row = w[b]
        bad = 0
        for i in range(row.shape[0]):      # no early exit: an integer OR the compiler vectorises
            x = row[i]
            bad |= 1 if x - x != 0 else 0   # NaN and +-inf give NaN, which is != 0
        out[b] = out[b] and bad == 0


_all_finite_kernel = compile_kernel(_all_finite_kernel_py)


def all_finite_cpu(*weights: torch.Tensor) -> torch.Tensor:
    """(B,) True where every entry of each (B, ...) tensor is finite; one pass, no temporaries."""
    out = np.ones(weights[0].shape[0], dtype=np.bool_)
    with kernel_thread_budget():
        for w in weights:
            pick_kernel(_all_finite_kernel, w.shape[0])(w.detach().reshape(w.shape[0], -1).numpy(), out)
    return torch.from_numpy(out)


# ---------------------------------------------------------------------------- (B, T, n) column blocks
# rows of the flattened (B T, n) arrays; the block widths are compile-time constants (tuples of
# their length), so the per-row loops unroll: a row of 6 floats per iteration instead of two
# loops of unknown length, ~3x torch's strided copy of a few columns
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


def split_last_cpu(x: torch.Tensor, k: int) -> tuple[torch.Tensor, torch.Tensor]:
    """``x[..., :k].contiguous(), x[..., k:].contiguous()`` of a (B, T, n) CPU tensor, in one
    pass. torch copies a block of a few columns at ~6 ns per row (~0.7 ms at B = 256: the PC
    populations are 1 and 5 columns of the drive); this is ~2x faster, and parallel."""
    x = x.contiguous()
    n = x.shape[-1]
    left = torch.empty(x.shape[:-1] + (k,), dtype=x.dtype)
    right = torch.empty(x.shape[:-1] + (n - k,), dtype=x.dtype)
    with kernel_thread_budget():
        pick_kernel(_column_blocks_kernel, x.shape[0])(x.view(-1, n).numpy(), left.view(-1, k).numpy(),
                                                       right.view(-1, n - k).numpy(), True, (0,) * k, (0,) * (n - k))
    return left, right


def join_last_cpu(left: torch.Tensor, right: torch.Tensor) -> torch.Tensor:
    """``torch.cat([left, right], -1)`` of two (B, T, .) CPU tensors of one dtype, in one pass
    (~3-4x faster than torch's at the PC layer's 1 + 5 columns; see :func:`split_last_cpu`)."""
    left, right = left.contiguous(), right.contiguous()
    k, m = left.shape[-1], right.shape[-1]
    out = torch.empty(left.shape[:-1] + (k + m,), dtype=left.dtype)
    with kernel_thread_budget():
        pick_kernel(_column_blocks_kernel, out.shape[0])(out.view(-1, k + m).numpy(), left.view(-1, k).numpy(),
                                                         right.view(-1, m).numpy(), False, (0,) * k, (0,) * m)
    return out
