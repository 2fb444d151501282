"""Shared fixtures: a finished tiny run of the real entry point, made once per test session."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import torch

from inprocess import ROOT, Ran, cerebtorch


def run_cli(*args: str, cwd: str | os.PathLike | None = None, env: dict | None = None) -> Ran:
    """``cerebtorch ARGS`` run in this process (:func:`inprocess.cerebtorch`)."""
    return cerebtorch(*args, cwd=cwd, env=env)


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory) -> Path:
    """Run directory of ``cerebtorch fit --config configs/tiny.yaml`` (12 trials, 2 learners)."""
    root = tmp_path_factory.mktemp("runs")
    proc = run_cli("fit", "--config", str(ROOT / "configs" / "tiny.yaml"), "--run.root", str(root),
                   "--run.figures", "true")
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    run_dir = root / "tiny" / "version_0"
    assert run_dir.is_dir(), proc.stdout
    return run_dir


@pytest.fixture
def one_thread():
    """Torch on one thread for the test: these tensors are small, and on a shared 2-core machine
    torch's thread pool costs ~10x. Use with ``pytestmark = pytest.mark.usefixtures("one_thread")``."""
    saved = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(saved)


TRIAL_FIELDS = ("release_step", "release_time_s", "outcome", "window_hit", "gain_level", "window_half_width_m")
"""what two cerebellar tasks on the same seeds must agree on exactly, trial by trial"""


def assert_same_trials(a, b, n: int, rtol: float = 1e-10, atol: float = 1e-12) -> None:
    """Run ``n`` trials of tasks ``a`` and ``b``: the same spikes and :data:`TRIAL_FIELDS` every
    trial, weights within float64 rounding."""
    for k in range(n):
        ra, rb = a.trial(), b.trial()
        assert torch.equal(ra.spikes, rb.spikes), f"trial {k}: spikes differ"
        for name in TRIAL_FIELDS:
            assert torch.equal(getattr(ra, name), getattr(rb, name)), f"trial {k}: {name} differs"
        torch.testing.assert_close(a.learner.w_exc, b.learner.w_exc, rtol=rtol, atol=atol)
        torch.testing.assert_close(a.learner.w_inh, b.learner.w_inh, rtol=rtol, atol=atol)
