r"""Adaptive-threshold spiking neurons, after Nelson & Paulin (1995).

Every unit in the model (granule, stellate and Purkinje cells) is one of these. The membrane is
a leaky integrator of a *drive* :math:`u(t)` expressed in the units of the membrane itself (a
constant drive :math:`u` holds the membrane at :math:`v = u`), and the threshold jumps at each
spike and relaxes back to rest:

.. math::

    \tau_m \dot v = -v + u(t), \qquad
    \tau_\vartheta \dot\vartheta = -(\vartheta - \vartheta_0), \qquad
    v \ge \vartheta \;\Rightarrow\; \text{spike},\; \vartheta \leftarrow \vartheta + J
    \;(\text{and } v \leftarrow v_r \text{ if ``reset``}).

Discretisation (exact for a drive held constant over a step of ``dt_s``), per step::

    v     <- v * d_m + u * (1 - d_m)              d_m = exp(-dt / tau_m)
    theta <- theta_0 + (theta - theta_0) * d_th   d_th = exp(-dt / tau_theta)
    spike  = v >= theta
    theta <- theta + J * spike;  v <- v_r where spike (only if reset)

At most one spike per step, so the rate is bounded by ``1 / dt`` and no input, however large,
can overflow the state: the threshold grows by at most ``J`` per step and decays geometrically.

Closed forms used by the tests (no reset, constant drive :math:`u > \vartheta_0`): the membrane
settles at :math:`u`, and between spikes the threshold decays from :math:`u + J` back to
:math:`u`, so the continuous-time inter-spike interval is

.. math::  T = \tau_\vartheta \ln\frac{u + J - \vartheta_0}{u - \vartheta_0},

and the rheobase is :math:`u = \vartheta_0`. With reset, :math:`T` solves
:math:`u(1 - e^{-T/\tau_m}) = \vartheta_0 + (\vartheta^+ - \vartheta_0) e^{-T/\tau_\vartheta}` with
:math:`\vartheta^+` the post-spike threshold of the periodic orbit (a one-dimensional root).

Two implementations give the same spikes: :func:`adaptive_threshold_step` (pure torch, any
device, the reference) looped by :func:`adaptive_threshold_run`, and a compiled CPU kernel in
:mod:`cerebtorch.network.fast` used by :func:`adaptive_threshold_run` when ``fast=True``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import torch

from cerebtorch.validation import ConfigError, check_finite, check_positive


@dataclass(frozen=True)
class AdaptiveThresholdParams:
    """Parameters of one population of adaptive-threshold neurons (physical units)."""

    tau_membrane_s: float = 0.005
    """membrane time constant (s)"""
    tau_threshold_s: float = 0.020
    """time constant of the threshold's relaxation back to rest (s)"""
    threshold_rest: float = 1.0
    """resting threshold, in drive units; also the rheobase"""
    threshold_jump: float = 0.5
    """step added to the threshold at each spike, in drive units"""
    reset: bool = False
    """reset the membrane to ``v_reset`` at a spike (False: the threshold alone ends a spike)"""
    v_reset: float = 0.0
    """membrane value after a spike when ``reset`` is on"""

    def __post_init__(self) -> None:
        check_positive("tau_membrane_s", self.tau_membrane_s, upper=10.0)
        check_positive("tau_threshold_s", self.tau_threshold_s, upper=10.0)
        check_positive("threshold_rest", self.threshold_rest, upper=1e6)
        check_positive("threshold_jump", self.threshold_jump, upper=1e6, allow_zero=True)
        check_finite("v_reset", self.v_reset)
        if not isinstance(self.reset, bool):
            raise ConfigError(f"reset must be true or false, got {self.reset!r}")

    def check_dt(self, dt_s: float, name: str = "dt_s") -> None:
        """Raise unless ``dt_s`` resolves both time constants (dt <= min(tau) / 2)."""
        limit = 0.5 * min(self.tau_membrane_s, self.tau_threshold_s)
        check_positive(name, dt_s, upper=limit, upper_reason="half the shortest neuron time constant")

    def decays(self, dt_s: float) -> tuple[float, float]:
        """Per-step decay factors ``(d_m, d_th)`` for step ``dt_s``."""
        return math.exp(-dt_s / self.tau_membrane_s), math.exp(-dt_s / self.tau_threshold_s)


class AdaptiveThresholdState(NamedTuple):
    v: torch.Tensor
    """membrane, drive units, (..., N)"""
    threshold: torch.Tensor
    """current threshold, drive units, (..., N)"""


