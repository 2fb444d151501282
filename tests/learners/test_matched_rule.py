"""The matched release rule holds where the paper's rule collapses (docs/robustness.md).

Short runs (6 learners x 300 trials) at settings outside the robustness grid: a 3 ms release
command and a 7 ms release-PC membrane, where the paper's rule drifts off its window (about
-0.8 and +0.5 ms per kept trial; 0.54 and 0.00 final hit rate in 8 x 400 trials), and the time
step halved. The release drift per kept trial must stay near zero, the hit rate far above uniform
release's chance (exact from the physics), and the time step must not change the result.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from cerebtorch.learners.cerebellar import CerebellarParams
from cerebtorch.learners.rules_matched import MatchedParams
from cerebtorch.network.purkinje import PurkinjeParams
from cerebtorch.physics.swings import swing_times
from cerebtorch.physics.window import good_window
from cerebtorch.task.drift import release_drift_s
from cerebtorch.task.throwing import ThrowingConfig, ThrowingTask

pytestmark = pytest.mark.usefixtures("one_thread")

B, N, LAST = 6, 300, 100


def run(purkinje: PurkinjeParams = PurkinjeParams(), dt_s: float = 1e-3):
    """(hits (N, B), drift_s (N - 1, B), chance (B,)) of the matched rule."""
    config = ThrowingConfig(dt_s=dt_s, learner=CerebellarParams(purkinje=purkinje, rule=MatchedParams()))
    task = ThrowingTask(config, n_learners=B, seed=0)
    t, hits, drift, prev = swing_times(dt_s), [], [], None
    for _ in range(N):
        r = task.trial()
        hits.append(r.hit.numpy())
        if prev is not None:
            drift.append(release_drift_s(prev, r, t, dt_s).numpy())
        prev = r
    chance = np.array([good_window(float(a)).width_s / 0.5 for a in task.alpha_per_s])
    return np.array(hits), np.array(drift), chance


def well_above_chance(hits: np.ndarray, chance: np.ndarray) -> bool:
    """Last-LAST hits of all learners against uniform release at each learner's final gain: z > 5."""
    observed = hits[-LAST:].sum()
    expected = LAST * chance.sum()
    sd = math.sqrt(LAST * float((chance * (1 - chance)).sum()))
    return observed > expected + 5 * sd


def test_a_kept_release_recurs_in_place_with_a_wider_command():
    hits, drift, chance = run(PurkinjeParams(release_ab_sigma_s=0.003))
    late = drift[N // 2:]
    assert np.isfinite(late).sum() > 100
    assert abs(float(np.nanmedian(late))) < 0.5e-3, np.nanmedian(late)
    assert well_above_chance(hits, chance)
    assert float(np.median(hits[-LAST:].mean(0))) > 0.75


def test_a_slower_release_membrane_still_learns():
    neuron = dataclasses.replace(PurkinjeParams().neuron, tau_membrane_s=0.007)
    hits, drift, chance = run(PurkinjeParams(neuron=neuron))
    assert well_above_chance(hits, chance)
    assert float(np.median(hits[-LAST:].mean(0))) > 0.75
    assert abs(float(np.nanmedian(drift[N // 2:]))) < 0.5e-3


def test_half_the_time_step_gives_the_same_result():
    full, _, _ = run(dt_s=1e-3)
    half, _, _ = run(dt_s=5e-4)
    a, b = float(np.median(full[-LAST:].mean(0))), float(np.median(half[-LAST:].mean(0)))
    assert a > 0.75 and b > 0.75
    assert abs(a - b) < 0.1, (a, b)


def test_its_excitability_travels_in_the_checkpoint():
    config = ThrowingConfig(learner=CerebellarParams(rule=MatchedParams()))
    a = ThrowingTask(config, n_learners=2, seed=3)
    for _ in range(5):
        a.trial()
    state = a.state_dict()
    assert "learner.rule.excitability" in state and bool((state["learner.rule.excitability"] != 0).any())
    b = ThrowingTask(config, n_learners=2, seed=3)
    b.load_state_dict(state)
    for _ in range(3):
        assert torch.equal(a.trial().release_time_s, b.trial().release_time_s)
