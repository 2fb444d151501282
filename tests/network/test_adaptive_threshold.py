r"""Adaptive-threshold neurons against expectations derived from their equations.

Notation (one neuron, constant drive :math:`u`, step :math:`dt`): :math:`\vartheta_0` the resting
threshold, :math:`J` the jump, :math:`d_m = e^{-dt/\tau_m}`, :math:`d = e^{-dt/\tau_\vartheta}`,
:math:`D = u - \vartheta_0` (the drive above rheobase), :math:`c = dt/\tau_\vartheta`.
"""

import math

import numpy as np
import pytest
import torch
from scipy.optimize import brentq

from cerebtorch.network.backend import Backend
from cerebtorch.network.adaptive_threshold import AdaptiveThresholdParams, AdaptiveThresholdState, adaptive_threshold_run, adaptive_threshold_step, initial_state

DT = 1e-3
DTYPES = (torch.float32, torch.float64)


def _constant(drives: torch.Tensor, n_steps: int) -> torch.Tensor:
    """(N,) drives -> (1, n_steps, N) held constant."""
    return drives[None, None, :].expand(1, n_steps, -1).contiguous()


def _steady_isis(spikes: torch.Tensor, skip: int = 20) -> list[np.ndarray]:
    """(1, T, N) spikes -> per neuron the inter-spike intervals in steps, first ``skip`` dropped."""
    return [np.diff(torch.nonzero(spikes[0, :, k]).flatten().numpy())[skip:]
            for k in range(spikes.shape[-1])]


# --------------------------------------------------------------------------- no reset: closed form
@pytest.mark.parametrize("dtype", DTYPES)
def test_isi_without_reset_matches_discrete_map_and_continuous_formula(dtype):
    r"""Without reset the membrane does not see the spikes: it settles at :math:`v = u` (to
    rounding). Let :math:`e_n \in (Dd, D]` be the threshold's excess over rest at the step of
    spike n (before the jump; it was above D one step earlier). After the jump the excess is
    :math:`e_n + J` and decays as :math:`(e_n + J) d^k`, so the next spike comes after

    .. math::  k_n = \min\{k \ge 1 : (e_n + J) d^k \le D\}
               = \lceil \ln((e_n + J)/D) / c \rceil ,\qquad e_{n+1} = (e_n + J) d^{k_n}.

    With :math:`L = \ln((D + J)/D)` (so the continuous-time interval is :math:`T = \tau_\vartheta L`)
    and :math:`e_n \in (Dd, D]`, every interval is :math:`\lceil T/dt - \delta\rceil` or
    :math:`\lceil T/dt \rceil` with :math:`\delta = \ln((J+D)/(J+Dd))/c \in (0, 1)`, hence the mean
    interval is within one dt of T. The map is a contraction on each branch (slope
    :math:`d^k < 1`), so a period-1 orbit, where it exists, attracts: the fixed point
    :math:`e^* = J d^K/(1 - d^K)` must lie in :math:`(Dd, D]`, i.e.
    :math:`K c \in [L, L + c(1 - \delta))`, and then every steady interval is exactly
    :math:`K = \lceil T/dt \rceil`.
    """
    p = AdaptiveThresholdParams()
    theta0, J, tau_th = p.threshold_rest, p.threshold_jump, p.tau_threshold_s
    c = DT / tau_th
    d = math.exp(-c)
    drives = torch.linspace(1.05, 6.0, 120, dtype=torch.float64).to(dtype)
    spikes, _ = adaptive_threshold_run(_constant(drives, 5000), p, DT, backend=Backend.COMPILED)
    n_period_one = 0
    for u, isi in zip(drives.tolist(), _steady_isis(spikes)):
        D = u - theta0
        L = math.log((D + J) / D)
        T_cont = tau_th * L
        delta = math.log((J + D) / (J + D * d)) / c
        K = math.ceil(T_cont / DT)
        assert len(isi) > 20
        assert set(isi.tolist()) <= {math.ceil(T_cont / DT - delta), K}, u
        assert abs(isi.mean() * DT - T_cont) < DT, u
        lo, hi = L / c, L / c + 1 - delta
        if lo + 1e-6 <= K < hi - 1e-6:  # a period-1 orbit, away from the branch edges
            n_period_one += 1
            assert (isi == K).all(), (u, K, set(isi.tolist()))
    assert n_period_one >= 20  # the exact check ran on many drives