def initial_state(shape: tuple[int, ...], params: AdaptiveThresholdParams,
                  dtype: torch.dtype = torch.float32, device=None) -> AdaptiveThresholdState:
    """Resting state: membrane at 0, threshold at rest."""
    return AdaptiveThresholdState(
        v=torch.zeros(shape, dtype=dtype, device=device),
        threshold=torch.full(shape, params.threshold_rest, dtype=dtype, device=device),
    )


def adaptive_threshold_step(drive: torch.Tensor, state: AdaptiveThresholdState,
                            params: AdaptiveThresholdParams, dt_s: float
                            ) -> tuple[torch.Tensor, AdaptiveThresholdState]:
    """One step for any batch shape: ``drive`` (..., N) -> (spikes (..., N) in {0, 1}, state)."""
    d_m, d_th = params.decays(dt_s)
    v = state.v * d_m + drive * (1.0 - d_m)
    threshold = params.threshold_rest + (state.threshold - params.threshold_rest) * d_th
    spikes = (v >= threshold).to(drive.dtype)
    threshold = threshold + params.threshold_jump * spikes
    if params.reset:
        v = torch.where(spikes > 0, torch.full_like(v, params.v_reset), v)
    return spikes, AdaptiveThresholdState(v, threshold)


def adaptive_threshold_run(drive: torch.Tensor, params: AdaptiveThresholdParams, dt_s: float,
                           state: AdaptiveThresholdState | None = None, fast: bool = False,
                           record_margin: bool = False):
    """Run over time: ``drive`` (B, T, N) -> spikes (B, T, N), final state (B, N).

    With ``record_margin`` also returns the margin ``v - threshold`` (B, T, N) at each step's
    spike decision (before the threshold jump): ``spikes, state, margin``. The release PC's
    spike probability is computed from it (:func:`cerebtorch.network.cerebellum.release_distribution`).

    ``fast=True`` uses the compiled CPU kernel when the tensors are on the CPU (same spikes as
    the torch loop; see :mod:`cerebtorch.network.fast`), and the torch loop elsewhere.
    Raises ``ValueError`` naming ``dt_s`` unless ``dt_s <= min(tau) / 2`` (the step function
    itself trusts its caller, to stay cheap inside the loop).
    """
    params.check_dt(dt_s)
    B, T, N = drive.shape
    if state is None:
        state = initial_state((B, N), params, drive.dtype, drive.device)
    if fast and drive.device.type == "cpu":
        from cerebtorch.network.fast import adaptive_threshold_run_cpu

        return adaptive_threshold_run_cpu(drive, params, dt_s, state, record_margin)
    spikes = torch.empty_like(drive)
    margin = torch.empty_like(drive) if record_margin else None
    d_m, d_th = params.decays(dt_s)
    for t in range(T):
        if record_margin:   # the step's own arithmetic, so the margin matches its decision
            margin[:, t] = (state.v * d_m + drive[:, t] * (1.0 - d_m)) - (
                params.threshold_rest + (state.threshold - params.threshold_rest) * d_th)
        spikes[:, t], state = adaptive_threshold_step(drive[:, t], state, params, dt_s)
    return (spikes, state, margin) if record_margin else (spikes, state)


class AdaptiveThresholdNeurons(torch.nn.Module):
    """A population of ``n`` neurons for ``batch`` independent learners, owning its state.

    The state lives in buffers (so it moves with ``.to(device)`` and is checkpointed);
    :meth:`forward` advances one step in place and returns the spikes.
    """

    def __init__(self, n: int, params: AdaptiveThresholdParams, dt_s: float, batch: int = 1,
                 dtype: torch.dtype = torch.float32):
        super().__init__()
        params.check_dt(dt_s)
        self.params, self.dt_s = params, dt_s
        s = initial_state((batch, n), params, dtype)
        self.register_buffer("v", s.v)
        self.register_buffer("threshold", s.threshold)

    def reset_state(self) -> None:
        self.v.zero_()
        self.threshold.fill_(self.params.threshold_rest)

    @torch.no_grad()
    def forward(self, drive: torch.Tensor) -> torch.Tensor:  # (B, n) -> (B, n)
        spikes, s = adaptive_threshold_step(drive, AdaptiveThresholdState(self.v, self.threshold),
                                            self.params, self.dt_s)
        self.v.copy_(s.v)
        self.threshold.copy_(s.threshold)
        return spikes

    @torch.no_grad()
    def run(self, drive: torch.Tensor, fast: bool = False) -> torch.Tensor:  # (B, T, n) -> (B, T, n)
        spikes, s = adaptive_threshold_run(drive, self.params, self.dt_s,
                                           AdaptiveThresholdState(self.v, self.threshold), fast)
        self.v.copy_(s.v)
        self.threshold.copy_(s.threshold)
        return spikes
