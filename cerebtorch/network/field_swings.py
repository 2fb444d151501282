r"""A one-off swing's granule (or stellate) layer in one compiled pass: separable field drive ->
adaptive-threshold neurons -> spike lists, with nothing of size (B, T, N) in memory.

A grid's field activation is separable: :math:`e^{h_{0i} + h_{1j}} = e^{h_{0i}}\,e^{h_{1j}}`
with :math:`h_d = -\tfrac12 d^2` along each of the grid's two axes
(:meth:`cerebtorch.network.encoding.MossyFibreEncoder.product_factors`). So the drive of cell
``(i, j)`` at step t is the peak drive g times a row factor :math:`f_{0i} = e^{\max(h_{0i}, c/2)}`
and a column factor :math:`f_{1j} = e^{\max(h_{1j}, c/2)}` (:math:`c = \ln` of the dtype's
smallest normal number): the ``exp`` runs on the (T, n0 + n1) axes instead of the (T, n0 n1)
cells, and the drive is made one step at a time in an L1-sized row, consumed at once by the
neuron step. Compared with the encoder's drive :math:`g\,e^{h_0 + h_1}` (what a swing cached
without noise uses), a product value differs by the two factors' rounding (a few units in the
last place) where it is at least :math:`g\,e^{c/2}`, and by at most :math:`g\,e^{c/2}` (1e-19 g in
float32) below that, where a factor is floored or the encoder cuts the drive to 0: flooring
each factor at :math:`e^{c/2}` keeps every product at least :math:`g\,e^{c}`, a normal number for
:math:`g \ge 1`, which the CPU multiplies at full speed (a sub-normal product costs ~100 cycles).
The neuron step's :math:`x (1 - d_m)` of such a drive is still sub-normal where
:math:`g (1 - d_m) < 1` (the defaults: g = 3, :math:`1 - d_m = 0.22`), so the kernel raises each
drive to at least :func:`drive_floor` (~1e-37 in float32) before the step: the spikes are the same,
and the float32 kernel ~1.4x faster per cell-step.

The neuron step is :func:`cerebtorch.network.cell_step.cells_step`, the one
:func:`cerebtorch.network.neurons.swing_traces_cpu`'s kernel calls; the constants come from the
model (this module knows no parameters).
"""

from __future__ import annotations

import numba
import numpy as np
import torch

from cerebtorch.network.cell_step import cells_step
from cerebtorch.network.compiled import compile_kernel, kernel_thread_budget, numpy_dtype, pick_kernel
from cerebtorch.network.events import SpikeEvents, list_fired

__all__ = ["axis_exponents_cpu", "drive_floor", "product_swing_spikes_cpu"]


def _product_swing_kernel_py(f0, f1, gain, floor, off0, off1, n0s, n1s, starts, v, thr, ptr, index,
                             d_m, one_minus_d_m, d_th, rest, jump, reset, v_reset, zero, one):
    B, N = v.shape
    T = f0.shape[1]
    words = (N + 7) // 8
    for b in numba.prange(B):
        x = np.empty(N, f0.dtype)                  # this step's drive
        vb_n = v[b]
        th_n = thr[b]
        fired = np.zeros(8 * words, np.uint8)      # this step's spikes, scanned 8 cells a word
        fired_words = fired.view(np.uint64)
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
            cells_step(x, vb_n, th_n, fired, d_m, one_minus_d_m, d_th, rest, jump, reset, v_reset, zero, one)
            p = list_fired(fired, fired_words, index[b], p)
            ptr[b, t + 1] = p


_product_swing_kernel = compile_kernel(_product_swing_kernel_py)


def _axis_exponents_kernel_py(rows, segments, centre, sigma, minus_half, half_floor, out):
    R = rows.shape[0]
    for r in numba.prange(R):
        z_r = rows[r]
        o = out[r]
        for s in range(segments.shape[0]):
            z = z_r[segments[s, 0]]
            lo, hi = segments[s, 1], segments[s, 2]
            c, sd, h_out = centre[lo:hi], sigma[lo:hi], o[lo:hi]    # zero-based views: the loop vectorises
            for k in range(hi - lo):
                d = (z - c[k]) / sd[k]
                h = minus_half * (d * d)
                h_out[k] = h if h > half_floor else half_floor


_axis_exponents_kernel = compile_kernel(_axis_exponents_kernel_py, divides=True)


