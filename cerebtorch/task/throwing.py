r"""One throwing trial for B independent learners at once, in plain torch (no Lightning).

For every learner: the swing for its current torque gain -> mossy-fibre state -> granule and
stellate traces -> Purkinje drive and spikes -> a release time drawn from the release PC ->
ballistic flight -> judged against the learner's target window -> the climbing fibre keeps or
discards the release PC's pending change (state PCs always keep theirs) -> the window shrinks or
grows, and a too-high throw lowers the gain.

Work that does not change between trials is not redone: without noise the swing, and so every
granule and stellate spike, depends only on the gain level, so it is computed once per level and
cached (:class:`Swing`). Learners on the same level share one matrix product for their PC drive.
``fast=False`` runs the straightforward path instead (per-learner tensors, the torch neuron loop,
the reference plasticity function); the tests hold the two to the same spikes, releases and
weights.

Randomness: learner ``b`` owns ``torch.Generator`` seeded ``seed + b``; each trial draws the same
number of uniforms from it, so a learner's results do not depend on the batch it runs in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import torch

from cerebtorch.network.cerebellum import (PurkinjeParams, inverse_norm, purkinje_drive, release_ab,
                                           release_distribution, sample_release_step, spike_probability)
from cerebtorch.network.encoding import EncodingParams, MossyFibreEncoder
from cerebtorch.network.neurons import AdaptiveThresholdState, adaptive_threshold_run
from cerebtorch.network.plasticity import PlasticityParams, ab_pf_ltp, commit, instar_update
from cerebtorch.physics.arm import ArmParams, SerialArm
from cerebtorch.physics.ballistics import flight_to_wall
from cerebtorch.physics.target import Outcome, TargetParams, classify
from cerebtorch.physics.trajectory import paper_torque, paper_trajectory, swing_times
from cerebtorch.task.curriculum import CurriculumParams, update_curriculum
from cerebtorch.validation import ConfigError, check_choice, check_positive

N_UNIFORMS = 2
"""uniforms drawn per learner per trial: release bin, position within the bin"""


@dataclass(frozen=True)
class ThrowingConfig:
    """Everything that defines the model and the task (one frozen value per concern)."""

    dt_s: float = 0.001
    """simulation time step (s)"""
    arm: ArmParams = field(default_factory=ArmParams)
    """the arm (default: the paper's single link)"""
    target: TargetParams = field(default_factory=TargetParams)
    """the wall and target"""
    encoding: EncodingParams = field(default_factory=EncodingParams)
    """mossy fibres -> granule and stellate cells"""
    purkinje: PurkinjeParams = field(default_factory=PurkinjeParams)
    """Purkinje layer, AB signals and release sampling"""
    plasticity: PlasticityParams = field(default_factory=PlasticityParams)
    """AB-PF learning rates"""
    curriculum: CurriculumParams = field(default_factory=CurriculumParams)
    """target window and gain heuristic"""
    dtype: str = "float32"
    """dtype of the network tensors ('float32' or 'float64'); physics is always float64"""
    fast: bool = True
    """cached swings, grouped products and compiled kernels (False: the straightforward path)"""

    def __post_init__(self) -> None:
        check_positive("dt_s", self.dt_s, upper=0.01)
        steps = 0.5 / self.dt_s
        if abs(steps - round(steps)) > 1e-6:
            raise ConfigError(f"dt_s must divide the 0.5 s swing into whole steps, got {self.dt_s!r}")
        self.encoding.check_dt(self.dt_s)
        self.purkinje.neuron.check_dt(self.dt_s, "dt_s (Purkinje cells)")
        check_choice("dtype", self.dtype, ("float32", "float64"))
        if len(self.arm.links) != 1:
            raise ConfigError("the throwing task drives a single-link arm (arm.links must have one "
                              f"link), got {len(self.arm.links)}")
        names = [v.name for v in self.encoding.variables]
        for cell in self.purkinje.state_cells:
            if cell.variable not in names:
                raise ConfigError(f"purkinje.state_cells: variable {cell.variable!r} is not a mossy "
                                  f"variable {names}")
        for name in names:
            if name not in SWING_VARIABLES:
                raise ConfigError(f"encoding.variables: {name!r} is not produced by the task; "
                                  f"choose from {list(SWING_VARIABLES)}")

    @property
    def torch_dtype(self) -> torch.dtype:
        return getattr(torch, self.dtype)


SWING_VARIABLES = ("theta", "theta_dot", "theta_ddot", "torque")


class Swing(NamedTuple):
    """Everything about one gain level's swing that does not depend on the weights."""

    alpha_per_s: float
    t_s: torch.Tensor             # (T,) float64
    kinematics: torch.Tensor      # (T, 4) float64: theta, theta_dot, theta_ddot, torque
    granule: torch.Tensor         # (T, n_gc) PF traces
    stellate: torch.Tensor        # (T, n_sc)
    inv_norm_granule: torch.Tensor  # (T,) 1 / (eps + sum of granule traces)
    inv_norm_stellate: torch.Tensor  # (T,)
    state_ab: torch.Tensor        # (T, n_state) AB inputs of the state PCs
    A_exc: torch.Tensor           # (n_gc, n_state)  dt * granule^T state_ab
    G_exc: torch.Tensor           # (n_gc,)          dt * granule^T 1
    A_inh: torch.Tensor           # (n_sc, n_state)  dt * stellate^T (1 - state_ab)
    G_inh: torch.Tensor           # (n_sc,)


class TrialResult(NamedTuple):
    """One trial's outcome for every learner, each (B,) unless noted."""

    trial: int
    alpha_per_s: torch.Tensor
    gain_level: torch.Tensor
    release_step: torch.Tensor
    release_time_s: torch.Tensor
    release_theta_rad: torch.Tensor
    release_theta_dot_rad_s: torch.Tensor
    height_at_wall_m: torch.Tensor
    outcome: torch.Tensor         # Outcome code against the real target
    hit: torch.Tensor             # real target hit
    too_high: torch.Tensor
    window_hit: torch.Tensor      # inside the learner's target window: learning kept
    window_half_width_m: torch.Tensor  # the window the throw was judged against
    spikes: torch.Tensor          # (B, T, n_pc) Purkinje spikes of this trial


class ThrowingTask(torch.nn.Module):
    """B independent cerebellar learners and their arms; :meth:`trial` runs one trial each."""

    def __init__(self, config: ThrowingConfig = ThrowingConfig(), n_learners: int = 1,
                 seed: int = 0, device: str | torch.device = "cpu"):
        super().__init__()
        if not isinstance(n_learners, int) or isinstance(n_learners, bool) or not 1 <= n_learners <= 1 << 20:
            raise ConfigError(f"n_learners must be an integer in [1, 1048576], got {n_learners!r}")
        if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2**62:
            raise ConfigError(f"seed must be an integer in [0, 2**62), got {seed!r}")
        self.config, self.n_learners, self.seed = config, n_learners, seed
        dtype = config.torch_dtype
        self.encoder = MossyFibreEncoder(config.encoding, config.dt_s).to(device)
        self.arm = SerialArm(config.arm)
        n_gc, n_sc = config.encoding.n_granule, config.encoding.n_stellate
        n_pc = config.purkinje.n_purkinje
        B = n_learners
        self.register_buffer("w_exc", torch.zeros(B, n_gc, n_pc, dtype=dtype, device=device))
        self.register_buffer("w_inh", torch.zeros(B, n_sc, n_pc, dtype=dtype, device=device))
        self.register_buffer("half_width_m", torch.full(
            (B,), config.curriculum.initial_half_width_m, dtype=torch.float64, device=device))
        self.register_buffer("gain_level", torch.zeros(B, dtype=torch.int64, device=device))
        self.register_buffer("trial_count", torch.zeros((), dtype=torch.int64))
        self.generators = [torch.Generator().manual_seed(seed + b) for b in range(B)]
        gE, gI, bias = config.purkinje.gains()
        self.register_buffer("gain_exc", gE.to(dtype).to(device), persistent=False)
        self.register_buffer("gain_inh", gI.to(dtype).to(device), persistent=False)
        self.register_buffer("bias", bias.to(dtype).to(device), persistent=False)
        p = config.plasticity
        n_state = len(config.purkinje.state_cells)
        rates = torch.tensor([p.release_rate_per_s] + [p.state_rate_per_s] * n_state, dtype=dtype)
        self.register_buffer("rate_exc", rates.to(device), persistent=False)
        self.register_buffer("rate_inh", (rates * p.inhibitory_rate_scale).to(device), persistent=False)
        self._swings: dict[int, Swing] = {}

    # ------------------------------------------------------------------ state
    @property
    def device(self) -> torch.device:
        return self.w_exc.device

    @property
    def alpha_per_s(self) -> torch.Tensor:  # (B,) float64
        return self.config.curriculum.alpha(self.gain_level)

    def get_extra_state(self) -> dict:
        return {"generators": [g.get_state() for g in self.generators]}

    def set_extra_state(self, state: dict) -> None:
        states = state["generators"]
        if len(states) != self.n_learners:
            raise ConfigError(f"checkpoint holds {len(states)} learners' random streams, this run has "
                              f"n_learners={self.n_learners}")
        for g, s in zip(self.generators, states):
            g.set_state(s)

    # ------------------------------------------------------------------ swing
    def swing(self, level: int) -> Swing:
        """The cached swing of gain level ``level`` (computed on first use)."""
        if level not in self._swings:
            self._swings[level] = self._compute_swing(level)
        return self._swings[level]

    def _compute_swing(self, level: int) -> Swing:
        cfg, dev, dtype = self.config, self.device, self.config.torch_dtype
        alpha = float(cfg.curriculum.alpha(torch.tensor(level)))
        t = swing_times(cfg.dt_s, device=dev)                                      # (T,)
        kin = self.kinematics(t, alpha)                                            # (T, 4)
        mossy = self.mossy(kin).to(dtype)                                          # (T, n_vars)
        traces = self.encoder.traces(mossy[None], fast=cfg.fast and dev.type == "cpu")[0]  # (T, n_pf)
        n_gc = cfg.encoding.n_granule
        granule, stellate = traces[:, :n_gc].contiguous(), traces[:, n_gc:].contiguous()
        state_ab = self.state_ab(t, alpha).to(dtype)                               # (T, n_state)
        dt = cfg.dt_s
        return Swing(
            alpha_per_s=alpha, t_s=t, kinematics=kin, granule=granule, stellate=stellate,
            inv_norm_granule=inverse_norm(granule), inv_norm_stellate=inverse_norm(stellate),
            state_ab=state_ab,
            A_exc=dt * granule.T @ state_ab, G_exc=dt * granule.sum(0),
            A_inh=dt * stellate.T @ (1.0 - state_ab), G_inh=dt * stellate.sum(0),
        )

    def kinematics(self, t_s: torch.Tensor, alpha_per_s: float | torch.Tensor) -> torch.Tensor:
        """(T,) times -> (..., T, 4): θ, θ̇, θ̈ and the paper's torque τ, float64."""
        link = self.config.arm.links[0]
        theta, theta_dot, theta_ddot = paper_trajectory(t_s, alpha_per_s)
        torque = paper_torque(theta, theta_ddot, link, self.config.arm.gravity_m_s2)
        return torch.stack([theta, theta_dot, theta_ddot, torque], dim=-1)

    def mossy(self, kinematics: torch.Tensor) -> torch.Tensor:
        """Kinematics (..., 4) -> mossy-fibre values (..., n_vars) in the encoder's order."""
        cols = [SWING_VARIABLES.index(name) for name in self.encoder.variable_names]
        return kinematics[..., cols]

    def state_ab(self, t_s: torch.Tensor, alpha_per_s: float) -> torch.Tensor:
        """AB inputs of the state PCs: (T,) -> (T, n_state) in [a_0, 1]."""
        p = self.config.purkinje
        ranges = {v.name: (v.low, v.high) for v in self.config.encoding.variables}
        columns = []
        for cell in p.state_cells:
            t_ahead = torch.clamp(t_s + cell.lead_s, max=float(t_s[-1]))
            value = self.mossy(self.kinematics(t_ahead, alpha_per_s))[
                ..., self.encoder.variable_names.index(cell.variable)]
            lo, hi = ranges[cell.variable]
            nu = ((value - lo) / (hi - lo)).clamp(0.0, 1.0)
            columns.append(p.ab_spontaneous + (1.0 - p.ab_spontaneous) * nu)
        return torch.stack(columns, dim=-1)

    # ------------------------------------------------------------------ network
    def _groups(self) -> list[tuple[Swing, torch.Tensor]]:
        levels = self.gain_level.tolist()
        groups: dict[int, list[int]] = {}
        for b, level in enumerate(levels):
            groups.setdefault(level, []).append(b)
        return [(self.swing(level), torch.tensor(idx, device=self.device))
                for level, idx in sorted(groups.items())]

    def drive(self, groups=None) -> torch.Tensor:
        """Purkinje drive for the current weights, (B, T, n_pc); no learning, no randomness."""
        groups = self._groups() if groups is None else groups
        if not self.config.fast:
            gran, stel = self._expanded(groups)
            return purkinje_drive(gran, stel, self.w_exc, self.w_inh, self.config.purkinje)
        T = groups[0][0].t_s.shape[0]
        U = torch.empty(self.n_learners, T, self.config.purkinje.n_purkinje,
                        dtype=self.w_exc.dtype, device=self.device)
        normalise = self.config.purkinje.normalise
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
        neuron = self.config.purkinje.neuron
        state = AdaptiveThresholdState(drive[:, 0].clone(), torch.full_like(drive[:, 0], neuron.threshold_rest))
        spikes, _, margin = adaptive_threshold_run(drive, neuron, self.config.dt_s, state,
                                                   fast=self.config.fast, record_margin=True)
        return spikes, margin

    def release_probability(self, margin: torch.Tensor) -> torch.Tensor:
        """Release-time distribution over the swing's steps, (B, T) float64, from (B, T, n_pc) margins."""
        p = self.config.purkinje
        return release_distribution(spike_probability(margin[..., 0].to(torch.float64), p.release_noise_beta),
                                    p.release_floor)

    # ------------------------------------------------------------------ trial
    @torch.no_grad()
    def trial(self) -> TrialResult:
        """Run one trial for every learner, learn in place, and return what happened."""
        cfg = self.config
        groups = self._groups()
        spikes, margin = self.purkinje_spikes(self.drive(groups))                # (B, T, n_pc)
        uniforms = torch.stack([torch.rand(N_UNIFORMS, generator=g, dtype=torch.float64)
                                for g in self.generators]).to(self.device)       # (B, 2)
        step = sample_release_step(self.release_probability(margin), uniforms[:, 0])  # (B,)
        t0 = groups[0][0].t_s
        release_time = t0[step] + uniforms[:, 1] * cfg.dt_s                         # (B,) s
        alpha = self.alpha_per_s
        kin = self.kinematics(release_time[:, None], alpha[:, None])[:, 0]         # (B, 4)
        theta, theta_dot = kin[:, :1], kin[:, 1:2]
        flight = flight_to_wall(self.arm.forward_kinematics(theta), self.arm.tip_velocity(theta, theta_dot),
                                cfg.target.distance_m, cfg.arm.gravity_m_s2)
        outcome = classify(flight, cfg.target.height_m, cfg.target.radius_m)
        window, level = self.half_width_m.clone(), self.gain_level.clone()
        window_hit = classify(flight, cfg.target.height_m, window) == int(Outcome.HIT)
        too_high = outcome == int(Outcome.TOO_HIGH)

        self._learn(groups, release_time, window_hit)
        self.half_width_m, self.gain_level = update_curriculum(
            cfg.curriculum, self.half_width_m, self.gain_level, window_hit, too_high, cfg.target.radius_m)
        trial = int(self.trial_count)
        self.trial_count += 1
        return TrialResult(
            trial=trial, alpha_per_s=alpha, gain_level=level,
            release_step=step, release_time_s=release_time,
            release_theta_rad=kin[:, 0], release_theta_dot_rad_s=kin[:, 1],
            height_at_wall_m=flight.height_at_wall_m, outcome=outcome,
            hit=outcome == int(Outcome.HIT), too_high=too_high, window_hit=window_hit,
            window_half_width_m=window, spikes=spikes)

    def _learn(self, groups, release_time: torch.Tensor, window_hit: torch.Tensor) -> None:
        """Pending AB-PF changes for all PCs; the release PC keeps its change only on a hit."""
        keep = torch.ones(self.n_learners, self.config.purkinje.n_purkinje, dtype=torch.bool,
                          device=self.device)
        keep[:, 0] = window_hit
        if self.config.fast and self.config.purkinje.ab_spontaneous > 0:
            dw_exc, dw_inh = self._pending_fast(groups, release_time)
        else:
            dw_exc, dw_inh = self._pending_reference(groups, release_time)
        commit(self.w_exc, dw_exc, keep)
        commit(self.w_inh, dw_inh, keep)

    def _ab(self, groups, release_time: torch.Tensor) -> torch.Tensor:
        """AB inputs of all PCs, (B, T, n_pc): release command, then the state variables."""
        t = groups[0][0].t_s
        dtype = self.w_exc.dtype
        state = torch.empty(self.n_learners, t.shape[0], self.config.purkinje.n_purkinje - 1,
                            dtype=dtype, device=self.device)
        for swing, idx in groups:
            state[idx] = swing.state_ab
        release = release_ab(t, release_time, self.config.purkinje).to(dtype)     # (B, T)
        return torch.cat([release[..., None], state], dim=-1)

    def _pending_reference(self, groups, release_time):
        gran, stel = self._expanded(groups)
        ab = self._ab(groups, release_time)
        dt = self.config.dt_s
        return (ab_pf_ltp(gran, ab, self.w_exc, self.rate_exc, dt),
                ab_pf_ltp(stel, ab, self.w_inh, self.rate_inh, dt, complement=True))

    def _pending_fast(self, groups, release_time):
        """Same change as the reference, from per-swing sums and a window around the release.

        With a spontaneous AB level a_0 > 0 the AB gate is 1 throughout, so G is the PF's summed
        trace (per swing), the state PCs' A is per swing too, and only the release command needs
        per-learner work: ``A = a_0 G + (1 - a_0) dt sum_t x(t) e(t)`` with the Gaussian ``e``
        non-negligible only within a few sigma of the release.
        """
        p, dt = self.config.purkinje, self.config.dt_s
        a0, sigma = p.ab_spontaneous, p.release_ab_sigma_s
        half = int(math.ceil(8 * sigma / dt))
        offsets = torch.arange(-half, half + 1, device=self.device)                 # (L,)
        B, dtype = self.n_learners, self.w_exc.dtype
        A_e = torch.empty_like(self.w_exc)
        G_e = torch.empty_like(self.w_exc)
        A_i = torch.empty_like(self.w_inh)
        G_i = torch.empty_like(self.w_inh)
        for swing, idx in groups:
            T = swing.t_s.shape[0]
            steps = torch.round((release_time[idx] - swing.t_s[0]) / dt).long()    # (n_g,)
            rows = steps[:, None] + offsets                                           # (n_g, L)
            valid = (rows >= 0) & (rows < T)
            rows = rows.clamp(0, T - 1)
            e = torch.exp(-0.5 * ((swing.t_s[rows] - release_time[idx, None]) / sigma) ** 2)
            e = torch.where(valid, e, torch.zeros_like(e)).to(dtype)                 # (n_g, L)
            burst_e = dt * torch.einsum("gl,gln->gn", e, swing.granule[rows])         # (n_g, n_gc)
            burst_i = dt * torch.einsum("gl,gln->gn", e, swing.stellate[rows])        # (n_g, n_sc)
            A_e[idx, :, 0] = a0 * swing.G_exc + (1.0 - a0) * burst_e
            A_e[idx, :, 1:] = swing.A_exc
            G_e[idx] = swing.G_exc[:, None]
            A_i[idx, :, 0] = (1.0 - a0) * (swing.G_inh - burst_i)
            A_i[idx, :, 1:] = swing.A_inh
            G_i[idx] = swing.G_inh[:, None]
        return (instar_update(A_e, G_e, self.w_exc, self.rate_exc),
                instar_update(A_i, G_i, self.w_inh, self.rate_inh))


def _shared_product(traces: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """One swing's traces (T, n) times a group's weights (n_g, n, n_pc) -> (n_g, T, n_pc).

    One (T, n) @ (n, n_g * n_pc) product instead of n_g skinny ones.
    """
    n_g, n, n_pc = weights.shape
    flat = weights.permute(1, 0, 2).reshape(n, n_g * n_pc)
    return (traces @ flat).reshape(-1, n_g, n_pc).permute(1, 0, 2)


@torch.no_grad()
def snapshot(task: ThrowingTask, learners: int | None = None) -> dict:
    """What the paper's figures need of the current network, for the first ``learners`` learners.

    Deterministic (no random draws, no learning): the release PC's excitatory and inhibitory
    synaptic currents, every PC's spikes and drive, the state PCs' AB signals, the release PC's
    weights, the release distribution, and each learner's gain and window. CPU tensors.
    """
    n = task.n_learners if learners is None else min(learners, task.n_learners)
    groups = task._groups()
    drive = task.drive(groups)
    spikes, margin = task.purkinje_spikes(drive)
    p = task.config.purkinje
    exc = torch.empty_like(drive[..., 0])
    inh = torch.empty_like(drive[..., 0])
    state_ab = torch.empty(task.n_learners, drive.shape[1], p.n_purkinje - 1, dtype=drive.dtype,
                           device=drive.device)
    for swing, idx in groups:
        e = swing.granule @ task.w_exc[idx, :, 0].T                                # (T, n_g)
        i = swing.stellate @ task.w_inh[idx, :, 0].T
        if p.normalise:
            e, i = e * swing.inv_norm_granule[:, None], i * swing.inv_norm_stellate[:, None]
        exc[idx] = (task.gain_exc[0] * e).T
        inh[idx] = (task.gain_inh[0] * i).T
        state_ab[idx] = swing.state_ab
    probs = task.release_probability(margin)
    out = {
        "trial": int(task.trial_count), "t_s": groups[0][0].t_s, "dt_s": task.config.dt_s,
        "alpha_per_s": task.alpha_per_s, "gain_level": task.gain_level,
        "half_width_m": task.half_width_m, "release_excitatory_current": exc,
        "release_inhibitory_current": inh, "release_bias": float(task.bias[0]), "drive": drive,
        "spikes": spikes, "state_ab": state_ab, "release_probability": probs,
        "w_exc_release": task.w_exc[..., 0], "w_inh_release": task.w_inh[..., 0],
        "state_cells": [(c.variable, c.lead_s) for c in p.state_cells],
    }
    shared = ("trial", "t_s", "dt_s", "release_bias", "state_cells")
    return {k: v if k in shared and not torch.is_tensor(v) else
            v.detach().cpu() if k in shared else v[:n].detach().cpu() for k, v in out.items()}
