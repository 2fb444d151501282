"""Several target heights: per-target curriculum, the height on the mossy fibres, batch independence."""

from __future__ import annotations

import math

import pytest
import torch

from cerebtorch.physics.target import Outcome
from cerebtorch.studies.heights import heights_config
from cerebtorch.task.targets import TargetHeights
from cerebtorch.task.throwing import ThrowingConfig, ThrowingTask, release_window
from cerebtorch.validation import ConfigError

pytestmark = pytest.mark.usefixtures("one_thread")

FIELDS = ("release_time_s", "outcome", "gain_level", "window_half_width_m", "target_height_m")


def test_one_height_in_the_set_is_the_paper_task_with_that_target():
    """targets.heights_m = [h] draws nothing: the same trials as target.height_m = h."""
    from cerebtorch.physics.target import TargetParams

    a = ThrowingTask(ThrowingConfig(targets=TargetHeights(heights_m=[3.5])), n_learners=2, seed=4)
    b = ThrowingTask(ThrowingConfig(target=TargetParams(height_m=3.5)), n_learners=2, seed=4)
    for _ in range(5):
        ra, rb = a.trial(), b.trial()
        for name in FIELDS:
            assert torch.equal(getattr(ra, name), getattr(rb, name)), name


def test_each_throw_is_judged_against_its_own_target():
    """hit <=> the ball crosses the wall within the radius of the trial's own target (a law of the
    task, checked on every row), and every height of the set is aimed at."""
    task = ThrowingTask(heights_config(), n_learners=6, seed=0)
    seen = set()
    for _ in range(8):
        r = task.trial()
        reached = (r.outcome == int(Outcome.HIT)) | (r.outcome == int(Outcome.TOO_HIGH)) | (
            r.outcome == int(Outcome.TOO_LOW))
        inside = (r.height_at_wall_m - r.target_height_m).abs() <= 0.25
        assert torch.equal(r.hit, reached & inside)
        seen |= set(r.target_height_m.tolist())
    assert seen == {2.0, 3.0, 4.0}


def test_the_curriculum_moves_only_the_slot_of_the_trials_target():
    """Window x 0.9 on a window hit, x 1.1 on a miss, gain level +1 on a too-high throw, in the
    slot of the height the trial aimed at; the other slots stay as they were."""
    task = ThrowingTask(heights_config(), n_learners=4, seed=1)
    for _ in range(10):
        widths, levels = task.half_widths_m.clone(), task.gain_levels.clone()
        r = task.trial()
        slot = torch.tensor([[2.0, 3.0, 4.0].index(h) for h in r.target_height_m.tolist()])
        for b in range(4):
            k = int(slot[b])
            factor = 0.9 if bool(r.window_hit[b]) else 1.1
            expected = min(max(float(widths[b, k]) * factor, 0.25), 10.0)
            assert float(task.half_widths_m[b, k]) == pytest.approx(expected, rel=1e-12)
            assert int(task.gain_levels[b, k]) == int(levels[b, k]) + int(r.too_high[b])
            others = [j for j in range(3) if j != k]
            assert torch.equal(task.half_widths_m[b, others], widths[b, others])
            assert torch.equal(task.gain_levels[b, others], levels[b, others])


def test_per_trial_heights_are_uniform_over_the_set():
    """The slot is floor(K u) of a uniform u from the learner's stream: each of K heights has
    probability 1/K (chi-square over 3000 draws, 2 dof, p > 0.001)."""
    targets = TargetHeights(heights_m=[2.0, 3.0, 4.0], per="trial")
    g = torch.Generator().manual_seed(0)
    _, slot = targets.pick(torch.rand(3000, generator=g, dtype=torch.float64), 3.0)
    counts = torch.bincount(slot, minlength=3).double()
    chi2 = float(((counts - 1000.0) ** 2 / 1000.0).sum())
    assert chi2 < 13.8


def test_a_range_splits_into_slots_and_draws_inside_it():
    targets = TargetHeights(range_m=(2.0, 4.0), range_slots=4)
    u = torch.tensor([0.0, 0.249, 0.25, 0.999], dtype=torch.float64)
    height, slot = targets.pick(u, 3.0)
    torch.testing.assert_close(height, 2.0 + 2.0 * u)
    assert slot.tolist() == [0, 0, 1, 3]


