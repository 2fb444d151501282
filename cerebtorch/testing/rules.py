"""The plasticity-rule contract: a :class:`~cerebtorch.learners.rules.RuleParams` plugged into the
cerebellar learner keeps its weights finite and within their bounds [0, 1], and the learner keeps
the learner contract (:mod:`cerebtorch.testing.learners`) with it."""

from __future__ import annotations

import dataclasses

import torch

from cerebtorch.learners.cerebellar import CerebellarParams
from cerebtorch.task.throwing import ThrowingConfig, ThrowingTask


def rule_params_are_a_frozen_dataclass(cls) -> None:
    params = cls()
    assert dataclasses.is_dataclass(params), "the rule's params class is not a dataclass"
    try:
        setattr(params, "x", 1)
    except dataclasses.FrozenInstanceError:
        return
    raise AssertionError("the rule's params dataclass is not frozen (@dataclass(frozen=True))")


def every_rule_keeps_the_weights_bounded_and_finite(cls) -> None:
    task = ThrowingTask(ThrowingConfig(learner=CerebellarParams(rule=cls())), n_learners=3, seed=2)
    for _ in range(6):
        task.trial()
    for name in ("w_exc", "w_inh"):
        w = getattr(task.learner, name)
        assert bool(torch.isfinite(w).all()), f"{name} is not finite after 6 trials"
        assert float(w.min()) >= 0.0 and float(w.max()) <= 1.0, \
            f"{name} left [0, 1] after 6 trials ({float(w.min()):.4g} .. {float(w.max()):.4g})"


def the_learner_with_this_rule_resumes_and_is_independent_of_its_batch(cls) -> None:
    """The learner contract's batch and resume checks, with this rule."""
    from cerebtorch.testing.learners import batch_independence, resume_equals_going_on

    config = ThrowingConfig(learner=CerebellarParams(rule=cls()), dtype="float64")
    batch_independence(config)
    resume_equals_going_on(config)


CHECKS = [(f.__name__, f) for f in (rule_params_are_a_frozen_dataclass, every_rule_keeps_the_weights_bounded_and_finite,
                                    the_learner_with_this_rule_resumes_and_is_independent_of_its_batch)]
"""every rule check, in order"""
