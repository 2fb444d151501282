"""One-off (noisy) swings on the compiled backend: the product drive made inside the neuron kernel,
the swing's sums and traces from its spike lists."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import torch

from cerebtorch.network.backend import Backend
from cerebtorch.network.mossy_fibres import MossyFibreEncoder
from cerebtorch.network.pf_traces import spike_events
from cerebtorch.network.adaptive_threshold import drive_floor
from cerebtorch.network.pf_traces import exponential_filter, trace_sums_from_events
from cerebtorch.task.throwing import NoiseParams, ThrowingConfig, ThrowingTask

pytestmark = pytest.mark.usefixtures("one_thread")


def noisy_mossy(n: int, sd: float = 0.03, seed: int = 0) -> torch.Tensor:
    task = ThrowingTask(ThrowingConfig(noise=NoiseParams(sensory_sd=sd)), n_learners=n, seed=seed)
    return task.swing_batch(task._draws()[1]).mossy


@pytest.mark.parametrize("population", ["granule", "stellate"])
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_product_drive_is_the_field_drive_to_rounding(population, dtype):
    """g e^{h0} e^{h1} (each factor floored at e^{c/2}, c = ln of the smallest normal number)
    against the encoder's g e^{h0 + h1}: to rounding where that is at least g e^{c/2} (no factor
    floored there), within g e^{c/2} elsewhere, and never below g e^{c} to rounding (never
    sub-normal for g > 1)."""
    enc = MossyFibreEncoder(ThrowingConfig().encoding, 0.001)
    mossy = noisy_mossy(2, seed=3).to(dtype)
    ref = enc.drive_by_pair(mossy, population)
    factors = enc.product_factors(mossy, population)
    mine = enc.product_drive(factors)
    eps, tiny = torch.finfo(dtype).eps, torch.finfo(dtype).tiny
    g = factors.gain
    large = ref >= g * math.sqrt(tiny)
    assert bool(large.any()) and (dtype == torch.float64 or bool((~large).any()))  # the cases are there
    # the reference rounds the exponent h0 + h1 first, which exp turns into a relative error of up
    # to |h0 + h1| eps / 2; the product has no such step
    exponent = torch.log(ref[large].double() / g).abs()
    assert bool(((mine[large] - ref[large]).abs() <= (4 + exponent) * eps * ref[large]).all())
    assert bool(((mine[~large] - ref[~large]).abs() <= g * math.sqrt(tiny) * (1 + 4 * eps)).all())
    assert bool((mine >= g * tiny * (1 - 64 * eps)).all())                 # e^{c/2} squared, rounded


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_fused_product_kernel_equals_the_materialised_drive_through_the_swing_kernel(dtype):
    """The drive made step by step inside the kernel is the materialised product, raised to the
    kernel's drive floor: the same spike lists as the model's fused swing kernel on
    :meth:`product_drive`, which has no floor (so the floor changes no spike)."""
    enc = MossyFibreEncoder(ThrowingConfig().encoding, 0.001)
    mossy = noisy_mossy(3, seed=5).to(dtype)
    for name, neuron in enc._populations():
        factors = enc.product_factors(mossy, name)
        events = neuron.model.compiled_product_swing_spikes(factors, neuron, 0.001)
        _, ref_events = neuron.model.compiled_swing_traces(enc.product_drive(factors), neuron, 0.001,
                                                           enc.params.trace_tau_s)
        assert sum(int(e.ptr[-1]) for e in events) > 100
        for mine, ref in zip(events, ref_events):
            assert np.array_equal(mine.ptr, ref.ptr) and np.array_equal(mine.index, ref.index)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_drive_floor_keeps_the_neuron_step_out_of_the_sub_normal_range(dtype):
    """From the product kernel's drive floor up, the step's x (1 - d_m) is normal, and so is
    v d_m once a cell has stepped from rest (v >= floor (1 - d_m)); a quarter of it would not do.
    A decay so extreme that the floor would not be tiny gets no floor (0)."""
    finfo = torch.finfo(dtype)
    np_dtype = {torch.float32: np.float32, torch.float64: np.float64}[dtype]
    for tau_ratio in (0.1, 0.25, 1.0, 4.0):              # dt / tau_m
        d = math.exp(-tau_ratio)
        floor = drive_floor(d, 1.0 - d, 1.0, dtype)
        x, dm, om = np_dtype(floor), np_dtype(d), np_dtype(1.0 - d)
        assert x * om >= finfo.tiny and (x * om) * dm >= finfo.tiny
        assert np_dtype(floor / 4) * om < finfo.tiny or np_dtype(floor / 4) * om * dm < finfo.tiny
        assert 0 < floor < finfo.eps * 1e-20                # far below a membrane's rounding at threshold
    assert drive_floor(1e-300, 1.0 - 1e-300, 1.0, dtype) == 0.0
    with warnings.catch_warnings():                     # the kernel's constants are NumPy scalars of
        warnings.simplefilter("error")                  # the dtype: their product must not underflow
        assert drive_floor(np_dtype(1e-30), np_dtype(1.0), 1.0, dtype) == 0.0
        assert drive_floor(np_dtype(0.0), np_dtype(1.0), 1.0, dtype) == 0.0


def test_axis_exponents_kernel_is_the_torch_expression():
    """Each grid's factors are exp of drive_by_pair's -d^2/2 per axis floored at c/2, bit for bit
    (computed by the compiled kernel, once per distinct axis)."""
    enc = MossyFibreEncoder(ThrowingConfig().encoding, 0.001)
    mossy = noisy_mossy(2, seed=1).float()
    rows = mossy.reshape(-1, mossy.shape[-1])
    half_floor = 0.5 * math.log(torch.finfo(torch.float32).tiny)
    for population, distinct in (("granule", 170), ("stellate", 56)):
        first, n_cells, _ = enc._population(population)
        _, halves = enc._exponents(rows, first, n_cells)
        factors = enc.product_factors(mossy, population)
        assert factors.row.shape[-1] == distinct
        row, column = (f.reshape(rows.shape[0], -1) for f in (factors.row, factors.column))
        for (o0, o1, n0, n1, _), (h0, h1) in zip(factors.layout, halves):
            assert torch.equal(row[:, o0:o0 + n0], h0.clamp(min=half_floor).exp())
            assert torch.equal(column[:, o1:o1 + n1], h1.clamp(min=half_floor).exp())


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_trace_sums_from_spike_lists_are_the_sums_of_the_filtered_spikes(dtype):
    """Closed forms per spike against the (T, T) kernel filter of the spike array, then summed."""
    gen = torch.Generator().manual_seed(0)
    T, n, K, dt, tau = 300, 50, 3, 0.001, 0.005
    spikes = (torch.rand(T, n, generator=gen) < 0.05).to(dtype)
    weights = torch.rand(T, K, generator=gen, dtype=dtype)
    traces = exponential_filter(spikes[None].double(), tau, dt)[0]                  # (T, n) float64
    total, weighted, per_step = (x[0] for x in trace_sums_from_events([spike_events(spikes)], n, weights[None], tau, dt))
    torch.testing.assert_close(total, dt * traces.sum(0), rtol=1e-12, atol=1e-15)
    torch.testing.assert_close(weighted, dt * traces.T @ weights.double(), rtol=1e-12, atol=1e-15)
    torch.testing.assert_close(per_step, traces.sum(1), rtol=1e-12, atol=1e-15)


def test_trace_sums_in_float32_are_the_float64_sums_rounded():
    """Sums asked for in float32 are the float64 sums rounded to nearest, bit for bit (the kernel
    scales and stores each swing's float64 sums in the output's dtype), swing by swing."""
    gen = torch.Generator().manual_seed(1)
    T, n, K, S = 200, 40, 3, 5
    events = [spike_events((torch.rand(T, n, generator=gen) < 0.04).double()) for _ in range(S)]
    weights = torch.rand(S, T, K, generator=gen)
    exact = trace_sums_from_events(events, n, weights, 0.005, 0.001)
    rounded = trace_sums_from_events(events, n, weights, 0.005, 0.001, torch.float32)
    assert all(x.dtype == torch.float64 for x in exact) and all(x.dtype == torch.float32 for x in rounded)
    for a, b in zip(exact, rounded):
        assert float(a.abs().sum()) > 0 and torch.equal(a.to(torch.float32), b)
    for q in range(S):                                   # each swing as if alone
        alone = trace_sums_from_events(events[q:q + 1], n, weights[q:q + 1], 0.005, 0.001)
        assert all(torch.equal(a[q], b[0]) for a, b in zip(exact, alone))


@pytest.mark.parametrize("dtype,rtol", [("float32", 1e-6), ("float64", 1e-12)])
def test_one_off_swing_traces_are_its_filtered_spikes(dtype, rtol):
    """A noisy swing keeps only its spike lists: its traces, rebuilt in full or at a few steps, are
    the (T, T) kernel filter of its spike array, and the rows are the full traces' rows bit for bit."""
    task = ThrowingTask(ThrowingConfig(dtype=dtype, noise=NoiseParams(sensory_sd=0.02)), n_learners=2, seed=3)
    tau, dt = task.config.encoding.trace_tau_s, task.config.dt_s
    for swing, _ in task.learner.groups(task.swing_batch(task._draws()[1])):
        assert not swing.holds_traces
        rows = torch.tensor([0, 7, 250, 251, 499])
        partial = swing.trace_rows(rows)
        for k, (full, n) in enumerate(((swing.granule, 3680), (swing.stellate, 600))):
            spikes = torch.zeros(500, n, dtype=torch.float64)
            ev = swing.events[k]
            spikes[np.repeat(np.arange(500), np.diff(ev.ptr)), ev.index] = 1.0
            ref = exponential_filter(spikes[None], tau, dt)[0]
            assert full.dtype == getattr(torch, dtype) and ref.sum() > 10
            torch.testing.assert_close(full.double(), ref, rtol=rtol, atol=rtol * 1e-3)
            assert torch.equal(partial[k], full[rows])


def test_noisy_float32_trials_keep_nearly_every_spike_of_the_exact_drive():
    """Product drive vs the encoder's drive on the same noisy swings, float32: the spike lists of
    each population agree except for a handful of rounding-edge spikes."""
    enc = MossyFibreEncoder(ThrowingConfig().encoding, 0.001)
    mossy = noisy_mossy(4, seed=6).float()
    one_off = enc.one_off_spikes(mossy)
    exact = enc.population_traces(mossy, Backend.COMPILED)
    for k in range(2):
        for mine, ref in zip(one_off[k], exact.events[k]):
            a = set(zip(np.repeat(np.arange(len(mine.ptr) - 1), np.diff(mine.ptr)), mine.index))
            b = set(zip(np.repeat(np.arange(len(ref.ptr) - 1), np.diff(ref.ptr)), ref.index))
            assert len(b) > 100 and len(a ^ b) <= 0.01 * len(b)