# --------------------------------------------------------------------------- reset: root solves
def _reset_roots(u: float, p: AdaptiveThresholdParams):
    r"""Continuous and discrete-time intervals of the reset neuron for drive ``u``.

    After a spike the membrane restarts from :math:`v_r`: :math:`v(t) = u + (v_r - u)e^{-t/\tau_m}`
    (the discrete step is exact on the grid: :math:`v_k = u + (v_r - u) d_m^k`). The threshold
    starts from :math:`\vartheta_s + J` (:math:`\vartheta_s` its value at the spike) and relaxes:
    :math:`\vartheta(t) = \vartheta_0 + (\vartheta_s + J - \vartheta_0) e^{-t/\tau_\vartheta}`.

    Continuous time: on the periodic orbit the spike happens where :math:`v = \vartheta`, and
    :math:`\vartheta_s = v(T)`, so :math:`v(T) = \vartheta_0 + (v(T) + J - \vartheta_0)
    e^{-T/\tau_\vartheta}`, i.e. :math:`u + (v_r - u)e^{-T/\tau_m} = \vartheta_0 + J/(e^{T/\tau_\vartheta} - 1)`:
    left side increasing from :math:`v_r`, right side decreasing from :math:`+\infty` to
    :math:`\vartheta_0`, one root for :math:`u > \vartheta_0`.

    Discrete time: a period-K orbit has excess :math:`e_K = J d^K / (1 - d^K)` at each spike; the
    next spike is at the first step k with :math:`F(k\,dt) \ge 0`,
    :math:`F(t) = u + (v_r - u)e^{-t/\tau_m} - \vartheta_0 - (e_K + J)e^{-t/\tau_\vartheta}`
    (increasing in t), i.e. at :math:`\lceil t^*/dt \rceil` with :math:`F(t^*) = 0`. K is a
    period-1 orbit iff :math:`\lceil t^*_K/dt \rceil = K`. Returns ``(T_cont, K or None, t*_K/dt)``.
    """
    tm, tt, theta0, J, vr = (p.tau_membrane_s, p.tau_threshold_s, p.threshold_rest,
                             p.threshold_jump, p.v_reset)
    d = math.exp(-DT / tt)
    T_cont = brentq(lambda t: u + (vr - u) * math.exp(-t / tm) - theta0 - J / math.expm1(t / tt),
                    1e-9, 10.0, xtol=1e-15, rtol=1e-14)
    for K in range(1, 400):
        e = J * d**K / (1 - d**K)
        t_star = brentq(lambda t: u + (vr - u) * math.exp(-t / tm) - theta0 - (e + J) * math.exp(-t / tt),
                        0.0, 10.0, xtol=1e-15, rtol=1e-14)
        if math.ceil(t_star / DT) == K:
            return T_cont, K, t_star / DT
    return T_cont, None, None


@pytest.mark.parametrize("dtype", DTYPES)
def test_isi_with_reset_matches_root_solves(dtype):
    """Steady intervals of the reset neuron: exactly the discrete period-1 root where one exists
    (drives whose root is within 1e-4 steps of the grid are left out, rounding could go either
    way), and the mean interval within one dt of the continuous-time root for every drive."""
    p = AdaptiveThresholdParams(reset=True, v_reset=0.0)
    drives = torch.linspace(1.1, 8.0, 100, dtype=torch.float64).to(dtype)
    spikes, _ = adaptive_threshold_run(_constant(drives, 5000), p, DT, backend=Backend.COMPILED)
    n_exact = 0
    for u, isi in zip(drives.tolist(), _steady_isis(spikes)):
        T_cont, K, t_star = _reset_roots(u, p)
        assert len(isi) > 20
        assert abs(isi.mean() * DT - T_cont) < DT, u
        if K is not None and abs(t_star - round(t_star)) > 1e-4:
            n_exact += 1
            assert (isi == K).all(), (u, K, set(isi.tolist()))
    assert n_exact >= 20


