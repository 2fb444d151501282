r"""The self-timed release rule, the cerebellar learner's default (``learner.init_args.rule``:
``SelfTimedParams``; the paper's AB–PF rule is ``cerebtorch.learners.rules.AbPfLtpParams``).

The release PC learns to make its *own output* match a teacher centred on the release it caused
(its own release spike), with a step that is large while its output is broad and small once it
is as sharp as the teacher. Four local parts, per learner ``b``, applied in place after every
trial on the batched tensors (B, ...), no gradient:

1. **Output matching, timed by the release** (CF silent: the throw was kept). With
   :math:`\hat p` the PC's noise-free release distribution, :math:`\hat e` a Gaussian kernel of
   width ``teacher_sigma_s`` around the release and :math:`q = \mu\hat e + (1-\mu)\,
   \mathrm{normalise}(\hat e\hat p)` (:func:`~cerebtorch.learners.release_matching.gated_teacher`),
   each synapse moves by its PSP times the error :math:`q - \hat p`
   (:func:`~cerebtorch.learners.release_matching.matching_update`): PF x teacher is LTP, PF x the
   PC's own output is LTD, a delta rule whose fixed point is an output with the teacher's moments.
   The timing comes from the PC's own spike, not from the release command on its AB, so an AB
   that leads or lags the release (``purkinje.release_ab_lead_s``) does not move what is learned.
2. **A step scaled by the PC's uncertainty**: rate :math:`\rho + \kappa u` with
   :math:`u = \max(0, \log(\max\hat e / \max\hat p))`
   (:func:`~cerebtorch.learners.release_matching.uncertainty`): one kept throw concentrates an
   untrained PC's output on it (the paper's one-shot learning), a trained PC averages kept throws.
   The rise of the margin at the release is capped so that the PC stays ``cap_nats`` escape-noise
   widths below threshold there (it reads out through escape noise, never by crossing threshold).
3. **CF LTD after a miss**: CF + PF activity at the missed release depresses those synapses, at
   rate :math:`\rho_{miss} + \kappa_{miss} u` (a broad output learns fast which releases miss).
4. **Intrinsic excitability**: a per-learner offset of the release PC's bias,
   :math:`b \mathrel{+}= \eta_h(m^* - \max_t m)`, :math:`m^* = -h\beta`, holds the PC's peak
   ``headroom_nats`` escape-noise widths below threshold, so its bias and threshold dynamics stop
   mattering and a kept throw has room to raise the margin at the release.

The state PCs keep the paper's AB–PF LTP. docs/robustness.md has the study that chose it and
what each part buys.
"""

from __future__ import annotations

from dataclasses import dataclass

import math

import numpy as np
import torch

from cerebtorch.learners import release_matching as matching
from cerebtorch.learners.rules import AbPfLtpParams
from cerebtorch.learners.rules_matched import ReleasePcRule
from cerebtorch.network.backend import Backend, kernels
from cerebtorch.validation import check_positive, check_range


@dataclass(frozen=True)
class SelfTimedParams(AbPfLtpParams):
    """The self-timed release rule (module docstring); the state PCs learn as in the paper."""

    rate: float = 2.0
    """rho: the kept step once the PC's output is as sharp as the teacher (LMS rate, normalised
    by the PSPs' mean squared norm)"""
    uncertainty_gain: float = 32.0
    """kappa: added to the kept step's rate per nat of the PC's uncertainty"""
    miss_rate: float = 2.0
    """rho_miss: rate of CF LTD at a missed release"""
    miss_uncertainty_gain: float = 12.0
    """kappa_miss: added to the CF LTD's rate per nat of the PC's uncertainty"""
    teacher_sigma_s: float = 0.001
    """width of the teacher kernel around the release (s)"""
    teacher_mix: float = 0.3
    """mu: share of the plain kernel in the teacher; the rest is the PC's own output gated by it"""
    headroom_nats: float = 30.0
    """h: the release PC's peak margin is held h escape-noise widths below threshold"""
    cap_nats: float = 1.0
    """a kept throw raises the release margin to at most this many escape-noise widths below threshold"""
    excitability_rate: float = 0.5
    """eta_h: gain of the release PC's excitability on its peak-margin error (per trial)"""

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("rate", "miss_rate"):
            check_positive(f"rule.{name}", getattr(self, name), upper=100.0, allow_zero=True)
        for name in ("uncertainty_gain", "miss_uncertainty_gain"):
            check_positive(f"rule.{name}", getattr(self, name), upper=1000.0, allow_zero=True)
        check_positive("rule.teacher_sigma_s", self.teacher_sigma_s, upper=0.05)
        check_range("rule.teacher_mix", self.teacher_mix, 0.0, 1.0)
        check_positive("rule.headroom_nats", self.headroom_nats, upper=200.0)
        check_range("rule.cap_nats", self.cap_nats, 0.0, self.headroom_nats,
                    reason="at least 0 and at most rule.headroom_nats")
        check_range("rule.excitability_rate", self.excitability_rate, 0.0, 2.0)


