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

Each has three implementations of the same change, chosen by the learner's backend: the
straightforward one (:func:`pending_reference`, per-learner traces), the grouped one
(:func:`pending_grouped`, per-swing sums plus a window around the release; needs a spontaneous AB
level a_0 > 0) and, for AB LTP on the CPU, one compiled pass
(:func:`~cerebtorch.network.plasticity.ltp_commit`). The tests
hold them to the same weights.
"""

from __future__ import annotations

import abc
import functools
import math
from dataclasses import dataclass
from typing import ClassVar

import torch

from cerebtorch.learners.granule_swings import learners_by_swing
from cerebtorch.network.backend import Backend, note_fallback
from cerebtorch.network.plasticity import ab_pf_ltp, cf_ltd, commit, instar_update, ltp_commit, pack_ltp_swings
from cerebtorch.network.release import release_ab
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
        spikes, margins), ``release_time_s`` (B,) the release command's centres."""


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
        self.commit_ab_ltp(learner, context.groups, release_time_s, keep)

    @staticmethod
    def commit_ab_ltp(learner, groups, release_time_s, keep: torch.Tensor) -> None:
        """AB–PF LTP of every PC, committed where ``keep`` (B, n_pc), on the learner's backend."""
        pending = pending_change(learner)
        if learner.backend is Backend.COMPILED and pending is pending_grouped:
            _ltp_commit_compiled(learner, groups, release_time_s, keep)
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
        groups = context.groups
        keep = torch.ones(learner.n_learners, learner.n_purkinje, dtype=torch.bool, device=learner.device)
        dw_exc, dw_inh, burst_exc = pending_change(learner)(learner, groups, release_time_s)
        keep[:, 0] = feedback.cf_error          # no AB LTP on the release PC; a miss depresses instead
        dw_exc[..., 0] = cf_ltd(burst_exc, learner.w_exc[..., 0], self.params.ltd_rate_per_s)
        dw_inh[..., 0] = 0.0
        commit(learner.w_exc, dw_exc, keep)
        commit(learner.w_inh, dw_inh, keep)


CfLtdParams.rule_class = CfLtd


# ---------------------------------------------------------------------- the trial's activity
def pending_change(learner):
    """The implementation of the AB–PF change for the learner's backend: :func:`pending_reference`
    on ``reference``, :func:`pending_grouped` on ``grouped`` and ``compiled`` (where the compiled
    rule fuses it with the commit). The grouped form needs a spontaneous AB level a_0 > 0; with
    a_0 = 0 the reference form runs instead, and says so once."""
    if learner.backend is Backend.REFERENCE:
        return pending_reference
    if learner.purkinje.ab_spontaneous > 0:
        return pending_grouped
    note_fallback("purkinje.ab_spontaneous", f"0 leaves the AB gate without the steady level that backend "
                  f"'{learner.backend.value}' sums per swing; the AB-PF LTP runs the reference rule (the same change)")
    return pending_reference


def release_burst(t_s: torch.Tensor, release_time_s: torch.Tensor, purkinje) -> torch.Tensor:
    """The release command e(t) (B, T), so that the release PC's AB is a_0 + (1 - a_0) e."""
    return (release_ab(t_s, release_time_s, purkinje) - purkinje.ab_spontaneous) / (1.0 - purkinje.ab_spontaneous)


def pending_reference(learner, groups, release_time):
    """(dw_exc, dw_inh, burst_exc) of AB–PF LTP from per-learner traces: the rule as written."""
    gran, stel = learner.expanded_traces(groups)
    t = groups[0][0].t_s
    dtype = learner.w_exc.dtype
    state = torch.empty(learner.n_learners, t.shape[0], learner.n_purkinje - 1, dtype=dtype, device=learner.device)
    for swing, idx in groups:
        state[idx] = swing.state_ab
    release = release_ab(t, release_time, learner.purkinje).to(dtype)         # (B, T)
    ab = torch.cat([release[..., None], state], dim=-1)                        # (B, T, n_pc)
    dt = learner.task_spec.dt_s
    burst = release_burst(t, release_time, learner.purkinje).to(dtype)         # (B, T)
    burst_exc = dt * torch.einsum("bt,btn->bn", burst, gran)
    return (ab_pf_ltp(gran, ab, learner.w_exc, learner.rate_exc, dt),
            ab_pf_ltp(stel, ab, learner.w_inh, learner.rate_inh, dt, complement=True), burst_exc)


@functools.lru_cache(maxsize=16)
def _window_offsets(half: int, device: torch.device) -> torch.Tensor:
    """``arange(-half, half + 1)`` on ``device``, made once (callers only read it)."""
    return torch.arange(-half, half + 1, device=device)


