"""One trial, many learners: compiled backend vs reference, batch vs loop, CF gating, learning."""

from __future__ import annotations

import math

import pytest
import torch

from cerebtorch.physics.target import Outcome
from cerebtorch.physics.window import good_window
from cerebtorch.task.curriculum import CurriculumParams, update_curriculum
from cerebtorch.learners.cerebellar import CerebellarParams
from cerebtorch.learners.rules import AbPfLtpParams
from cerebtorch.task.throwing import ThrowingConfig, ThrowingTask
from conftest import assert_same_trials


def run(task: ThrowingTask, n: int):
    return [task.trial() for _ in range(n)]


FIELDS = ("release_step", "release_time_s", "outcome", "window_hit", "gain_level", "window_half_width_m")


def test_untrained_release_distribution_is_exactly_uniform():
    task = ThrowingTask(ThrowingConfig(), n_learners=3, seed=0)
    p, ctx = task.learner.release_probability(task.swing_batch())
    spikes = ctx.spikes
    T = p.shape[-1]
    assert spikes[..., 0].sum() == 0                          # untrained release PC is silent
    torch.testing.assert_close(p, torch.full_like(p, 1.0 / T), rtol=1e-12, atol=0)


def test_compiled_backend_equals_the_reference_float64():
    cfg = dict(dtype="float64")
    compiled = ThrowingTask(ThrowingConfig(**cfg, backend="compiled"), n_learners=3, seed=11)
    reference = ThrowingTask(ThrowingConfig(**cfg, backend="reference"), n_learners=3, seed=11)
    assert_same_trials(compiled, reference, 12)


def test_compiled_backend_equals_the_reference_float32_first_trials():
    compiled = ThrowingTask(ThrowingConfig(backend="compiled"), n_learners=2, seed=3)
    reference = ThrowingTask(ThrowingConfig(backend="reference"), n_learners=2, seed=3)
    for _ in range(4):
        a, b = compiled.trial(), reference.trial()
        assert torch.equal(a.release_step, b.release_step)
        assert torch.equal(a.outcome, b.outcome)
        torch.testing.assert_close(compiled.learner.w_exc, reference.learner.w_exc, rtol=1e-4, atol=1e-5)


def test_batch_equals_separate_learners():
    """B learners with seeds s..s+B-1 in one batch == B runs of one learner with those seeds."""
    cfg = ThrowingConfig(dtype="float64")
    batch = run(ThrowingTask(cfg, n_learners=3, seed=20), 10)
    for b in range(3):
        single = run(ThrowingTask(cfg, n_learners=1, seed=20 + b), 10)
        for k, (rb, rs) in enumerate(zip(batch, single)):
            for name in FIELDS:
                assert torch.equal(getattr(rb, name)[b:b + 1], getattr(rs, name)), (b, k, name)


def test_hit_commits_release_learning_and_miss_leaves_weights_bit_for_bit():
    """The paper's rule: the CF discards a miss's learning (the default rule turns it into CF LTD)."""
    task = ThrowingTask(ThrowingConfig(learner=CerebellarParams(rule=AbPfLtpParams())), n_learners=6, seed=1)
    seen_hit = seen_miss = False
    for _ in range(40):
        w_exc, w_inh = task.learner.w_exc, task.learner.w_inh
        before_e, before_i = w_exc[..., 0].clone(), w_inh[..., 0].clone()
        r = task.trial()
        for b in range(task.n_learners):
            if r.window_hit[b]:
                seen_hit = True
                # the PFs active at the release gained weight toward the release command
                step = int(r.release_step[b])
                swing = task.learner.swings._cache[(int(r.gain_level[b]), task.device)]
                active = swing.granule[step] > 0.05
                assert active.any()
                assert (w_exc[b, active, 0] > before_e[b, active]).any()
            else:
                seen_miss = True
                assert torch.equal(w_exc[b, :, 0], before_e[b])
                assert torch.equal(w_inh[b, :, 0], before_i[b])
    assert seen_hit and seen_miss


