"""The learner contract: what the task relies on of every :class:`~cerebtorch.learners.base.LearnerParams`.

Each check takes the params class (built with its defaults, on the paper's task in float64) and
raises AssertionError naming what does not hold: a frozen dataclass that builds its learner; a
``class_path`` config that reads back equal; a release distribution over the swing as the task
checks it every trial (:mod:`cerebtorch.learners.output_checks`); feedback limited to
``observes``; learners independent of their batch; a resume from ``state_dict()`` equal to going
on; per-learner views for the loggers; a NaN in per-learner state reported by ``finite()``.
"""

from __future__ import annotations

import copy
import dataclasses

import torch

from cerebtorch.learners.base import Learner
from cerebtorch.learners.output_checks import ROW_SUM_TOLERANCE, check_distribution, release_output
from cerebtorch.plugins import class_path
from cerebtorch.task.batch import Feedback
from cerebtorch.task.config_io import config_from_dict, config_to_dict
from cerebtorch.task.throwing import ThrowingConfig, ThrowingTask


def _config(cls) -> ThrowingConfig:
    return ThrowingConfig(learner=cls(), dtype="float64")


def params_are_frozen_dataclasses_that_build_their_learner(cls) -> None:
    params = cls()
    assert dataclasses.is_dataclass(params), "the params class is not a dataclass"
    try:
        setattr(params, "x", 1)
    except dataclasses.FrozenInstanceError:
        pass
    else:
        raise AssertionError("the params dataclass is not frozen (@dataclass(frozen=True))")
    config = _config(cls)
    learner = params.build(config.task_spec(), 3, 0, "cpu")
    assert isinstance(learner, Learner), f"build() gave a {type(learner).__name__}, not a Learner"
    assert isinstance(learner, cls.learner_class), "build() does not give the class's learner_class"
    assert set(learner.observes) <= set(Feedback._fields), \
        f"observes {learner.observes} names fields Feedback does not have ({Feedback._fields})"


def config_names_the_learner_by_class_path_and_reads_back_equal(cls) -> None:
    config = _config(cls)
    data = config_to_dict(config)
    assert data["learner"]["class_path"] == class_path(cls), "the config does not name the class by class_path"
    assert config_from_dict(data) == config, "the config does not read back equal to itself"


def release_distribution_covers_the_swing(cls) -> None:
    task = ThrowingTask(_config(cls), n_learners=3, seed=0)
    for _ in range(3):
        task.trial()
    batch = task.swing_batch()
    p, _ = release_output(task.learner, batch, int(task.trial_count))     # the run-time check, as data
    check_distribution(task.learner, p, None, int(task.trial_count))
    assert bool((p >= 0).all()) and bool(((p.sum(-1) - 1).abs() <= ROW_SUM_TOLERANCE).all())


def feedback_holds_only_what_the_learner_observes(cls) -> None:
    task = ThrowingTask(_config(cls), n_learners=2, seed=1)
    seen: list[Feedback] = []
    learn = task.learner.learn

    def spy(batch, context, release_time_s, feedback):
        seen.append(feedback)
        return learn(batch, context, release_time_s, feedback)

    task.learner.learn = spy
    task.trial()
    assert len(seen) == 1, "learn was not called once per trial"
    for name in Feedback._fields:
        value = getattr(seen[0], name)
        assert (value is not None) == (name in task.learner.observes), \
            f"feedback.{name} is {'given' if value is not None else 'withheld'} against observes"


def a_learner_does_not_depend_on_its_batch(cls) -> None:
    """Learner 2 of a batch of three is the lone learner seeded seed + 2."""
    batch_independence(_config(cls))


def resume_from_the_state_dict_equals_going_on(cls) -> None:
    resume_equals_going_on(_config(cls))


def batch_independence(config: ThrowingConfig) -> None:
    """:func:`a_learner_does_not_depend_on_its_batch` for the learner of ``config``."""
    big, one = ThrowingTask(config, n_learners=3, seed=4), ThrowingTask(config, n_learners=1, seed=6)
    for k in range(4):
        rb, r1 = big.trial(), one.trial()
        assert torch.equal(rb.release_step[2:], r1.release_step), f"trial {k}: learner 2 of 3 differs from alone"
        torch.testing.assert_close(rb.height_at_wall_m[2:], r1.height_at_wall_m, rtol=1e-9, atol=1e-12)


def resume_equals_going_on(config: ThrowingConfig) -> None:
    """:func:`resume_from_the_state_dict_equals_going_on` for the learner of ``config``."""
    a = ThrowingTask(config, n_learners=2, seed=5)
    for _ in range(3):
        a.trial()
    b = ThrowingTask(config, n_learners=2, seed=5)
    b.load_state_dict(copy.deepcopy(a.state_dict()))
    for k in range(3):
        ra, rb = a.trial(), b.trial()
        assert torch.equal(ra.release_time_s, rb.release_time_s), f"trial {k} after the resume differs"
        assert torch.equal(ra.window_hit, rb.window_hit), f"trial {k} after the resume differs"


def the_loggers_views_are_per_learner(cls) -> None:
    task = ThrowingTask(_config(cls), n_learners=3, seed=0)
    r = task.trial()
    finite = task.learner.finite()
    assert finite.shape == (3,) and finite.dtype == torch.bool and bool(finite.all()), "finite() is not (B,) bool"
    for name, w in task.learner.weight_histograms().items():
        assert w.shape[0] == 3, f"weight_histograms()[{name!r}] is not per learner"
    assert all(w.shape[0] == 3 for w in task.learner.synaptic_weights()), "synaptic_weights() not per learner"
    if r.spikes is not None:
        assert r.spikes.shape[:2] == (3, task.swing_batch().t_s.shape[0]), "trial_spikes is not (B, T, n_cells)"
        assert r.spikes.shape[-1] == len(task.learner.cell_names()), "cell_names() does not name every cell"
    snap = task.learner.snapshot(task.swing_batch(), 2)
    assert snap["release_probability"].shape[0] == 2, "snapshot(batch, 2) is not of the first 2 learners"


def a_learner_turned_non_finite_is_reported(cls) -> None:
    """The default ``finite`` (or the learner's own) sees a NaN in a per-learner floating tensor."""
    from cerebtorch.testing import NotApplicable

    task = ThrowingTask(_config(cls), n_learners=2, seed=0)
    tensors = [t for t in list(task.learner.parameters()) + list(task.learner.buffers())
               if t.is_floating_point() and t.dim() >= 1 and t.shape[0] == 2]
    if not tensors:
        raise NotApplicable("the learner holds no per-learner floating tensor")
    with torch.no_grad():
        tensors[0][1].view(-1)[0] = float("nan")
    assert task.learner.finite().tolist() == [True, False], "finite() does not see learner 1's NaN"


CHECKS = [(f.__name__, f) for f in (
    params_are_frozen_dataclasses_that_build_their_learner, config_names_the_learner_by_class_path_and_reads_back_equal,
    release_distribution_covers_the_swing, feedback_holds_only_what_the_learner_observes,
    a_learner_does_not_depend_on_its_batch, resume_from_the_state_dict_equals_going_on,
    the_loggers_views_are_per_learner, a_learner_turned_non_finite_is_reported)]
"""every learner check, in order"""
