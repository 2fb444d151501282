r"""Plasticity rules of the cerebellar learner, as plug-ins (``learner.init_args.rule``).

A rule turns one trial's activity into the weight change of every Purkinje cell and decides what
is kept. The math of the synapse lives in :mod:`cerebtorch.network.plasticity` (pure functions
returning ``dw``); a rule here gathers the trial's activity from the learner's swings, calls them
and commits in place.

- :class:`AbPfLtpParams` (the paper): AB–PF LTP on every PC; the release PC's change is
  discarded when its climbing fibre signals a miss (``cf_forgets``, True in the paper).
- :class:`CfLtdParams` (ablation, classic Marr–Albus): no AB LTP on the release PC, whose
  weights start at 1; a miss depresses the PF synapses active around the release. State PCs keep
  AB LTP.

Each gathers the trial's AB–PF activity on the learner's backend (:mod:`cerebtorch.learners.ab_ltp`:
per-learner traces, per-swing sums, or one compiled pass); the tests hold them to the same weights.
The library's default, the self-timed release rule, is :mod:`cerebtorch.learners.rules_self_timed`.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import ClassVar

import torch

from cerebtorch.learners.ab_ltp import ltp_commit_compiled, pending_change, pending_grouped
from cerebtorch.network.backend import Backend
from cerebtorch.network.plasticity import cf_ltd, commit
from cerebtorch.plugins import plugin_base
from cerebtorch.validation import ConfigError, check_positive


@plugin_base
@dataclass(frozen=True)
class RuleParams:
    """Base of a plasticity rule's config: the AB–PF learning rates every rule uses for the state
    PCs (per second of full-rate PF activity); a subclass sets :attr:`rule_class`."""

    rule_class: ClassVar[type["PlasticityRule"]]

    release_rate_per_s: float = 400.0
    """eta for the release PC, excitatory synapses"""
    state_rate_per_s: float = 100.0
    """eta for the state PCs, excitatory synapses"""
    inhibitory_rate_scale: float = 1.0
    """eta of inhibitory synapses relative to excitatory ones"""

    def __post_init__(self) -> None:
        check_positive("rule.release_rate_per_s", self.release_rate_per_s, upper=1e6, allow_zero=True)
        check_positive("rule.state_rate_per_s", self.state_rate_per_s, upper=1e6, allow_zero=True)
        check_positive("rule.inhibitory_rate_scale", self.inhibitory_rate_scale, upper=1e3, allow_zero=True)

    def build(self) -> "PlasticityRule":
        return self.rule_class(self)


class PlasticityRule(torch.nn.Module, abc.ABC):
    """Learns in place from one trial; may hold per-learner buffers (B, ...) of its own, made in
    :meth:`setup` (they travel in the learner's checkpoint)."""

    wants_output: ClassVar[bool] = False
    """True: the trial's context carries the release PC's own normalised output (``context.output``)"""

    def __init__(self, params: RuleParams):
        super().__init__()
        self.params = params

    def setup(self, learner) -> None:
        """Called once the learner's weights exist: register per-learner buffers here (default: none)."""

    def release_excitability(self) -> torch.Tensor | None:
        """(B,) offset added to the release PC's drive before its neuron runs (default: None, no offset)."""
        return None

    def clear_cache(self) -> None:
        """Forget cached per-swing work (default: nothing cached)."""

    def rates(self, n_state: int, dtype: torch.dtype) -> tuple[torch.Tensor, torch.Tensor]:
        """Excitatory and inhibitory rates (n_pc,), release PC first."""
        q = self.params
        exc = torch.tensor([q.release_rate_per_s] + [q.state_rate_per_s] * n_state, dtype=dtype)
        return exc, exc * q.inhibitory_rate_scale

    def initial_weights(self, w_exc: torch.Tensor, w_inh: torch.Tensor) -> None:
        """Set the weights a learner starts from, in place (default: leave them at 0)."""

    @abc.abstractmethod
    def learn(self, learner, context, release_time_s: torch.Tensor, feedback) -> None:
        """Apply this trial's change to ``learner.w_exc`` and ``learner.w_inh`` in place; ``context``
        is the trial's :class:`~cerebtorch.learners.cerebellar.CerebellarContext` (swing groups,
        spikes, margins), ``release_time_s`` (B,) the release times (:meth:`command_centre` gives
        the release command's centres on the release PC's AB)."""

    @staticmethod
    def command_centre(learner, release_time_s: torch.Tensor) -> torch.Tensor:
        """The centres (B,) of the release command on the release PC's AB: ``purkinje.release_ab_lead_s``
        before each release (0 in the paper)."""
        return release_time_s - learner.purkinje.release_ab_lead_s


@dataclass(frozen=True)
class AbPfLtpParams(RuleParams):
    """The paper's rule: AB–PF LTP on every PC, the CF discards a miss's learning."""

    cf_forgets: bool = True
    """the CF error discards the release PC's pending change (False: ablation, learning from
    every throw)"""

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.cf_forgets, bool):
            raise ConfigError(f"rule.cf_forgets must be true or false, got {self.cf_forgets!r}")


class AbPfLtp(PlasticityRule):
    def learn(self, learner, context, release_time_s, feedback) -> None:
        keep = torch.ones(learner.n_learners, learner.n_purkinje, dtype=torch.bool, device=learner.device)
        if self.params.cf_forgets:
            keep[:, 0] = ~feedback.cf_error
        self.commit_ab_ltp(learner, context.groups, self.command_centre(learner, release_time_s), keep)

    @staticmethod
    def commit_ab_ltp(learner, groups, release_time_s, keep: torch.Tensor) -> None:
        """AB–PF LTP of every PC, committed where ``keep`` (B, n_pc), on the learner's backend."""
        pending = pending_change(learner)
        if learner.backend is Backend.COMPILED and pending is pending_grouped:
            ltp_commit_compiled(learner, groups, release_time_s, keep)
            return
        dw_exc, dw_inh, _ = pending(learner, groups, release_time_s)
        commit(learner.w_exc, dw_exc, keep)
        commit(learner.w_inh, dw_inh, keep)


AbPfLtpParams.rule_class = AbPfLtp


@dataclass(frozen=True)
class CfLtdParams(RuleParams):
    """Ablation: the release PC learns only by CF LTD after a miss (classic Marr–Albus)."""

    ltd_rate_per_s: float = 400.0
    """eta of CF LTD (per second of PF activity around the release)"""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_positive("rule.ltd_rate_per_s", self.ltd_rate_per_s, upper=1e6, allow_zero=True)


class CfLtd(PlasticityRule):
    def initial_weights(self, w_exc, w_inh) -> None:
        w_exc[..., 0] = 1.0       # LTD can only carve a silent region out of a firing cell

    def learn(self, learner, context, release_time_s, feedback) -> None:
        groups, release_time_s = context.groups, self.command_centre(learner, release_time_s)
        keep = torch.ones(learner.n_learners, learner.n_purkinje, dtype=torch.bool, device=learner.device)
        dw_exc, dw_inh, burst_exc = pending_change(learner)(learner, groups, release_time_s)
        keep[:, 0] = feedback.cf_error          # no AB LTP on the release PC; a miss depresses instead
        dw_exc[..., 0] = cf_ltd(burst_exc, learner.w_exc[..., 0], self.params.ltd_rate_per_s)
        dw_inh[..., 0] = 0.0
        commit(learner.w_exc, dw_exc, keep)
        commit(learner.w_inh, dw_inh, keep)


CfLtdParams.rule_class = CfLtd
