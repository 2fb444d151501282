"""The surrogate-gradient comparator: its forward is the project's neuron, its backward the
analytic surrogate derivative, its runs are batch independent and resume exactly, and it learns."""

from __future__ import annotations

import math

import pytest
import torch

from cerebtorch.learners.surrogate import SurrogateLearner, SurrogateParams
from cerebtorch.learners.surrogate_cf import SurrogateCfLearner, SurrogateCfParams
from cerebtorch.learners.surrogate_spike import release_pc_run, surrogate_antiderivative, surrogate_spike
from cerebtorch.network.release import release_distribution, spike_probability
from cerebtorch.network.adaptive_threshold import AdaptiveThresholdParams, adaptive_threshold_margin, adaptive_threshold_step
from cerebtorch.physics.arm import ArmParams, LinkParams
from cerebtorch.physics.swings import TwoLinkSwing
from cerebtorch.physics.window import good_window
from cerebtorch.task.batch import Feedback
from cerebtorch.task.throwing import ThrowingConfig, ThrowingTask
from cerebtorch.validation import ConfigError

pytestmark = pytest.mark.usefixtures("one_thread")

NEURON = AdaptiveThresholdParams(tau_membrane_s=0.005, tau_threshold_s=0.020, threshold_jump=1.0)


def reference_run(drive, params, dt_s):
    """The project's neuron from its settled state: spikes and margins (B, T) by
    adaptive_threshold_step and adaptive_threshold_margin."""
    state = params.model.settled_state(params, drive[:, :1])
    spikes, margins = [], []
    for t in range(drive.shape[1]):
        margins.append(adaptive_threshold_margin(drive[:, t:t + 1], state, params, dt_s))
        s, state = adaptive_threshold_step(drive[:, t:t + 1], state, params, dt_s)
        spikes.append(s)
    return torch.cat(spikes, 1), torch.cat(margins, 1)


# ---------------------------------------------------------------------- forward
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("reset", [False, True])
def test_forward_spikes_are_the_adaptive_threshold_neurons(dtype, reset):
    params = AdaptiveThresholdParams(tau_membrane_s=0.005, tau_threshold_s=0.02, threshold_jump=0.7,
                                     reset=reset, v_reset=0.2)
    g = torch.Generator().manual_seed(1)
    drive = (0.6 + 1.5 * torch.rand(4, 400, generator=g, dtype=torch.float64)).to(dtype)
    spikes, margins = release_pc_run(drive.requires_grad_(), params, 0.001, "arctan", 3.0)
    ref_spikes, ref_margins = reference_run(drive.detach(), params, 0.001)
    assert 20 < ref_spikes.sum() < ref_spikes.numel() / 2        # the drive does make it fire, not always
    assert torch.equal(spikes.detach(), ref_spikes)
    assert torch.equal(margins.detach(), ref_margins)


def test_release_distribution_is_the_cerebellar_learners_for_the_same_weights():
    """Same release-PC weights in both learners -> the same release distribution."""
    cfg = ThrowingConfig(dtype="float64", backend="reference")
    cereb = ThrowingTask(cfg, n_learners=2, seed=0).learner
    surr = ThrowingTask(ThrowingConfig(dtype="float64", backend="reference", learner=SurrogateParams()),
                        n_learners=2, seed=0)
    g = torch.Generator().manual_seed(4)
    with torch.no_grad():
        cereb.w_exc[:, :, 0] = torch.rand(cereb.w_exc.shape[:2], generator=g, dtype=torch.float64)
        cereb.w_inh[:, :, 0] = torch.rand(cereb.w_inh.shape[:2], generator=g, dtype=torch.float64)
        surr.learner.w_exc.copy_(cereb.w_exc[:, :, 0])
        surr.learner.w_inh.copy_(cereb.w_inh[:, :, 0])
    batch = surr.swing_batch()
    p_cereb, ctx = cereb.release_probability(batch)
    p_surr, surr_ctx = surr.learner.release_probability(batch)
    assert ctx.spikes[..., 0].sum() > 0
    assert torch.equal(surr_ctx.spikes[..., 0], ctx.spikes[..., 0])
    torch.testing.assert_close(p_surr, p_cereb, rtol=1e-12, atol=1e-15)


