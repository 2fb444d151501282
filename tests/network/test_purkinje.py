"""The Purkinje layer (drive, spikes, its compiled column blocks) and the release (ascending-branch
command, release distribution and sampling)."""

import math

import numpy as np
import pytest
import torch
from scipy import stats

from cerebtorch.network.adaptive_threshold import adaptive_threshold_run
from cerebtorch.network.purkinje import PurkinjeParams, StateCell, purkinje_drive
from cerebtorch.network.release import release_ab, release_distribution, sample_release_step
from cerebtorch.physics.swings import SWING_START_S, swing_times

DT = 1e-3
T = 500
N_DRAWS = 20000


def _draw_release_times(probs: torch.Tensor, seed: int) -> np.ndarray:
    """Release times (s) for N_DRAWS draws from one learner's (T,) distribution: the step from
    sample_release_step, then a uniform position within the step (as the task does), both from
    one seeded generator."""
    g = torch.Generator().manual_seed(seed)
    u = torch.rand(N_DRAWS, 2, generator=g, dtype=torch.float64)
    steps = sample_release_step(probs.expand(N_DRAWS, -1), u[:, 0])
    t = swing_times(DT)
    return (t[steps] + u[:, 1] * DT).numpy(), steps


def test_untrained_release_pc_is_silent_so_release_is_uniform():
    """Zero weights: the release PC's drive is its sub-threshold bias, it never fires, and the
    release times drawn from its distribution pass a KS test against U(-0.25 s, +0.25 s)."""
    params = PurkinjeParams()
    g = torch.Generator().manual_seed(0)
    gran = torch.rand(1, T, 50, generator=g)
    stel = torch.rand(1, T, 10, generator=g)
    drive = purkinje_drive(gran, stel, torch.zeros(1, 50, 6), torch.zeros(1, 10, 6), params)
    spikes, _ = adaptive_threshold_run(drive, params.neuron, DT)
    assert spikes[0, :, 0].sum() == 0
    probs = release_distribution(spikes[..., 0].double(), params.release_floor)
    torch.testing.assert_close(probs, torch.full((1, T), 1.0 / T, dtype=torch.float64), rtol=0, atol=0)
    times, steps = _draw_release_times(probs, seed=1)
    assert times.min() >= SWING_START_S and times.max() < -SWING_START_S
    result = stats.kstest(times, stats.uniform(loc=SWING_START_S, scale=T * DT).cdf)
    assert result.pvalue > 0.01
    # and every step is reachable: a chi-square over 50 blocks of 10 steps
    counts = np.bincount(steps.numpy() // 10, minlength=50)
    assert stats.chisquare(counts).pvalue > 0.01


def test_release_distribution_with_spikes():
    """p = (1 - floor) / n_spikes + floor / T on spike bins, floor / T elsewhere; the draws put
    (1 - floor) + floor n_spikes / T of their mass on spike bins (binomial, 5 sigma), and the KS
    test rejects uniformity (it has the power to see a learned distribution)."""
    floor = 0.1
    spikes = torch.zeros(1, T, dtype=torch.float64)
    spike_bins = torch.tensor([240, 243, 246, 249, 252, 300])
    spikes[0, spike_bins] = 1.0
    probs = release_distribution(spikes, floor)
    n = len(spike_bins)
    expected = torch.full((1, T), floor / T, dtype=torch.float64)
    expected[0, spike_bins] += (1 - floor) / n
    torch.testing.assert_close(probs, expected, rtol=1e-14, atol=0)
    assert probs.sum().item() == pytest.approx(1.0, abs=1e-14)

    times, steps = _draw_release_times(probs, seed=2)
    mass = (1 - floor) + floor * n / T
    on_spikes = np.isin(steps.numpy(), spike_bins.numpy()).mean()
    assert abs(on_spikes - mass) < 5 * math.sqrt(mass * (1 - mass) / N_DRAWS)
    per_bin = np.bincount(steps.numpy(), minlength=T)[spike_bins.numpy()] / N_DRAWS
    assert np.allclose(per_bin, (1 - floor) / n + floor / T, atol=5 * math.sqrt(0.15 / N_DRAWS))
    assert stats.kstest(times, stats.uniform(loc=SWING_START_S, scale=T * DT).cdf).pvalue < 1e-6


def test_release_distribution_floor_zero_and_graded_input():
    """With floor 0 only spike bins can be drawn; a graded (non-binary) input is normalised too."""
    spikes = torch.zeros(2, T, dtype=torch.float64)
    spikes[:, 100] = 1.0
    spikes[:, 400] = 1.0
    probs = release_distribution(spikes, 0.0)
    g = torch.Generator().manual_seed(3)
    steps = sample_release_step(probs, torch.rand(2, generator=g, dtype=torch.float64))
    assert set(steps.tolist()) <= {100, 400}
    edge = sample_release_step(probs[:1].expand(3, -1),
                               torch.tensor([0.0, 0.5 - 1e-12, 1 - 1e-12], dtype=torch.float64))
    assert edge.tolist() == [100, 100, 400]
    graded = torch.zeros(1, T, dtype=torch.float64)
    graded[0, 50:60] = 0.01                       # e.g. a firing probability, sums to 0.1
    p = release_distribution(graded, 0.2)
    assert p.sum().item() == pytest.approx(1.0, abs=1e-14)
    assert p[0, 55].item() == pytest.approx(0.8 / 10 + 0.2 / T, rel=1e-12)


def test_batch_release_sampling_equals_single():
    g = torch.Generator().manual_seed(4)
    spikes = (torch.rand(6, T, generator=g, dtype=torch.float64) > 0.97).double()
    spikes[2] = 0.0
    u = torch.rand(6, generator=g, dtype=torch.float64)
    probs = release_distribution(spikes, 0.05)
    steps = sample_release_step(probs, u)
    for b in range(6):
        assert sample_release_step(release_distribution(spikes[b:b + 1], 0.05), u[b:b + 1]).item() == steps[b].item()


@pytest.mark.parametrize("normalise", [True, False])
def test_drive_with_zero_weights_is_the_bias(normalise):
    params = PurkinjeParams(normalise=normalise)
    g = torch.Generator().manual_seed(5)
    gran, stel = torch.rand(3, 40, 30, generator=g), torch.rand(3, 40, 8, generator=g)
    drive = purkinje_drive(gran, stel, torch.zeros(3, 30, 6), torch.zeros(3, 8, 6), params)
    bias = torch.tensor([params.release_bias] + [params.state_bias] * 5, dtype=torch.float32)
    assert torch.equal(drive, bias.expand(3, 40, 6))


def test_normalised_drive_is_weighted_average_of_active_weights():
    """gE = 1, gI = 0, b = 0: the drive is sum(w x) / (eps + sum x), i.e. the x-weighted average
    of the active fibres' weights up to the relative shunt eps / sum(x) (eps = 1e-3); inhibition
    alone gives minus the average of the inhibitory weights; unnormalised, the plain sum."""
    n_state = 2
    cells = tuple(StateCell("theta") for _ in range(n_state))
    exc_only = PurkinjeParams(state_cells=cells, release_excitatory_gain=1.0, release_inhibitory_gain=0.0,
                              release_bias=0.0, state_excitatory_gain=1.0, state_inhibitory_gain=0.0,
                              state_bias=0.0)
    g = torch.Generator().manual_seed(6)
    n_gc, n_sc = 200, 30
    w = torch.rand(2, n_gc, 3, generator=g, dtype=torch.float64)
    v = torch.rand(2, n_sc, 3, generator=g, dtype=torch.float64)
    gran = torch.rand(2, 5, n_gc, generator=g, dtype=torch.float64)
    gran = gran * (torch.rand(2, 5, n_gc, generator=g, dtype=torch.float64) > 0.9)   # ~20 active
    stel = torch.rand(2, 5, n_sc, generator=g, dtype=torch.float64)
    drive = purkinje_drive(gran, stel, w, v, exc_only)
    for b in range(2):
        for t in range(5):
            x = gran[b, t].numpy()
            active = x > 0
            for j in range(3):
                avg = np.average(w[b, active, j].numpy(), weights=x[active])
                shunt = 1e-3 / x.sum()
                got = drive[b, t, j].item()
                assert avg * (1 - shunt) - 1e-12 <= got <= avg
                assert got == pytest.approx(avg, rel=1e-3)
    inh_only = PurkinjeParams(state_cells=cells, release_excitatory_gain=0.0, release_inhibitory_gain=1.0,
                              release_bias=0.0, state_excitatory_gain=0.0, state_inhibitory_gain=1.0,
                              state_bias=0.0)
    drive = purkinje_drive(gran, stel, w, v, inh_only)
    y = stel[0, 0].numpy()
    assert drive[0, 0, 1].item() == pytest.approx(-np.average(v[0, :, 1].numpy(), weights=y), rel=1e-3)
    plain = PurkinjeParams(state_cells=cells, normalise=False)
    drive = purkinje_drive(gran, stel, w, v, plain)
    gE, gI, bias = plain.gains()
    ref = (gE.double().numpy() * np.einsum("tn,np->tp", gran[1].numpy(), w[1].numpy())
           - gI.double().numpy() * np.einsum("tn,np->tp", stel[1].numpy(), v[1].numpy()) + bias.double().numpy())
    np.testing.assert_allclose(drive[1].numpy(), ref, rtol=1e-12)


@pytest.mark.parametrize("sigma", [0.002, 0.005])
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_release_ab_peaks_at_one_at_release_with_configured_sigma(sigma, dtype):
    params = PurkinjeParams(release_ab_sigma_s=sigma)
    a0 = params.ab_spontaneous
    t = swing_times(DT, dtype=dtype)
    release = t[[100, 250, 333]].clone()
    ab = release_ab(t, release, params)
    assert ab.shape == (3, T) and ab.dtype == dtype
    tol = 1e-5 if dtype == torch.float32 else 1e-13  # float32 times: ~1e-8 s rounding in t - t_r
    for b, k in enumerate([100, 250, 333]):
        assert ab[b].argmax().item() == k
        assert ab[b, k].item() == pytest.approx(1.0, abs=tol)
        for steps in (1, 2, 5):
            dz = (t[k + steps] - t[k]).item() / sigma
            expected = a0 + (1 - a0) * math.exp(-0.5 * dz * dz)
            assert ab[b, k + steps].item() == pytest.approx(expected, abs=tol)
            assert ab[b, k - steps].item() == pytest.approx(expected, abs=tol)
        far = (t - t[k]).abs() > 10 * sigma
        torch.testing.assert_close(ab[b, far], torch.full_like(ab[b, far], a0), rtol=0, atol=tol)
    assert (ab >= a0).all() and (ab <= 1).all()
    # sigma is the standard deviation: the excess over a0, as a density in time, has that spread
    fine = torch.linspace(-0.05, 0.05, 20001, dtype=torch.float64)
    excess = release_ab(fine, torch.zeros(1, dtype=torch.float64), params)[0] - a0
    spread = torch.sqrt((excess * fine**2).sum() / excess.sum()).item()
    assert spread == pytest.approx(sigma, rel=1e-6)


def test_purkinje_params_validation():
    assert PurkinjeParams().n_purkinje == 6
    for field, bad in [("release_ab_sigma_s", 0.0), ("release_floor", 1.5), ("ab_spontaneous", 1.0),
                       ("release_excitatory_gain", -1.0), ("state_bias", float("nan"))]:
        with pytest.raises(ValueError, match=field):
            PurkinjeParams(**{field: bad})
    with pytest.raises(ValueError, match="lead_s"):
        StateCell("torque", -0.01)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_column_block_kernels_equal_slicing_and_cat(dtype):
    """The compiled split of the PC drive into its two populations and the join of their outputs
    are torch's slicing and torch.cat, bit for bit (odd sizes, both dtypes, NaN and inf kept)."""
    from cerebtorch.network.purkinje import join_columns, split_columns
    x = torch.randn(7, 13, 6, dtype=dtype)
    x[3, 4, 0], x[2, 5, 4] = float("nan"), float("inf")
    left, right = split_columns(x, 1)
    assert left.is_contiguous() and right.is_contiguous()
    assert torch.equal(left.view(torch.int8), x[..., :1].contiguous().view(torch.int8))
    assert torch.equal(right.view(torch.int8), x[..., 1:].contiguous().view(torch.int8))
    joined = join_columns(left, right)
    assert joined.dtype == dtype and torch.equal(joined.view(torch.int8), torch.cat([left, right], -1).view(torch.int8))
    a, b = split_columns(x, 4)
    assert a.shape == (7, 13, 4) and torch.equal(join_columns(a, b).view(torch.int8), x.view(torch.int8))
    strided = torch.randn(13, 7, 6, dtype=dtype).transpose(0, 1)          # not contiguous
    assert torch.equal(split_columns(strided, 2)[1], strided[..., 2:].contiguous())


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("threads", [1, 2])
def test_settled_blocks_kernel_equals_each_population_run_on_its_own(dtype, threads):
    """The one-call run of a drive's column blocks (each its own params, each from the settled
    state) equals running each block by itself through the model's compiled run and its torch
    reference loop: spikes and margins bit for bit, with reset on and off, a one-cell block, an
    empty block, NaN and inf in the drive, serial (B = 1) and parallel batches."""
    from cerebtorch.network.adaptive_threshold import AdaptiveThresholdParams
    from cerebtorch.network.backend import Backend
    from cerebtorch.network.threads import kernel_threads, set_kernel_threads
    settled_blocks = AdaptiveThresholdParams.model.compiled_settled_blocks
    p1 = AdaptiveThresholdParams(tau_membrane_s=0.012, tau_threshold_s=0.02, threshold_rest=0.3,
                                 threshold_jump=0.5, reset=False)
    p2 = AdaptiveThresholdParams(tau_membrane_s=0.004, tau_threshold_s=0.05, threshold_rest=0.5,
                                 threshold_jump=2.0, reset=True, v_reset=-0.2)
    p3 = AdaptiveThresholdParams()
    g = torch.Generator().manual_seed(2)
    layouts = ([(p1, 0, 1), (p2, 1, 6)], [(p2, 0, 3), (p1, 3, 3), (p3, 3, 7)], [(p3, 0, 4)])
    saved = kernel_threads()
    set_kernel_threads(threads)
    try:
        for blocks in layouts:
            for B in (1, 9):
                n = blocks[-1][2]
                drive = (torch.rand(B, 120, n, generator=g, dtype=torch.float64) * 2.0 - 0.3).to(dtype)
                drive[-1, 7, 0], drive[0, 50, n - 1] = float("nan"), float("inf")
                spikes, margin = settled_blocks(drive, blocks, DT)
                assert spikes.shape == margin.shape == drive.shape and spikes.dtype == margin.dtype == dtype
                for params, k0, k1 in blocks:
                    part = drive[..., k0:k1].contiguous()
                    for backend in (Backend.COMPILED, Backend.REFERENCE):
                        start = params.model.settled_state(params, part[:, 0])
                        ref_spikes, _, ref_margin = params.model.run(part, params, DT, start, backend, True)
                        assert torch.equal(spikes[..., k0:k1], ref_spikes), (blocks, B, backend)
                        bits = torch.int64 if dtype == torch.float64 else torch.int32      # NaN compares too
                        assert torch.equal(margin[..., k0:k1].contiguous().view(bits), ref_margin.view(bits)), \
                            (blocks, B, backend)
        assert spikes.sum() > 0
        with pytest.raises(ValueError, match="end to end"):
            settled_blocks(drive, [(p1, 0, 1), (p2, 2, 4)], DT)               # a gap
        with pytest.raises(ValueError, match="end to end"):
            settled_blocks(drive, [(p1, 0, 3)], DT)                           # short of the 4 columns
    finally:
        set_kernel_threads(saved)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_paper_pc_layer_runs_in_one_block_call_and_equals_the_reference(dtype, monkeypatch):
    """On the compiled backend the paper's PC layer (release PC and state PCs, one neuron model)
    takes the one-call block kernel, and gives the torch reference's spikes and margins bit for bit."""
    from cerebtorch.network.backend import Backend, kernels
    from cerebtorch.network.purkinje import purkinje_spikes
    calls = []
    real = kernels().adaptive_threshold.settled_blocks
    monkeypatch.setattr(kernels().adaptive_threshold, "settled_blocks", lambda *a: calls.append(1) or real(*a))
    p = PurkinjeParams()
    g = torch.Generator().manual_seed(8)
    drive = (torch.rand(3, T, p.n_purkinje, generator=g, dtype=torch.float64) * 2.5).to(dtype)
    spikes, margin = purkinje_spikes(drive, p, DT, Backend.COMPILED)
    assert calls == [1]
    ref_spikes, ref_margin = purkinje_spikes(drive, p, DT, Backend.REFERENCE)
    assert spikes.sum() > 0 and torch.equal(spikes, ref_spikes) and torch.equal(margin, ref_margin)
