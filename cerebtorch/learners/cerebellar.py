r"""The cerebellar learner: B sets of Purkinje-cell weights that choose the release and learn.

It implements the learner side of :class:`cerebtorch.task.throwing.ThrowingTask`:
:meth:`release_probability` (the swing -> mossy fibres -> granule/stellate traces -> PC drive ->
spikes -> the release PC's spike probability) and :meth:`learn` (AB–PF LTP for every PC, the
release PC's change kept only when its climbing fibre is silent).

Work that does not change between trials is not redone: without noise a swing, and so every
granule and stellate spike, depends only on the gain level, so it is computed once per level and
cached (:class:`Swing`), and learners on the same level share one matrix product for their PC
drive. ``config.fast = False`` runs the straightforward path instead (per-learner tensors, the
torch neuron loop, the reference plasticity function); the tests hold the two to the same
spikes, releases and weights.

It observes only what the paper's circuit receives: the mossy-fibre state during the swing, its
own release command (AB), and after the throw the CF error and the too-high signal.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch

from cerebtorch.network.cerebellum import (inverse_norm, purkinje_drive, release_ab,
                                           release_distribution, spike_probability)
from cerebtorch.network.encoding import MossyFibreEncoder
from cerebtorch.network.fast import all_finite_cpu, event_drive_cpu, ltp_commit_cpu
from cerebtorch.network.neurons import AdaptiveThresholdState, adaptive_threshold_run
from cerebtorch.network.plasticity import ab_pf_ltp, cf_ltd, commit, instar_update


class Swing(NamedTuple):
    """Everything about one gain level's swing that does not depend on the weights."""

    t_s: torch.Tensor             # (T,) float64
    granule: torch.Tensor         # (T, n_gc) PF traces
    stellate: torch.Tensor        # (T, n_sc)
    inv_norm_granule: torch.Tensor  # (T,) 1 / (eps + sum of granule traces)
    inv_norm_stellate: torch.Tensor  # (T,)
    state_ab: torch.Tensor        # (T, n_state) AB inputs of the state PCs
    A_exc: torch.Tensor           # (n_gc, n_state)  dt * granule^T state_ab
    G_exc: torch.Tensor           # (n_gc,)          dt * granule^T 1
    A_inh: torch.Tensor           # (n_sc, n_state)  dt * stellate^T (1 - state_ab)
    G_inh: torch.Tensor           # (n_sc,)
    events: tuple | None = None   # (granule, stellate) :class:`~cerebtorch.network.fast.SpikeEvents`
    #                               on the CPU fast path in spiking mode, for the event-driven drive


class CerebellarContext(NamedTuple):
    """What :meth:`CerebellarLearner.release_probability` hands on to :meth:`CerebellarLearner.learn`."""

    groups: list                  # [(Swing, learner indices)]
    spikes: torch.Tensor          # (B, T, n_pc)
    margin: torch.Tensor          # (B, T, n_pc) v - threshold


