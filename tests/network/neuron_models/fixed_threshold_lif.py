r"""A second neuron model that lives only here: the plain leaky integrate-and-fire neuron with a
fixed threshold and reset to 0. It is one file (params, state, step, model), to show that a new
model plugs into the encoder and the Purkinje layer without an edit to the package.

.. math::  \tau \dot v = -v + I, \qquad v \ge \vartheta \Rightarrow \text{spike},\; v \leftarrow 0,

discretised exactly for a drive held over a step: ``v <- v d + I (1 - d)``, ``d = exp(-dt/tau)``.
From reset under a constant ``I > theta`` the membrane is ``I (1 - d^k)`` after k steps, so the
interval is the first k with ``I (1 - d^k) >= theta``; in continuous time
:math:`T = \tau \ln\frac{I}{I - \vartheta}`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import torch

from cerebtorch.network.neuron_model import NeuronModel, NeuronParams
from cerebtorch.validation import check_positive


class LIFState(NamedTuple):
    v: torch.Tensor
    """membrane, drive units, (..., N)"""


def lif_step(drive, state: LIFState, params: "FixedThresholdLIFParams", dt_s: float):
    d = math.exp(-dt_s / params.tau_membrane_s)
    v = state.v * d + drive * (1.0 - d)
    spikes = (v >= params.threshold).to(drive.dtype)
    return spikes, LIFState(torch.where(spikes > 0, torch.zeros_like(v), v))


def lif_margin(drive, state: LIFState, params: "FixedThresholdLIFParams", dt_s: float):
    d = math.exp(-dt_s / params.tau_membrane_s)
    return (state.v * d + drive * (1.0 - d)) - params.threshold


class FixedThresholdLIF(NeuronModel):
    name = "fixed_threshold_lif"
    step = staticmethod(lif_step)
    margin = staticmethod(lif_margin)

    def initial_state(self, params, shape, dtype=torch.float32, device=None):
        return LIFState(torch.zeros(shape, dtype=dtype, device=device))

    def settled_state(self, params, drive):
        return LIFState(drive.clone())

    def constant_drive_interval_s(self, params, drive: float) -> float | None:
        if drive <= params.threshold:
            return None
        return params.tau_membrane_s * math.log(drive / (drive - params.threshold))


@dataclass(frozen=True)
class FixedThresholdLIFParams(NeuronParams):
    """A leaky integrate-and-fire population with a fixed threshold."""

    model: ClassVar[NeuronModel] = FixedThresholdLIF()

    tau_membrane_s: float = 0.010
    """membrane time constant (s)"""
    threshold: float = 1.0
    """firing threshold, drive units"""

    def __post_init__(self) -> None:
        check_positive("tau_membrane_s", self.tau_membrane_s, upper=10.0)
        check_positive("threshold", self.threshold, upper=1e6)

    def check_dt(self, dt_s: float, name: str = "dt_s") -> None:
        check_positive(name, dt_s, upper=0.5 * self.tau_membrane_s,
                       upper_reason="half the membrane time constant")