# --------------------------------------------------------------------------- step dynamics
def test_threshold_jumps_by_J_and_decays_geometrically():
    """A spike from rest: the threshold is exactly rest + J after it, then its excess is
    J exp(-k dt / tau_theta) k steps later (membrane and drive set to 0, so no further spike)."""
    p = AdaptiveThresholdParams()
    drive = torch.zeros(1, 200, 1, dtype=torch.float64)
    state = AdaptiveThresholdState(v=torch.full((1, 1), 5.0, dtype=torch.float64),
                                   threshold=torch.full((1, 1), p.threshold_rest, dtype=torch.float64))
    spikes, state = adaptive_threshold_step(torch.full((1, 1), 5.0, dtype=torch.float64), state, p, DT)
    assert spikes.item() == 1.0
    assert state.threshold.item() == p.threshold_rest + p.threshold_jump  # exact: 1 + 0.5
    state = AdaptiveThresholdState(torch.zeros_like(state.v), state.threshold)
    thresholds = []
    for k in range(200):
        s, state = adaptive_threshold_step(drive[:, k], state, p, DT)
        assert s.item() == 0.0
        thresholds.append(state.threshold.item())
    k = np.arange(1, 201)
    expected = p.threshold_rest + p.threshold_jump * np.exp(-k * DT / p.tau_threshold_s)
    np.testing.assert_allclose(thresholds, expected, rtol=1e-13, atol=0)
    assert all(a > b for a, b in zip(thresholds, thresholds[1:]))  # relaxes toward rest


@pytest.mark.parametrize("u", [0.2, 0.7, 0.999])
def test_subthreshold_membrane_is_exact_exponential(u):
    """Below rheobase from rest: v_k = u (1 - exp(-k dt / tau_m)), no spike, threshold at rest."""
    p = AdaptiveThresholdParams()
    drive = torch.full((1, 300, 1), u, dtype=torch.float64)
    state = initial_state((1, 1), p, torch.float64)
    vs = []
    for k in range(300):
        s, state = adaptive_threshold_step(drive[:, k], state, p, DT)
        assert s.item() == 0.0
        assert state.threshold.item() == p.threshold_rest
        vs.append(state.v.item())
    k = np.arange(1, 301)
    np.testing.assert_allclose(vs, u * -np.expm1(-k * DT / p.tau_membrane_s), rtol=1e-12, atol=0)


@pytest.mark.parametrize("reset", [False, True])
@pytest.mark.parametrize("dtype", DTYPES)
def test_rate_monotone_in_drive_and_zero_at_or_below_rheobase(reset, dtype):
    """Spike count over 2 s from rest is non-decreasing in the drive (without reset this is a
    theorem: v is monotone in u and, by induction, the k-th spike of the more driven neuron is
    never later, so its threshold is never higher; with reset it is checked on a fine grid) and
    zero for every drive <= rheobase, the rheobase itself included."""
    p = AdaptiveThresholdParams(reset=reset)
    below = torch.linspace(0.0, p.threshold_rest, 60, dtype=torch.float64)
    above = torch.linspace(p.threshold_rest, 40.0, 1500, dtype=torch.float64)[1:]
    drives = torch.cat([below, above]).to(dtype)
    assert drives[59].item() == p.threshold_rest
    spikes, _ = adaptive_threshold_run(_constant(drives, 2000), p, DT, backend=Backend.COMPILED)
    counts = spikes[0].sum(0)
    assert (counts[:60] == 0).all()
    assert (counts[1:] >= counts[:-1]).all()
    assert counts[-1] > 10 * counts[70]  # and it really rises


