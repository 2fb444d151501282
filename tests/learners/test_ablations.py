"""The cerebellar ablations differ from the full model in the documented way.

- ``rule: CfLtdParams`` (classic Marr-Albus): the release PC's excitatory PF weights start
  at 1 and only ever decrease, and only on trials with a CF error (a miss of the target window);
  its inhibitory weights never change; no AB LTP on it.
- ``rule: AbPfLtpParams(cf_forgets=False)``: the release PC keeps the AB-LTP change of a miss too.
- full model: a miss leaves the release PC's weights bit-for-bit unchanged, a window hit changes them.
In all three the state PCs learn from every throw.
"""

from __future__ import annotations

import pytest
import torch

from cerebtorch.learners.cerebellar import CerebellarParams
from cerebtorch.learners.rules import AbPfLtpParams, CfLtdParams, RuleParams
from cerebtorch.task.throwing import ThrowingConfig, ThrowingTask


pytestmark = pytest.mark.usefixtures("one_thread")


def trials(rule: RuleParams, n: int, B: int = 4, seed: int = 0):
    """[(window_hit (B,), release w_exc before, after, w_inh before, after, state w before, after)]."""
    task = ThrowingTask(ThrowingConfig(learner=CerebellarParams(rule=rule)), n_learners=B, seed=seed)
    L = task.learner
    out = []
    for _ in range(n):
        we, wi, ws = L.w_exc[..., 0].clone(), L.w_inh[..., 0].clone(), L.w_exc[..., 1:].clone()
        r = task.trial()
        out.append((r.window_hit, we, L.w_exc[..., 0].clone(), wi, L.w_inh[..., 0].clone(), ws,
                    L.w_exc[..., 1:].clone()))
    return out


def changed(before: torch.Tensor, after: torch.Tensor) -> torch.Tensor:
    """(B,) True where a learner's weights differ at all."""
    return (before != after).flatten(1).any(1)


def test_cf_ltd_only_depresses_and_only_after_misses():
    log = trials(CfLtdParams(), n=8)
    assert torch.equal(log[0][1], torch.ones_like(log[0][1]))             # starts fully potentiated
    misses = depressed = 0
    for hit, we0, we1, wi0, wi1, ws0, ws1 in log:
        assert (we1 <= we0).all()                                          # never potentiated
        assert torch.equal(wi0, wi1)                                       # inhibitory: untouched
        assert not changed(we0, we1)[hit].any()                            # a window hit: no change
        assert changed(we0, we1)[~hit].all()                               # every miss depresses
        misses += int((~hit).sum())
        depressed += int(changed(we0, we1).sum())
        assert changed(ws0, ws1).all()                                     # state PCs learn always
    assert misses > 0 and depressed == misses


def test_no_cf_forgetting_keeps_a_miss_and_full_model_discards_it():
    full = trials(AbPfLtpParams(), n=8)
    keep = trials(AbPfLtpParams(cf_forgets=False), n=8)
    full_misses = keep_misses = 0
    for hit, we0, we1, wi0, wi1, ws0, ws1 in full:
        assert not changed(we0, we1)[~hit].any() and not changed(wi0, wi1)[~hit].any()
        assert changed(we0, we1)[hit].all()
        full_misses += int((~hit).sum())
    for hit, we0, we1, wi0, wi1, *_ in keep:
        assert changed(we0, we1).all() and changed(wi0, wi1).all()       # hit or miss: learned
        keep_misses += int((~hit).sum())
    assert full_misses > 0 and keep_misses > 0
    # same seeds, same first trial: the miss's change is exactly the one a hit would have kept
    hit_f, _, we1_f, *_ = full[0]
    hit_k, we0_k, we1_k, *_ = keep[0]
    assert torch.equal(hit_f, hit_k)
    miss = ~hit_f
    if miss.any():
        assert not torch.equal(we1_k[miss], we1_f[miss])                  # kept vs discarded
        assert torch.equal(we1_f[miss], we0_k[miss])                       # full: as before
    assert torch.equal(we1_k[hit_f], we1_f[hit_f])                         # hits: the same change