class SelfTimedRelease(ReleasePcRule):
    """The self-timed rule: its excitability offset and PSP features are :class:`~cerebtorch.learners.rules_matched.ReleasePcRule`'s;
    it also keeps each cached swing's active-fibre features for the compiled commit."""

    wants_output = True

    def __init__(self, params: SelfTimedParams):
        super().__init__(params)
        self._active: dict[int, tuple] = {}

    def clear_cache(self) -> None:
        super().clear_cache()
        self._active.clear()

    def learn(self, learner, context, release_time_s, feedback) -> None:
        cf_error = feedback.cf_error if self.params.cf_forgets else None
        self._learn_release(learner, context, release_time_s, cf_error)
        keep = torch.ones(learner.n_learners, learner.n_purkinje, dtype=torch.bool, device=learner.device)
        keep[:, 0] = False                         # the release PC learned above; the paper's rule teaches the rest
        self.commit_ab_ltp(learner, context.groups, self.command_centre(learner, release_time_s), keep)

    def errors(self, learner, context, release_time_s, cf_error):
        """What the release PC learns from this trial, per learner: ``(error (B, T) float64, rate (B,)
        float64 signed (+ kept, - CF LTD), release step (B,) int64, room (B,) float64)``: the room is
        how far (threshold units) a kept throw may raise the margin at the release step. The
        teacher lives in a window around the release (:func:`~cerebtorch.learners.release_matching.kernel_window`)."""
        q, p, dt = self.params, learner.purkinje, learner.task_spec.dt_s
        beta = p.release_noise_beta
        t = context.groups[0][0].t_s
        margin = context.margin[..., 0]                                             # (B, T)
        p_hat = context.output if context.output is not None else matching.normalised_output(
            margin.to(torch.float64), beta)
        rows, e_hat = matching.kernel_window(t, release_time_s, q.teacher_sigma_s, dt)   # (B, L)
        teacher = matching.gated_teacher(e_hat, p_hat.gather(1, rows), q.teacher_mix)
        u = matching.uncertainty(e_hat, p_hat)                                     # (B,) nats
        rate = q.rate + q.uncertainty_gain * u
        if cf_error is None:
            error = p_hat.neg()
        else:                                      # a miss depresses the PFs active at it: CF LTD
            rate = torch.where(cf_error, -(q.miss_rate + q.miss_uncertainty_gain * u), rate)
            error = p_hat * (cf_error.to(p_hat.dtype) - 1.0)[:, None]
            teacher = torch.where(cf_error[:, None], e_hat, teacher)
        error.scatter_add_(1, rows, teacher)                                       # q - p_hat, or e_hat after a miss
        step = rows[:, rows.shape[1] // 2]
        room = (-q.cap_nats * beta - margin.gather(1, step[:, None])[:, 0].to(torch.float64)).clamp_(min=0.0)
        return error, rate, step, room

    def _learn_release(self, learner, context, release_time_s, cf_error) -> None:
        if learner.backend is Backend.COMPILED and learner.device.type == "cpu" and context.output is not None:
            self._learn_compiled(learner, context, release_time_s, cf_error)
            return
        p = learner.purkinje
        error, rate, step, room = self.errors(learner, context, release_time_s, cf_error)
        lo, hi = matching.learner_supports(error)
        steps = torch.arange(error.shape[-1], device=error.device)
        error = torch.where((steps >= lo[:, None]) & (steps < hi[:, None]), error, torch.zeros_like(error))
        for swing, idx in context.groups:
            self._commit_group(learner, swing, idx, error[idx], rate[idx], step[idx], room[idx])
        if self.params.excitability_rate > 0:
            peak = context.margin[..., 0].amax(-1).to(self.excitability.dtype)      # (B,)
            target = -self.params.headroom_nats * p.release_noise_beta
            self.excitability.add_(self.params.excitability_rate * (target - peak)).clamp_(-10.0, 10.0)

    def _commit_group(self, learner, swing, idx, error, rate, step, room) -> None:
        """The matching change of one swing's learners, capped at the release and committed."""
        p, dtype = learner.purkinje, learner.w_exc.dtype
        psi_e, psi_i, k_bar = self.features(learner, swing)
        gE, gI, beta = p.release_excitatory_gain, p.release_inhibitory_gain, p.release_noise_beta
        ones = torch.ones_like(rate, dtype=dtype)
        dw_e, dw_i = matching.matching_update(error.to(dtype), psi_e, psi_i, ones, gE, gI, beta, k_bar)  # per unit rate
        rise = (gE * (psi_e[step] * dw_e).sum(-1) - gI * (psi_i[step] * dw_i).sum(-1)).to(torch.float64)
        capped = torch.where((rate > 0) & (rise > 0), torch.minimum(rate, room / rise.clamp(min=1e-300)), rate)
        scale = capped.to(dtype)[:, None]
        learner.w_exc[idx, :, 0] = (learner.w_exc[idx, :, 0] + scale * dw_e).clamp_(0.0, 1.0)
        learner.w_inh[idx, :, 0] = (learner.w_inh[idx, :, 0] + scale * dw_i).clamp_(0.0, 1.0)

    def active_features(self, learner, swing) -> tuple:
        """The PSPs of a swing's active fibres for the compiled commit, its ``k_bar``, and the
        tensors behind the NumPy views (kept alive with them); kept while the swing is cached."""
        hit = self._active.get(id(swing))
        if hit is not None and hit[0] is swing:
            return hit[1]
        p, dt = learner.purkinje, learner.task_spec.dt_s
        act_e, tr_e, act_i, tr_i = swing.active_traces()
        if p.normalise:
            tr_e, tr_i = tr_e * swing.inv_norm_granule[:, None], tr_i * swing.inv_norm_stellate[:, None]
        decay = math.exp(-dt / p.neuron.tau_membrane_s)
        psi_e, psi_i = matching.membrane_features_cpu(tr_e, decay), matching.membrane_features_cpu(tr_i, decay)
        k_bar = matching.mean_kernel(psi_e, psi_i, p.release_excitatory_gain, p.release_inhibitory_gain)
        held = (act_e.contiguous(), psi_e, *matching.live_steps(psi_e), act_i.contiguous(), psi_i,
                *matching.live_steps(psi_i))
        out = (kernels().release_matching.ActiveFeatures(*(x.numpy() for x in held)), k_bar, held)
        if learner.swings.is_cached(swing):
            self._active[id(swing)] = (swing, out)
        return out

    def _learn_compiled(self, learner, context, release_time_s, cf_error) -> None:
        """:meth:`errors`, :meth:`_commit_group` and the excitability step of every learner in one
        compiled call per swing (:func:`~cerebtorch.learners.release_matching.learn_cpu`)."""
        q, p, dt = self.params, learner.purkinje, learner.task_spec.dt_s
        kernel = kernels().release_matching
        t_s = context.groups[0][0].t_s
        no_error = torch.zeros(learner.n_learners, dtype=torch.bool)
        trial = kernel.Trial(t_s.contiguous().numpy(), context.output.contiguous().numpy(), context.margin.numpy(),
                             release_time_s.contiguous().numpy(),
                             (cf_error if cf_error is not None else no_error).contiguous().numpy())
        rule = kernel.Rule(dt, q.teacher_sigma_s, int(math.ceil(matching.KERNEL_HALF_WIDTH * q.teacher_sigma_s / dt)),
                           q.teacher_mix, q.rate, q.uncertainty_gain, q.miss_rate, q.miss_uncertainty_gain,
                           p.release_noise_beta, q.cap_nats, -q.headroom_nats * p.release_noise_beta,
                           q.excitability_rate, matching.SUPPORT_TOLERANCE, cf_error is not None)
        known = learner.finite_known()        # the last verdict on the weights, if nothing wrote them since
        for swing, idx in context.groups:
            features, k_bar, _ = self.active_features(learner, swing)
            gains = kernel.Gains(p.release_noise_beta / k_bar, p.release_excitatory_gain, p.release_inhibitory_gain)
            learners = idx.cpu().numpy().astype(np.int64, copy=False)
            finite = matching.learn_cpu(features, trial, rule, gains, learners, learner.w_exc, learner.w_inh,
                                        self.excitability)
            if known is not None:
                known.numpy()[learners] &= finite
        if known is not None:                 # only the kernel wrote, and it checked what it wrote
            learner.remember_finite(known)


SelfTimedParams.rule_class = SelfTimedRelease