# --------------------------------------------------------------------------- batching and paths
def _random_drive(shape, dtype, seed):
    g = torch.Generator().manual_seed(seed)
    # mixture: silent, near rheobase and strong drives, so every branch is exercised
    base = torch.rand(shape, generator=g, dtype=torch.float64) * 4.0
    return base.to(dtype)


@pytest.mark.parametrize("reset", [False, True])
@pytest.mark.parametrize("dtype", DTYPES)
def test_batch_equals_one_at_a_time(reset, dtype):
    """(B, T, N) at once equals each neuron run alone as (1, T, 1), bit for bit, both paths."""
    p = AdaptiveThresholdParams(reset=reset, v_reset=0.2)
    drive = _random_drive((3, 200, 7), dtype, seed=1)
    for backend in (Backend.REFERENCE, Backend.COMPILED):
        spikes, state = adaptive_threshold_run(drive, p, DT, backend=backend)
        assert spikes.sum() > 0
        for b in range(3):
            for n in range(7):
                s1, st1 = adaptive_threshold_run(drive[b:b + 1, :, n:n + 1].contiguous(), p, DT, backend=backend)
                assert torch.equal(s1[0, :, 0], spikes[b, :, n])
                assert torch.equal(st1.v[0, 0], state.v[b, n])
                assert torch.equal(st1.threshold[0, 0], state.threshold[b, n])


@pytest.mark.parametrize("reset", [False, True])
@pytest.mark.parametrize("dtype", DTYPES)
def test_compiled_run_equals_the_torch_loop(reset, dtype):
    """The numba kernel gives the torch loop's spikes and final state exactly, also from a
    non-resting initial state, and leaves the caller's state tensors untouched."""
    p = AdaptiveThresholdParams(tau_membrane_s=0.004, tau_threshold_s=0.03, threshold_jump=0.7,
                                reset=reset, v_reset=-0.1)
    drive = _random_drive((4, 300, 33), dtype, seed=2)
    g = torch.Generator().manual_seed(3)
    start = AdaptiveThresholdState(v=torch.rand(4, 33, generator=g, dtype=torch.float64).to(dtype),
                                   threshold=(1 + torch.rand(4, 33, generator=g, dtype=torch.float64)).to(dtype))
    before = (start.v.clone(), start.threshold.clone())
    s_ref, st_ref = adaptive_threshold_run(drive, p, DT, state=start, backend=Backend.REFERENCE)
    s_fast, st_fast = adaptive_threshold_run(drive, p, DT, state=start, backend=Backend.COMPILED)
    assert 0.02 < s_ref.mean() < 0.5
    assert s_fast.dtype == s_ref.dtype == dtype and st_fast.v.dtype == dtype
    assert torch.equal(s_fast, s_ref)
    assert torch.equal(st_fast.v, st_ref.v)
    assert torch.equal(st_fast.threshold, st_ref.threshold)
    assert torch.equal(start.v, before[0]) and torch.equal(start.threshold, before[1])


def test_compiled_run_leaves_torch_thread_count_alone():
    """numba's OpenMP layer sets the OpenMP thread count to all cores when it launches; the kernels
    put torch's count back."""
    n_before = torch.get_num_threads()
    try:
        torch.set_num_threads(1)
        adaptive_threshold_run(_random_drive((4, 50, 8), torch.float32, seed=9),
                               AdaptiveThresholdParams(), DT, backend=Backend.COMPILED)
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(n_before)


def test_steps_equal_run_and_a_run_in_two_parts_carries_the_state():
    """The pure step, looped by hand, equals the run on every backend, and a run continued from
    the state the first part ended in equals the run in one part."""
    p = AdaptiveThresholdParams()
    drive = _random_drive((2, 100, 5), torch.float32, seed=4)
    expected, end = adaptive_threshold_run(drive, p, DT)
    state = initial_state((2, 5), p)
    stepped = []
    for t in range(100):
        spikes, state = adaptive_threshold_step(drive[:, t], state, p, DT)
        stepped.append(spikes)
    assert torch.equal(torch.stack(stepped, dim=1), expected)
    assert torch.equal(state.v, end.v) and torch.equal(state.threshold, end.threshold)
    for backend in (Backend.REFERENCE, Backend.COMPILED):
        first, middle = adaptive_threshold_run(drive[:, :40], p, DT, backend=backend)
        second, last = adaptive_threshold_run(drive[:, 40:], p, DT, state=middle, backend=backend)
        assert torch.equal(torch.cat([first, second], 1), expected)
        assert torch.equal(last.v, end.v) and torch.equal(last.threshold, end.threshold)