def test_a_learner_does_not_depend_on_its_batch_with_per_trial_heights():
    cfg = heights_config()
    batch = ThrowingTask(cfg, n_learners=3, seed=7)
    singles = [ThrowingTask(cfg, n_learners=1, seed=7 + b) for b in range(3)]
    for _ in range(6):
        rb = batch.trial()
        for b, task in enumerate(singles):
            rs = task.trial()
            for name in FIELDS:
                assert torch.equal(getattr(rb, name)[b:b + 1], getattr(rs, name)), (b, name)


def test_height_tuned_granule_cells_fire_for_their_own_height():
    """The (height, theta) granule cells centred on the trial's height carry almost all of that grid's
    activity; cells centred 1 m away overlap at exp(-2) of the peak drive, so they fire far less."""
    task = ThrowingTask(heights_config(per="learner"), n_learners=1, seed=0)
    enc = task.config.encoding
    offset = sum(g.n_cells for g in enc.granule_grids[:5])            # the paper's five grids first
    rows, cols = enc.granule_grids[5].shape                             # (height centres, theta centres)
    counts = {}
    for h in (2.0, 4.0):
        task.target_height_m.fill_(h)
        batch = task.swing_batch()
        swing = task.learner.swings.get(None, batch.t_s, batch.mossy[0], task.device)
        grid = swing.granule[:, offset:offset + rows * cols].sum(0).reshape(rows, cols).sum(1)
        counts[h] = grid                                                # activity per height centre
    centres = torch.linspace(1.5, 4.5, rows)
    own2, own4 = int(torch.argmin((centres - 2.0).abs())), int(torch.argmin((centres - 4.0).abs()))
    assert counts[2.0][own2] > 10 * counts[2.0][own4]
    assert counts[4.0][own4] > 10 * counts[4.0][own2]


def test_old_checkpoints_with_one_window_per_learner_still_load():
    task = ThrowingTask(ThrowingConfig(), n_learners=2, seed=0)
    task.trial()
    state = task.state_dict()
    old = {k: v for k, v in state.items() if k not in ("half_widths_m", "gain_levels", "target_height_m",
                                                         "target_slot")}
    old["half_width_m"], old["gain_level"] = state["half_widths_m"][:, 0], state["gain_levels"][:, 0]
    fresh = ThrowingTask(ThrowingConfig(), n_learners=2, seed=0)
    fresh.load_state_dict(old)
    assert torch.equal(fresh.half_width_m, task.half_width_m)
    assert torch.equal(fresh.gain_level, task.gain_level)
    assert torch.equal(fresh.target_height_m, torch.full((2,), 3.0, dtype=torch.float64))


@pytest.mark.parametrize("kwargs, field", [
    (dict(heights_m=[2.0], range_m=(1.0, 2.0)), "targets: give heights_m"),
    (dict(heights_m=[2.0, -1.0]), r"targets.heights_m\[1\] must be in \(0, 100\]"),
    (dict(heights_m=[2.0, 2.0]), "repeated"),
    (dict(range_m=(3.0, 2.0)), r"targets.range_m\[1\] must be in \(3, 100\]"),
    (dict(per="sometimes"), "targets.per must be one of"),
    (dict(range_m=(1.0, 2.0), range_slots=0), r"targets.range_slots must be an integer in \[1, 64\]"),
])
def test_bad_target_settings_name_the_field(kwargs, field):
    with pytest.raises(ConfigError, match=field):
        TargetHeights(**kwargs)


def test_the_window_analysis_takes_the_height():
    """release_window(config, alpha, h) == the window of a config whose target is at h."""
    from cerebtorch.physics.target import TargetParams

    cfg = ThrowingConfig()
    for h in (2.0, 4.0):
        a = release_window(cfg, 30.0, h)
        b = release_window(ThrowingConfig(target=TargetParams(height_m=h)), 30.0)
        assert a.intervals_s == b.intervals_s and math.isclose(a.target_height_m, h)


@pytest.mark.parametrize("targets", [TargetHeights(heights_m=[2.0, 3.0, 4.0]),
                                     TargetHeights(range_m=(2.0, 4.0), range_slots=4)], ids=["set", "range"])
def test_slot_of_recovers_the_slot_pick_assigned(targets):
    u = torch.rand(500, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    height, slot = targets.pick(u, 3.0)
    assert torch.equal(targets.slot_of(height, 3.0), slot)
    assert targets.slot_of(torch.tensor([9.0], dtype=torch.float64), 3.0).tolist() == [-1]
