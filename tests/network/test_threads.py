"""The thread plan: its choice from the work and its overrides, and results that do not depend on it."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
import torch

from cerebtorch.network import threads
from cerebtorch.network.kernels.runtime import compile_kernel
from cerebtorch.task.throwing import NoiseParams, ThrowingConfig, ThrowingTask
from cerebtorch.validation import ConfigError

pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.fixture(autouse=True)
def restore_kernel_threads():
    yield
    threads.set_kernel_threads(None)


def test_default_threads_grow_with_the_learners_up_to_the_cores():
    per = threads.LEARNERS_PER_THREAD
    assert threads.default_threads(1, cores=16) == 1
    assert threads.default_threads(per - 1, cores=16) == 1
    assert threads.default_threads(2 * per, cores=16) == 2
    assert threads.default_threads(256 * per, cores=16) == 16
    assert threads.default_threads(256 * per, cores=2) == 2
    assert 1 <= threads.default_threads(4096) <= threads.available_cores()


def test_explicit_count_beats_the_environment_which_beats_the_default(monkeypatch):
    monkeypatch.delenv(threads.ENV_VAR, raising=False)
    assert threads.resolve_threads(1) == 1
    monkeypatch.setenv(threads.ENV_VAR, "3")
    assert threads.resolve_threads(1) == 3
    assert threads.resolve_threads(1, requested=5) == 5
    monkeypatch.setenv(threads.ENV_VAR, "auto")
    assert threads.resolve_threads(1, requested=0) == 1


@pytest.mark.parametrize("bad", [-1, 1.5, "two", True, threads.MAX_THREADS + 1])
def test_bad_thread_counts_are_refused_naming_the_field(bad):
    with pytest.raises(ConfigError, match=r"threads must be an integer in \[0, 1024\]"):
        threads.parse_threads(bad)


def test_a_bad_environment_value_names_the_variable(monkeypatch):
    monkeypatch.setenv(threads.ENV_VAR, "many")
    with pytest.raises(ConfigError, match=threads.ENV_VAR):
        threads.resolve_threads(8)


def test_apply_threads_puts_torch_on_one_thread_and_the_kernels_on_the_choice():
    torch.set_num_threads(2)
    assert threads.apply_threads(8, requested=2) == 2
    assert torch.get_num_threads() == 1 and threads.kernel_threads() == 2


def _run(config: ThrowingConfig, n_learners: int, n_threads: int, trials: int):
    threads.set_kernel_threads(n_threads)
    task = ThrowingTask(config, n_learners=n_learners, seed=3)
    results = [task.trial() for _ in range(trials)]
    return results, task.learner.w_exc.clone(), task.learner.w_inh.clone()


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="numba has one thread on this machine")
@pytest.mark.parametrize("noise", [NoiseParams(), NoiseParams(sensory_sd=0.02), NoiseParams(motor_sd_nm=1.0)],
                         ids=["noise-free", "sensory", "motor"])
def test_one_and_two_kernel_threads_give_bit_identical_trials(noise):
    """Learners are split between threads, never one learner's arithmetic: same bits either way."""
    config = ThrowingConfig(noise=noise)
    one, two = _run(config, 8, 1, 3), _run(config, 8, 2, 3)
    assert any(bool(r.spikes.any()) for r in one[0])                          # not vacuous
    for k, (a, b) in enumerate(zip(one[0], two[0])):
        assert torch.equal(a.spikes, b.spikes), f"trial {k}: spikes differ"
        for name in ("release_step", "release_time_s", "release_theta_rad", "outcome", "gain_level"):
            assert torch.equal(getattr(a, name), getattr(b, name)), f"trial {k}: {name} differs"
    assert torch.equal(one[1], two[1]) and torch.equal(one[2], two[2])


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_a_task_scripted_on_two_torch_threads_gives_the_one_thread_bits(dtype):
    """A user who builds a ThrowingTask with torch on two threads (no ``apply_threads``) gets the
    trials and weights of one thread: a cached swing's sums are made on one torch thread. (They
    were not: BLAS split the matrix product's sums between the threads, and the weights moved in
    their last bits from the first trial on.)"""
    config = ThrowingConfig(dtype=dtype)

    def run(n_torch: int):
        torch.set_num_threads(n_torch)
        try:
            task = ThrowingTask(config, n_learners=4, seed=3)
            initial = task.learner.w_exc.clone()
            results = [task.trial() for _ in range(2)]
            assert torch.get_num_threads() == n_torch          # the caller's count is put back
        finally:
            torch.set_num_threads(1)
        assert not torch.equal(task.learner.w_exc, initial)            # not vacuous: it learnt
        return results, task.learner.w_exc, task.learner.w_inh

    one, two = run(1), run(2)
    for k, (a, b) in enumerate(zip(one[0], two[0])):
        for name in ("release_step", "release_time_s", "release_probability", "spikes", "gain_level"):
            assert torch.equal(getattr(a, name), getattr(b, name)), f"trial {k}: {name} differs"
    assert torch.equal(one[1], two[1]) and torch.equal(one[2], two[2])


def _thread_ids_py(out):
    for b in numba.prange(out.shape[0]):
        out[b] = numba.get_thread_id()