@pytest.mark.parametrize("reset", [False, True])
@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("backend", [Backend.REFERENCE, Backend.COMPILED])
def test_no_nan_or_overflow_up_to_1e6_times_rheobase(reset, dtype, backend):
    """Drives from 0 to 1e6 x rheobase for 2 s: finite state, binary spikes, at most one spike a
    step, and the threshold bounded by its all-spiking fixed point rest + J / (1 - d)."""
    p = AdaptiveThresholdParams(reset=reset)
    drives = torch.cat([torch.zeros(1, dtype=torch.float64),
                        torch.logspace(-3, 6, 60, dtype=torch.float64) * p.threshold_rest]).to(dtype)
    spikes, state = adaptive_threshold_run(_constant(drives, 2000), p, DT, backend=backend)
    assert torch.isfinite(spikes).all() and ((spikes == 0) | (spikes == 1)).all()
    assert torch.isfinite(state.v).all() and torch.isfinite(state.threshold).all()
    bound = p.threshold_rest + p.threshold_jump / -math.expm1(-DT / p.tau_threshold_s)
    assert (state.threshold <= bound * (1 + 1e-5)).all()
    assert (state.v <= drives.max()).all()
    assert spikes[0, :, -1].sum() == 2000  # the largest drive fires every step


# --------------------------------------------------------------------------- validation
@pytest.mark.parametrize("field", ["tau_membrane_s", "tau_threshold_s"])
@pytest.mark.parametrize("bad", [-0.01, 0.0, float("nan"), float("inf")])
def test_bad_time_constants_raise_naming_the_field(field, bad):
    with pytest.raises(ValueError, match=field):
        AdaptiveThresholdParams(**{field: bad})


@pytest.mark.parametrize("field,bad", [("threshold_rest", 0.0), ("threshold_rest", -1.0),
                                       ("threshold_jump", -0.5), ("v_reset", float("nan")),
                                       ("reset", "yes")])
def test_other_bad_values_raise_naming_the_field(field, bad):
    with pytest.raises(ValueError, match=field):
        AdaptiveThresholdParams(**{field: bad})


def test_dt_longer_than_half_the_shortest_time_constant_raises():
    p = AdaptiveThresholdParams(tau_membrane_s=0.004, tau_threshold_s=0.020)
    p.check_dt(0.002)  # exactly half the shortest: allowed
    for bad in (0.0021, 0.01, 0.0, -1e-3, float("nan")):
        with pytest.raises(ValueError, match="dt_s"):
            p.check_dt(bad)
        with pytest.raises(ValueError, match="dt_s"):
            adaptive_threshold_run(torch.zeros(1, 5, 3), p, bad)


# --------------------------------------------------------------------------- CUDA
@pytest.mark.gpu
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
@pytest.mark.parametrize("dtype", DTYPES)
def test_cuda_equals_cpu(dtype):
    p = AdaptiveThresholdParams(reset=True)
    drive = _random_drive((4, 300, 64), dtype, seed=5)
    s_cpu, st_cpu = adaptive_threshold_run(drive, p, DT, backend=Backend.COMPILED)
    s_gpu, st_gpu = adaptive_threshold_run(drive.cuda(), p, DT)  # the torch loop on CUDA
    assert s_gpu.device.type == "cuda"
    assert torch.equal(s_gpu.cpu(), s_cpu)
    assert torch.equal(st_gpu.threshold.cpu(), st_cpu.threshold)
