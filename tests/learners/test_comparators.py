"""Comparators: gradient through arm + ballistics, learning over chance, what REINFORCE is told,
checkpointable optimiser state, batch independence; and the metrics of the compare report."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from cerebtorch.learners.gradient import (GradientComparator, GradientParams, expected_squared_miss,
                                          release_heights, soft_squared_miss)
from cerebtorch.learners.reinforce import ReinforceComparator, ReinforceParams
from cerebtorch.learners.release_mlp import log_release_distribution, released_step
from cerebtorch.physics.arm import ArmParams, LinkParams, SerialArm
from cerebtorch.physics.swings import TwoLinkSwing
from cerebtorch.physics.window import good_window
from cerebtorch.analysis.comparison import binned, trials_to_criterion
from cerebtorch.task.throwing import Feedback, ThrowingConfig, ThrowingTask
from cerebtorch.validation import ConfigError

PARAMS = {"gradient": GradientParams, "reinforce": ReinforceParams}


pytestmark = pytest.mark.usefixtures("one_thread")


def config(learner: str, dtype: str = "float64", **params) -> ThrowingConfig:
    return ThrowingConfig(learner=PARAMS[learner](**params), dtype=dtype)


# ---------------------------------------------------------------------- gradient
def test_gradient_through_arm_and_ballistics_matches_finite_differences():
    """d(expected squared miss) / d(MLP parameters, release states), autograd vs central
    differences, float64, at a few steps of the swing (softmax over those steps)."""
    cfg = config("gradient", hidden=2)
    task = ThrowingTask(cfg, n_learners=1, seed=3)
    learner = task.learner
    batch = task.swing_batch()
    steps = torch.tensor([220, 250, 262, 275, 300])          # around the good window
    theta, theta_dot = learner.swing_states(batch)
    theta, theta_dot = theta[:, steps].clone(), theta_dot[:, steps].clone()  # (B, S)
    mossy = batch.mossy[:, steps]
    g = torch.Generator().manual_seed(0)
    w2 = torch.randn(learner.policy.w2.shape, generator=g, dtype=torch.float64)
    c1, w1 = learner.policy.c1.detach().clone(), learner.policy.w1.detach().clone()
    arm, centre = SerialArm(cfg.arm), torch.full((2, 1), cfg.target.height_m, dtype=torch.float64)

    def loss(theta, theta_dot, w1, c1, w2):
        h = release_heights(arm, theta, theta_dot, cfg.target.distance_m, cfg.arm.gravity_m_s2)
        x = learner.policy.features(mossy)
        scores = torch.bmm(torch.tanh(torch.baddbmm(c1, x, w1)), w2)[..., 0]
        log_p = log_release_distribution(scores, cfg.learner.release_floor)
        return expected_squared_miss(log_p, soft_squared_miss(h, centre, cfg.learner.miss_scale_m))

    inputs = tuple(t.requires_grad_(True) for t in (theta, theta_dot, w1, c1, w2))
    assert torch.autograd.gradcheck(loss, inputs, eps=1e-6, atol=1e-6, rtol=1e-5)
    # and the physics really is in the graph: the loss depends on the release states
    grads = torch.autograd.grad(loss(*inputs).sum(), inputs[:2])
    assert all(gr.abs().max() > 1e-3 for gr in grads)


def test_gradient_learn_step_lowers_the_expected_squared_miss():
    task = ThrowingTask(config("gradient"), n_learners=3, seed=0)
    batch = task.swing_batch()
    learner = task.learner
    centre = torch.full((3,), 3.0, dtype=torch.float64)
    cost = learner.squared_miss(batch, centre)
    before = expected_squared_miss(learner.policy.log_probability(batch.mossy), cost).detach()
    fb = task.feedback(cf_error=torch.zeros(3, dtype=torch.bool), too_high=torch.zeros(3, dtype=torch.bool),
                       height_at_wall_m=torch.zeros(3, dtype=torch.float64), window_centre_m=centre,
                       window_half_width_m=torch.ones(3, dtype=torch.float64))
    for _ in range(5):
        learner.learn(batch, None, batch.t_s[:3], fb)
    after = expected_squared_miss(learner.policy.log_probability(batch.mossy), cost).detach()
    assert (after < before).all()


def test_untrained_comparators_release_uniformly():
    for name in ("gradient", "reinforce"):
        task = ThrowingTask(config(name), n_learners=2, seed=0)
        p, _ = task.learner.release_probability(task.swing_batch())
        torch.testing.assert_close(p, torch.full_like(p, 1.0 / p.shape[-1]), rtol=1e-12, atol=0)


# ---------------------------------------------------------------------- learning over chance
@pytest.mark.parametrize("name", ["gradient", "reinforce"])
def test_comparator_beats_uniform_release_chance(name):
    """Hits in trials 71..100 of 8 learners against uniform release at each learner's gain then
    (chance = good window / swing length, exact from the physics): a z > 4 binomial margin."""
    B, n, last = 8, 100, 30
    task = ThrowingTask(config(name, dtype="float32"), n_learners=B, seed=100)
    hits, chance = torch.zeros(B), torch.zeros(B)
    windows: dict[float, float] = {}
    for k in range(n):
        r = task.trial()
        if k >= n - last:
            hits += r.hit.float()
            for b, a in enumerate(r.alpha_per_s.tolist()):
                if a not in windows:
                    windows[a] = good_window(a, task.config.target, task.config.arm).width_s / 0.5
                chance[b] += windows[a]
    expected = float(chance.sum())
    sd = math.sqrt(sum(c / last * (1 - c / last) * last for c in chance.tolist()))
    observed = float(hits.sum())
    assert observed > expected + 4 * sd, (observed, expected, sd)


# ---------------------------------------------------------------------- information
def test_reinforce_is_told_only_what_the_cf_tells():
    task = ThrowingTask(config("reinforce"), n_learners=3, seed=1)
    seen: list[Feedback] = []
    learn = task.learner.learn

    def spy(batch, context, release_time_s, feedback):
        seen.append(feedback)
        return learn(batch, context, release_time_s, feedback)

    task.learner.learn = spy
    for _ in range(4):
        task.trial()
    assert set(ReinforceComparator.observes) == {"cf_error", "too_high"}
    assert len(seen) == 4
    for fb in seen:
        for name in Feedback._fields:
            value = getattr(fb, name)
            if name in ("cf_error", "too_high"):
                assert value.dtype == torch.bool and value.shape == (3,)
            else:
                assert value is None, name


def test_gradient_observes_more_than_the_cf():
    assert {"height_at_wall_m", "window_centre_m"} <= set(GradientComparator.observes)


# ---------------------------------------------------------------------- state
@pytest.mark.parametrize("name", ["gradient", "reinforce"])
def test_optimiser_state_survives_a_checkpoint(name):
    cfg = config(name)
    a = ThrowingTask(cfg, n_learners=2, seed=5)
    for _ in range(4):
        a.trial()
    state = a.state_dict()
    assert "exp_avg" in str(state["learner._extra_state"]["optimizer"]["state"][0].keys())
    b = ThrowingTask(cfg, n_learners=2, seed=5)
    b.load_state_dict(state)
    for _ in range(3):
        ra, rb = a.trial(), b.trial()
        assert torch.equal(ra.release_time_s, rb.release_time_s)
    for pa, pb in zip(a.learner.parameters(), b.learner.parameters()):
        assert torch.equal(pa, pb)
    if name == "reinforce":
        assert torch.equal(a.learner.baseline, b.learner.baseline) and a.learner.baseline.abs().sum() > 0


@pytest.mark.parametrize("name", ["gradient", "reinforce"])
def test_learner_does_not_depend_on_its_batch(name):
    cfg = config(name)
    big = ThrowingTask(cfg, n_learners=3, seed=7)
    one = ThrowingTask(cfg, n_learners=1, seed=9)          # learner 2 of the batch
    for _ in range(5):
        rb, r1 = big.trial(), one.trial()
        assert torch.equal(rb.release_step[2:], r1.release_step)
    torch.testing.assert_close(big.learner.policy.w2[2:], one.learner.policy.w2, rtol=1e-10, atol=1e-12)


def test_params_build_their_learner_and_are_validated():
    cfg = config("gradient")
    assert isinstance(cfg.learner.build(cfg.task_spec(), 2, 0, "cpu"), GradientComparator)
    assert isinstance(ThrowingTask(config("reinforce"), n_learners=2).learner, ReinforceComparator)
    for cls, bad in ((GradientParams, dict(release_floor=1.5)), (GradientParams, dict(learning_rate=0.0)),
                     (ReinforceParams, dict(baseline_rate=0.0)), (ReinforceParams, dict(hidden=0)),
                     (GradientParams, dict(miss_scale_m=-1.0))):
        name = next(iter(bad))
        with pytest.raises(ConfigError, match=f"learner.{name}"):
            cls(**bad)


def test_gradient_comparator_refuses_a_two_link_arm_at_config_time():
    """It differentiates the one-link swing: a two-link config is refused when it is built, with
    the arm named, not at the first trial."""
    two_links = ArmParams(links=[LinkParams(0.25, 0.5), LinkParams(0.25, 0.5)])
    with pytest.raises(ConfigError, match="arm.links has 2 links"):
        ThrowingConfig(arm=two_links, swing=TwoLinkSwing(), learner=GradientParams())
    ThrowingConfig(arm=two_links, swing=TwoLinkSwing(), learner=ReinforceParams())   # serves any arm


def test_released_step_is_exact_at_step_starts():
    t = -0.25 + 0.001 * torch.arange(500, dtype=torch.float64)
    steps = torch.tensor([0, 1, 250, 499])
    for frac in (0.0, 0.5, 0.999999):
        assert torch.equal(released_step(t, t[steps] + frac * 0.001), steps)


# ---------------------------------------------------------------------- report metrics
def test_trials_to_criterion_and_bins():
    hits = np.zeros((3, 200))
    hits[0, 100:] = 1                 # trailing-50 mean reaches 0.5 at trial 125
    hits[1, ::2] = 1                  # 0.5 from the first full window: trial 50
    assert trials_to_criterion(hits)[0] == 125
    assert trials_to_criterion(hits)[1] == 50
    assert math.isnan(trials_to_criterion(hits)[2])
    assert binned(hits).shape == (3, 20) and binned(hits)[1, 0] == 0.5
