"""The compiled kernels' restriction to active fibres: which fibres count as active, their traces,
and that the LTP kernel leaves every synapse it must not change bit-for-bit as it was."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from cerebtorch.learners.ab_ltp import release_window
from cerebtorch.learners.cerebellar import CerebellarParams
from cerebtorch.learners.rules import AbPfLtpParams
from cerebtorch.network.plasticity import ltp_commit, pack_ltp_swings
from cerebtorch.task.throwing import NoiseParams, ThrowingConfig, ThrowingTask

pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.mark.parametrize("noise", [NoiseParams(), NoiseParams(sensory_sd=0.01)], ids=["cached", "one-off"])
def test_active_fibres_are_those_that_spike(noise):
    """G > 0 exactly for the fibres in the swing's spike lists (both populations), ascending,
    for a cached swing and for a one-off (noisy) one; made once per swing."""
    task = ThrowingTask(ThrowingConfig(noise=noise), n_learners=2, seed=4)
    swing, _ = task.learner.groups(task.swing_batch(task._draws()[1]))[0]
    for active, events in zip(swing.active_fibres(), swing.events):
        assert active.dtype == torch.int64
        assert np.array_equal(active.numpy(), np.unique(events.index)) and len(active) > 0
    assert swing.active_fibres() is swing.active_fibres()


def _task_with_learning(n: int = 4) -> ThrowingTask:
    # the paper's rule, whose LTP kernel this file checks; its learners here share one swing
    config = ThrowingConfig(learner=CerebellarParams(rule=AbPfLtpParams()))
    task = ThrowingTask(config, n_learners=n, seed=2)
    for _ in range(6):
        task.trial()
    return task


def test_active_traces_are_the_columns_of_fibres_with_positive_sums():
    task = _task_with_learning(2)
    swing, _ = task.learner.groups(task.swing_batch())[0]
    act_e, gran, act_i, stel = swing.active_traces()
    mask_e, mask_i = swing.G_exc > 0, swing.G_inh > 0
    assert 0 < len(act_e) < swing.G_exc.numel() and 0 < len(act_i) <= swing.G_inh.numel()
    assert torch.equal(act_e, torch.arange(mask_e.numel())[mask_e])
    assert torch.equal(gran, swing.granule[:, mask_e]) and torch.equal(stel, swing.stellate[:, mask_i])
    # the silent fibres' traces are zero throughout, so nothing is lost by leaving them out
    assert float(swing.granule[:, ~mask_e].abs().sum()) == 0.0
    rows = torch.tensor([3, 200, 499])
    assert torch.equal(swing.active_traces(rows)[1], swing.granule[rows][:, mask_e])
    assert swing.active_traces()[1] is gran              # a held swing keeps them


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_one_off_active_traces_are_the_full_traces_columns(dtype):
    """A one-off swing rebuilds only the active fibres' traces in a window: the columns of its
    full rebuilt traces at those steps, bit for bit (the same float64 sums, cast as torch casts),
    and the silent fibres' columns of the full traces are zero."""
    task = ThrowingTask(ThrowingConfig(dtype=dtype, noise=NoiseParams(sensory_sd=0.01)), n_learners=2, seed=4)
    swing, _ = task.learner.groups(task.swing_batch(task._draws()[1]))[0]
    assert not swing.holds_traces
    rows = torch.tensor([0, 120, 121, 260, 499])
    act_e, gran, act_i, stel = swing.active_traces(rows)
    assert gran.dtype == stel.dtype == getattr(torch, dtype) and gran.shape == (5, len(act_e))
    full_e, full_i = swing.granule[rows], swing.stellate[rows]     # rebuilt in full from here on
    assert float(gran.abs().sum()) > 0
    assert torch.equal(gran, full_e[:, act_e]) and torch.equal(stel, full_i[:, act_i])
    silent = torch.ones(full_e.shape[1], dtype=torch.bool)
    silent[act_e] = False
    assert float(full_e[:, silent].abs().sum()) == 0.0