def release_window(learner, swing, release_time):
    """Each learner's release window on its swing: rows (n_g, L) clamped to the swing and the
    release command e (n_g, L) there, 0 off the swing (the Gaussian is negligible past 8 sigma)."""
    p, dt = learner.purkinje, learner.task_spec.dt_s
    offsets = _window_offsets(int(math.ceil(8 * p.release_ab_sigma_s / dt)), learner.device)  # (L,)
    T = swing.t_s.shape[0]
    steps = torch.round((release_time - swing.t_s[0]) / dt).long()              # (n_g,)
    rows = steps[:, None] + offsets                                               # (n_g, L)
    valid = (rows >= 0) & (rows < T)
    rows = rows.clamp(0, T - 1)
    e = torch.exp(-0.5 * ((swing.t_s[rows] - release_time[:, None]) / p.release_ab_sigma_s) ** 2)
    return rows, torch.where(valid, e, torch.zeros_like(e)).to(learner.w_exc.dtype)


def _all_windows(learner, groups, release_time):
    """Every learner's release window (:func:`release_window`) in one call, (B, L) rows and
    command, when all swings of the trial share one time grid (each learner's window is computed
    on its own, so it is the same as per group); None otherwise."""
    t_s = groups[0][0].t_s
    if len(groups) < 2 or not all(s.t_s is t_s or torch.equal(s.t_s, t_s) for s, _ in groups):
        return None
    return release_window(learner, groups[0][0], release_time)


def pending_grouped(learner, groups, release_time):
    """Same change as :func:`pending_reference`, from per-swing sums and a window around the release.

    With a spontaneous AB level a_0 > 0 the AB gate is 1 throughout, so G is the PF's summed
    trace (per swing), the state PCs' A is per swing too, and only the release command needs
    per-learner work: ``A = a_0 G + (1 - a_0) dt sum_t x(t) e(t)`` with the Gaussian ``e``
    non-negligible only within a few sigma of the release.
    """
    a0, dt = learner.purkinje.ab_spontaneous, learner.task_spec.dt_s
    A_e, G_e = torch.empty_like(learner.w_exc), torch.empty_like(learner.w_exc)
    A_i, G_i = torch.empty_like(learner.w_inh), torch.empty_like(learner.w_inh)
    burst_exc = torch.empty_like(learner.w_exc[..., 0])
    for swing, idx in groups:
        rows, e = release_window(learner, swing, release_time[idx])                # (n_g, L)
        gran, stel = (x.reshape(rows.shape + (-1,)) for x in swing.trace_rows(rows.reshape(-1)))
        b_e = dt * torch.einsum("gl,gln->gn", e, gran)                              # (n_g, n_gc)
        b_i = dt * torch.einsum("gl,gln->gn", e, stel)                              # (n_g, n_sc)
        burst_exc[idx] = b_e
        A_e[idx, :, 0] = a0 * swing.G_exc + (1.0 - a0) * b_e
        A_e[idx, :, 1:] = swing.A_exc
        G_e[idx] = swing.G_exc[:, None]
        A_i[idx, :, 0] = (1.0 - a0) * (swing.G_inh - b_i)
        A_i[idx, :, 1:] = swing.A_inh
        G_i[idx] = swing.G_inh[:, None]
    return (instar_update(A_e, G_e, learner.w_exc, learner.rate_exc),
            instar_update(A_i, G_i, learner.w_inh, learner.rate_inh), burst_exc)


def _ltp_commit_compiled(learner, groups, release_time, keep) -> None:
    """:func:`pending_grouped` + :func:`commit` in one compiled pass over every swing's learners
    (CPU, AB LTP)."""
    dtype = learner.w_exc.dtype
    windows = _all_windows(learner, groups, release_time)
    held = all(swing.holds_traces for swing, _ in groups)
    swings, positions = None, None
    if held:                              # laid out once while the trials' swings are among them
        swings, positions = learner.laid_out("ltp", groups, lambda kept: pack_ltp_swings(
            [(*s.active_traces(), s.G_exc, s.A_exc, s.G_inh, s.A_inh) for s in kept], dtype))
    learners, swing_of = learners_by_swing(groups, positions)
    if held and windows is not None:      # each learner's window in one gather
        at = torch.from_numpy(learners).to(windows[0].device)
        rows, e = windows[0][at], windows[1][at]
    else:
        inputs, per_group = [], []
        for swing, idx in groups:
            rows, e = (windows[0][idx], windows[1][idx]) if windows else release_window(learner, swing,
                                                                                         release_time[idx])
            if swing.holds_traces:
                traces = swing.active_traces()
            else:                         # a one-off swing: its traces rebuilt in the windows only
                traces = swing.active_traces(rows.reshape(-1))
                rows = torch.arange(rows.numel(), device=rows.device).reshape(rows.shape)
            inputs.append((*traces, swing.G_exc, swing.A_exc, swing.G_inh, swing.A_inh))
            per_group.append((rows, e))
        if not held:
            swings = pack_ltp_swings(inputs, dtype)
        rows, e = per_group[0] if len(groups) == 1 else (torch.cat(x) for x in zip(*per_group))
    known = learner.finite_known()        # the last verdict on the weights, if nothing wrote them since
    wrote_finite = ltp_commit(swings, (learners, swing_of), (rows, e), (learner.w_exc, learner.w_inh),
                              (learner.rate_exc, learner.rate_inh), keep, learner.purkinje.ab_spontaneous,
                              learner.task_spec.dt_s)
    if known is not None:                 # only the kernel wrote, and it checked what it wrote
        known.numpy()[learners] &= wrote_finite.numpy()
        learner.remember_finite(known)