class CerebellarLearner(torch.nn.Module):
    """The paper's model for B learners: weights (B, n_pf, n_pc), one release PC, state PCs."""

    observes = ("cf_error", "too_high")
    """what this learner is told after a throw (see :class:`cerebtorch.task.throwing.Feedback`)"""

    def __init__(self, config, n_learners: int, device: str | torch.device = "cpu"):
        super().__init__()
        self.config, self.n_learners = config, n_learners
        dtype = config.torch_dtype
        self.encoder = MossyFibreEncoder(config.encoding, config.dt_s).to(device)
        n_gc, n_sc = config.encoding.n_granule, config.encoding.n_stellate
        p, B = config.purkinje, n_learners
        self.register_buffer("w_exc", torch.zeros(B, n_gc, p.n_purkinje, dtype=dtype, device=device))
        self.register_buffer("w_inh", torch.zeros(B, n_sc, p.n_purkinje, dtype=dtype, device=device))
        if config.plasticity.rule == "cf_ltd":
            self.w_exc[..., 0] = 1.0       # LTD can only carve a silent region out of a firing cell
        gE, gI, bias = p.gains()
        self.register_buffer("gain_exc", gE.to(dtype).to(device), persistent=False)
        self.register_buffer("gain_inh", gI.to(dtype).to(device), persistent=False)
        self.register_buffer("bias", bias.to(dtype).to(device), persistent=False)
        q = config.plasticity
        rates = torch.tensor([q.release_rate_per_s] + [q.state_rate_per_s] * len(p.state_cells), dtype=dtype)
        self.register_buffer("rate_exc", rates.to(device), persistent=False)
        self.register_buffer("rate_inh", (rates * q.inhibitory_rate_scale).to(device), persistent=False)
        self._swings: dict[tuple, Swing] = {}

    @property
    def device(self) -> torch.device:
        return self.w_exc.device

    @property
    def kernels(self) -> bool:
        """True when the compiled CPU kernels run: on the CPU, unless ``config.compiled_kernels`` is
        False (then the device-generic torch path a GPU runs, so it can be checked on a CPU)."""
        return self.device.type == "cpu" and self.config.compiled_kernels

    def clear_cache(self) -> None:
        self._swings.clear()

    # ------------------------------------------------------------------ swing
    def swing(self, key, t_s: torch.Tensor, mossy: torch.Tensor) -> Swing:
        """The cached swing for ``key`` (a gain level), computed from mossy values (T, n_vars);
        ``key`` None computes a one-off (noisy) swing without caching it."""
        if key is None:
            return self._compute_swing(t_s, mossy)
        key = (key, self.device)
        if key not in self._swings:
            self._swings[key] = self._compute_swing(t_s, mossy)
        return self._swings[key]

    def _compute_swing(self, t_s: torch.Tensor, mossy: torch.Tensor) -> Swing:
        cfg, dtype = self.config, self.config.torch_dtype
        fast = cfg.fast and self.kernels
        if fast and cfg.encoding.mode == "spiking":
            return self._compute_swings(t_s, mossy[None])[0]
        traces = self.encoder.traces(mossy.to(dtype)[None], fast=fast)[0]        # (T, n_pf)
        n_gc = cfg.encoding.n_granule
        return self._swing_from_traces(t_s, mossy, traces[:, :n_gc].contiguous(),
                                       traces[:, n_gc:].contiguous(), None)

    def _compute_swings(self, t_s: torch.Tensor, mossy: torch.Tensor) -> list[Swing]:
        """Swings of n learners at once, (n, T, n_vars) mossy values -> n :class:`Swing`, each as
        :meth:`_compute_swing` would make it alone (CPU fast path, spiking mode): the encoder,
        the neuron kernel, the trace filter and the spike lists run once on (n, T, n_cells), which
        lets the compiled kernels run the n swings in parallel. What ``encoder.traces`` does,
        keeping the spikes for the event-driven PC drive."""
        (granule, g_events), (stellate, s_events) = self.encoder.population_traces_cpu(
            mossy.to(self.config.torch_dtype))                                   # (n, T, n_gc), (n, T, n_sc)
        return [self._swing_from_traces(t_s, mossy[k], granule[k], stellate[k], (g_events[k], s_events[k]))
                for k in range(mossy.shape[0])]

    def _swing_from_traces(self, t_s, mossy, granule, stellate, events) -> Swing:
        """A :class:`Swing` from one swing's mossy values (T, n_vars) and its contiguous PF
        traces, granule (T, n_gc) and stellate (T, n_sc)."""
        state_ab = self.state_ab(mossy).to(self.config.torch_dtype)               # (T, n_state)
        dt = self.config.dt_s
        return Swing(t_s=t_s, granule=granule, stellate=stellate,
                     inv_norm_granule=inverse_norm(granule), inv_norm_stellate=inverse_norm(stellate),
                     state_ab=state_ab, A_exc=dt * granule.T @ state_ab, G_exc=dt * granule.sum(0),
                     A_inh=dt * stellate.T @ (1.0 - state_ab), G_inh=dt * stellate.sum(0),
                     events=events)

    def state_ab(self, mossy: torch.Tensor) -> torch.Tensor:
        """AB inputs of the state PCs, (T, n_vars) mossy values -> (T, n_state) in [a_0, 1].

        A cell with ``lead_s > 0`` gets its variable ``round(lead_s / dt)`` steps ahead (held at
        the swing's last value past its end), so it learns to predict it.
        """
        p = self.config.purkinje
        names = self.encoder.variable_names
        ranges = {v.name: (v.low, v.high) for v in self.config.encoding.variables}
        T = mossy.shape[0]
        columns = []
        for cell in p.state_cells:
            ahead = torch.clamp(torch.arange(T, device=mossy.device) + round(cell.lead_s / self.config.dt_s),
                                max=T - 1)
            value = mossy[ahead, names.index(cell.variable)]
            lo, hi = ranges[cell.variable]
            nu = ((value - lo) / (hi - lo)).clamp(0.0, 1.0)
            columns.append(p.ab_spontaneous + (1.0 - p.ab_spontaneous) * nu)
        return torch.stack(columns, dim=-1)

    def groups(self, batch) -> list[tuple[Swing, torch.Tensor]]:
        """[(Swing, learner indices)] for a :class:`cerebtorch.task.throwing.SwingBatch`.

        On the CPU fast path all one-off (noisy) swings of the trial are computed in one batched
        call (:meth:`_compute_swings`); each is what :meth:`swing` would compute alone.
        """
        cfg = self.config
        one_off = [int(idx[0]) for key, idx in batch.groups if key is None]
        computed = {}
        if (len(one_off) > 1 and cfg.fast and self.kernels and cfg.encoding.mode == "spiking"):
            rows = torch.tensor(one_off, device=batch.mossy.device)
            computed = dict(zip(one_off, self._compute_swings(batch.t_s, batch.mossy[rows])))
        return [(computed[int(idx[0])] if key is None and int(idx[0]) in computed
                 else self.swing(key, batch.t_s, batch.mossy[int(idx[0])]), idx) for key, idx in batch.groups]

    # ------------------------------------------------------------------ network
    def drive(self, groups) -> torch.Tensor:
        """Purkinje drive for the current weights, (B, T, n_pc); no learning, no randomness."""
        if not self.config.fast:
            gran, stel = self._expanded(groups)
            return purkinje_drive(gran, stel, self.w_exc, self.w_inh, self.config.purkinje)
        T = groups[0][0].t_s.shape[0]
        U = torch.empty(self.n_learners, T, self.config.purkinje.n_purkinje,
                        dtype=self.w_exc.dtype, device=self.device)
        normalise = self.config.purkinje.normalise
        if self.kernels and all(swing.events is not None for swing, _ in groups):
            decay = math.exp(-self.config.dt_s / self.config.encoding.trace_tau_s)
            for swing, idx in groups:
                event_drive_cpu(swing.events[0], swing.events[1], swing.inv_norm_granule,
                                swing.inv_norm_stellate, self.w_exc, self.w_inh, idx, decay,
                                self.gain_exc, self.gain_inh, self.bias, normalise, U)
            return U
        for swing, idx in groups:
            exc = _shared_product(swing.granule, self.w_exc[idx])                  # (n_g, T, n_pc)
            inh = _shared_product(swing.stellate, self.w_inh[idx])
            if normalise:
                exc = exc * swing.inv_norm_granule[None, :, None]
                inh = inh * swing.inv_norm_stellate[None, :, None]
            U[idx] = self.gain_exc * exc - self.gain_inh * inh + self.bias
        return U

    def _expanded(self, groups) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-learner traces (B, T, n) for the straightforward path."""
        T = groups[0][0].t_s.shape[0]
        enc = self.config.encoding
        gran = torch.empty(self.n_learners, T, enc.n_granule, dtype=self.w_exc.dtype, device=self.device)
        stel = torch.empty(self.n_learners, T, enc.n_stellate, dtype=self.w_exc.dtype, device=self.device)
        for swing, idx in groups:
            gran[idx] = swing.granule
            stel[idx] = swing.stellate
        return gran, stel

    def purkinje_spikes(self, drive: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, T, n_pc) drive -> (spikes, margin v - threshold), both (B, T, n_pc).

        Each trial starts from rest (the arm rests between throws): the threshold at its resting
        value and the membrane at the equilibrium of the swing's first drive.
        """
        p = self.config.purkinje
        out = []
        for neuron, part in ((p.neuron, drive[..., :1]), (p.state_neuron, drive[..., 1:])):
            part = part.contiguous()
            state = AdaptiveThresholdState(part[:, 0].clone(), torch.full_like(part[:, 0], neuron.threshold_rest))
            spikes, _, margin = adaptive_threshold_run(part, neuron, self.config.dt_s, state,
                                                       fast=self.config.fast and self.kernels,
                                                       record_margin=True)
            out.append((spikes, margin))
        return torch.cat([out[0][0], out[1][0]], -1), torch.cat([out[0][1], out[1][1]], -1)

    def release_from_margin(self, margin: torch.Tensor) -> torch.Tensor:
        """Release-time distribution over the swing's steps, (B, T) float64, from (B, T, n_pc) margins."""
        p = self.config.purkinje
        return release_distribution(spike_probability(margin[..., 0].to(torch.float64), p.release_noise_beta),
                                    p.release_floor)

    @torch.no_grad()
    def release_probability(self, batch) -> tuple[torch.Tensor, CerebellarContext]:
        """The learner's release distribution (B, T) for this trial's swings, and its context."""
        groups = self.groups(batch)
        spikes, margin = self.purkinje_spikes(self.drive(groups))                # (B, T, n_pc)
        return self.release_from_margin(margin), CerebellarContext(groups, spikes, margin)

    # ------------------------------------------------------------------ learning
    @torch.no_grad()
    def learn(self, batch, ctx: CerebellarContext, release_time_s: torch.Tensor, feedback) -> None:
        """Pending AB-PF changes for all PCs; the release PC keeps its change only without CF error.

        The release command on the release PC's AB is centred ``purkinje.release_ab_lead_s``
        before the release (0 in the paper)."""
        q = self.config.plasticity
        release_time_s = release_time_s - self.config.purkinje.release_ab_lead_s
        keep = torch.ones(self.n_learners, self.config.purkinje.n_purkinje, dtype=torch.bool,
                          device=self.device)
        if q.cf_forgets or q.rule == "cf_ltd":
            keep[:, 0] = ~feedback.cf_error
        if (self.config.fast and self.config.purkinje.ab_spontaneous > 0 and q.rule == "ab_ltp"
                and self.kernels):
            self._learn_fused(ctx.groups, release_time_s, keep)
            return
        if self.config.fast and self.config.purkinje.ab_spontaneous > 0:
            dw_exc, dw_inh, burst_exc = self._pending_fast(ctx.groups, release_time_s)
        else:
            dw_exc, dw_inh, burst_exc = self._pending_reference(ctx.groups, release_time_s)
        if q.rule == "cf_ltd":          # no AB LTP on the release PC; a miss depresses instead
            keep[:, 0] = feedback.cf_error
            dw_exc[..., 0] = cf_ltd(burst_exc, self.w_exc[..., 0], q.ltd_rate_per_s)
            dw_inh[..., 0] = 0.0
        commit(self.w_exc, dw_exc, keep)
        commit(self.w_inh, dw_inh, keep)

    def _release_burst(self, t_s: torch.Tensor, release_time_s: torch.Tensor) -> torch.Tensor:
        """The release command e(t) (B, T), so that the release PC's AB is a_0 + (1 - a_0) e."""
        p = self.config.purkinje
        return (release_ab(t_s, release_time_s, p) - p.ab_spontaneous) / (1.0 - p.ab_spontaneous)

    def _pending_reference(self, groups, release_time):
        gran, stel = self._expanded(groups)
        t = groups[0][0].t_s
        dtype = self.w_exc.dtype
        state = torch.empty(self.n_learners, t.shape[0], self.config.purkinje.n_purkinje - 1,
                            dtype=dtype, device=self.device)
        for swing, idx in groups:
            state[idx] = swing.state_ab
        release = release_ab(t, release_time, self.config.purkinje).to(dtype)     # (B, T)
        ab = torch.cat([release[..., None], state], dim=-1)                        # (B, T, n_pc)
        dt = self.config.dt_s
        burst = self._release_burst(t, release_time).to(dtype)                     # (B, T)
        burst_exc = dt * torch.einsum("bt,btn->bn", burst, gran)
        return (ab_pf_ltp(gran, ab, self.w_exc, self.rate_exc, dt),
                ab_pf_ltp(stel, ab, self.w_inh, self.rate_inh, dt, complement=True), burst_exc)

    def _release_window(self, swing, release_time):
        """Each learner's release window on its swing: rows (n_g, L) clamped to the swing and the
        release command e (n_g, L) there, 0 off the swing (the Gaussian is negligible past 8 sigma)."""
        p, dt = self.config.purkinje, self.config.dt_s
        half = int(math.ceil(8 * p.release_ab_sigma_s / dt))
        offsets = torch.arange(-half, half + 1, device=self.device)                 # (L,)
        T = swing.t_s.shape[0]
        steps = torch.round((release_time - swing.t_s[0]) / dt).long()             # (n_g,)
        rows = steps[:, None] + offsets                                               # (n_g, L)
        valid = (rows >= 0) & (rows < T)
        rows = rows.clamp(0, T - 1)
        e = torch.exp(-0.5 * ((swing.t_s[rows] - release_time[:, None]) / p.release_ab_sigma_s) ** 2)
        return rows, torch.where(valid, e, torch.zeros_like(e)).to(self.w_exc.dtype)

    def _learn_fused(self, groups, release_time, keep) -> None:
        """:meth:`_pending_fast` + :func:`commit` in one compiled pass per swing (CPU, AB LTP)."""
        a0 = self.config.purkinje.ab_spontaneous
        for swing, idx in groups:
            rows, e = self._release_window(swing, release_time[idx])
            ltp_commit_cpu(swing.granule, swing.stellate, swing.G_exc, swing.A_exc, swing.G_inh,
                           swing.A_inh, idx, rows, e, self.w_exc, self.w_inh, self.rate_exc,
                           self.rate_inh, keep, a0, self.config.dt_s)

    def _pending_fast(self, groups, release_time):
        """Same change as the reference, from per-swing sums and a window around the release.

        With a spontaneous AB level a_0 > 0 the AB gate is 1 throughout, so G is the PF's summed
        trace (per swing), the state PCs' A is per swing too, and only the release command needs
        per-learner work: ``A = a_0 G + (1 - a_0) dt sum_t x(t) e(t)`` with the Gaussian ``e``
        non-negligible only within a few sigma of the release.
        """
        a0, dt = self.config.purkinje.ab_spontaneous, self.config.dt_s
        A_e, G_e = torch.empty_like(self.w_exc), torch.empty_like(self.w_exc)
        A_i, G_i = torch.empty_like(self.w_inh), torch.empty_like(self.w_inh)
        burst_exc = torch.empty_like(self.w_exc[..., 0])
        for swing, idx in groups:
            rows, e = self._release_window(swing, release_time[idx])                 # (n_g, L)
            b_e = dt * torch.einsum("gl,gln->gn", e, swing.granule[rows])             # (n_g, n_gc)
            b_i = dt * torch.einsum("gl,gln->gn", e, swing.stellate[rows])            # (n_g, n_sc)
            burst_exc[idx] = b_e
            A_e[idx, :, 0] = a0 * swing.G_exc + (1.0 - a0) * b_e
            A_e[idx, :, 1:] = swing.A_exc
            G_e[idx] = swing.G_exc[:, None]
            A_i[idx, :, 0] = (1.0 - a0) * (swing.G_inh - b_i)
            A_i[idx, :, 1:] = swing.A_inh
            G_i[idx] = swing.G_inh[:, None]
        return (instar_update(A_e, G_e, self.w_exc, self.rate_exc),
                instar_update(A_i, G_i, self.w_inh, self.rate_inh), burst_exc)

    def finite(self) -> torch.Tensor:
        """(B,) True where every weight of the learner is finite."""
        if self.config.fast and self.kernels:
            return all_finite_cpu(self.w_exc, self.w_inh)
        return torch.isfinite(self.w_exc).flatten(1).all(1) & torch.isfinite(self.w_inh).flatten(1).all(1)

    # ------------------------------------------------------------------ what the trainer logs
    def weight_histograms(self) -> dict[str, torch.Tensor]:
        """The release PC's weights, (B, n_gc) and (B, n_sc)."""
        return {"release_excitatory": self.w_exc[:, :, 0], "release_inhibitory": self.w_inh[:, :, 0]}

    def synaptic_weights(self) -> list[torch.Tensor]:
        """Every PF -> PC weight, (B, n_gc, n_pc) and (B, n_sc, n_pc)."""
        return [self.w_exc, self.w_inh]

    def cell_names(self) -> list[str]:
        """'release', then each state cell's variable ('_ahead' when it predicts)."""
        return ["release"] + [f"{c.variable}{'_ahead' if c.lead_s > 0 else ''}"
                              for c in self.config.purkinje.state_cells]

    # ------------------------------------------------------------------ figures
    @torch.no_grad()
    def snapshot(self, batch, learners: int) -> dict:
        """Release-PC currents, all PCs' spikes and drive, state ABs and release-PC weights."""
        groups = self.groups(batch)
        drive = self.drive(groups)
        spikes, margin = self.purkinje_spikes(drive)
        p = self.config.purkinje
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


def _shared_product(traces: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """One swing's traces (T, n) times a group's weights (n_g, n, n_pc) -> (n_g, T, n_pc).

    One (T, n) @ (n, n_g * n_pc) product instead of n_g skinny ones.
    """
    n_g, n, n_pc = weights.shape
    flat = weights.permute(1, 0, 2).reshape(n, n_g * n_pc)
    return (traces @ flat).reshape(-1, n_g, n_pc).permute(1, 0, 2)
