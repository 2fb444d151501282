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

:func:`adaptive_threshold_step` (pure torch, any device) is the definition, looped by
:meth:`~cerebtorch.network.neuron_model.NeuronModel.run`. Its compiled twins are in
:mod:`cerebtorch.network.kernels.adaptive_threshold` (the step over time, the PC layer's column
blocks, and a swing's granule or stellate layer fused with its trace filter and spike lists); the
model's ``compiled_*`` hooks below hand them the tensors on the ``compiled`` backend. They run the
same per-step arithmetic in the tensor's dtype (no fused multiply-add), and the tests hold them
to the same spikes bit for bit.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np
import torch

from cerebtorch.network.backend import Backend, array_dtype, kernel_thread_budget, kernels
from cerebtorch.network.neuron_model import NeuronModel, NeuronParams
from cerebtorch.network.pf_traces import SpikeEvents
from cerebtorch.validation import ConfigError, check_finite, check_positive


@dataclass(frozen=True)
class AdaptiveThresholdParams(NeuronParams):
    """Parameters of one population of adaptive-threshold neurons (physical units)."""

    model: ClassVar[NeuronModel]            # AdaptiveThresholdModel(), set below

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


def adaptive_threshold_margin(drive: torch.Tensor, state: AdaptiveThresholdState,
                              params: AdaptiveThresholdParams, dt_s: float) -> torch.Tensor:
    """``v - threshold`` at the spike decision of :func:`adaptive_threshold_step` (before the
    jump), by the step's own arithmetic: (..., N)."""
    d_m, d_th = params.decays(dt_s)
    return (state.v * d_m + drive * (1.0 - d_m)) - (
        params.threshold_rest + (state.threshold - params.threshold_rest) * d_th)


# ---------------------------------------------------------------------------- the model
class AdaptiveThresholdModel(NeuronModel):
    """The adaptive-threshold neuron as a :class:`~cerebtorch.network.neuron_model.NeuronModel`."""

    name = "adaptive_threshold"
    step = staticmethod(adaptive_threshold_step)
    margin = staticmethod(adaptive_threshold_margin)

    def initial_state(self, params, shape, dtype=torch.float32, device=None) -> AdaptiveThresholdState:
        return initial_state(shape, params, dtype, device)

    def settled_state(self, params, drive) -> AdaptiveThresholdState:
        """Membrane at the drive (a constant drive holds ``v = u``), threshold at rest."""
        return AdaptiveThresholdState(drive.clone(), torch.full_like(drive, params.threshold_rest))

    def constant_drive_interval_s(self, params, drive: float) -> float | None:
        r"""Without reset, :math:`\tau_\vartheta \ln((u + J - \vartheta_0)/(u - \vartheta_0))`
        (module docstring); with reset the interval is a root, not a closed form: None."""
        excess = drive - params.threshold_rest
        if params.reset or excess <= 0 or params.threshold_jump == 0:
            return None
        return params.tau_threshold_s * math.log((excess + params.threshold_jump) / excess)

    # ------------------------------------------------------------------ the compiled twins (CPU)
    def compiled_run(self, drive, params, dt_s, state, record_margin):
        v = state.v.detach().clone().contiguous()
        thr = state.threshold.detach().clone().contiguous()
        with kernel_thread_budget():
            spikes, margin = kernels().adaptive_threshold.run(
                drive.detach().contiguous().numpy(), v.numpy(), thr.numpy(), _constants(params, dt_s, drive.dtype),
                record_margin)
        return (torch.from_numpy(spikes), AdaptiveThresholdState(v, thr),
                torch.from_numpy(margin) if record_margin else None)

    def compiled_settled_blocks(self, drive, blocks, dt_s):
        x = drive.detach().contiguous()
        key = (tuple(tuple(b) for b in blocks), x.shape[-1], float(dt_s), x.dtype)
        try:
            layout = _block_layout(*key)
        except TypeError:                   # params that do not hash: laid out for this call only
            layout = _block_layout.__wrapped__(*key)
        with kernel_thread_budget():
            spikes, margin = kernels().adaptive_threshold.settled_blocks(x.numpy(), layout)
        return torch.from_numpy(spikes), torch.from_numpy(margin)

    def compiled_swing_traces(self, drive, params, dt_s, trace_tau_s):
        k = kernels()
        x = drive.detach().contiguous()
        B, T, N = x.shape
        v, thr = _resting_arrays(params, B, N, x.dtype)
        traces = torch.empty(x.shape, dtype=x.dtype)
        lists = k.runtime.spike_lists(B, T, N)
        decay = math.exp(-dt_s / trace_tau_s)
        with kernel_thread_budget():
            k.adaptive_threshold.swing_traces(x.numpy(), v, thr, traces.numpy(), lists,
                                              _constants(params, dt_s, x.dtype),
                                              k.runtime.Decay(float(decay), float(1.0 - decay)))
        return traces, [SpikeEvents(*swing) for swing in k.runtime.split_lists(lists)]

    def compiled_product_swing_spikes(self, factors, params, dt_s):
        k = kernels()
        dtype, cast = factors.row.dtype, array_dtype(factors.row.dtype)
        B, T = factors.row.shape[:2]
        v, thr = _resting_arrays(params, B, factors.n_cells, dtype)
        lists = k.runtime.spike_lists(B, T, factors.n_cells)
        c = _constants(params, dt_s, dtype)
        floor = drive_floor(c.d_m, c.one_minus_d_m, params.threshold_rest, dtype)
        drive = k.adaptive_threshold.ProductDrive(factors.row.contiguous().numpy(), factors.column.contiguous().numpy(),
                                                  cast(factors.gain), cast(floor))
        with kernel_thread_budget():
            k.adaptive_threshold.product_swing_spikes(drive, k.receptive_fields.grid_layout(factors.layout), v, thr,
                                                      lists, c)
        return [SpikeEvents(*swing) for swing in k.runtime.split_lists(lists)]


AdaptiveThresholdParams.model = AdaptiveThresholdModel()


def _constants(params: AdaptiveThresholdParams, dt_s: float, dtype: torch.dtype):
    """The kernels' per-step constants of ``params`` at ``dt_s``, in ``dtype``."""
    cast = array_dtype(dtype)
    d_m, d_th = params.decays(dt_s)
    return kernels().adaptive_threshold.Constants(
        cast(d_m), cast(1.0 - d_m), cast(d_th), cast(params.threshold_rest), cast(params.threshold_jump),
        bool(params.reset), cast(params.v_reset))


@functools.lru_cache(maxsize=64)
def _block_layout(blocks: tuple, n_columns: int, dt_s: float, dtype: torch.dtype):
    """The settled-blocks kernel's layout of ``blocks`` ((params, first column, end column), ...),
    made once per layout."""
    return kernels().adaptive_threshold.block_layout(
        tuple((_constants(params, dt_s, dtype), start, end) for params, start, end in blocks), n_columns)


def _resting_arrays(params: AdaptiveThresholdParams, B: int, N: int, dtype: torch.dtype):
    """Membranes at 0 and thresholds at rest, (B, N) arrays each, for a kernel to step in place."""
    cast = array_dtype(dtype)
    return np.zeros((B, N), dtype=cast), np.full((B, N), params.threshold_rest, dtype=cast)


def drive_floor(d_m: float, one_minus_d_m: float, threshold_rest: float, dtype: torch.dtype) -> float:
    r"""The least drive the product kernel passes to the neuron step: :math:`2\,\text{tiny} /
    (d_m (1 - d_m))` (tiny = the dtype's smallest normal number); 0 (no floor) where
    :math:`d_m (1 - d_m) < 2^{-19}`, so that the floor would not be tiny itself, or where it would
    not lie far below the resting threshold.

    A cell far from its field is driven at about :math:`g\,\text{tiny}` (both factors floored,
    :meth:`~cerebtorch.network.receptive_fields.ReceptiveFields.product_factors`), and the step's
    :math:`x (1 - d_m)` is then sub-normal, which costs the CPU several times a normal step. From
    this floor up, :math:`x (1 - d_m)` and (from the first step on) :math:`v\,d_m` stay normal.
    It changes no spike: a membrane driven near the floor stays below it (~1e-37 in float32,
    against a threshold near 1), and where the cell's drive later rises, the difference (at most
    the floor) is far below half a unit in the last place of a membrane near threshold and rounds
    away (tests/network/test_field_swings.py compares the spikes with the unfloored drive's)."""
    finfo = torch.finfo(dtype)
    product = float(d_m) * float(one_minus_d_m)   # in float64: the dtype's constants could underflow it to 0
    if product == 0.0:
        return 0.0
    floor = 2.0 * finfo.tiny / product
    return floor if floor <= 2.0**20 * finfo.tiny and floor < finfo.eps * threshold_rest else 0.0


def adaptive_threshold_run(drive: torch.Tensor, params: AdaptiveThresholdParams, dt_s: float,
                           state: AdaptiveThresholdState | None = None, backend: Backend = Backend.REFERENCE,
                           record_margin: bool = False):
    """Run over time: ``drive`` (B, T, N) -> spikes (B, T, N), final state (B, N) (, margin).

    ``params.model.run(drive, params, dt_s, state, backend, record_margin)`` with the margin
    returned only when ``record_margin`` (``spikes, state, margin``). Raises naming ``dt_s`` unless
    ``dt_s <= min(tau) / 2``.
    """
    spikes, state, margin = params.model.run(drive, params, dt_s, state, backend, record_margin)
    return (spikes, state, margin) if record_margin else (spikes, state)
