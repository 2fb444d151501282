"""The release drift against distributions built by hand: a bump centred 1 ms after the committed
release drifts +1 ms; a trial that was not kept, or whose swing changed, gives NaN."""

from __future__ import annotations

import math

import torch

from cerebtorch.physics.swings import swing_times
from cerebtorch.task.drift import release_drift_s
from cerebtorch.task.throwing import ThrowingConfig, ThrowingTask

DT = 1e-3


class _Result:
    def __init__(self, **fields):
        self.target_height_m = None
        self.__dict__.update(fields)


def _bump(t_s, centre_s, sd_s=0.003, floor=0.02):
    centres = t_s + 0.5 * DT
    p = torch.exp(-0.5 * ((centres - centre_s[:, None]) / sd_s) ** 2)
    p = (1 - floor) * p / p.sum(-1, keepdim=True) + floor / t_s.shape[0]
    return p.to(torch.float64)


def test_a_bump_after_the_release_drifts_by_its_offset():
    t = swing_times(DT)
    release = torch.tensor([-0.05, 0.0, 0.1], dtype=torch.float64)
    prev = _Result(release_time_s=release, window_hit=torch.tensor([True, True, False]),
                   gain_level=torch.tensor([0, 2, 0]))
    now = _Result(release_probability=_bump(t, release + torch.tensor([0.001, -0.002, 0.0], dtype=torch.float64)),
                  gain_level=torch.tensor([0, 2, 0]))
    d = release_drift_s(prev, now, t, DT)
    assert abs(float(d[0]) - 0.001) < 5e-5 and abs(float(d[1]) + 0.002) < 5e-5     # the floor's pull is small
    assert math.isnan(float(d[2]))                                                   # not kept
    now.gain_level = torch.tensor([1, 2, 0])
    assert math.isnan(float(release_drift_s(prev, now, t, DT)[0]))                   # the swing changed


def test_the_task_reports_the_distribution_each_release_was_drawn_from():
    task = ThrowingTask(ThrowingConfig(), n_learners=2, seed=0)
    r = task.trial()
    p, _ = ThrowingTask(ThrowingConfig(), n_learners=2, seed=0).learner.release_probability(task.swing_batch())
    assert torch.equal(r.release_probability, p)          # untrained: both are the first trial's
