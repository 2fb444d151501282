"""The reference network's input generator against closed forms, and its fast path against its
eager path (same seeds: same spikes, same weights), serial against parallel, bad input refused."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
import torch
from scipy import stats

from cerebtorch.bench import reference as ref
from cerebtorch.validation import ConfigError

pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.mark.parametrize("p_spike", [0.02, 0.3, 1e-4])
def test_gap_table_masses_are_the_geometric_law(p_spike):
    cells, cum = ref.gap_table(p_spike)
    K = ref.GAP_OUTCOMES - 1
    bounds = [int(c) for c in cum[:-1]] + [1 << 64]            # the last bound is 2^64 (stored 2^64 - 1)
    p, q = Fraction(p_spike), 1 - Fraction(p_spike)
    for r in range(K + 1):                                     # P(r silent steps, then a spike) = p q^r
        exact = q**K if r == K else p * q**r
        assert abs(Fraction(bounds[r + 1] - bounds[r], 1 << 64) - exact) <= Fraction(1, 1 << 56), r
    shift = 64 - ref.GAP_CELLS_LOG2
    for c in range(0, 1 << ref.GAP_CELLS_LOG2, 97):             # a cell's entry is the outcome of its lowest u
        u, r = c << shift, int(cells[c])
        assert bounds[r] <= u < bounds[r + 1]


def _many_learners(params, n):
    return [ref.input_spikes(params, s) for s in ref.trial_seeds(n, torch.Generator().manual_seed(5))]


def test_input_counts_per_fibre_have_the_binomial_mean_and_variance():
    params = ref.ReferenceParams()
    draws = _many_learners(params, 12)
    counts = np.concatenate([np.bincount(f, minlength=params.n_inputs) for f, _ in draws]).astype(float)
    n, T, p = counts.size, params.n_steps, params.p_spike
    mean, var = T * p, T * p * (1 - p)                          # Binomial(T, p) per fibre and trial
    assert abs(counts.mean() - mean) < 5 * math.sqrt(var / n)
    # the sample variance's standard error, from the binomial's fourth central moment
    mu4 = T * p * (1 - p) * (1 + 3 * (T - 2) * p * (1 - p))
    assert abs(counts.var(ddof=1) - var) < 5 * math.sqrt((mu4 - var**2) / n)
    for f, t in draws:                                          # fibre-major, steps increasing within a fibre
        assert np.all(np.diff(f) >= 0) and f.min() >= 0 and f.max() < params.n_inputs
        same = np.diff(f) == 0
        assert np.all(np.diff(t)[same] > 0) and t.min() >= 0 and t.max() < T


def test_inter_spike_gaps_are_geometric():
    """Gaps between consecutive spikes on a learner's (fibre, step) grid, laid out fibre after
    fibre: P(G = g) = p q^(g - 1), g >= 1. (Gaps within one fibre's trial would be biased towards
    short ones by the trial's end.) A uniform jitter makes them continuous, G - U with a known
    CDF, so the KS test is exact."""
    params = ref.ReferenceParams()
    p = params.p_spike
    gaps = np.concatenate([np.diff(f.astype(np.int64) * params.n_steps + t) for f, t in _many_learners(params, 8)])
    jittered = gaps - np.random.default_rng(0).random(gaps.size)          # in (g - 1, g]

    def cdf(x):
        g = np.floor(x)                                                 # P(G <= g) = 1 - q^g
        return 1.0 - (1 - p) ** g + (x - g) * p * (1 - p) ** g
    assert stats.kstest(jittered, cdf).pvalue > 1e-4
    # and nearly exponential with the input rate: the mean gap is 1 / p steps
    assert abs(gaps.mean() * p - 1.0) < 5 * math.sqrt(1 - p) / math.sqrt(gaps.size)
    # consecutive gaps are uncorrelated
    a, b = gaps[:-1] - gaps.mean(), gaps[1:] - gaps.mean()
    assert abs((a * b).mean() / gaps.var()) < 5 / math.sqrt(gaps.size)


def test_learners_get_independent_inputs():
    params = ref.ReferenceParams(n_inputs=1000)
    (f1, t1), (f2, t2) = _many_learners(params, 2)
    grid = np.zeros((2, params.n_inputs * params.n_steps))
    grid[0, f1 * params.n_steps + t1] = 1
    grid[1, f2 * params.n_steps + t2] = 1
    assert abs(np.corrcoef(grid)[0, 1]) < 5 / math.sqrt(grid.shape[1])


@pytest.mark.parametrize("params, n_learners, n_trials", [
    (ref.ReferenceParams(n_inputs=600, n_steps=200, drive_gain=1.5 / (600 * 0.02 * 0.5)), 3, 3),
    (ref.ReferenceParams(n_cells=3, n_steps=300), 2, 2),
    (ref.ReferenceParams(n_cells=6, n_steps=300), 2, 2),
], ids=["small", "full-size-3-cells", "full-size-6-cells"])
def test_fast_path_gives_the_eager_spikes_and_weights(params, n_learners, n_trials):
    w_fast = ref.initial_weights(params, n_learners, seed=8)
    w_eager = w_fast.clone()
    g = torch.Generator().manual_seed(3)
    fired = 0.0
    for _ in range(n_trials):
        seeds = ref.trial_seeds(n_learners, g)
        fast = ref.run_fast(params, w_fast, seeds)
        eager = ref.run_eager(params, w_eager, ref.dense_inputs(params, ref.poisson_events(params, seeds)))
        assert torch.equal(fast, eager)
        torch.testing.assert_close(w_fast, w_eager, rtol=0, atol=1e-6)
        fired += float(fast.sum())
    assert fired > 0                              # the cells do fire: the comparison is not vacuous
    assert not torch.equal(w_fast, ref.initial_weights(params, n_learners, seed=8))   # and learning happened


def test_parallel_kernel_equals_serial_kernel():
    params = ref.ReferenceParams(n_steps=200)
    seeds = ref.trial_seeds(6, torch.Generator().manual_seed(1))
    out = {}
    for threads in (1, 2):
        torch.set_num_threads(threads)               # run_fast runs numba on torch's thread budget
        w = ref.initial_weights(params, 6, seed=2)
        out[threads] = (ref.run_fast(params, w, seeds), w)
    torch.set_num_threads(1)
    assert torch.equal(out[1][0], out[2][0]) and torch.equal(out[1][1], out[2][1])


def test_the_parallel_kernel_compiles_to_a_parallel_loop():
    """numba runs a prange with a second exit (a raise inside it) serially, saying so only in a
    NumbaPerformanceWarning; the reference kernel's did, so its 'parallel' version was serial."""
    import warnings

    import numba

    params = ref.ReferenceParams(n_inputs=50, n_steps=40, drive_gain=1.0)
    w = ref.initial_weights(params, 3)
    args = ref.kernel_args(params, w, ref.trial_seeds(3, torch.Generator().manual_seed(0)),
                           torch.empty(3, params.n_steps, params.n_cells))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        numba.njit(parallel=True)(ref._fast_kernel_py)(*args, np.empty(3, np.int64))
    serial = [str(c.message) for c in caught if "will not be executed in parallel" in str(c.message)]
    assert serial == []


def test_run_fast_refuses_a_spike_buffer_it_overflows(monkeypatch):
    params = ref.ReferenceParams(n_inputs=50, n_steps=40, drive_gain=1.0)
    monkeypatch.setattr(ref, "_capacity", lambda p: 3)           # far fewer than ~40 spikes
    with pytest.raises(RuntimeError, match=r"spike buffer \(3 spikes\) was too small for learner\(s\) \[0, 1\]"):
        ref.run_fast(params, ref.initial_weights(params, 2), ref.trial_seeds(2, torch.Generator().manual_seed(0)))


@pytest.mark.parametrize("field, value", [("n_inputs", 0), ("n_cells", 65), ("rate_hz", 600.0),
                                          ("rate_hz", -1.0), ("dt_s", 0.0), ("learning_rate", 2.0),
                                          ("trace_tau_s", math.nan), ("n_steps", 1.5),
                                          ("n_inputs", 1_000_000)])
def test_reference_params_reject_bad_values(field, value):
    with pytest.raises(ConfigError, match=f"reference.{field}"):
        ref.ReferenceParams(**{field: value})


def test_run_fast_rejects_mismatched_weights_and_seeds():
    params = ref.ReferenceParams(n_inputs=50, drive_gain=0.1)
    seeds = ref.trial_seeds(2, torch.Generator().manual_seed(0))
    with pytest.raises(ValueError, match="w must be"):
        ref.run_fast(params, torch.zeros(2, 50, 5), seeds)
    with pytest.raises(ValueError, match="one seed per learner"):
        ref.run_fast(params, torch.zeros(3, 50, 6), seeds)
