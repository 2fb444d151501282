"""Noisy (one-off) swings: the compiled backend gives what the reference gives, on the same seed."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from cerebtorch.network.purkinje import inverse_norm
from cerebtorch.network.mossy_fibres import MossyFibreEncoder
from cerebtorch.network.pf_traces import spike_events
from cerebtorch.network.adaptive_threshold import initial_state
from cerebtorch.network.pf_traces import exponential_filter_cpu
from cerebtorch.physics.arm import ArmParams, LinkParams, SerialArm
from cerebtorch.network.backend import Backend
from cerebtorch.task.throwing import NoiseParams, ThrowingConfig, ThrowingTask

pytestmark = pytest.mark.usefixtures("one_thread")


def noisy_mossy(n: int, sd: float = 0.03, seed: int = 0) -> torch.Tensor:
    """(n, T, 4) mossy values of the paper swing with sensory noise, as the task makes them."""
    task = ThrowingTask(ThrowingConfig(noise=NoiseParams(sensory_sd=sd)), n_learners=n, seed=seed)
    _, normals = task._draws()
    return task.swing_batch(normals).mossy


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_drive_by_pair_equals_drive_except_below_the_smallest_normal(dtype):
    enc = MossyFibreEncoder(ThrowingConfig().encoding, 0.001)
    mossy = noisy_mossy(2).to(dtype)
    ref = enc.drive(mossy)                                                   # (2, T, n_pf)
    new = torch.cat([enc.drive_by_pair(mossy, "granule"), enc.drive_by_pair(mossy, "stellate")], -1)
    kept = new != 0
    assert torch.equal(new[kept], ref[kept])                                 # bit for bit
    tiny = torch.finfo(dtype).tiny
    gain = enc.field_gain.to(dtype).expand_as(ref)[~kept]
    assert bool((ref[~kept] <= gain * tiny).all())                           # the cut-off's bound
    # the cut is what it claims: exactly the activations whose exponent is below ln(tiny)
    z = mossy[..., enc.field_index]
    d = (z - enc.field_centre.to(dtype)) / enc.field_sigma.to(dtype)
    assert torch.equal(~kept, -0.5 * (d * d).sum(-1) < math.log(tiny))
    assert 0.02 < (~kept).double().mean() < 0.7                              # it cuts something


def test_drive_by_pair_rejects_an_unknown_population():
    enc = MossyFibreEncoder(ThrowingConfig().encoding, 0.001)
    with pytest.raises(ValueError, match="population"):
        enc.drive_by_pair(noisy_mossy(1).float(), "purkinje")


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_noisy_spikes_fast_equal_the_torch_neuron_loop(dtype):
    enc = MossyFibreEncoder(ThrowingConfig().encoding, 0.001)
    mossy = noisy_mossy(2, seed=4).to(dtype)
    assert torch.equal(enc.spikes(mossy, Backend.COMPILED), enc.spikes(mossy, Backend.REFERENCE))


def test_fused_swing_kernel_equals_neurons_then_filter_then_spike_lists():
    enc = MossyFibreEncoder(ThrowingConfig().encoding, 0.001)
    mossy = noisy_mossy(3, seed=2).float()
    drive = enc.drive_by_pair(mossy, "granule")
    p = enc.params.granule_neuron
    traces, events = p.model.compiled_swing_traces(drive, p, 0.001, enc.params.trace_tau_s)
    spikes, _, _ = p.model.compiled_run(drive, p, 0.001, initial_state(drive.shape[::2], p, drive.dtype), False)
    assert spikes.sum() > 0
    assert torch.equal(traces, exponential_filter_cpu(spikes, enc.params.trace_tau_s, 0.001))
    for b in range(3):
        ref = spike_events(spikes[b])
        assert np.array_equal(events[b].ptr, ref.ptr) and np.array_equal(events[b].index, ref.index)


def test_batched_one_off_swings_equal_one_at_a_time():
    task = ThrowingTask(ThrowingConfig(noise=NoiseParams(sensory_sd=0.02)), n_learners=3, seed=1)
    _, normals = task._draws()
    batch = task.swing_batch(normals)
    together = task.learner.groups(batch)
    for (swing, idx) in together:
        alone = task.learner.swings.compute(batch.t_s, batch.mossy[int(idx[0])])
        for name in ("granule", "stellate", "A_exc", "G_exc", "A_inh", "G_inh", "inv_norm_granule"):
            assert torch.equal(getattr(swing, name), getattr(alone, name)), name
        for mine, ref in zip(swing.events, alone.events):
            assert np.array_equal(mine.ptr, ref.ptr) and np.array_equal(mine.index, ref.index)


@pytest.mark.parametrize("noise", [dict(sensory_sd=0.03), dict(motor_sd_nm=3.0)])
def test_noisy_compiled_backend_equals_the_reference(noise):
    """Same seed, ``backend: compiled`` vs ``reference`` (torch neuron loop, reference drive and
    plasticity): same spikes and releases every trial, weights to float64 rounding."""
    cfg = dict(dtype="float64", noise=NoiseParams(**noise))
    fast = ThrowingTask(ThrowingConfig(**cfg, backend="compiled"), n_learners=2, seed=7)
    slow = ThrowingTask(ThrowingConfig(**cfg, backend="reference"), n_learners=2, seed=7)
    for k in range(4):
        a, b = fast.trial(), slow.trial()
        assert torch.equal(a.spikes, b.spikes), f"trial {k}: PC spikes differ"
        for name in ("release_step", "release_time_s", "outcome", "window_hit", "gain_level"):
            assert torch.equal(getattr(a, name), getattr(b, name)), f"trial {k}: {name} differs"
        torch.testing.assert_close(a.release_theta_rad, b.release_theta_rad, rtol=0, atol=1e-12)
        torch.testing.assert_close(fast.learner.w_exc, slow.learner.w_exc, rtol=1e-10, atol=1e-12)
        torch.testing.assert_close(fast.learner.w_inh, slow.learner.w_inh, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("link", [LinkParams(), LinkParams(length_m=0.7, mass_kg=2.0, com_m=0.2,
                                                             inertia_kgm2=0.05, theta_offset_rad=0.3)])
def test_compiled_single_link_rollout_equals_the_generic_rk4(link):
    """The compiled loop (closed-form single-link dynamics) vs the generic RK4 through the RNEA
    and the mass matrix, which runs when a gradient is to be tracked."""
    arm = SerialArm(ArmParams(links=(link,)))
    g = torch.Generator().manual_seed(0)
    tau = 20 * torch.randn(3, 200, 1, generator=g, dtype=torch.float64)
    q0 = torch.rand(3, 1, generator=g, dtype=torch.float64)
    qd0 = torch.randn(3, 1, generator=g, dtype=torch.float64)
    q, qd = arm.rollout(q0, qd0, tau, 1e-3)
    with torch.enable_grad():
        q_ref, qd_ref = arm.rollout(q0, qd0, tau.clone().requires_grad_(True), 1e-3)
    assert q_ref.requires_grad and not q.requires_grad                     # the two paths did run
    torch.testing.assert_close(q, q_ref.detach(), rtol=0, atol=1e-12)
    torch.testing.assert_close(qd, qd_ref.detach(), rtol=0, atol=1e-11)


def test_compiled_rollout_conserves_energy_without_torque():
    """Physical check independent of either integrator's code: no torque, energy is constant
    (RK4 at 0.1 ms drifts far below 1e-9 of the energy over a second)."""
    arm = SerialArm(ArmParams())
    q0 = torch.tensor([[0.3]], dtype=torch.float64)
    qd0 = torch.tensor([[2.0]], dtype=torch.float64)
    q, qd = arm.rollout(q0, qd0, torch.zeros(1, 10_000, 1, dtype=torch.float64), 1e-4)
    e = arm.energy(q[0], qd[0])
    assert float((e - e[0]).abs().max()) < 1e-9 * float(e[0].abs())


@pytest.mark.parametrize("population", ["granule", "stellate"])
def test_drive_by_pair_torch_ops_equal_the_compiled_kernel(population):
    """The torch-op version (used off the CPU) against the compiled one, on the CPU."""
    enc = MossyFibreEncoder(ThrowingConfig().encoding, 0.001)
    mossy = noisy_mossy(2, seed=9).float()
    assert torch.equal(enc.drive_by_pair(mossy, population, compiled=False),
                       enc.drive_by_pair(mossy, population, compiled=True))


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_drive_by_pair_on_cuda_matches_the_cpu_to_rounding():
    enc = MossyFibreEncoder(ThrowingConfig().encoding, 0.001)
    mossy = noisy_mossy(1).float()
    cpu = enc.drive_by_pair(mossy, "granule")
    gpu = enc.to("cuda").drive_by_pair(mossy.cuda(), "granule").cpu()
    torch.testing.assert_close(gpu, cpu, rtol=1e-5, atol=1e-30)


@pytest.mark.parametrize("noise", [NoiseParams(), NoiseParams(sensory_sd=0.02)], ids=["cached", "one-off"])
@pytest.mark.parametrize("dtype,rtol", [("float32", 2e-5), ("float64", 1e-12)])
def test_swing_sums_are_the_sums_of_its_traces(noise, dtype, rtol):
    """A swing's A, G and norms are the sums of the traces it holds, recomputed here in float64:
    (dt x)^T ab, dt x^T 1 and 1 / (eps + x 1); a noisy swing makes them from its spike lists
    (:func:`trace_sums_from_events`), a cached one by dense products."""
    task = ThrowingTask(ThrowingConfig(dtype=dtype, noise=noise), n_learners=3, seed=4)
    batch = task.swing_batch(task._draws()[1])
    dt = task.config.dt_s
    for swing, _ in task.learner.groups(batch):
        assert task.learner.swings.is_cached(swing) == (noise.sensory_sd == 0)
        gran, stel, ab = (x.double() for x in (swing.granule, swing.stellate, swing.state_ab))
        assert gran.abs().sum() > 0
        for mine, ref in ((swing.A_exc, dt * gran.T @ ab), (swing.A_inh, dt * stel.T @ (1.0 - ab)),
                          (swing.G_exc, dt * gran.sum(0)), (swing.G_inh, dt * stel.sum(0)),
                          (swing.inv_norm_granule, inverse_norm(gran)), (swing.inv_norm_stellate, inverse_norm(stel))):
            torch.testing.assert_close(mine.double(), ref, rtol=rtol, atol=rtol * float(ref.abs().max()))
