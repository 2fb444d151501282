"""The event-driven PC drive over several swings in one kernel call: each learner's drive is the
dense product of its swing's traces and its own weights (float64, from the traces the encoder
made, not from the spike lists), whatever the order in which learners and swings are laid out."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from cerebtorch.network.purkinje import event_drive, normalised, pack_swing_events, purkinje_drive
from cerebtorch.task.throwing import ThrowingConfig, ThrowingTask

pytestmark = pytest.mark.usefixtures("one_thread")


def _swings_and_learner():
    task = ThrowingTask(ThrowingConfig(), n_learners=5, seed=9)
    for _ in range(8):                                   # some learning, so the weights differ
        task.trial()
    task.gain_level.copy_(torch.tensor([0, 4, 4, 9, 0]))  # three swings, their learners interleaved
    groups = task.learner.groups(task.swing_batch())
    assert len(groups) == 3
    return task, groups


def _pack(groups):
    return pack_swing_events([(*s.events, *s.active_fibres(), s.inv_norm_granule, s.inv_norm_stellate)
                              for s, _ in groups])


def test_one_call_over_several_swings_is_each_learners_dense_product():
    task, groups = _swings_and_learner()
    learner = task.learner
    decay = math.exp(-task.config.dt_s / task.config.encoding.trace_tau_s)
    order = [3, 0, 4, 1, 2]                              # learners in no particular order
    swing_of_learner = {int(b): g for g, (_, idx) in enumerate(groups) for b in idx}
    out = torch.full((5, groups[0][0].t_s.shape[0], learner.n_purkinje), float("nan"))
    event_drive(_pack(groups), (np.array(order), np.array([swing_of_learner[b] for b in order])),
                (learner.w_exc, learner.w_inh), (learner.gain_exc, learner.gain_inh, learner.bias), decay,
                learner.purkinje.normalise, out)
    assert learner.purkinje.normalise
    for swing, idx in groups:
        dense = purkinje_drive(swing.granule.double().expand(len(idx), -1, -1),
                               swing.stellate.double().expand(len(idx), -1, -1),
                               learner.w_exc[idx].double(), learner.w_inh[idx].double(), learner.purkinje)
        torch.testing.assert_close(out[idx].double(), dense, rtol=1e-5, atol=1e-5)
    assert torch.isfinite(out).all()                     # every learner's drive was written
    # the normaliser the kernel was handed is the dense one's (the traces' own norm per step)
    swing = groups[0][0]
    torch.testing.assert_close(normalised(swing.granule.double()[None])[0],
                               swing.granule.double() * swing.inv_norm_granule.double()[:, None])


def test_packing_does_not_change_a_learners_drive():
    """One call over all swings gives, bit for bit, what one call per swing gives."""
    task, groups = _swings_and_learner()
    learner = task.learner
    args = ((learner.w_exc, learner.w_inh), (learner.gain_exc, learner.gain_inh, learner.bias), 0.97, True)
    T = groups[0][0].t_s.shape[0]
    together, apart = torch.empty(5, T, learner.n_purkinje), torch.empty(5, T, learner.n_purkinje)
    learners = np.concatenate([idx.numpy() for _, idx in groups])
    event_drive(_pack(groups), (learners, np.repeat(np.arange(3), [len(i) for _, i in groups])), *args, together)
    for g in range(3):
        idx = groups[g][1].numpy()
        event_drive(_pack(groups[g:g + 1]), (idx, np.zeros(len(idx), np.int64)), *args, apart)
    assert torch.equal(together, apart)


def test_pack_rejects_swings_of_different_lengths_and_drive_mismatched_learners():
    task, groups = _swings_and_learner()
    s = groups[0][0]
    short = type(s.events[0])(s.events[0].ptr[:-1], s.events[0].index)
    with pytest.raises(ValueError, match="same number of steps"):
        pack_swing_events([(*s.events, *s.active_fibres(), s.inv_norm_granule, s.inv_norm_stellate),
                           (short, s.events[1], *s.active_fibres(), s.inv_norm_granule, s.inv_norm_stellate)])
    learner = task.learner
    with pytest.raises(ValueError, match="one swing per learner"):
        event_drive(_pack(groups), (np.arange(3), np.zeros(2, np.int64)), (learner.w_exc, learner.w_inh),
                    (learner.gain_exc, learner.gain_inh, learner.bias), 0.9, True, torch.empty(5, 500, 6))


def test_a_kept_layout_serves_a_later_trial_whose_swings_it_holds():
    """The learner keeps its swings' layout and reuses it for a trial with a subset of those
    swings in another order (positions map each group to its swing there); the drive is then
    what a fresh layout gives, bit for bit."""
    task, groups = _swings_and_learner()
    learner = task.learner
    learner.drive(groups)
    kept, _ = learner._swing_events(groups)
    task.gain_level.copy_(torch.tensor([9, 9, 0, 0, 9]))         # two of the three swings, 9's first
    later = learner.groups(task.swing_batch())
    layout, positions = learner._swing_events(later)
    assert layout is kept and len(later) == 2
    swings_then = [s for s, _ in groups]
    assert [swings_then[p] for p in positions] == [s for s, _ in later]
    reused = learner.drive(later).clone()
    learner.clear_cache()                                         # no kept layout: laid out anew
    fresh = learner.drive(learner.groups(task.swing_batch()))
    assert torch.equal(reused, fresh)
    with pytest.raises(ValueError, match="swing_of must index"):
        event_drive(layout, (np.arange(2), np.array([0, 3])), (learner.w_exc, learner.w_inh),
                    (learner.gain_exc, learner.gain_inh, learner.bias), 0.9, True, torch.empty(5, 500, 6))
