"""What the mossy-fibre encoder is configured by: the mossy variables, the receptive-field grids
of the granule and stellate cells, their gains and neuron models, the PF trace's time constant.
The fields themselves are :mod:`cerebtorch.network.receptive_fields` (its docstring gives the
equations), the encoder :mod:`cerebtorch.network.mossy_fibres`."""

from __future__ import annotations

from typing import Literal

from dataclasses import dataclass, field

from cerebtorch.network.neuron_model import NeuronParams, as_neuron_params
from cerebtorch.network.adaptive_threshold import AdaptiveThresholdParams
from cerebtorch.validation import ConfigError, check_choice, check_int, check_positive


@dataclass(frozen=True)
class MossyVariable:
    """One mossy-fibre variable and the range its receptive fields cover (SI units)."""

    name: str
    """name as produced by the task: theta, theta_dot, theta_ddot, torque, target_height, ..."""
    low: float
    """lower end of the covered range"""
    high: float
    """upper end of the covered range"""

    def __post_init__(self) -> None:
        check_positive(f"mossy variable {self.name!r}: high - low", self.high - self.low)


@dataclass(frozen=True)
class FieldGrid:
    """A grid of receptive-field centres over one pair of mossy variables."""

    variables: tuple[str, str]
    """the two variable names"""
    shape: tuple[int, int]
    """number of centres along each of the two variables"""

    def __post_init__(self) -> None:
        if len(self.variables) != 2 or self.variables[0] == self.variables[1]:
            raise ConfigError(f"a field grid needs two different variables, got {self.variables!r}")
        for k, n in enumerate(self.shape):
            check_int(f"grid {self.variables} shape[{k}]", n, 2, 1000)

    @property
    def n_cells(self) -> int:
        return self.shape[0] * self.shape[1]


PAIRS = (("theta", "theta_dot"), ("theta", "theta_ddot"), ("theta_dot", "theta_ddot"),
         ("theta", "torque"), ("theta_dot", "torque"))


def default_variables() -> list[MossyVariable]:
    """The paper's four mossy variables (θ, θ̇, θ̈, τ) with ranges covering its swing."""
    # Ranges cover the paper swing at the initial gain alpha = 30 /s (and so every lower gain):
    # theta in [0, pi]; theta_dot <= pi/2 * alpha = 47.1 rad/s; |theta_ddot| <= 0.385 * pi * alpha^2
    # = 1088 rad/s^2; |torque| <= m L^2/3 * 1088 + m g L/2 = 93 N m.
    return [MossyVariable("theta", 0.0, 3.14159265), MossyVariable("theta_dot", 0.0, 48.0),
            MossyVariable("theta_ddot", -1100.0, 1100.0), MossyVariable("torque", -95.0, 95.0)]


@dataclass(frozen=True)
class EncodingParams:
    """Mossy-fibre variables and the granule/stellate receptive-field layout."""

    variables: list[MossyVariable] = field(default_factory=default_variables)
    """mossy-fibre variables, in the order the task supplies them"""
    granule_grids: list[FieldGrid] = field(default_factory=lambda: [FieldGrid(PAIRS[0], (32, 40))] + [
        FieldGrid(p, (24, 25)) for p in PAIRS[1:]])
    """granule-cell grids (defaults: 3680 cells)"""
    stellate_grids: list[FieldGrid] = field(default_factory=lambda: [FieldGrid(p, (10, 12)) for p in PAIRS])
    """stellate-cell grids, coarser (defaults: 600 cells)"""
    granule_width: float = 1.0
    """Gaussian sigma in units of the grid spacing (1: neighbours overlap at exp(-1/2))"""
    stellate_width: float = 1.0
    """same for stellate cells, relative to their own (coarser) grid"""
    granule_gain: float = 3.0
    """peak drive of a granule cell, in units of its resting threshold"""
    stellate_gain: float = 3.0
    """peak drive of a stellate cell"""
    granule_neuron: NeuronParams = AdaptiveThresholdParams(
        tau_membrane_s=0.004, tau_threshold_s=0.020, threshold_jump=0.5)
    """granule-cell neuron model and its parameters (any :class:`~cerebtorch.network.neuron_model.NeuronParams`;
    in YAML ``class_path`` + ``init_args``, or the adaptive-threshold fields alone)"""
    stellate_neuron: NeuronParams = AdaptiveThresholdParams(
        tau_membrane_s=0.004, tau_threshold_s=0.020, threshold_jump=0.5)
    """stellate-cell neuron model and its parameters (as ``granule_neuron``)"""
    trace_tau_s: float = 0.005
    """time constant of the parallel-fibre trace (synaptic current and plasticity term), s"""
    mode: Literal["spiking", "rate"] = "spiking"
    """'spiking' (adaptive-threshold units, the paper) or 'rate' (Gaussian activity, no spikes)"""

    def __post_init__(self) -> None:
        for name in ("granule_neuron", "stellate_neuron"):   # a mapping from a run's config.yaml
            object.__setattr__(self, name, as_neuron_params(getattr(self, name), f"encoding.{name}",
                                                            AdaptiveThresholdParams))
        names = [v.name for v in self.variables]
        if len(set(names)) != len(names):
            raise ConfigError(f"encoding.variables has duplicate names: {names}")
        for grids, label in ((self.granule_grids, "granule_grids"), (self.stellate_grids, "stellate_grids")):
            if not grids:
                raise ConfigError(f"encoding.{label} must list at least one grid")
            for g in grids:
                for name in g.variables:
                    if name not in names:
                        raise ConfigError(f"encoding.{label}: variable {name!r} is not one of "
                                          f"encoding.variables {names}")
        check_positive("encoding.granule_width", self.granule_width, upper=20.0)
        check_positive("encoding.stellate_width", self.stellate_width, upper=20.0)
        check_positive("encoding.granule_gain", self.granule_gain, upper=1e3)
        check_positive("encoding.stellate_gain", self.stellate_gain, upper=1e3)
        check_positive("encoding.trace_tau_s", self.trace_tau_s, upper=1.0)
        check_choice("encoding.mode", self.mode, ("spiking", "rate"))

    @property
    def n_granule(self) -> int:
        return sum(g.n_cells for g in self.granule_grids)

    @property
    def n_stellate(self) -> int:
        return sum(g.n_cells for g in self.stellate_grids)

    @property
    def n_parallel_fibres(self) -> int:
        return self.n_granule + self.n_stellate

    def check_dt(self, dt_s: float) -> None:
        self.granule_neuron.check_dt(dt_s, "dt_s (granule cells)")
        self.stellate_neuron.check_dt(dt_s, "dt_s (stellate cells)")
        check_positive("dt_s", dt_s, upper=self.trace_tau_s, upper_reason="encoding.trace_tau_s")
