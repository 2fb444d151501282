r"""The paper's learner: B sets of Purkinje-cell weights that choose the release and learn.

:meth:`CerebellarLearner.release_probability`: the swing -> mossy fibres -> granule/stellate
traces (:mod:`cerebtorch.learners.granule_swings`) -> PC drive -> spikes -> the release PC's
spike probability. :meth:`CerebellarLearner.learn`: the plasticity rule (``rule``, a plug-in of
:mod:`cerebtorch.learners.rules`; by default the self-timed release rule,
:mod:`cerebtorch.learners.rules_self_timed`) changes every PC's weights in place. It observes only
what the paper's circuit receives: the mossy-fibre state during the swing, its own release command
(AB), and after the throw the CF error and the too-high signal.

The execution backend is chosen in one place (:attr:`CerebellarLearner.backend`): ``reference``
(per-learner tensors, the torch neuron loop, the rule as written), ``grouped``
(learners on the same swing share one product; what a GPU runs) or ``compiled`` (the numba CPU
kernels). The tests hold the three to the same spikes, releases and weights.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import torch

from cerebtorch.learners.base import Learner, LearnerParams, TaskSpec
from cerebtorch.learners.finite_memo import FiniteMemo
from cerebtorch.learners.granule_swings import GranuleSwings, learners_by_swing
from cerebtorch.learners.rules import RuleParams
from cerebtorch.learners.rules_self_timed import SelfTimedParams
from cerebtorch.network.backend import Backend, choose_backend, note_fallback
from cerebtorch.network.backend import row_threads
from cerebtorch.network.mossy_fibres import MossyFibreEncoder
from cerebtorch.network.plasticity import all_finite
from cerebtorch.network.purkinje import (PurkinjeParams, event_drive, pack_swing_events, purkinje_drive,
                                         purkinje_spikes)
from cerebtorch.network.release import release_distribution, release_distribution_and_output, spike_probability
from cerebtorch.validation import ConfigError

MAX_STATE_CELLS = 64
"""most state Purkinje cells (the paper: 5)"""


@dataclass(frozen=True)
class CerebellarParams(LearnerParams):
    """The paper's cerebellar learner: its Purkinje layer and its plasticity rule."""

    purkinje: PurkinjeParams = field(default_factory=PurkinjeParams)
    """Purkinje layer, AB signals and release sampling"""
    rule: RuleParams = field(default_factory=SelfTimedParams)
    """the plasticity rule: the self-timed release rule (the default), the paper's AB-PF LTP with CF
    forgetting (:class:`~cerebtorch.learners.rules.AbPfLtpParams`), or an ablation"""

    def check_task(self, task: TaskSpec) -> None:
        p = self.purkinje
        p.neuron.check_dt(task.dt_s, "dt_s (Purkinje cells)")
        p.state_neuron.check_dt(task.dt_s, "dt_s (state Purkinje cells)")
        if len(p.state_cells) > MAX_STATE_CELLS:
            raise ConfigError(f"purkinje.state_cells: {len(p.state_cells)} cells, allowed at most "
                              f"{MAX_STATE_CELLS} (the paper has 5)")
        names = task.mossy_names
        for cell in p.state_cells:
            if cell.variable not in names:
                raise ConfigError(f"purkinje.state_cells: variable {cell.variable!r} is not a mossy variable {names}")


class CerebellarContext(NamedTuple):
    """What :meth:`CerebellarLearner.release_probability` hands on to :meth:`CerebellarLearner.learn`."""

    groups: list                  # [(Swing, learner indices)]
    spikes: torch.Tensor          # (B, T, n_pc)
    margin: torch.Tensor          # (B, T, n_pc) v - threshold
    output: torch.Tensor | None = None   # (B, T) float64 the release PC's own normalised output (no floor)


