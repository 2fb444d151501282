"""Compiled CPU kernels (numba) for the cerebellar learner's fast path, giving the reference's results.

A Python loop over 500 time steps costs several microseconds per torch op, which dominates a
trial for small batches. These kernels run the reference arithmetic in the tensors' own dtype
(see :mod:`cerebtorch.network.compiled`): the receptive-field drive, the event-driven PC drive,
the fused AB-PF LTP + commit and the finiteness check. The neuron kernels sit beside their
reference in the neuron model's module (:mod:`cerebtorch.network.neurons`), the trace filter's in
:mod:`cerebtorch.network.traces`.
"""

from __future__ import annotations

import numba
import numpy as np
import torch

from cerebtorch.network.compiled import compile_kernel, numpy_dtype, pick_kernel, kernel_thread_budget
from cerebtorch.network.events import SpikeEvents

__all__ = ["all_finite_cpu", "event_drive_cpu", "ltp_commit_cpu", "pair_drive_cpu"]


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
def _event_drive_kernel_py(ptr_e, idx_e, inv_e, w_e, ptr_i, idx_i, inv_i, w_i, learners, decay,
                        one_minus_decay, gain_e, gain_i, bias, normalise, out):
    T = ptr_e.shape[0] - 1
    n_pc = out.shape[2]
    for k in numba.prange(learners.shape[0]):
        b = learners[k]
        y_e = np.zeros(n_pc)                       # float64 running traces . weights
        y_i = np.zeros(n_pc)
        exc = np.empty(n_pc, out.dtype)
        inh = np.empty(n_pc, out.dtype)
        for t in range(T):
            for j in range(n_pc):
                y_e[j] *= decay
                y_i[j] *= decay
            for p in range(ptr_e[t], ptr_e[t + 1]):
                i = idx_e[p]
                for j in range(n_pc):
                    y_e[j] += one_minus_decay * w_e[b, i, j]
            for p in range(ptr_i[t], ptr_i[t + 1]):
                i = idx_i[p]
                for j in range(n_pc):
                    y_i[j] += one_minus_decay * w_i[b, i, j]
            for j in range(n_pc):
                exc[j] = y_e[j]                    # cast to the network dtype, as the dense product
                inh[j] = y_i[j]
                if normalise:
                    exc[j] = exc[j] * inv_e[t]
                    inh[j] = inh[j] * inv_i[t]
                out[b, t, j] = gain_e[j] * exc[j] - gain_i[j] * inh[j] + bias[j]



_event_drive_kernel = compile_kernel(_event_drive_kernel_py)


def event_drive_cpu(granule: SpikeEvents, stellate: SpikeEvents, inv_norm_granule: torch.Tensor,
                    inv_norm_stellate: torch.Tensor, w_exc: torch.Tensor, w_inh: torch.Tensor,
                    learners: torch.Tensor, trace_decay: float, gain_exc: torch.Tensor,
                    gain_inh: torch.Tensor, bias: torch.Tensor, normalise: bool, out: torch.Tensor) -> None:
    r"""PC drive of the learners ``learners`` on one swing, written into ``out`` (B, T, n_pc).

    The PF trace is a linear filter of the spikes, :math:`x_t = d x_{t-1} + (1 - d) s_t`, so the
    dense product :math:`\sum_i x_i(t) w_{ij}` equals :math:`y_t = d\,y_{t-1} + (1-d)\sum_{i \in
    s_t} w_{ij}`: one weight row per spike (spikes are ~0.2 % of fibre-steps) instead of
    ``n_pf`` multiply-adds per step. ``y`` runs in float64 and is cast to the network dtype where
    the dense product would round, then normalised and gained as in
    :meth:`cerebtorch.learners.cerebellar.CerebellarLearner.drive`; same value to rounding.
    """
    with kernel_thread_budget():
        pick_kernel(_event_drive_kernel, len(learners))(granule.ptr, granule.index, inv_norm_granule.contiguous().numpy(),
                            w_exc.numpy(), stellate.ptr, stellate.index,
                            inv_norm_stellate.contiguous().numpy(), w_inh.numpy(),
                            learners.to(torch.int64).cpu().contiguous().numpy(), float(trace_decay),
                            float(1.0 - trace_decay), gain_exc.contiguous().numpy(),
                            gain_inh.contiguous().numpy(), bias.contiguous().numpy(), bool(normalise),
                            out.numpy())


