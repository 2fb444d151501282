"""Where a backend cannot serve a setting, the learner runs another implementation of the same
model and says so once, in one line naming the setting (:func:`cerebtorch.network.backend.note_fallback`)."""

from __future__ import annotations

import logging

import pytest
import torch

from cerebtorch.learners.cerebellar import CerebellarParams
from cerebtorch.network.purkinje import PurkinjeParams
from cerebtorch.network.encoding import EncodingParams
from cerebtorch.task.throwing import ThrowingConfig, ThrowingTask

pytestmark = pytest.mark.usefixtures("one_thread")


def _said(caplog, setting: str) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.getMessage().startswith(setting + ":")]


def test_ltp_without_a_spontaneous_ab_level_runs_the_reference_rule_and_says_so_once(caplog):
    learner = CerebellarParams(purkinje=PurkinjeParams(ab_spontaneous=0.0))
    tasks = {backend: ThrowingTask(ThrowingConfig(dtype="float64", learner=learner, backend=backend),
                                   n_learners=3, seed=2) for backend in ("compiled", "grouped", "reference")}
    with caplog.at_level(logging.WARNING, logger="cerebtorch"):
        for _ in range(3):
            results = {name: task.trial() for name, task in tasks.items()}
    for name in ("compiled", "grouped"):
        assert torch.equal(results[name].release_step, results["reference"].release_step)
        for w in ("w_exc", "w_inh"):                      # the drive's sums differ in order: rounding
            torch.testing.assert_close(getattr(tasks[name].learner, w), getattr(tasks["reference"].learner, w),
                                       rtol=1e-10, atol=1e-12)
    said = _said(caplog, "purkinje.ab_spontaneous")
    assert len(said) == 2 and all("\n" not in s and "reference rule" in s for s in said)   # once per backend
    assert {"'compiled'" in s for s in said} == {True, False}


def test_rate_mode_on_the_compiled_backend_drives_the_pcs_by_grouped_products_and_says_so(caplog):
    cfg = dict(dtype="float64", encoding=EncodingParams(mode="rate"))
    compiled = ThrowingTask(ThrowingConfig(**cfg, backend="compiled"), n_learners=2, seed=4)
    grouped = ThrowingTask(ThrowingConfig(**cfg, backend="grouped"), n_learners=2, seed=4)
    with caplog.at_level(logging.WARNING, logger="cerebtorch"):
        for _ in range(3):
            a, b = compiled.trial(), grouped.trial()
            assert torch.equal(a.release_step, b.release_step) and torch.equal(a.spikes, b.spikes)
    said = _said(caplog, "encoding.mode")
    assert len(said) == 1 and "grouped products" in said[0]