class CerebellarLearner(Learner):
    """The paper's model for B learners: weights (B, n_pf, n_pc), one release PC, state PCs."""

    observes = ("cf_error", "too_high")

    def __init__(self, params: CerebellarParams, task: TaskSpec, n_learners: int, seed: int = 0,
                 device: str | torch.device = "cpu"):
        super().__init__(params, task, n_learners, seed, device)
        self.purkinje = p = params.purkinje
        dtype = task.dtype
        self.encoder = MossyFibreEncoder(task.encoding, task.dt_s).to(device)
        self.swings = GranuleSwings(self.encoder, p, task, dtype)
        self._laid_out: dict = {}         # kernel layouts of the last trial's held swings (laid_out)
        self._finite_memo = FiniteMemo()  # the weights' last finiteness verdict (finite)
        self.rule = params.rule.build()
        n_gc, n_sc, B = task.encoding.n_granule, task.encoding.n_stellate, n_learners
        self.register_buffer("w_exc", torch.zeros(B, n_gc, p.n_purkinje, dtype=dtype, device=device))
        self.register_buffer("w_inh", torch.zeros(B, n_sc, p.n_purkinje, dtype=dtype, device=device))
        self.rule.initial_weights(self.w_exc, self.w_inh)
        self.rule.setup(self)
        gE, gI, bias = p.gains()
        self.register_buffer("gain_exc", gE.to(dtype).to(device), persistent=False)
        self.register_buffer("gain_inh", gI.to(dtype).to(device), persistent=False)
        self.register_buffer("bias", bias.to(dtype).to(device), persistent=False)
        rate_exc, rate_inh = self.rule.rates(len(p.state_cells), dtype)
        self.register_buffer("rate_exc", rate_exc.to(device), persistent=False)
        self.register_buffer("rate_inh", rate_inh.to(device), persistent=False)

    @property
    def device(self) -> torch.device:
        return self.w_exc.device

    @property
    def n_purkinje(self) -> int:
        return self.purkinje.n_purkinje

    @property
    def backend(self) -> Backend:
        """The execution path, chosen in one place from the device and the config (remembered
        per device: a trial asks several times)."""
        device, memo = self.w_exc.device, self.__dict__.get("_backend_memo")
        if memo is None or memo[0] != device:
            memo = self._backend_memo = (device, choose_backend(device, self.task_spec.backend))
        return memo[1]

    def clear_cache(self) -> None:
        self.swings.clear()
        self.rule.clear_cache()
        self._laid_out.clear()

    def groups(self, batch):
        """[(Swing, learner indices)] of this trial's swings (cached per key)."""
        self.swings.backend, self.swings.device_type = self.backend, self.device.type
        return self.swings.groups(batch, self.device)

    # ------------------------------------------------------------------ network
    def drive(self, groups) -> torch.Tensor:
        """Purkinje drive for the current weights, (B, T, n_pc); no learning, no randomness."""
        backend = self.backend
        if backend is Backend.REFERENCE:
            gran, stel = self.expanded_traces(groups)
            return purkinje_drive(gran, stel, self.w_exc, self.w_inh, self.purkinje)
        T = groups[0][0].t_s.shape[0]
        U = torch.empty(self.n_learners, T, self.n_purkinje, dtype=self.w_exc.dtype, device=self.device)
        normalise = self.purkinje.normalise
        if backend is Backend.COMPILED:
            if all(swing.events is not None for swing, _ in groups):
                decay = math.exp(-self.task_spec.dt_s / self.task_spec.encoding.trace_tau_s)
                swings, positions = self._swing_events(groups)
                event_drive(swings, learners_by_swing(groups, positions), (self.w_exc, self.w_inh),
                            (self.gain_exc, self.gain_inh, self.bias), decay, normalise, U)
                return U
            note_fallback("encoding.mode", f"{self.task_spec.encoding.mode!r} gives no spike lists for the "
                                           "compiled event-driven PC drive; it runs as grouped products")
        for swing, idx in groups:
            exc = _shared_product(swing.granule, self.w_exc[idx])                  # (n_g, T, n_pc)
            inh = _shared_product(swing.stellate, self.w_inh[idx])
            if normalise:
                exc = exc * swing.inv_norm_granule[None, :, None]
                inh = inh * swing.inv_norm_stellate[None, :, None]
            U[idx] = self.gain_exc * exc - self.gain_inh * inh + self.bias
        return U

    def _swing_events(self, groups) -> tuple[object, list[int]]:
        """The trial's swings laid out for one drive kernel call (:meth:`laid_out`)."""
        return self.laid_out("drive", groups, lambda swings: pack_swing_events(
            [(*s.events, *s.active_fibres(), s.inv_norm_granule, s.inv_norm_stellate) for s in swings]))

    def laid_out(self, name: str, groups, build) -> tuple[object, list[int]]:
        """``(build(swings), positions)`` for the trial's swings: ``positions[g]`` is where group
        ``g``'s swing lies in the layout. A layout of held swings is kept under ``name`` and
        reused while every swing of a trial is in it, in any order (learners move between levels,
        the levels mostly stay); a trial with a swing it lacks lays out that trial's swings anew.
        A one-off (noisy) swing is never kept past its trial."""
        swings = tuple(swing for swing, _ in groups)
        memo = self._laid_out.get(name)
        if memo is not None:
            kept, value, where = memo
            positions = [where.get(id(s), -1) for s in swings]
            if all(p >= 0 and kept[p] is s for p, s in zip(positions, swings)):
                return value, positions
        value = build(swings)
        if all(s.holds_traces for s in swings):
            self._laid_out[name] = (swings, value, {id(s): i for i, s in enumerate(swings)})
        else:
            self._laid_out.pop(name, None)
        return value, list(range(len(swings)))

    def expanded_traces(self, groups) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-learner traces (B, T, n_gc), (B, T, n_sc) for the reference path."""
        T = groups[0][0].t_s.shape[0]
        enc = self.task_spec.encoding
        gran = torch.empty(self.n_learners, T, enc.n_granule, dtype=self.w_exc.dtype, device=self.device)
        stel = torch.empty(self.n_learners, T, enc.n_stellate, dtype=self.w_exc.dtype, device=self.device)
        for swing, idx in groups:
            gran[idx] = swing.granule
            stel[idx] = swing.stellate
        return gran, stel

    def purkinje_spikes(self, drive: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, T, n_pc) drive -> (spikes, margin), both (B, T, n_pc); each trial starts from rest
        (:func:`cerebtorch.network.purkinje.purkinje_spikes`). The rule's release-PC
        excitability, where it has one, is added to the release PC's drive first (in place)."""
        offset = self.rule.release_excitability()
        if offset is not None:
            drive[..., 0] += offset[:, None]
        return purkinje_spikes(drive, self.purkinje, self.task_spec.dt_s, self.backend)

    def release_from_margin(self, margin: torch.Tensor, with_output: bool = False):
        """Release-time distribution over the swing's steps, (B, T) float64, from (B, T, n_pc) margins;
        with ``with_output`` also the release PC's own normalised output it mixes the floor into."""
        p = self.purkinje
        with row_threads(margin.shape[0]):      # row-wise ops: the same bits on any thread count
            spikes = spike_probability(margin[..., 0].to(torch.float64), p.release_noise_beta)
            return (release_distribution_and_output if with_output else release_distribution)(spikes, p.release_floor)

    @torch.no_grad()
    def release_probability(self, batch) -> tuple[torch.Tensor, CerebellarContext]:
        """The learner's release distribution (B, T) for this trial's swings, and its context."""
        groups = self.groups(batch)
        spikes, margin = self.purkinje_spikes(self.drive(groups))                # (B, T, n_pc)
        probs, output = self.release_from_margin(margin, with_output=True) if self.rule.wants_output else (
            self.release_from_margin(margin), None)
        return probs, CerebellarContext(groups, spikes, margin, output)

    # ------------------------------------------------------------------ learning
    @torch.no_grad()
    def learn(self, batch, ctx: CerebellarContext, release_time_s: torch.Tensor, feedback) -> None:
        """The rule's change for every PC, applied in place."""
        self.rule.learn(self, ctx, release_time_s, feedback)

    def finite(self) -> torch.Tensor:
        """(B,) True where every weight of the learner is finite; on the compiled backend scanned
        only after a write nobody checked (:mod:`cerebtorch.learners.finite_memo`)."""
        if self.backend is Backend.COMPILED:
            known = self.finite_known()
            if known is None:
                known = all_finite(self.w_exc, self.w_inh)
                self.remember_finite(known)
            return known.clone()
        return torch.isfinite(self.w_exc).flatten(1).all(1) & torch.isfinite(self.w_inh).flatten(1).all(1)

    def finite_known(self) -> torch.Tensor | None:
        """The (B,) verdict last given to :meth:`remember_finite`, if nothing has written the
        weights since; else None (a scan is needed)."""
        return self._finite_memo.known((self.w_exc, self.w_inh))

    def remember_finite(self, verdict: torch.Tensor) -> None:
        """Record ``verdict`` (B,) as the finiteness of the weights as they are now."""
        self._finite_memo.remember((self.w_exc, self.w_inh), verdict)

    # ------------------------------------------------------------------ what the loggers read
    def trial_spikes(self, context: CerebellarContext) -> torch.Tensor:
        return context.spikes

    def cell_names(self) -> list[str]:
        """'release', then each state cell's variable ('_ahead' when it predicts)."""
        return ["release"] + [f"{c.variable}{'_ahead' if c.lead_s > 0 else ''}" for c in self.purkinje.state_cells]

    def weight_histograms(self) -> dict[str, torch.Tensor]:
        return {"release_excitatory": self.w_exc[:, :, 0], "release_inhibitory": self.w_inh[:, :, 0]}

    def synaptic_weights(self) -> list[torch.Tensor]:
        return [self.w_exc, self.w_inh]

    @torch.no_grad()
    def snapshot(self, batch, learners: int) -> dict:
        """Release-PC currents, all PCs' spikes and drive, state ABs and release-PC weights."""
        groups = self.groups(batch)
        drive = self.drive(groups)
        spikes, margin = self.purkinje_spikes(drive)
        p = self.purkinje
        exc, inh = torch.empty_like(drive[..., 0]), torch.empty_like(drive[..., 0])
        state_ab = torch.empty(self.n_learners, drive.shape[1], p.n_purkinje - 1, dtype=drive.dtype,
                               device=drive.device)
        for swing, idx in groups:
            e = swing.granule @ self.w_exc[idx, :, 0].T                            # (T, n_g)
            i = swing.stellate @ self.w_inh[idx, :, 0].T
            if p.normalise:
                e, i = e * swing.inv_norm_granule[:, None], i * swing.inv_norm_stellate[:, None]
            exc[idx] = (self.gain_exc[0] * e).T
            inh[idx] = (self.gain_inh[0] * i).T
            state_ab[idx] = swing.state_ab
        per_learner = {
            "release_excitatory_current": exc, "release_inhibitory_current": inh, "drive": drive,
            "spikes": spikes, "state_ab": state_ab, "release_probability": self.release_from_margin(margin),
            "w_exc_release": self.w_exc[..., 0], "w_inh_release": self.w_inh[..., 0],
        }
        out = {k: v[:learners].detach().cpu() for k, v in per_learner.items()}
        out["release_bias"] = float(self.bias[0])
        out["state_cells"] = [(c.variable, c.lead_s) for c in p.state_cells]
        return out


CerebellarParams.learner_class = CerebellarLearner


def _shared_product(traces: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """One swing's traces (T, n) times a group's weights (n_g, n, n_pc) -> (n_g, T, n_pc).

    One (T, n) @ (n, n_g * n_pc) product instead of n_g skinny ones.
    """
    n_g, n, n_pc = weights.shape
    flat = weights.permute(1, 0, 2).reshape(n, n_g * n_pc)
    return (traces @ flat).reshape(-1, n_g, n_pc).permute(1, 0, 2)