def test_ltp_kernel_writes_only_kept_synapses_of_active_fibres():
    """Synapses of silent fibres and of PCs whose change is discarded are left as they were (bit
    for bit), and the kept ones are the instar update computed here in float64 from its formula."""
    task = _task_with_learning(4)
    learner = task.learner
    swing, idx = learner.groups(task.swing_batch())[0]
    release = swing.t_s[0] + torch.tensor([0.05, 0.12, 0.2, 0.31], dtype=torch.float64)[: len(idx)]
    rows, e = release_window(learner, swing, release)
    keep = torch.ones(learner.n_learners, learner.n_purkinje, dtype=torch.bool)
    keep[0, 0] = keep[1, 2:] = False
    w_exc, w_inh = learner.w_exc.clone(), learner.w_inh.clone()
    before_e, before_i = w_exc.clone(), w_inh.clone()
    a0, dt = learner.purkinje.ab_spontaneous, task.config.dt_s
    swings = pack_ltp_swings([(*swing.active_traces(), swing.G_exc, swing.A_exc, swing.G_inh, swing.A_inh)],
                             w_exc.dtype)
    ltp_commit(swings, (idx.numpy(), np.zeros(len(idx), np.int64)), (rows, e), (w_exc, w_inh),
               (learner.rate_exc, learner.rate_inh), keep, a0, dt)
    silent_e, silent_i = swing.G_exc <= 0, swing.G_inh <= 0
    assert torch.equal(w_exc[:, silent_e], before_e[:, silent_e])
    assert torch.equal(w_inh[:, silent_i], before_i[:, silent_i])
    for b in idx.tolist():
        for j in range(learner.n_purkinje):
            if not keep[b, j]:
                assert torch.equal(w_exc[b, :, j], before_e[b, :, j]) and torch.equal(w_inh[b, :, j], before_i[b, :, j])
    # the kept change from the rule's formula, float64: w + min(rate G, 1) (A / G - w), clipped
    G = swing.G_exc.double()
    burst = dt * torch.einsum("bl,bln->bn", e.double(), swing.granule.double()[rows])
    A = torch.cat([(a0 * G + (1 - a0) * burst)[..., None],
                   swing.A_exc.double()[None].expand(len(idx), -1, -1)], -1)          # (n, n_gc, n_pc)
    kappa = torch.clamp(learner.rate_exc.double() * G[:, None], max=1.0)
    want = (before_e.double() + kappa * (A / G.clamp(min=1e-30)[:, None] - before_e.double())).clamp(0, 1)
    active = ~silent_e
    for b in idx.tolist():
        for j in range(learner.n_purkinje):
            if keep[b, j]:
                torch.testing.assert_close(w_exc[b, active, j].double(), want[b, active, j], rtol=0, atol=2e-6)
    assert not torch.equal(w_exc, before_e)                # something was learned


def test_ltp_kernel_reports_which_learners_it_wrote_non_finite_and_advances_the_versions():
    """A NaN release command for one learner makes its kept synapses NaN: the kernel's verdict is
    False for that learner alone (as torch.isfinite of what it wrote says), and the weights'
    version counters move as a torch op's would (the learner's finiteness memo keys on them)."""
    task = _task_with_learning(4)
    learner = task.learner
    swing, idx = learner.groups(task.swing_batch())[0]
    release = swing.t_s[0] + torch.tensor([0.05, 0.12, 0.2, 0.31], dtype=torch.float64)[: len(idx)]
    rows, e = release_window(learner, swing, release)
    assert len(idx) >= 2
    e = e.clone()
    e[1] = float("nan")
    keep = torch.ones(learner.n_learners, learner.n_purkinje, dtype=torch.bool)
    w_exc, w_inh = learner.w_exc.clone(), learner.w_inh.clone()
    versions = (w_exc._version, w_inh._version)
    swings = pack_ltp_swings([(*swing.active_traces(), swing.G_exc, swing.A_exc, swing.G_inh, swing.A_inh)],
                             w_exc.dtype)
    verdict = ltp_commit(swings, (idx.numpy(), np.zeros(len(idx), np.int64)), (rows, e), (w_exc, w_inh),
                         (learner.rate_exc, learner.rate_inh), keep, learner.purkinje.ab_spontaneous,
                         task.config.dt_s)
    by_torch = torch.isfinite(w_exc[idx]).flatten(1).all(1) & torch.isfinite(w_inh[idx]).flatten(1).all(1)
    assert verdict.dtype == torch.bool and torch.equal(verdict, by_torch)
    assert verdict.tolist() == [k != 1 for k in range(len(idx))]
    assert w_exc._version > versions[0] and w_inh._version > versions[1]


