"""The device-generic fast path (what a GPU runs) against the compiled CPU kernels, on the CPU."""

from __future__ import annotations

import pytest
import torch

from cerebtorch.task.throwing import NoiseParams, ThrowingConfig, ThrowingTask

pytestmark = pytest.mark.usefixtures("one_thread")
FIELDS = ("release_step", "release_time_s", "outcome", "window_hit", "gain_level", "window_half_width_m")


@pytest.mark.parametrize("noise", [NoiseParams(), NoiseParams(sensory_sd=0.01)], ids=["cached", "sensory"])
def test_generic_fast_path_equals_the_compiled_kernels(noise):
    """Same spikes, releases and judgements, weights to float64 rounding: the grouped products,
    torch plasticity and torch neuron loop give what the event-driven numba kernels give."""
    cfg = dict(dtype="float64", noise=noise)
    compiled = ThrowingTask(ThrowingConfig(**cfg), n_learners=3, seed=5)
    generic = ThrowingTask(ThrowingConfig(**cfg, compiled_kernels=False), n_learners=3, seed=5)
    assert compiled.learner.kernels and not generic.learner.kernels
    for k in range(8):
        a, b = compiled.trial(), generic.trial()
        assert torch.equal(a.spikes, b.spikes), f"trial {k}: spikes differ"
        for name in FIELDS:
            assert torch.equal(getattr(a, name), getattr(b, name)), f"trial {k}: {name} differs"
        torch.testing.assert_close(compiled.learner.w_exc, generic.learner.w_exc, rtol=1e-10, atol=1e-12)
        torch.testing.assert_close(compiled.learner.w_inh, generic.learner.w_inh, rtol=1e-10, atol=1e-12)
    assert float(compiled.learner.w_exc.abs().sum()) > 0          # something was learned and compared