# ---------------------------------------------------------------------- backward
@pytest.mark.parametrize("surrogate,k,points", [
    ("fast_sigmoid", 10.0, [(0.0, 1.0), (0.1, 0.25), (-0.3, 1 / 16)]),      # 1 / (1 + k|m|)^2
    ("arctan", 2.0, [(0.0, 1.0), (1 / math.pi, 0.5), (-1 / math.pi, 0.5)]),  # (k/2) / (1 + (pi k m / 2)^2)
])
def test_spike_backward_is_the_published_surrogate(surrogate, k, points):
    m = torch.tensor([p for p, _ in points], dtype=torch.float64, requires_grad=True)
    s = surrogate_spike(m, surrogate, k)
    assert torch.equal(s.detach(), (m.detach() >= 0).double())
    (grad,) = torch.autograd.grad(s.sum(), m)
    torch.testing.assert_close(grad, torch.tensor([d for _, d in points], dtype=torch.float64),
                               rtol=1e-14, atol=0)
    # the surrogate is the derivative of its antiderivative (torch's autograd of the smooth form)
    x = torch.linspace(-2, 2, 101, dtype=torch.float64, requires_grad=True)
    (smooth,) = torch.autograd.grad(surrogate_antiderivative(x, surrogate, k).sum(), x)
    (ours,) = torch.autograd.grad(surrogate_spike(x, surrogate, k).sum(), x)
    torch.testing.assert_close(ours, smooth, rtol=1e-12, atol=1e-14)


def small_network_loss(w, traces, c, e, surrogate, k, smooth):
    """A small network as the learner's: drive = traces @ w, the release PC through time, a loss
    on its release distribution (escape noise) and on its spikes."""
    drive = torch.einsum("tn,bn->bt", traces, w)
    spikes, margin = release_pc_run(drive, NEURON, 0.001, surrogate, k, smooth)
    p = release_distribution(spike_probability(margin, 0.5), 0.02)
    return (p * c).sum() + (spikes * e).sum()


@pytest.mark.parametrize("surrogate", ["fast_sigmoid", "arctan"])
def test_bptt_gradcheck_with_the_spike_replaced_by_its_surrogate(surrogate):
    """Check mode: the spike's forward is the surrogate's antiderivative, its backward the
    hand-written surrogate; gradcheck holds BPTT through 40 steps to finite differences."""
    g = torch.Generator().manual_seed(2)
    traces = torch.rand(40, 6, generator=g, dtype=torch.float64)
    w = (0.8 * torch.rand(2, 6, generator=g, dtype=torch.float64)).requires_grad_()
    c, e = torch.randn(2, 40, generator=g, dtype=torch.float64), torch.randn(2, 40, generator=g, dtype=torch.float64)
    assert torch.autograd.gradcheck(lambda w: small_network_loss(w, traces, c, e, surrogate, 2.0, True), (w,),
                                    eps=1e-6, atol=1e-7, rtol=1e-5)


def test_bptt_equals_the_hand_derived_adjoint():
    """Heaviside forward: autograd's gradient w.r.t. the drive equals the reverse-time adjoint of
    the neuron written out by hand, with delta(m) replaced by 1 / (1 + k|m|)^2."""
    k = 4.0
    g = torch.Generator().manual_seed(3)
    drive = (0.5 + 1.5 * torch.rand(3, 120, generator=g, dtype=torch.float64)).requires_grad_()
    c, e = torch.randn(3, 120, generator=g, dtype=torch.float64), torch.randn(3, 120, generator=g, dtype=torch.float64)
    spikes, margin = release_pc_run(drive, NEURON, 0.001, "fast_sigmoid", k)
    (auto,) = torch.autograd.grad((margin * c).sum() + (spikes * e).sum(), drive)
    d_m, d_th = math.exp(-0.001 / 0.005), math.exp(-0.001 / 0.020)
    m = margin.detach()
    expected = torch.zeros_like(drive)
    g_v, g_th = torch.zeros(3, dtype=torch.float64), torch.zeros(3, dtype=torch.float64)
    for t in reversed(range(120)):
        g_spike = e[:, t] + NEURON.threshold_jump * g_th            # theta_t = a_t + J s_t
        g_margin = c[:, t] + g_spike / (1.0 + k * m[:, t].abs()) ** 2
        g_v_t = g_v + g_margin                                       # m_t = v_t - a_t
        g_a = g_th - g_margin
        expected[:, t] += (1.0 - d_m) * g_v_t                        # v_t = d_m v_{t-1} + (1 - d_m) u_t
        g_v, g_th = d_m * g_v_t, d_th * g_a
    expected[:, 0] += g_v                                            # v_{-1} = u_0 (settled)
    assert spikes.sum() > 10
    torch.testing.assert_close(auto, expected, rtol=1e-12, atol=1e-14)


# ---------------------------------------------------------------------- the learner
def config(params_class=SurrogateParams, **kw) -> ThrowingConfig:
    return ThrowingConfig(learner=params_class(**kw), dtype="float64")


@pytest.mark.parametrize("params_class", [SurrogateParams, SurrogateCfParams])
def test_builds_from_defaults_and_starts_uniform(params_class):
    task = ThrowingTask(ThrowingConfig(learner=params_class()), n_learners=2, seed=0)
    assert isinstance(task.learner, (SurrogateLearner, SurrogateCfLearner))
    p, context = task.learner.release_probability(task.swing_batch())
    torch.testing.assert_close(p, torch.full_like(p, 1.0 / p.shape[-1]), rtol=1e-6, atol=0)
    assert not p.requires_grad and context.probs.requires_grad
    spikes = task.learner.trial_spikes(context)
    assert spikes.shape == (2, p.shape[1], 1) and task.learner.cell_names() == ["release"]