def test_state_cells_learn_every_trial_and_weights_stay_bounded():
    task = ThrowingTask(ThrowingConfig(), n_learners=2, seed=4)
    before = task.learner.w_exc[..., 1:].clone()
    run(task, 3)
    assert not torch.equal(task.learner.w_exc[..., 1:], before)
    for w in (task.learner.w_exc, task.learner.w_inh):
        assert torch.isfinite(w).all() and w.min() >= 0 and w.max() <= 1


def test_curriculum_window_and_gain_rules():
    p = CurriculumParams()
    width = torch.tensor([1.0, 1.0, 0.26, 9.5], dtype=torch.float64)
    level = torch.tensor([0, 3, 5, 0])
    hit = torch.tensor([True, False, True, False])
    high = torch.tensor([False, True, False, True])
    new_w, new_l = update_curriculum(p, width, level, hit, high, floor_m=0.25)
    assert new_w.tolist() == [1.0 * 0.9, 1.0 * 1.1, 0.25, 10.0]      # exact: float64 factors
    assert new_l.tolist() == [0, 4, 5, 1]
    torch.testing.assert_close(p.alpha(torch.tensor([0, 1, 10])),
                               torch.tensor([30.0, 28.5, 30 * 0.95 ** 10], dtype=torch.float64))


def test_judgement_matches_the_exact_window():
    """A release inside the exact good window hits the real target, one outside does not."""
    task = ThrowingTask(ThrowingConfig(dtype="float64"), n_learners=1, seed=0)
    w = good_window(30.0)
    t0, t1 = w.intervals_s[-1]
    mid = 0.5 * (t0 + t1)
    alpha = torch.tensor([[30.0]], dtype=torch.float64)
    for t, expect in ((mid, True), (t1 + 2e-4, False), (t0 - 2e-4, False)):
        from cerebtorch.physics.target import classify

        state = task.kinematics(torch.tensor([[t]], dtype=torch.float64), alpha)[:, 0, :2]
        f = task.throw(state)
        assert (classify(f, 3.0, 0.25) == int(Outcome.HIT)).item() is expect


@pytest.mark.timeout(600)
def test_learning_raises_hit_rate_far_above_random_release():
    """16 learners x 300 trials: the hit rate of trials 201-300 against uniform release.

    Chance for a learner is its good-window width over the 500 ms swing at its final gain
    (uniform release, exact window). The learned rate must exceed five times the mean chance and
    chance by more than five binomial standard errors.
    """
    B, n = 16, 300
    task = ThrowingTask(ThrowingConfig(), n_learners=B, seed=100)
    hits = torch.stack([r.hit.double() for r in run(task, n)[-100:]])            # (100, B)
    chance = torch.tensor([good_window(float(a)).width_s / 0.5 for a in task.alpha_per_s])
    rate, p0 = hits.mean().item(), chance.mean().item()
    se = math.sqrt(p0 * (1 - p0) / hits.numel())
    assert rate > 5 * p0 and rate > p0 + 5 * se, (rate, p0)


def test_noisy_swing_without_noise_follows_the_ideal_swing():
    """Forward dynamics of the paper's torque (midpoint-held, RK4) reproduces θ(t) within 1e-4 rad."""
    from cerebtorch.physics.swings import swing_times

    task = ThrowingTask(ThrowingConfig(dtype="float64"), n_learners=2, seed=0)
    t = swing_times(0.001)
    kin, actual = task.noisy_swing(t, task.alpha_per_s, torch.zeros(2, t.shape[0], 1, dtype=torch.float64))
    ideal = task.kinematics(t[None], task.alpha_per_s[:, None])
    assert (kin[..., 0] - ideal[..., 0]).abs().max() < 1e-4
    assert actual.shape == (2, t.shape[0] + 1, 2)


