"""The swing kernels' row step (``cells_step`` of cerebtorch.network.kernels.adaptive_threshold) is
the scalar neuron step, cell by cell
and bit for bit, with and without reset, in float32 and float64, for drives from sub-normal to
far above threshold; and the trace step is the float64 filter of the spikes, stored in its dtype."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from cerebtorch.network.kernels.adaptive_threshold import Constants, cells_step, neuron_step, trace_step
from cerebtorch.network.kernels.runtime import Decay


@numba.njit
def _scalar_steps(xs, v, thr, spikes, c):
    for t in range(xs.shape[0]):
        for n in range(xs.shape[1]):
            vb, th, spiked, _ = neuron_step(v[n], thr[n], xs[t, n], c)
            v[n], thr[n] = vb, th
            spikes[t, n] = 1 if spiked else 0


@numba.njit
def _row_steps(xs, v, thr, spikes, fired, c, zero, one):
    for t in range(xs.shape[0]):
        cells_step(xs[t], v, thr, fired, c, zero, one)
        spikes[t] = fired[:xs.shape[1]]


def _drives(rng, T, N, dtype):
    """Drives around threshold, with cells that sit at sub-normal, zero and very large drive."""
    x = (rng.random((T, N)) * 3.0).astype(dtype)
    x[:, : N // 4] = np.finfo(dtype).tiny * rng.random((T, N // 4)).astype(dtype)   # below the normal range
    x[:, N // 4: N // 4 + 3] = 0.0
    x[:, -2:] = 1e6
    return x


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("reset", [False, True])
def test_row_step_is_the_scalar_neuron_step(dtype, reset):
    rng = np.random.default_rng(3 + int(reset))
    T, N = 60, 37                                     # not a multiple of any vector width
    xs = _drives(rng, T, N, dtype)
    c = Constants(d_m=dtype(0.7788008), one_minus_d_m=dtype(0.2211992), d_th=dtype(0.95122945), rest=dtype(1.0),
                  jump=dtype(0.5), reset=reset, v_reset=dtype(-0.25))
    v0 = (rng.random(N) * 0.5).astype(dtype)
    th0 = (1.0 + rng.random(N)).astype(dtype)
    v_a, th_a, s_a = v0.copy(), th0.copy(), np.zeros((T, N), np.uint8)
    v_b, th_b, s_b = v0.copy(), th0.copy(), np.zeros((T, N), np.uint8)
    _scalar_steps(xs, v_a, th_a, s_a, c)
    _row_steps(xs, v_b, th_b, s_b, np.zeros(N + 3, np.uint8), c, dtype(0.0), dtype(1.0))
    assert s_a.sum() > T                              # cells fired (and, with reset, were reset)
    np.testing.assert_array_equal(s_a, s_b)
    assert np.array_equal(v_a.view(np.uint8), v_b.view(np.uint8))
    assert np.array_equal(th_a.view(np.uint8), th_b.view(np.uint8))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_trace_step_is_the_float64_filter_of_the_spikes(dtype):
    rng = np.random.default_rng(11)
    T, N = 40, 13
    fired = (rng.random((T, N)) < 0.3).astype(np.uint8)
    decay = 0.9512294245007140
    acc, out = np.zeros(N), np.empty((T, N), dtype)
    for t in range(T):
        trace_step(fired[t], acc, out[t], Decay(decay, 1.0 - decay))
    expected = np.zeros(N)
    for t in range(T):                                # the filter written out in Python floats
        expected = np.array([decay * float(a) + (1.0 - decay) * float(s) for a, s in zip(expected, fired[t])])
        np.testing.assert_array_equal(out[t], expected.astype(dtype))
    np.testing.assert_array_equal(acc, expected)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_a_membrane_exactly_at_threshold_fires_in_both(dtype):
    # d_m = 1/2 from rest: v = 2 * 1/2 = 1.0 = the threshold, exactly (v >= threshold fires)
    xs = np.array([[2.0, 1.9999, 0.0]], dtype)
    c = Constants(dtype(0.5), dtype(0.5), dtype(0.5), dtype(1.0), dtype(1.0), False, dtype(0.0))
    s_a, s_b = np.zeros((1, 3), np.uint8), np.zeros((1, 3), np.uint8)
    _scalar_steps(xs, np.zeros(3, dtype), np.ones(3, dtype), s_a, c)
    _row_steps(xs, np.zeros(3, dtype), np.ones(3, dtype), s_b, np.zeros(8, np.uint8), c, dtype(0.0), dtype(1.0))
    np.testing.assert_array_equal(s_a, [[1, 0, 0]])
    np.testing.assert_array_equal(s_b, s_a)
