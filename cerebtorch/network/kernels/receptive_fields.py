"""Compiled twins of :mod:`cerebtorch.network.receptive_fields`: a grid's Gaussian field exponents
from its two 1-D axes, and the per-axis exponents of the separable (product) drive.

The ``exp`` itself stays torch's (its CPU kernel), so that the values are bit-identical to the
torch expressions; these kernels make the sums and the cut-offs around it.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from cerebtorch.network.kernels.runtime import compile_kernel, pick


class GridLayout(NamedTuple):
    """The grids of a population side by side (int64, one entry per grid): a grid's cells are the
    outer product of its row axis (``n0`` values from ``offset0`` in the row exponents or factors)
    and its column axis (``n1`` from ``offset1``); its first cell is ``start``."""

    offset0: np.ndarray
    offset1: np.ndarray
    n0: np.ndarray
    n1: np.ndarray
    start: np.ndarray


def grid_layout(grids) -> GridLayout:
    """:class:`GridLayout` of ``grids``, a sequence of (offset0, offset1, n0, n1, start)."""
    g = np.asarray(grids, dtype=np.int64).reshape(-1, 5)
    return GridLayout(*(g[:, k].copy() for k in range(5)))


class Axes(NamedTuple):
    """Every distinct axis of a population's grids (:func:`axis_exponents`)."""

    segments: np.ndarray          # (S, 3) int64: (mossy variable, first centre, end centre) per axis
    centre: np.ndarray            # (K,) the centres, axes side by side
    sigma: np.ndarray             # (K,) their widths


def _pair_exponent_kernel_py(h0, h1, grids, floor, nan, out):
    off0, off1, n0s, n1s, starts = grids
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


def pair_exponents(h0: np.ndarray, h1: np.ndarray, grids: GridLayout, floor, out: np.ndarray) -> None:
    """Into ``out`` (R, n_cells): cell ``start + i n1 + j`` of each grid gets ``h0[r, offset0 + i] +
    h1[r, offset1 + j]`` where that is at least ``floor``, and NaN elsewhere (``exp`` of NaN is as
    cheap as of any value; of an exponent far below the floor it is not). One add in the arrays'
    dtype, as torch adds."""
    pick(_pair_exponent_kernel, h0.shape[0] // 64)(h0, h1, grids, floor, out.dtype.type(np.nan), out)


def finish_fields(x: np.ndarray, gain) -> None:
    """``x`` (R, N) in place after ``exp``: NaN (a cut-off field) -> 0, else ``x * gain``."""
    pick(_finish_fields_kernel, x.shape[0] // 64)(x, gain, x.dtype.type(0.0))


def _axis_exponents_kernel_py(rows, axes, minus_half, half_floor, out):
    segments, centre, sigma = axes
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


def axis_exponents(rows: np.ndarray, axes: Axes, half_floor, out: np.ndarray) -> None:
    r"""Into ``out`` (R, K): :math:`\max(-\tfrac12 ((z_v - c_k)/\sigma_k)^2, c/2)` for mossy rows
    (R, n_vars) and every axis centre k, operation for operation the torch expression."""
    pick(_axis_exponents_kernel, rows.shape[0] // 64)(rows, axes, out.dtype.type(-0.5), half_floor, out)
