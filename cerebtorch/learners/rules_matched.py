r"""The matched release rule: a plasticity plug-in of the cerebellar learner whose release PC learns
to make its *own output* match the kept release (``learner.init_args.rule``: ``MatchedParams``).

Why (docs/robustness.md): the paper's rule moves each PF weight toward the release command, so
the PC's *drive* peaks at a kept release, but the release is drawn from its *output*, which lags
and reshapes the drive by every gain, time constant and width on the path. The next release then
recurs off the kept one by a setting-dependent offset; nothing pulls it back until it falls off
the window's edge, and learning collapses when the offset is more than a fraction of a ms.

Three local parts, each applied in place on the batched tensors (B, ...), no gradient:

1. **Output matching** on a kept trial (CF silent): :func:`~cerebtorch.learners.release_matching.matching_update`
   with the teacher ``q = mu e_hat + (1 - mu) normalise(e_hat p_hat)``: pre x teacher is LTP, pre x
   the PC's own normalised output is LTD, each synapse by its PSP (the PF input through the
   membrane); the normalised-LMS step makes the kept release's log-probability rise by about
   ``rate`` whatever the gains, noise width or encoding size. Fixed point: the output has the
   teacher's moments, so there is no intrinsic drift.
2. **CF LTD after a miss**: CF + PF at the missed release depresses those synapses (rate
   ``miss_rate``), a restoring force that pushes releases off the window's edges.
3. **Intrinsic excitability**: a per-learner offset of the release PC's bias,
   ``b_b += eta_h (m* - max_t margin_b)`` after every trial, holds the PC's peak just below
   threshold, so it reads out through escape noise and its bias and threshold dynamics stop
   mattering.

The state PCs keep the paper's AB–PF LTP (:class:`~cerebtorch.learners.rules.AbPfLtpParams`).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from cerebtorch.learners.rules import AbPfLtp, AbPfLtpParams, PlasticityRule
from cerebtorch.learners import release_matching as matching
from cerebtorch.validation import check_positive, check_range


@dataclass(frozen=True)
class MatchedParams(AbPfLtpParams):
    """The matched release rule (module docstring); the state PCs learn as in the paper."""

    rate: float = 2.0
    """rho: rise of the kept release's log-probability per kept trial (nats)"""
    miss_rate: float = 2.0
    """rho_miss: fall of a missed release's log-probability after a miss (nats; CF LTD)"""
    teacher_mix: float = 0.3
    """mu: share of the plain release command in the teacher; the rest is the PC's own output
    gated by the command, which sharpens the learned distribution below the command's width"""
    excitability_rate: float = 0.5
    """eta_h: gain of the release PC's excitability on its peak-margin error (per trial)"""
    peak_margin: float = -0.1
    """m*: the peak margin v - threshold the excitability holds the release PC at (threshold units)"""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_positive("rule.rate", self.rate, upper=100.0, allow_zero=True)
        check_positive("rule.miss_rate", self.miss_rate, upper=100.0, allow_zero=True)
        check_range("rule.teacher_mix", self.teacher_mix, 0.0, 1.0)
        check_positive("rule.excitability_rate", self.excitability_rate, upper=100.0, allow_zero=True)
        check_range("rule.peak_margin", self.peak_margin, -10.0, 10.0)


class ReleasePcRule(AbPfLtp):
    """What the release-PC rules (matched, self-timed) share: each learner's release-PC
    excitability offset (B,), a checkpointed buffer, and the swings' PSP features, kept while a
    swing is cached; the state PCs learn as in the paper."""

    def __init__(self, params: AbPfLtpParams):
        super().__init__(params)
        self._features: dict[int, tuple] = {}

    def setup(self, learner) -> None:
        self.register_buffer("excitability", torch.zeros(learner.n_learners, dtype=learner.w_exc.dtype,
                                                         device=learner.device))

    def release_excitability(self) -> torch.Tensor:
        return self.excitability

    def clear_cache(self) -> None:
        self._features.clear()

    def features(self, learner, swing) -> tuple:
        """``(psi_exc (T, n_gc), psi_inh (T, n_sc), k_bar)`` of a swing: the PSPs of its
        (normalised) PF traces and their mean squared norm, kept while the swing is cached."""
        hit = self._features.get(id(swing))
        if hit is not None and hit[0] is swing:
            return hit[1]
        p, dt = learner.purkinje, learner.task_spec.dt_s
        gran, stel = swing.granule, swing.stellate
        if p.normalise:
            gran, stel = gran * swing.inv_norm_granule[:, None], stel * swing.inv_norm_stellate[:, None]
        gran = matching.membrane_features(gran, p.neuron.tau_membrane_s, dt).contiguous()
        stel = matching.membrane_features(stel, p.neuron.tau_membrane_s, dt).contiguous()
        out = (gran, stel, matching.mean_kernel(gran, stel, p.release_excitatory_gain, p.release_inhibitory_gain))
        if learner.swings.is_cached(swing):
            self._features[id(swing)] = (swing, out)
        return out


class MatchedRelease(ReleasePcRule):
    """The matched rule: its excitability offset and PSP features are :class:`ReleasePcRule`'s."""

    def learn(self, learner, context, release_time_s, feedback) -> None:
        release_time_s = self.command_centre(learner, release_time_s)
        self._learn_release(learner, context, release_time_s, feedback.cf_error if self.params.cf_forgets else None)
        keep = torch.ones(learner.n_learners, learner.n_purkinje, dtype=torch.bool, device=learner.device)
        keep[:, 0] = False                         # the release PC learned above; the paper's rule teaches the rest
        self.commit_ab_ltp(learner, context.groups, release_time_s, keep)

    def _learn_release(self, learner, context, release_time_s, cf_error) -> None:
        q, p, dt = self.params, learner.purkinje, learner.task_spec.dt_s
        dtype = learner.w_exc.dtype
        t = context.groups[0][0].t_s
        p_hat = matching.normalised_output(context.margin[..., 0].to(torch.float64), p.release_noise_beta)
        e_hat = matching.normalised_command(t, release_time_s, p.release_ab_sigma_s, dt)
        gated = e_hat * p_hat
        gated = gated / gated.sum(-1, keepdim=True).clamp(min=torch.finfo(gated.dtype).tiny)
        teacher = q.teacher_mix * e_hat + (1.0 - q.teacher_mix) * gated
        error = (teacher - p_hat).to(dtype)                                       # (B, T)
        rate = torch.full((learner.n_learners,), q.rate, dtype=dtype, device=learner.device)
        if cf_error is not None:                   # a miss depresses the PFs active at it: CF LTD
            rate = torch.where(cf_error, torch.full_like(rate, -q.miss_rate), rate)
            error = torch.where(cf_error[:, None], e_hat.to(dtype), error)
        for swing, idx in context.groups:
            psi_e, psi_i, k_bar = self.features(learner, swing)
            dw_e, dw_i = matching.matching_update(error[idx], psi_e, psi_i, rate[idx], p.release_excitatory_gain,
                                                  p.release_inhibitory_gain, p.release_noise_beta, k_bar)
            learner.w_exc[idx, :, 0] = (learner.w_exc[idx, :, 0] + dw_e).clamp_(0.0, 1.0)
            learner.w_inh[idx, :, 0] = (learner.w_inh[idx, :, 0] + dw_i).clamp_(0.0, 1.0)
        if q.excitability_rate > 0:
            peak = context.margin[..., 0].amax(-1).to(dtype)                       # (B,)
            self.excitability.add_(q.excitability_rate * (q.peak_margin - peak)).clamp_(-10.0, 10.0)


MatchedParams.rule_class = MatchedRelease
