"""The learner protocol, held by every learner and every plasticity rule the package defines.

The learners are found, not listed: every concrete :class:`LearnerParams` subclass of the
package and of the modules in ``extension/`` beside this file (a learner written outside the
package), so a new learner is tested here without editing this file. Each is checked against what the task relies on: a release
distribution over the swing, feedback limited to what it observes, learners independent of their
batch, a checkpoint that resumes exactly, finite-state reporting and the loggers' views.
"""

from __future__ import annotations

import copy
import dataclasses
import importlib
import sys
from pathlib import Path

import pytest
import torch

from cerebtorch.learners.base import Learner, LearnerParams
from cerebtorch.learners.cerebellar import CerebellarParams
from cerebtorch.learners.rules import RuleParams
from cerebtorch.plugins import class_path, import_package, subclasses
from cerebtorch.task.batch import Feedback
from cerebtorch.task.config_io import config_from_dict, config_to_dict
from cerebtorch.task.throwing import ThrowingConfig, ThrowingTask

EXTENSION = Path(__file__).parent / "extension"
if str(EXTENSION) not in sys.path:
    sys.path.insert(0, str(EXTENSION))
import_package("cerebtorch.learners")
for _module in sorted(EXTENSION.glob("*.py")):
    importlib.import_module(_module.stem)
LEARNERS = [cls for cls in subclasses(LearnerParams) if "learner_class" in vars(cls)]
RULES = [cls for cls in subclasses(RuleParams) if "rule_class" in vars(cls)]

pytestmark = pytest.mark.usefixtures("one_thread")


def test_the_package_learners_and_rules_are_found():
    names = {cls.__name__ for cls in LEARNERS}
    assert {"CerebellarParams", "GradientParams", "ReinforceParams", "ReleaseMemoryParams"} <= names
    assert {"AbPfLtpParams", "CfLtdParams"} <= {cls.__name__ for cls in RULES}


@pytest.fixture(params=LEARNERS, ids=lambda cls: cls.__name__)
def config(request) -> ThrowingConfig:
    return ThrowingConfig(learner=request.param(), dtype="float64")


def test_params_are_frozen_dataclasses_that_build_their_learner(config):
    params = config.learner
    assert dataclasses.is_dataclass(params)
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(params, "x", 1)
    learner = params.build(config.task_spec(), 3, 0, "cpu")
    assert isinstance(learner, Learner) and isinstance(learner, params.learner_class)
    assert set(learner.observes) <= set(Feedback._fields)


def test_a_config_names_the_learner_by_class_path_and_reads_back_equal(config):
    data = config_to_dict(config)
    assert data["learner"]["class_path"] == class_path(type(config.learner))
    assert config_from_dict(data) == config


def test_release_distribution_covers_the_swing(config):
    task = ThrowingTask(config, n_learners=3, seed=0)
    for _ in range(3):
        task.trial()
    batch = task.swing_batch()
    p, _ = task.learner.release_probability(batch)
    assert p.shape == (3, batch.t_s.shape[0]) and p.dtype == torch.float64
    assert bool((p >= 0).all())
    torch.testing.assert_close(p.sum(-1), torch.ones(3, dtype=torch.float64), rtol=0, atol=1e-9)


def test_feedback_holds_only_what_the_learner_observes(config):
    task = ThrowingTask(config, n_learners=2, seed=1)
    seen: list[Feedback] = []
    learn = task.learner.learn

    def spy(batch, context, release_time_s, feedback):
        seen.append(feedback)
        return learn(batch, context, release_time_s, feedback)

    task.learner.learn = spy
    task.trial()
    for name in Feedback._fields:
        value = getattr(seen[0], name)
        assert (value is not None) == (name in task.learner.observes), name


def test_a_learner_does_not_depend_on_its_batch(config):
    """Learner 2 of a batch of three is the lone learner seeded seed + 2."""
    big, one = ThrowingTask(config, n_learners=3, seed=4), ThrowingTask(config, n_learners=1, seed=6)
    for _ in range(4):
        rb, r1 = big.trial(), one.trial()
        assert torch.equal(rb.release_step[2:], r1.release_step)
        torch.testing.assert_close(rb.height_at_wall_m[2:], r1.height_at_wall_m, rtol=1e-9, atol=1e-12)


def test_resume_from_the_state_dict_equals_going_on(config):
    a = ThrowingTask(config, n_learners=2, seed=5)
    for _ in range(3):
        a.trial()
    b = ThrowingTask(config, n_learners=2, seed=5)
    b.load_state_dict(copy.deepcopy(a.state_dict()))
    for _ in range(3):
        ra, rb = a.trial(), b.trial()
        assert torch.equal(ra.release_time_s, rb.release_time_s)
        assert torch.equal(ra.window_hit, rb.window_hit)


def test_the_loggers_views_are_per_learner(config):
    task = ThrowingTask(config, n_learners=3, seed=0)
    r = task.trial()
    finite = task.learner.finite()
    assert finite.shape == (3,) and finite.dtype == torch.bool and bool(finite.all())
    for name, w in task.learner.weight_histograms().items():
        assert w.shape[0] == 3, name
    assert all(w.shape[0] == 3 for w in task.learner.synaptic_weights())
    if r.spikes is not None:
        assert r.spikes.shape[:2] == (3, task.swing_batch().t_s.shape[0])
        assert r.spikes.shape[-1] == len(task.learner.cell_names())
    snap = task.learner.snapshot(task.swing_batch(), 2)
    assert snap["release_probability"].shape[0] == 2


def test_a_learner_turned_non_finite_is_reported():
    """The default ``finite`` sees a NaN in any per-learner floating tensor of the learner."""
    for cls in LEARNERS:
        task = ThrowingTask(ThrowingConfig(learner=cls()), n_learners=2, seed=0)
        tensors = [t for t in list(task.learner.parameters()) + list(task.learner.buffers())
                   if t.is_floating_point() and t.dim() >= 1 and t.shape[0] == 2]
        if not tensors:
            continue
        with torch.no_grad():
            tensors[0][1].view(-1)[0] = float("nan")
        assert task.learner.finite().tolist() == [True, False], cls.__name__


@pytest.mark.parametrize("rule", RULES, ids=lambda cls: cls.__name__)
def test_every_rule_keeps_the_weights_bounded_and_finite(rule):
    task = ThrowingTask(ThrowingConfig(learner=CerebellarParams(rule=rule())), n_learners=3, seed=2)
    for _ in range(6):
        task.trial()
    for w in (task.learner.w_exc, task.learner.w_inh):
        assert bool(torch.isfinite(w).all()) and float(w.min()) >= 0.0 and float(w.max()) <= 1.0
