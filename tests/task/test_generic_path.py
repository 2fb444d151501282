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
    generic = ThrowingTask(ThrowingConfig(**cfg, compiled_kernels=False), n_learners=3, seed=5)
    assert compiled.learner.backend is Backend.COMPILED and generic.learner.backend is Backend.GROUPED
    assert_same_trials(compiled, generic, 8)
    assert float(compiled.learner.w_exc.abs().sum()) > 0          # something was learned and compared
