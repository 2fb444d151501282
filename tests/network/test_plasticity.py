r"""The AB–PF instar rule, its bounds, and the climbing fibre's gate.

The rule under test (module docstring of :mod:`cerebtorch.network.plasticity`), for PF i and PC j:
:math:`\Delta w_{ij} = \eta_j\,dt\sum_t x_i(t)\,\mathbb 1[a_j(t) > 0]\,(a_j(t) - w_{ij})`, with the
step capped so that :math:`w` moves at most all the way to the AB average
(:math:`\kappa = \min(1, \eta G)`), and toward :math:`1 - a` for inhibitory synapses.
"""

import math

import numpy as np
import pytest
import torch

from cerebtorch.network.purkinje import PurkinjeParams, purkinje_drive
from cerebtorch.network.plasticity import ab_pf_ltp, commit, instar_update

DT = 1e-3


@pytest.fixture(autouse=True)
def _one_torch_thread():
    """These tensors are tiny: intra-op threads only add barrier waits, which on a busy machine
    cost ~8 ms per op (the 1e4-trial check went from 0.3 s to 20 s). Restored afterwards."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _random_trial(B, T, n_pf, n_pc, gen, dtype=torch.float64, ab_zero_fraction=0.3):
    """Random traces in [0, 1] (some fibres silent), AB in [0, 1] with exact zeros, weights in [0, 1]."""
    x = torch.rand(B, T, n_pf, generator=gen, dtype=torch.float64)
    x = x * (torch.rand(B, 1, n_pf, generator=gen, dtype=torch.float64) > 0.2)   # silent fibres
    ab = torch.rand(B, T, n_pc, generator=gen, dtype=torch.float64)
    ab = ab * (torch.rand(B, T, n_pc, generator=gen, dtype=torch.float64) > ab_zero_fraction)
    w = torch.rand(B, n_pf, n_pc, generator=gen, dtype=torch.float64)
    return x.to(dtype), ab.to(dtype), w.to(dtype)


def _loop_reference(x, ab, w, rate, dt, complement=False):
    """Independent float64 implementation: a loop over time steps of the rule's equation.

    ``acc_ij = sum_t dt x_i(t) 1[a_j(t) > 0] (target_j(t) - w_ij)`` and ``G_ij = sum_t dt x_i 1[a_j > 0]``;
    ``dw = eta acc`` while ``eta G <= 1``, else the full step ``acc / G`` (w lands on the average).
    """
    x, ab, w, rate = (np.asarray(v, dtype=np.float64) for v in (x, ab, w, rate))
    B, T, n_pf = x.shape
    n_pc = ab.shape[-1]
    dw = np.zeros_like(w)
    for b in range(B):
        acc = np.zeros((n_pf, n_pc))
        G = np.zeros((n_pf, n_pc))
        for t in range(T):
            on = (ab[b, t] > 0).astype(np.float64)                              # (n_pc,)
            target = (1.0 - ab[b, t]) if complement else ab[b, t]
            acc += dt * x[b, t][:, None] * on[None, :] * (target[None, :] - w[b])
            G += dt * x[b, t][:, None] * on[None, :]
        capped = rate[None, :] * G > 1.0
        dw[b] = np.where(capped, acc / np.where(G > 0, G, 1.0), rate[None, :] * acc)
    return dw


def test_no_ab_activity_means_exactly_no_change():
    g = torch.Generator().manual_seed(0)
    for dtype in (torch.float32, torch.float64):
        x, _, w = _random_trial(3, 50, 40, 6, g, dtype)
        x = x * 1e3  # any traces, even out of range
        ab = torch.zeros(3, 50, 6, dtype=dtype)
        for complement in (False, True):
            dw = ab_pf_ltp(x, ab, w, torch.tensor([1e6, 400, 100, 1, 0, 5]), DT, complement)
            assert (dw == 0).all()
            w_before = w.clone()
            commit(w, dw, torch.ones(3, 6, dtype=torch.bool))
            assert torch.equal(w, w_before)


def test_silent_fibres_and_silent_ab_pcs_do_not_change():
    """Per synapse: a fibre never active, or a PC whose AB is silent, gets dw == 0 exactly."""
    g = torch.Generator().manual_seed(1)
    _, ab, w = _random_trial(2, 60, 30, 4, g)
    x = torch.rand(2, 60, 30, generator=g, dtype=torch.float64) + 0.01
    x[:, :, :5] = 0.0
    ab[:, :, 2] = 0.0
    dw = ab_pf_ltp(x, ab, w, torch.full((4,), 300.0), DT)
    assert (dw[:, :5] == 0).all() and (dw[:, :, 2] == 0).all()
    assert (dw[:, 5:, [0, 1, 3]] != 0).all()


def test_cf_error_restores_weights_bit_for_bit():
    g = torch.Generator().manual_seed(2)
    for dtype in (torch.float32, torch.float64):
        _, _, w = _random_trial(4, 1, 50, 6, g, dtype)
        w[0, :3] = torch.tensor([0.0, 1.0, 2.0**-140 if dtype == torch.float32 else 1e-310])[:, None]
        before = w.clone()
        for dw in (torch.randn(4, 50, 6, generator=g, dtype=torch.float64).to(dtype) * 1e30,
                   torch.full((4, 50, 6), float("inf"), dtype=dtype),
                   torch.full((4, 50, 6), float("nan"), dtype=dtype),
                   -w):  # would give -0.0 / exact zeros if added
            commit(w, dw, torch.zeros(4, 6, dtype=torch.bool))
            assert torch.equal(w, before)
            assert torch.equal(torch.signbit(w), torch.signbit(before))


def test_cf_gates_only_the_columns_it_marks():
    """keep (B, n_pc): the release PC's column (0) discarded, state PCs' kept, per learner."""
    g = torch.Generator().manual_seed(3)
    x, ab, w = _random_trial(3, 40, 20, 6, g)
    dw = ab_pf_ltp(x, ab, w, torch.full((6,), 200.0, dtype=torch.float64), DT)
    keep = torch.ones(3, 6, dtype=torch.bool)
    keep[:, 0] = torch.tensor([False, True, False])
    before = w.clone()
    commit(w, dw, keep)
    assert torch.equal(w[0, :, 0], before[0, :, 0]) and torch.equal(w[2, :, 0], before[2, :, 0])
    assert torch.equal(w[1, :, 0], (before[1, :, 0] + dw[1, :, 0]).clamp(0, 1))
    assert torch.equal(w[:, :, 1:], (before[:, :, 1:] + dw[:, :, 1:]).clamp(0, 1))


@pytest.mark.parametrize("complement", [False, True])
def test_update_equals_hand_computed_time_loop(complement):
    g = torch.Generator().manual_seed(4)
    x, ab, w = _random_trial(3, 37, 25, 5, g)
    x = x * 0.05  # small traces: most synapses uncapped (eta G < 1), some capped
    rate = torch.tensor([2000.0, 400.0, 100.0, 10.0, 0.0], dtype=torch.float64)
    dw = ab_pf_ltp(x, ab, w, rate, DT, complement)
    ref = _loop_reference(x, ab, w, rate, DT, complement)
    G = DT * torch.einsum("btn,btp->bnp", x, (ab > 0).double())
    capped = rate * G > 1
    assert 0 < capped.sum() < capped.numel()  # both branches exercised
    np.testing.assert_allclose(dw.numpy(), ref, rtol=1e-12, atol=1e-15)


def test_instar_update_direct():
    """dw = min(1, eta G) (A/G - w); zero where G == 0; a capped step lands on A/G exactly."""
    A = torch.tensor([[[0.002, 0.0, 0.3]]], dtype=torch.float64)
    G = torch.tensor([[[0.004, 0.0, 0.5]]], dtype=torch.float64)
    w = torch.tensor([[[0.1, 0.7, 0.9]]], dtype=torch.float64)
    rate = torch.tensor([100.0, 100.0, 100.0], dtype=torch.float64)
    dw = instar_update(A, G, w, rate)
    expected = torch.tensor([[[0.4 * (0.5 - 0.1), 0.0, 0.6 - 0.9]]], dtype=torch.float64)
    torch.testing.assert_close(dw, expected, rtol=1e-14, atol=0)
    assert w[0, 0, 2] + dw[0, 0, 2] == 0.6


def test_weights_stay_in_bounds_over_1e4_random_trials():
    """500 learners x 20 sequential trials = 1e4 trials, random traces, AB, keep and learning
    rates (0 to 1e6 /s); the weights never leave [0, 1], and w + dw itself stays in [0, 1] up to
    rounding (commit's clamp only trims ulps)."""
    g = torch.Generator().manual_seed(5)
    rates = torch.tensor([0.0, 1e-3, 1.0, 1e2, 4e2, 1e4, 1e6], dtype=torch.float64)
    for dtype in (torch.float32, torch.float64):
        B, n_pf, n_pc, T = 500, 12, 7, 15
        w_exc = torch.rand(B, n_pf, n_pc, generator=g, dtype=torch.float64).to(dtype)
        w_inh = torch.rand(B, n_pf, n_pc, generator=g, dtype=torch.float64).to(dtype)
        eps = 8 * torch.finfo(dtype).eps
        for trial in range(20):
            x, ab, _ = _random_trial(B, T, n_pf, n_pc, g, dtype, ab_zero_fraction=0.5)
            x = x * torch.rand((), generator=g, dtype=torch.float64).item() * 3
            rate = rates[torch.randperm(n_pc, generator=g)].to(dtype)
            keep = torch.rand(B, n_pc, generator=g) > 0.5
            for w, complement in ((w_exc, False), (w_inh, True)):
                dw = ab_pf_ltp(x, ab, w, rate, DT, complement)
                raw = w + dw
                assert raw.min() >= -eps and raw.max() <= 1 + eps
                commit(w, dw, keep)
                assert w.min() >= 0 and w.max() <= 1 and torch.isfinite(w).all()
        assert w_exc.std() > 0.05  # the weights did move around


def test_b_learners_at_once_equal_single_learners():
    g = torch.Generator().manual_seed(6)
    x, ab, w = _random_trial(5, 40, 30, 6, g)
    rate = torch.tensor([400.0, 100, 100, 100, 100, 100], dtype=torch.float64)
    keep = torch.rand(5, 6, generator=g) > 0.5
    for complement in (False, True):
        dw = ab_pf_ltp(x, ab, w, rate, DT, complement)
        w_all = w.clone()
        commit(w_all, dw, keep)
        for b in range(5):
            dw_b = ab_pf_ltp(x[b:b + 1], ab[b:b + 1], w[b:b + 1], rate, DT, complement)
            assert torch.equal(dw_b[0], dw[b])
            w_b = w[b:b + 1].clone()
            commit(w_b, dw_b, keep[b:b + 1])
            assert torch.equal(w_b[0], w_all[b])


def test_committed_ltp_raises_drive_to_paired_pattern_only():
    """Pair PF pattern P (granule 0-9, stellate 0-3) with a strong AB burst on the release PC,
    while an unpaired, non-overlapping pattern Q (granule 20-29, stellate 6-9) is active only at
    another time, under the AB's spontaneous level. After commit the PC's normalised drive to P
    rises (excitatory weights up, inhibitory ones down), its drive to Q does not rise, and a
    pattern R that was silent in the trial is untouched."""
    params = PurkinjeParams()
    n_gc, n_sc, n_pc, T = 40, 12, params.n_purkinje, 60
    g = torch.Generator().manual_seed(7)
    w_exc = (0.2 + 0.3 * torch.rand(1, n_gc, n_pc, generator=g, dtype=torch.float64))
    w_inh = (0.2 + 0.3 * torch.rand(1, n_sc, n_pc, generator=g, dtype=torch.float64))
    P = (torch.arange(n_gc) < 10).double(), (torch.arange(n_sc) < 4).double()
    Q = ((torch.arange(n_gc) >= 20) & (torch.arange(n_gc) < 30)).double(), (torch.arange(n_sc) >= 6).double()
    R = (torch.arange(n_gc) >= 32).double(), ((torch.arange(n_sc) >= 4) & (torch.arange(n_sc) < 6)).double()

    gran = torch.zeros(1, T, n_gc, dtype=torch.float64)
    stel = torch.zeros(1, T, n_sc, dtype=torch.float64)
    gran[0, 10:20] = 0.5 * P[0]
    stel[0, 10:20] = 0.5 * P[1]
    gran[0, 40:50] = 0.5 * Q[0]
    stel[0, 40:50] = 0.5 * Q[1]
    ab = torch.full((1, T, n_pc), params.ab_spontaneous, dtype=torch.float64)
    ab[0, 10:20, 0] = 1.0                                          # release command during P

    def drive(pattern):
        gx, sx = (p_[None, None, :] for p_ in pattern)            # (1, 1, n)
        return purkinje_drive(gx, sx, w_exc, w_inh, params)[0, 0, 0].item()

    before = {name: drive(pat) for name, pat in (("P", P), ("Q", Q), ("R", R))}
    rate = torch.tensor([400.0] * n_pc, dtype=torch.float64)     # the release PC's default rate (1/s)
    keep = torch.ones(1, n_pc, dtype=torch.bool)
    dw_exc = ab_pf_ltp(gran, ab, w_exc, rate, DT)
    dw_inh = ab_pf_ltp(stel, ab, w_inh, rate, DT, complement=True)
    commit(w_exc, dw_exc, keep)
    commit(w_inh, dw_inh, keep)
    after = {name: drive(pat) for name, pat in (("P", P), ("Q", Q), ("R", R))}
    assert after["P"] > before["P"] + 0.5
    assert after["Q"] <= before["Q"]
    assert after["R"] == before["R"]


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_compiled_finite_check_is_torch_isfinite_per_learner(dtype):
    """all_finite against torch.isfinite: NaN, +inf and -inf anywhere make a learner non-finite;
    the largest and smallest finite numbers and signed zeros do not."""
    from cerebtorch.network.plasticity import all_finite
    gen = torch.Generator().manual_seed(0)
    w_exc = torch.rand(40, 30, 6, generator=gen, dtype=dtype)
    w_inh = torch.rand(40, 20, 6, generator=gen, dtype=dtype)
    info = torch.finfo(dtype)
    w_exc[0, 0, 0], w_exc[1, -1, -1], w_inh[2, 5, 3] = info.max, -info.max, info.tiny / 4
    w_exc[3, 0, 1] = -0.0
    w_exc[10, 7, 2], w_exc[11, 29, 5], w_inh[12, 0, 0], w_inh[39, 19, 5] = math.nan, math.inf, -math.inf, math.nan
    expected = torch.isfinite(w_exc).flatten(1).all(1) & torch.isfinite(w_inh).flatten(1).all(1)
    assert int((~expected).sum()) == 4
    assert torch.equal(all_finite(w_exc, w_inh), expected)