def test_bad_params_and_tasks_are_refused():
    with pytest.raises(ConfigError, match="learner.surrogate"):
        SurrogateParams(surrogate="relu")
    with pytest.raises(ConfigError, match="learner.steepness"):
        SurrogateParams(steepness=-1.0)
    with pytest.raises(ConfigError, match="learner.baseline_rate"):
        SurrogateCfParams(baseline_rate=0.0)
    two_links = ArmParams(links=[LinkParams(0.25, 0.5), LinkParams(0.25, 0.5)])
    with pytest.raises(ConfigError, match="arm.links"):
        ThrowingConfig(arm=two_links, swing=TwoLinkSwing(), learner=SurrogateCfParams())


def test_cf_regime_is_told_only_what_the_cf_tells():
    task = ThrowingTask(config(SurrogateCfParams), n_learners=2, seed=1)
    seen: list[Feedback] = []
    learn = task.learner.learn
    task.learner.learn = lambda b, c, r, fb: (seen.append(fb), learn(b, c, r, fb))[1]
    for _ in range(3):
        task.trial()
    assert len(seen) == 3
    for fb in seen:
        assert all((getattr(fb, name) is None) == (name not in ("cf_error", "too_high")) for name in Feedback._fields)


@pytest.mark.parametrize("params_class", [SurrogateParams, SurrogateCfParams])
def test_a_learners_run_does_not_depend_on_its_batch(params_class):
    together = ThrowingTask(config(params_class), n_learners=3, seed=5)
    alone = [ThrowingTask(config(params_class), n_learners=1, seed=5 + b) for b in range(3)]
    for _ in range(6):
        r = together.trial()
        for b, task in enumerate(alone):
            assert int(task.trial().release_step[0]) == int(r.release_step[b])
    for b, task in enumerate(alone):
        torch.testing.assert_close(task.learner.w_exc[0], together.learner.w_exc[b], rtol=1e-9, atol=1e-12)
        torch.testing.assert_close(task.learner.w_inh[0], together.learner.w_inh[b], rtol=1e-9, atol=1e-12)
    assert together.learner.w_exc.abs().sum() > 0


@pytest.mark.parametrize("params_class", [SurrogateParams, SurrogateCfParams])
def test_resume_from_state_dict_equals_uninterrupted(params_class):
    straight = ThrowingTask(config(params_class), n_learners=2, seed=7)
    first = ThrowingTask(config(params_class), n_learners=2, seed=7)
    for _ in range(4):
        straight.trial()
        first.trial()
    state = first.state_dict()
    resumed = ThrowingTask(config(params_class), n_learners=2, seed=7)
    resumed.load_state_dict(state)
    for _ in range(4):
        a, b = straight.trial(), resumed.trial()
        assert torch.equal(a.release_step, b.release_step)
    assert torch.equal(straight.learner.w_exc, resumed.learner.w_exc)
    assert torch.equal(straight.learner.w_inh, resumed.learner.w_inh)
    moments = lambda t: [s["exp_avg"] for s in t.learner.optimizer.state_dict()["state"].values()]
    assert all(torch.equal(x, y) for x, y in zip(moments(straight), moments(resumed)))


def test_rich_regime_beats_uniform_release_chance():
    """Hits in trials 31..45 of 6 learners against uniform release at each learner's gain then
    (chance = good window / swing length): a z > 4 binomial margin."""
    B, n, last = 6, 45, 15
    task = ThrowingTask(ThrowingConfig(learner=SurrogateParams()), n_learners=B, seed=100)
    hits, chance = 0.0, []
    for k in range(n):
        r = task.trial()
        if k >= n - last:
            hits += float(r.hit.float().sum())
            chance += [good_window(a, task.config.target, task.config.arm).width_s / 0.5 for a in r.alpha_per_s.tolist()]
    expected = sum(chance)
    sd = math.sqrt(sum(c * (1 - c) for c in chance))
    assert hits > expected + 4 * sd, (hits, expected, sd)


def test_learn_gains_makes_the_gains_per_learner_parameters():
    task = ThrowingTask(config(SurrogateParams, learn_gains=True), n_learners=2, seed=3)
    learner = task.learner
    names = {name for name, _ in learner.named_parameters()}
    assert names == {"w_exc", "w_inh", "gain_exc", "gain_inh", "bias"}
    before = learner.bias.detach().clone()
    for _ in range(3):
        task.trial()
    assert not torch.equal(learner.bias.detach(), before)
    assert learner.gain_exc.shape == (2,) and bool((learner.gain_inh >= 0).all())
    assert "bias" in learner.state_dict() and "bias" not in ThrowingTask(config(), n_learners=2).learner.state_dict()
