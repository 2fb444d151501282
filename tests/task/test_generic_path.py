"""The device-generic fast path (what a GPU runs) against the compiled CPU kernels, on the CPU."""

from __future__ import annotations

import pytest
import torch

from cerebtorch.network.backend import Backend
from cerebtorch.task.throwing import NoiseParams, ThrowingConfig, ThrowingTask
from conftest import assert_same_trials

pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.mark.parametrize("noise", [NoiseParams(), NoiseParams(sensory_sd=0.01)], ids=["cached", "sensory"])
def test_generic_fast_path_equals_the_compiled_kernels(noise):
    """Same spikes, releases and judgements, weights to float64 rounding: the grouped products,
    torch plasticity and torch neuron loop give what the event-driven numba kernels give."""
    cfg = dict(dtype="float64", noise=noise)
    compiled = ThrowingTask(ThrowingConfig(**cfg), n_learners=3, seed=5)
    generic = ThrowingTask(ThrowingConfig(**cfg, backend="grouped"), n_learners=3, seed=5)
    assert compiled.learner.backend is Backend.COMPILED and generic.learner.backend is Backend.GROUPED
    assert_same_trials(compiled, generic, 8)
    assert float(compiled.learner.w_exc.abs().sum()) > 0          # something was learned and compared


def assert_same_trials_across_devices(a: ThrowingTask, b: ThrowingTask, n: int) -> None:
    """``n`` trials of ``a`` and ``b`` (any devices): same spikes, releases and judgements every
    trial, weights to float64 rounding."""
    for k in range(n):
        ra, rb = a.trial(), b.trial()
        assert torch.equal(ra.spikes.cpu(), rb.spikes.cpu()), f"trial {k}: spikes differ"
        for name in ("release_step", "outcome", "window_hit", "gain_level"):
            assert torch.equal(getattr(ra, name).cpu(), getattr(rb, name).cpu()), f"trial {k}: {name} differs"
        torch.testing.assert_close(ra.release_time_s.cpu(), rb.release_time_s.cpu(), rtol=0, atol=1e-12)
    torch.testing.assert_close(a.learner.w_exc.cpu(), b.learner.w_exc.cpu(), rtol=1e-9, atol=1e-12)
    torch.testing.assert_close(a.learner.w_inh.cpu(), b.learner.w_inh.cpu(), rtol=1e-9, atol=1e-12)


@pytest.mark.gpu
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
@pytest.mark.parametrize("noise", [NoiseParams(), NoiseParams(sensory_sd=0.01), NoiseParams(motor_sd_nm=1.0)],
                         ids=["cached", "sensory", "motor"])
def test_whole_trials_on_cuda_equal_the_cpu(noise):
    """The GPU's path (grouped products, torch neuron loop) against the CPU's compiled kernels,
    float64, the same seeds (every learner's noise is drawn on the CPU and moved)."""
    cfg = ThrowingConfig(dtype="float64", noise=noise)
    cpu = ThrowingTask(cfg, n_learners=4, seed=9)
    cuda = ThrowingTask(cfg, n_learners=4, seed=9, device="cuda")
    assert cuda.learner.backend is Backend.GROUPED
    assert_same_trials_across_devices(cpu, cuda, 6)
    assert float(cuda.learner.w_exc.abs().sum().cpu()) > 0


@pytest.mark.parametrize("noise", [NoiseParams(motor_sd_nm=1.0)], ids=["motor"])
def test_the_device_comparison_holds_on_the_cpu_paths(noise):
    """The CUDA test's comparison, run here between the CPU's two fast paths (so it is exercised
    on a machine without a GPU): compiled kernels against the grouped torch path."""
    cfg = dict(dtype="float64", noise=noise)
    assert_same_trials_across_devices(ThrowingTask(ThrowingConfig(**cfg), n_learners=3, seed=9),
                                      ThrowingTask(ThrowingConfig(**cfg, backend="grouped"), n_learners=3,
                                                   seed=9), 4)


def test_one_off_swings_batched_as_on_a_gpu_give_the_same_trials(monkeypatch):
    """A GPU encodes a trial's noisy swings together (GranuleSwings.batched off the CPU); run that
    batching on the CPU's grouped path against one swing at a time: the same trials."""
    from cerebtorch.learners.granule_swings import GranuleSwings

    cfg = ThrowingConfig(dtype="float64", noise=NoiseParams(sensory_sd=0.01), backend="grouped")
    alone = ThrowingTask(cfg, n_learners=3, seed=2)
    together = ThrowingTask(cfg, n_learners=3, seed=2)
    calls = []
    original = GranuleSwings.compute_many

    def counted(self, t_s, mossy):
        calls.append(mossy.shape[0])
        return original(self, t_s, mossy)

    monkeypatch.setattr(GranuleSwings, "compute_many", counted)
    for k in range(3):
        ra = alone.trial()
        monkeypatch.setattr(GranuleSwings, "batched", property(lambda self: True))
        rb = together.trial()
        monkeypatch.undo()
        monkeypatch.setattr(GranuleSwings, "compute_many", counted)
        assert torch.equal(ra.spikes, rb.spikes) and torch.equal(ra.release_step, rb.release_step), k
    assert 3 in calls                                     # the batched path did run, 3 swings at once
    torch.testing.assert_close(alone.learner.w_exc, together.learner.w_exc, rtol=1e-9, atol=1e-12)