# ---------------------------------------------------------------------------- fused AB-PF LTP + commit
def _ltp_commit_kernel_py(granule, stellate, G_exc, A_exc, G_inh, A_inh, learners, rows, e, w_exc, w_inh,
                          rate_exc, rate_inh, keep, a0, one_minus_a0, dt, tiny, zero, one):
    n_pc = w_exc.shape[2]
    L = rows.shape[1]
    for k in numba.prange(learners.shape[0]):
        b = learners[k]
        for pop in range(2):
            traces = granule if pop == 0 else stellate
            G = G_exc if pop == 0 else G_inh
            A = A_exc if pop == 0 else A_inh
            w = w_exc if pop == 0 else w_inh
            rate = rate_exc if pop == 0 else rate_inh
            n = traces.shape[1]
            burst = np.empty(n, traces.dtype)              # sum_l e_l x_i(t_l) over the window
            for i in range(n):
                burst[i] = traces[rows[k, 0], i] * e[k, 0]
            for m in range(1, L):
                r = rows[k, m]
                for i in range(n):
                    burst[i] += e[k, m] * traces[r, i]
            for i in range(n):
                g = G[i]
                if not g > 0:
                    continue
                bi = dt * burst[i]
                for j in range(n_pc):
                    if not keep[b, j]:
                        continue
                    if j == 0:
                        a = a0 * g + one_minus_a0 * bi if pop == 0 else one_minus_a0 * (g - bi)
                    else:
                        a = A[i, j - 1]
                    kappa = min(rate[j] * g, one)
                    dw = kappa * (a / max(g, tiny) - w[b, i, j])
                    w[b, i, j] = min(max(w[b, i, j] + dw, zero), one)


_ltp_commit_kernel = compile_kernel(_ltp_commit_kernel_py)


def ltp_commit_cpu(granule, stellate, G_exc, A_exc, G_inh, A_inh, learners, rows, e, w_exc, w_inh,
                   rate_exc, rate_inh, keep, a0: float, dt_s: float) -> None:
    r"""The AB-PF instar change of one swing's learners, committed in place where ``keep`` (B, n_pc).

    Fuses :meth:`cerebtorch.learners.cerebellar.CerebellarLearner._pending_fast`,
    :func:`cerebtorch.network.plasticity.instar_update` and
    :func:`cerebtorch.network.plasticity.commit` (same arithmetic in the weights' dtype, one pass
    over the weights instead of a dozen temporaries). ``rows`` (n_g, L) are the swing steps of
    each learner's release window (clamped) and ``e`` (n_g, L) the release command there (0 off
    the swing). A synapse whose learner does not keep, or whose PF was silent (``G = 0``), is not
    written, so a discarded change leaves it bit-for-bit as it was.
    """
    np_dtype = w_exc.numpy().dtype.type
    with kernel_thread_budget():
        pick_kernel(_ltp_commit_kernel, len(learners))(granule.contiguous().numpy(), stellate.contiguous().numpy(),
                           G_exc.contiguous().numpy(), A_exc.contiguous().numpy(),
                           G_inh.contiguous().numpy(), A_inh.contiguous().numpy(),
                           learners.to(torch.int64).contiguous().numpy(), rows.contiguous().numpy(),
                           e.contiguous().numpy(), w_exc.numpy(), w_inh.numpy(),
                           rate_exc.contiguous().numpy(), rate_inh.contiguous().numpy(),
                           keep.contiguous().numpy(), np_dtype(a0), np_dtype(1.0 - a0), np_dtype(dt_s),
                           np_dtype(torch.finfo(w_exc.dtype).tiny), np_dtype(0.0), np_dtype(1.0))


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