def test_ltp_kernel_over_several_swings_is_the_per_swing_kernel():
    """One call over three swings (learners interleaved, a held swing's A a transposed view read
    in place) writes what one call per swing writes, bit for bit; bad arguments are refused."""
    task = _task_with_learning(5)
    learner = task.learner
    task.gain_level.copy_(torch.tensor([0, 4, 4, 9, 0]))
    groups = learner.groups(task.swing_batch())
    assert len(groups) == 3 and any(not s.A_exc.is_contiguous() for s, _ in groups)
    keep = torch.ones(learner.n_learners, learner.n_purkinje, dtype=torch.bool)
    keep[1, 0] = keep[3, 2] = False
    a0, dt = learner.purkinje.ab_spontaneous, task.config.dt_s
    inputs = [(*s.active_traces(), s.G_exc, s.A_exc, s.G_inh, s.A_inh) for s, _ in groups]
    packed = pack_ltp_swings(inputs, learner.w_exc.dtype)
    windows = [release_window(learner, s, s.t_s[0] + 0.05 * (1 + torch.arange(len(idx), dtype=torch.float64)))
               for s, idx in groups]
    together = (learner.w_exc.clone(), learner.w_inh.clone())
    order = [2, 0, 1]                                        # swings in another order than the groups'
    learners = np.concatenate([groups[g][1].numpy() for g in order])
    ltp_commit(packed, (learners, np.repeat(order, [len(groups[g][1]) for g in order])),
               (torch.cat([windows[g][0] for g in order]), torch.cat([windows[g][1] for g in order])),
               together, (learner.rate_exc, learner.rate_inh), keep, a0, dt)
    apart = (learner.w_exc.clone(), learner.w_inh.clone())
    for g, (_, idx) in enumerate(groups):
        ltp_commit(pack_ltp_swings(inputs[g:g + 1], learner.w_exc.dtype), (idx.numpy(), np.zeros(len(idx), np.int64)),
                   windows[g], apart, (learner.rate_exc, learner.rate_inh), keep, a0, dt)
    assert torch.equal(together[0], apart[0]) and torch.equal(together[1], apart[1])
    assert not torch.equal(together[0], learner.w_exc)       # something was learned
    rows, e = windows[0]
    idx = groups[0][1].numpy()
    with pytest.raises(ValueError, match="swing_of must index"):
        ltp_commit(pack_ltp_swings(inputs[:1], learner.w_exc.dtype), (idx, np.ones(len(idx), np.int64)), (rows, e),
                   apart, (learner.rate_exc, learner.rate_inh), keep, a0, dt)
    with pytest.raises(ValueError, match="like the weights"):
        pack_ltp_swings([tuple(x.double() if x.is_floating_point() else x for x in inputs[0])], learner.w_exc.dtype)
    with pytest.raises(ValueError, match="laid out for torch.float64"):
        ltp_commit(pack_ltp_swings([tuple(x.double() if x.is_floating_point() else x for x in inputs[0])],
                                   torch.float64), (idx, np.zeros(len(idx), np.int64)), (rows, e), apart,
                   (learner.rate_exc, learner.rate_inh), keep, a0, dt)
