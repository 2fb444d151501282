"""The vector row intrinsics (cerebtorch.bench.lanes) give, bit for bit, what numba's scalar
loops give: lane counts from 0 to 11 (every mix of chunks of 4, 2 and 1), float32 and float64 rows and
accumulators, int32 and int64 indices, signed zeros, subnormals, infinities and NaN; and they
refuse arrays whose rows are not contiguous."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from numba.core.errors import TypingError
from numba.cpython.unsafe.tuple import tuple_setitem

from cerebtorch.bench.lanes import add_row, chunks, sum_rows

LANE_COUNTS = (0, 1, 2, 3, 5, 6, 7, 11)
"""every chunk pattern: none, 1, 2, 2 + 1, 4 + 1, 4 + 2 (the cerebellum's 6 cells), 4 + 2 + 1, 4 + 4 + 2 + 1"""


def _index_dtype(n: int):
    """int32 indices for odd lane counts, int64 for even ones (both kinds, half the compilations)."""
    return np.int32 if n % 2 else np.int64


# ---------------------------------------------------------------------------- scalar twins
@numba.njit
def _add_scalar(y, w, ts, fs, lanes):
    for m in range(ts.shape[0]):
        yr, wr = y[ts[m]], w[fs[m]]
        for j in range(len(lanes)):
            yr[j] += wr[j]


@numba.njit
def _add_vector(y, w, ts, fs, lanes):
    for m in range(ts.shape[0]):
        add_row(y, ts[m], w, fs[m], lanes)


@numba.njit
def _sums_scalar(q, rows, starts, lanes, out):
    for i in range(starts.shape[0] - 1):
        acc = lanes
        for m in range(starts[i], starts[i + 1]):
            qr = q[rows[m]]
            for j in range(len(lanes)):
                acc = tuple_setitem(acc, j, acc[j] + qr[j])
        for j in range(len(lanes)):
            out[i, j] = acc[j]


@numba.njit
def _sums_vector(q, rows, starts, lanes, out):
    for i in range(starts.shape[0] - 1):
        acc = sum_rows(q, rows, starts[i], starts[i + 1], lanes)
        for j in range(len(lanes)):
            out[i, j] = acc[j]


@numba.njit
def _sums_width(q, rows, starts, lanes):
    return len(sum_rows(q, rows, starts[0], starts[-1], lanes))


def _values(rng, shape, dtype):
    """Random values with the awkward ones mixed in: signed zeros, subnormals, huge, inf, NaN."""
    x = rng.standard_normal(shape).astype(dtype)
    tiny = np.finfo(dtype).smallest_subnormal
    special = np.array([0.0, -0.0, tiny, -3 * tiny, np.finfo(dtype).max, np.inf, -np.inf, np.nan], dtype)
    flat = x.reshape(-1)
    at = rng.choice(flat.size, size=min(flat.size, 3 * special.size), replace=False)
    flat[at] = np.resize(special, at.size)
    return x


def _same(a, b) -> bool:
    """Bit-equal, NaN where NaN (its payload aside)."""
    nan = np.isnan(a)
    return bool(np.array_equal(nan, np.isnan(b)) and np.array_equal(a[~nan].view(np.uint8), b[~nan].view(np.uint8)))


# ---------------------------------------------------------------------------- tests
@pytest.mark.parametrize("n", range(12))
def test_chunks_cover_each_lane_once_widest_first(n):
    parts = chunks(n)
    covered = [first + k for first, width in parts for k in range(width)]
    assert covered == list(range(n))
    widths = [w for _, w in parts]
    assert widths == sorted(widths, reverse=True) and all(w in (1, 2, 4) for w in widths)
    assert len(parts) == n // 4 + (n % 4) // 2 + n % 2           # as few vectors as the widths allow


@pytest.mark.parametrize("n", LANE_COUNTS)
@pytest.mark.parametrize("y_dtype,w_dtype", [(np.float64, np.float32), (np.float64, np.float64),
                                             (np.float32, np.float32), (np.float32, np.float64)])
def test_add_row_is_the_scalar_loop_bit_for_bit(n, y_dtype, w_dtype):
    index_dtype = _index_dtype(n)
    rng = np.random.default_rng(100 * n + 7)
    T, F, S = 37, 53, 2000
    y = _values(rng, (T, n), y_dtype)
    w = _values(rng, (F, n), w_dtype)
    ts = rng.integers(0, T, S).astype(index_dtype)
    fs = rng.integers(0, F, S).astype(index_dtype)
    lanes = (0.0,) * n
    y_scalar, y_vector = y.copy(), y.copy()
    _add_scalar(y_scalar, w, ts, fs, lanes)
    _add_vector(y_vector, w, ts, fs, lanes)
    assert _same(y_scalar, y_vector)
    if n:
        assert not np.array_equal(y_vector, y, equal_nan=True)       # it did add something


@pytest.mark.parametrize("n", LANE_COUNTS)
@pytest.mark.parametrize("q_dtype,acc_dtype", [(np.float64, np.float64), (np.float32, np.float64),
                                               (np.float32, np.float32)])
def test_sum_rows_is_the_scalar_loop_bit_for_bit(n, q_dtype, acc_dtype):
    index_dtype = _index_dtype(n)
    rng = np.random.default_rng(10 * n + 3)
    T, groups = 41, 60
    q = _values(rng, (T, n), q_dtype)
    sizes = rng.integers(0, 9, groups)                            # empty groups too
    starts = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    rows = rng.integers(0, T, int(starts[-1])).astype(index_dtype)
    start_values = tuple(acc_dtype(v) for v in rng.standard_normal(n))   # not only zeros
    out_scalar = np.full((groups, n), 7.0, acc_dtype)
    out_vector = np.full((groups, n), 7.0, acc_dtype)
    if n == 0:                                                    # nothing to sum, an empty tuple back
        assert _sums_width(q, rows, starts, ()) == 0
        return
    _sums_scalar(q, rows, starts, start_values, out_scalar)
    _sums_vector(q, rows, starts, start_values, out_vector)
    assert _same(out_scalar, out_vector)
    empty = sizes == 0                                            # an empty range gives the start values
    if empty.any():
        assert _same(out_vector[empty], np.broadcast_to(np.array(start_values, acc_dtype), (int(empty.sum()), n)))


def test_sum_rows_against_a_plain_python_sum():
    q = np.array([[1.0, 2.0, 3.0, 4.0, 5.0, 6.0], [0.5, 0.25, 1e16, -1e16, 3.0, 1.0], [2.0, 2.0, 1.0, 1.0, -5.0, 0.0]])
    rows = np.array([2, 0, 1, 1, 0], np.int64)
    starts = np.array([0, 2, 5], np.int64)
    out = np.empty((2, 6))
    _sums_vector(q, rows, starts, (0.0,) * 6, out)
    for i in range(2):
        for j in range(6):
            total = 0.0
            for m in range(starts[i], starts[i + 1]):
                total += float(q[rows[m], j])
            assert out[i, j] == total                             # the same order, the same rounding


def test_rows_must_be_contiguous_float_arrays():
    y = np.zeros((5, 6))
    w = np.zeros((7, 6), np.float32)
    idx = np.zeros(3, np.int64)
    with pytest.raises(TypingError, match="C-contiguous"):
        _add_vector(np.asfortranarray(y), w, idx, idx, (0.0,) * 6)
    with pytest.raises(TypingError, match="C-contiguous"):
        _add_vector(y, w[:, ::2], idx, idx, (0.0,) * 3)
    with pytest.raises(TypingError, match="C-contiguous"):
        _sums_vector(np.zeros((5, 6), np.int64), idx, np.zeros(2, np.int64), (0.0,) * 6, y)
    with pytest.raises(TypingError, match="float64 or q's dtype"):
        _sums_vector(y, idx, np.zeros(2, np.int64), (np.float32(0.0),) * 6, y.astype(np.float32))