def axis_exponents_cpu(rows: torch.Tensor, segments: np.ndarray, centre: torch.Tensor, sigma: torch.Tensor,
                       half_floor: float, out: torch.Tensor | None = None) -> torch.Tensor:
    r""":math:`\max(-\tfrac12 ((z_v - c_k)/\sigma_k)^2, c/2)` for mossy rows (R, n_vars) and
    every axis centre k: (R, K). ``segments`` (S, 3) int64 lists ``(variable, first k, end k)``
    of each axis (its centres side by side in ``centre`` and ``sigma``, (K,) in the rows' dtype);
    the expression is torch's, operation for operation. ``out`` (R, K), contiguous, receives it if
    given (a reused buffer: a fresh one costs more in page faults than the kernel takes)."""
    np_dtype = numpy_dtype(rows.dtype)
    if out is None:
        out = torch.empty(rows.shape[0], centre.shape[0], dtype=rows.dtype)
    with kernel_thread_budget():
        pick_kernel(_axis_exponents_kernel, rows.shape[0] // 64)(
            rows.contiguous().numpy(), segments, centre.contiguous().numpy(), sigma.contiguous().numpy(),
            np_dtype(-0.5), np_dtype(half_floor), out.numpy())
    return out


def drive_floor(d_m: float, one_minus_d_m: float, threshold_rest: float, dtype: torch.dtype) -> float:
    r"""The least drive the product kernel passes to the neuron step: :math:`2\,\text{tiny} /
    (d_m (1 - d_m))` (tiny = the dtype's smallest normal number); 0 (no floor) where
    :math:`d_m (1 - d_m) < 2^{-19}`, so that the floor would not be tiny itself, or where it would
    not lie far below the resting threshold.

    A cell far from its field is driven at about :math:`g\,\text{tiny}` (both factors floored),
    and the step's :math:`x (1 - d_m)` is then sub-normal, which costs the CPU ~3x per cell-step.
    From this floor up, :math:`x (1 - d_m)` and (from the first step on) :math:`v\,d_m` stay
    normal. It changes no spike: a membrane driven near the floor stays below it (~1e-37 in
    float32, against a threshold near 1), and where the cell's drive later rises, the difference
    (at most the floor) is far below half a unit in the last place of a membrane near threshold
    and rounds away (tests/network/test_field_swings.py compares the spikes with the unfloored
    drive's; docs/performance.md)."""
    finfo = torch.finfo(dtype)
    product = float(d_m) * float(one_minus_d_m)   # in float64: the dtype's constants could underflow it to 0
    if product == 0.0:
        return 0.0
    floor = 2.0 * finfo.tiny / product
    return floor if floor <= 2.0**20 * finfo.tiny and floor < finfo.eps * threshold_rest else 0.0


def product_swing_spikes_cpu(f0: torch.Tensor, f1: torch.Tensor, gain: float, layout, n_cells: int,
                             constants: tuple, threshold_rest: float) -> list[SpikeEvents]:
    """Adaptive-threshold neurons from rest under the product drive of ``f0`` (B, T, sum n0) and
    ``f1`` (B, T, sum n1) -> their spikes, per swing a
    :class:`~cerebtorch.network.events.SpikeEvents` of ``n_cells`` cells.

    ``layout`` lists ``(offset in f0, offset in f1, n0, n1, first cell)`` per grid (cell
    ``first + i n1 + j`` is driven by ``(gain * f0[..., offset0 + i]) * f1[..., offset1 + j]``);
    ``constants`` are the neuron kernels' ``(d_m, 1 - d_m, d_th, rest, jump, reset, v_reset)``
    (:func:`cerebtorch.network.neurons._kernel_constants`). Nothing of size (B, T, n_cells) is
    written: the spike lists are all a one-off swing keeps
    (:func:`cerebtorch.network.traces.traces_from_events` rebuilds traces where they are needed).
    """
    np_dtype = numpy_dtype(f0.dtype)
    B, T = f0.shape[:2]
    g = np.asarray(layout, dtype=np.int64).reshape(-1, 5)
    v = np.zeros((B, n_cells), dtype=np_dtype)
    thr = np.full((B, n_cells), threshold_rest, dtype=np_dtype)
    ptr = np.empty((B, T + 1), dtype=np.int64)
    index = np.empty((B, T * n_cells), dtype=np.int64)   # pages are touched only as spikes are written
    floor = drive_floor(constants[0], constants[1], threshold_rest, f0.dtype)
    with kernel_thread_budget():
        pick_kernel(_product_swing_kernel, B)(
            f0.contiguous().numpy(), f1.contiguous().numpy(), np_dtype(gain), np_dtype(floor), g[:, 0].copy(), g[:, 1].copy(),
            g[:, 2].copy(), g[:, 3].copy(), g[:, 4].copy(), v, thr, ptr, index, *constants,
            np_dtype(0.0), np_dtype(1.0))
    return [SpikeEvents(ptr[b].copy(), index[b, : ptr[b, -1]].copy()) for b in range(B)]