@pytest.mark.parametrize("noise", [dict(release_jitter_s=0.002), dict(sensory_sd=0.02), dict(motor_sd_nm=0.5)])
def test_noise_is_per_learner_reproducible_and_finite(noise):
    from cerebtorch.task.throwing import NoiseParams

    cfg = ThrowingConfig(noise=NoiseParams(**noise))
    a = run(ThrowingTask(cfg, n_learners=2, seed=5), 3)
    b = run(ThrowingTask(cfg, n_learners=2, seed=5), 3)
    quiet = run(ThrowingTask(ThrowingConfig(), n_learners=2, seed=5), 3)
    for ra, rb in zip(a, b):
        assert torch.equal(ra.release_time_s, rb.release_time_s)
        assert torch.isfinite(ra.height_at_wall_m).all()
    assert any(not torch.equal(ra.release_time_s, rq.release_time_s) or
               not torch.equal(ra.height_at_wall_m, rq.height_at_wall_m) for ra, rq in zip(a, quiet))


@pytest.mark.parametrize("noise", [dict(), dict(release_jitter_s=0.002), dict(sensory_sd=0.02),
                                   dict(release_jitter_s=0.002, motor_sd_nm=0.5)],
                         ids=["quiet", "jitter", "sensory", "jitter+motor"])
def test_each_learners_draws_are_its_own_streams_rand_then_randn(noise):
    """A trial's random numbers are, per learner and in this order, torch.rand(2), torch.randn(1)
    (release jitter) and torch.randn(T, width) (a noisy swing) from that learner's generator, as
    the streams' documented order has them: checkpoints and earlier runs depend on it."""
    from cerebtorch.physics.swings import swing_steps
    from cerebtorch.task.throwing import N_UNIFORMS, NoiseParams

    cfg = ThrowingConfig(noise=NoiseParams(**noise))
    task = ThrowingTask(cfg, n_learners=3, seed=7)
    twins = [torch.Generator().set_state(g.get_state()) for g in task.generators]
    width = cfg.n_joints + len(cfg.encoding.variables)
    for _ in range(2):
        uniforms, normals = task._draws()
        for b, g in enumerate(twins):
            expected = torch.rand(N_UNIFORMS, generator=g, dtype=torch.float64)
            if cfg.noise.release_jitter_s > 0:
                expected = torch.cat([expected, torch.randn(1, generator=g, dtype=torch.float64)])
            assert torch.equal(uniforms[b], expected)
            if cfg.noise.swing_is_noisy:
                assert torch.equal(normals[b], torch.randn(swing_steps(cfg.dt_s), width, generator=g,
                                                           dtype=torch.float64))
            else:
                assert normals is None
    assert all(torch.equal(g.get_state(), t.get_state()) for g, t in zip(task.generators, twins))


def test_rows_finite_is_isfinite_all_along_the_last_dimension():
    from cerebtorch.task.batch import rows_finite

    g = torch.Generator().manual_seed(0)
    for dtype in (torch.float64, torch.float32):
        for _ in range(300):
            B, n = (int(v) for v in torch.randint(1, 600, (2,), generator=g))
            x = (10 * torch.randn(B % 9 + 1, n, generator=g, dtype=torch.float64)).to(dtype)
            for _ in range(int(torch.randint(0, 4, (), generator=g))):
                b, j = int(torch.randint(0, x.shape[0], (), generator=g)), int(torch.randint(0, n, (), generator=g))
                x[b, j] = (math.nan, math.inf, -math.inf)[int(torch.randint(0, 3, (), generator=g))]
            assert torch.equal(rows_finite(x), torch.isfinite(x).all(-1))
    for other in (torch.zeros(3, 0), torch.tensor(math.nan), torch.arange(6).reshape(2, 3),
                  torch.tensor([[3e38 + 3e38j, 1j]], dtype=torch.complex64)):     # isfinite's own answer
        assert torch.equal(rows_finite(other), torch.isfinite(other).all(-1))
