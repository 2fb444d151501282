"""The self-timed release rule (the default): its math against closed forms, its compiled commit
against the torch path, and what it must do (docs/robustness.md): one kept throw concentrates an
untrained release PC's output on it, as the paper's one-shot rule does and the matched rule does
not; a taught release recurs in place whatever the release command's lead; the PC stays below
threshold at the release; short runs learn far above chance, and half the time step gives the
same result."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from cerebtorch.learners.cerebellar import CerebellarParams
from cerebtorch.learners.rules import AbPfLtpParams
from cerebtorch.learners.rules_matched import MatchedParams
from cerebtorch.learners.rules_self_timed import SelfTimedParams
from cerebtorch.learners import release_matching as matching
from cerebtorch.learners.release_matching import membrane_features_cpu
from cerebtorch.network.purkinje import PurkinjeParams
from cerebtorch.physics.swings import swing_times
from cerebtorch.physics.window import good_window
from cerebtorch.task.config import NoiseParams
from cerebtorch.task.throwing import ThrowingConfig, ThrowingTask
from cerebtorch.validation import ConfigError

pytestmark = pytest.mark.usefixtures("one_thread")


def config(rule=None, purkinje=PurkinjeParams(), **task) -> ThrowingConfig:
    return ThrowingConfig(learner=CerebellarParams(purkinje=purkinje, rule=rule or SelfTimedParams()), **task)


# ---------------------------------------------------------------------------------- the math
def test_the_teacher_of_a_uniform_output_is_the_kernel_and_sums_to_one():
    t = swing_times(1e-3)
    e = matching.normalised_command(t, torch.tensor([-0.02, 0.01], dtype=torch.float64), 1e-3, 1e-3)
    uniform = torch.full_like(e, 1.0 / e.shape[-1])
    q = matching.gated_teacher(e, uniform, 0.3)
    torch.testing.assert_close(q, e, rtol=1e-12, atol=1e-15)
    torch.testing.assert_close(q.sum(-1), torch.ones(2, dtype=torch.float64))


def test_uncertainty_is_log_T_peak_for_a_uniform_output_and_zero_for_a_sharp_one():
    t = swing_times(1e-3)
    e = matching.normalised_command(t, torch.tensor([-0.02], dtype=torch.float64), 1e-3, 1e-3)
    T = e.shape[-1]
    uniform = torch.full_like(e, 1.0 / T)
    assert float(matching.uncertainty(e, uniform)) == pytest.approx(math.log(T * float(e.max())), rel=1e-12)
    assert float(matching.uncertainty(e, e)) == 0.0


def test_each_learner_gets_its_own_support():
    error = torch.zeros(3, 10, dtype=torch.float64)
    error[0, 2:5] = torch.tensor([1e-6, 1.0, -0.5])         # 1e-6 is below the tolerance of its largest
    error[1, 7] = -2.0
    lo, hi = matching.learner_supports(error)
    assert lo.tolist() == [3, 7, 0] and hi.tolist() == [5, 8, 0]


def test_the_compiled_membrane_filter_is_the_recursion():
    x = torch.rand(60, 7, dtype=torch.float64, generator=torch.Generator().manual_seed(1))
    torch.testing.assert_close(membrane_features_cpu(x, math.exp(-1e-3 / 5e-3)),
                               matching.membrane_features(x, 5e-3, 1e-3), rtol=1e-12, atol=1e-14)


def test_bad_values_are_refused_by_name():
    with pytest.raises(ConfigError, match="rule.cap_nats"):
        SelfTimedParams(headroom_nats=5.0, cap_nats=6.0)
    with pytest.raises(ConfigError, match="rule.teacher_sigma_s"):
        SelfTimedParams(teacher_sigma_s=0.0)


def test_it_is_the_default_rule():
    assert isinstance(CerebellarParams().rule, SelfTimedParams)
    assert isinstance(ThrowingConfig().learner.rule, SelfTimedParams)


# --------------------------------------------------------------------------- compiled vs torch
@pytest.mark.parametrize("noise", [NoiseParams(), NoiseParams(sensory_sd=0.01)], ids=["cached", "one-off"])
@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_the_compiled_commit_is_the_torch_path(noise, dtype):
    B, N = (6, 12) if noise.sensory_sd == 0 else (3, 5)     # one-off swings: the torch path builds each in full
    a = ThrowingTask(config(noise=noise, dtype=dtype), n_learners=B, seed=2)
    b = ThrowingTask(config(noise=noise, dtype=dtype, backend="grouped"), n_learners=B, seed=2)
    tol = dict(rtol=1e-4, atol=1e-5) if dtype == "float32" else dict(rtol=1e-9, atol=1e-11)
    for _ in range(N):
        ra, rb = a.trial(), b.trial()
        assert torch.equal(ra.release_step, rb.release_step)
        torch.testing.assert_close(a.learner.w_exc, b.learner.w_exc, **tol)
        torch.testing.assert_close(a.learner.w_inh, b.learner.w_inh, **tol)
        torch.testing.assert_close(a.learner.rule.excitability, b.learner.rule.excitability, **tol)


# ------------------------------------------------------------------------------- what it does
def teach(cfg: ThrowingConfig, release_s: float, kept: int, misses: int = 6):
    """A learner shown ``misses`` missed releases far from ``release_s`` (its excitability settles),
    then ``kept`` kept releases at ``release_s``: (its release distribution (T,), margin (T,), t (T,))."""
    task = ThrowingTask(cfg, n_learners=1, seed=0)
    learner, batch = task.learner, task.swing_batch()
    for k in range(misses + kept):
        keep = k >= misses
        _, ctx = learner.release_probability(batch)
        feedback = task.feedback(cf_error=torch.tensor([not keep]), too_high=torch.tensor([False]),
                                 height_at_wall_m=torch.zeros(1), window_centre_m=torch.zeros(1),
                                 window_half_width_m=torch.zeros(1))
        learner.learn(batch, ctx, torch.tensor([release_s if keep else 0.2], dtype=torch.float64), feedback)
    p, ctx = learner.release_probability(batch)
    return p[0].numpy(), ctx.margin[0, :, 0].double().numpy(), batch.t_s.numpy() + 0.5 * cfg.dt_s


def mass_near(p: np.ndarray, t: np.ndarray, centre: float, half_width: float = 5e-3) -> float:
    return float(p[np.abs(t - centre) <= half_width].sum())


def test_one_kept_throw_concentrates_an_untrained_output_as_the_papers_rule_does():
    release = -0.02
    own = mass_near(*teach(config(), release, kept=1)[::2], release)
    paper = mass_near(*teach(config(AbPfLtpParams()), release, kept=1)[::2], release)
    matched = mass_near(*teach(config(MatchedParams()), release, kept=1)[::2], release)
    uniform = 11 / 500
    assert paper > 0.8 and matched < 2 * uniform          # the two references: one-shot, and not
    assert own > 0.5, (own, paper, matched)


@pytest.mark.parametrize("lead_s", [0.0, 0.0015, -0.0015])
def test_a_taught_release_recurs_in_place_whatever_the_commands_lead(lead_s):
    release = -0.03
    p, margin, t = teach(config(purkinje=PurkinjeParams(release_ab_lead_s=lead_s)), release, kept=4)
    near = np.abs(t - release) <= 0.01
    centre = float((p[near] * t[near]).sum() / p[near].sum())
    assert abs(centre - release) < 0.5e-3, (lead_s, centre - release)
    beta = PurkinjeParams().release_noise_beta
    assert margin.max() <= -SelfTimedParams().cap_nats * beta + 1e-6     # read out through escape noise


B, N, LAST = 6, 300, 100


def run(dt_s: float = 1e-3):
    """(hits (N, B), chance (B,)): a short run at the defaults."""
    task = ThrowingTask(ThrowingConfig(dt_s=dt_s), n_learners=B, seed=0)
    hits = np.array([task.trial().hit.numpy() for _ in range(N)])
    chance = np.array([good_window(float(a)).width_s / 0.5 for a in task.alpha_per_s])
    return hits, chance


def test_a_short_run_learns_far_above_chance_and_half_the_time_step_gives_the_same():
    full, chance = run()
    half, _ = run(dt_s=5e-4)
    observed, expected = full[-LAST:].sum(), LAST * chance.sum()
    assert observed > expected + 5 * math.sqrt(LAST * float((chance * (1 - chance)).sum()))
    a, b = float(np.median(full[-LAST:].mean(0))), float(np.median(half[-LAST:].mean(0)))
    assert a > 0.85 and b > 0.85
    assert abs(a - b) < 0.08, (a, b)


def test_its_excitability_travels_in_the_checkpoint():
    a = ThrowingTask(config(), n_learners=2, seed=3)
    for _ in range(5):
        a.trial()
    state = a.state_dict()
    assert "learner.rule.excitability" in state and bool((state["learner.rule.excitability"] != 0).any())
    b = ThrowingTask(config(), n_learners=2, seed=3)
    b.load_state_dict(state)
    for _ in range(3):
        assert torch.equal(a.trial().release_time_s, b.trial().release_time_s)