_thread_ids = compile_kernel(_thread_ids_py)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 numba threads")
def test_the_parallel_kernel_runs_on_several_threads_even_when_the_serial_one_was_cached_first():
    """compile_kernel's two versions have their own entries in numba's on-disk cache: the serial
    one compiled (and cached) first, the parallel one still spreads its loop over the threads.
    (With one function behind both, the parallel version would load the serial code from the
    cache.)"""
    parallel, serial = _thread_ids
    assert parallel.py_func.__qualname__ != serial.py_func.__qualname__
    out = np.full(64, -1, dtype=np.int64)
    serial(out)
    assert set(out) == {0}
    saved = numba.get_num_threads()
    numba.set_num_threads(2)
    try:
        parallel(out)
    finally:
        numba.set_num_threads(saved)
    assert set(out) == {0, 1}


def test_row_thread_blocks_give_the_same_bits_on_two_torch_threads():
    """The torch blocks run on the kernels' threads (the release distribution, its sampling, the
    finite check) are split over rows, never within one: the same bits as on one thread. The size
    is above torch's parallel grain (32,768 elements) and splits unevenly, so a chunk boundary
    falls mid-row and off the vector width."""
    from cerebtorch.network.release import release_distribution, sample_release_step, spike_probability
    from cerebtorch.network.backend import row_threads
    from cerebtorch.task.batch import rows_finite

    B, T = 67, 501
    assert B * T > 32768
    g = torch.Generator().manual_seed(0)
    margin = 0.3 * torch.randn(B, T, generator=g, dtype=torch.float64) - 0.2
    margin[3] = -1e4                                                          # never fires: uniform
    margin[5, 7] = math.nan
    margin[9, 400] = -math.inf
    u = torch.rand(B, generator=g, dtype=torch.float64)

    def block():
        probs = release_distribution(spike_probability(margin.clone(), 0.05), 0.01)
        return probs, sample_release_step(probs, u), rows_finite(probs), rows_finite(margin)

    one = block()
    threads.set_kernel_threads(2)
    with row_threads(B):
        assert torch.get_num_threads() == 2
        two = block()
    assert torch.get_num_threads() == 1                                         # put back
    for a, b in zip(one, two):
        assert torch.equal(a, b)
    probs, steps, finite_probs, finite_margin = two
    assert torch.equal(probs[3], torch.full((T,), 1.0 / T, dtype=torch.float64))  # the uniform branch
    assert int(steps.unique().numel()) > 10                                     # not vacuous
    assert torch.equal(finite_margin, torch.isfinite(margin).all(-1)) and not bool(finite_margin[5])
    assert not bool(finite_margin[9]) and bool(finite_probs.all())


def test_a_one_row_block_runs_on_one_thread_and_the_count_is_put_back():
    from cerebtorch.network.backend import row_threads

    threads.set_kernel_threads(2)
    torch.set_num_threads(2)
    try:
        with row_threads(1):                      # a one-row reduction would be split within the row
            assert torch.get_num_threads() == 1
        assert torch.get_num_threads() == 2
        with pytest.raises(RuntimeError), row_threads(1):
            raise RuntimeError("inside the block")
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(1)


@pytest.mark.parametrize("kernel_threads", [1, 2])
def test_the_trial_runs_its_release_blocks_on_the_kernels_threads(monkeypatch, kernel_threads):
    """The wiring: a trial's release distribution and its sampling run inside ``row_threads``
    (torch at the kernel count), the rest of the trial on one torch thread."""
    import cerebtorch.learners.cerebellar as cerebellar
    import cerebtorch.task.throwing as throwing

    seen = {}

    def spy(name, fn):
        def run(*args, **kwargs):
            seen.setdefault(name, []).append(torch.get_num_threads())
            return fn(*args, **kwargs)
        return run

    # the default rule reads the release PC's output too, so the trial takes the _and_output form
    for name in ("release_distribution", "release_distribution_and_output"):
        monkeypatch.setattr(cerebellar, name, spy("distribution", getattr(cerebellar, name)))
    monkeypatch.setattr(throwing, "sample_release_step", spy("sampling", throwing.sample_release_step))
    threads.set_kernel_threads(kernel_threads)
    task = ThrowingTask(ThrowingConfig(), n_learners=4, seed=0)
    task.trial()
    assert seen == {"distribution": [kernel_threads], "sampling": [kernel_threads]}
    assert torch.get_num_threads() == 1


def test_the_learners_release_distribution_has_the_same_bits_on_two_threads():
    """``release_from_margin`` end to end, from a float32 (B, T, n_pc) margin (a strided select
    cast to float64), at a size torch splits."""
    task = ThrowingTask(ThrowingConfig(), n_learners=2, seed=0)
    g = torch.Generator().manual_seed(1)
    margin = (0.3 * torch.randn(67, 501, 3, generator=g) - 0.2).to(torch.float32)
    threads.set_kernel_threads(1)
    one = task.learner.release_from_margin(margin)
    threads.set_kernel_threads(2)
    two = task.learner.release_from_margin(margin)
    assert torch.equal(one, two) and not torch.equal(one[0], one[1])
