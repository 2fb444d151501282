r"""The neuron-model contract: what a spiking unit of the network must provide to be plugged in.

A model is, in the functional-core / module-shell style:

- a ``Params`` class: a frozen dataclass deriving from :class:`NeuronParams`, a docstring per
  field, validated in ``__post_init__``, whose class attribute ``model`` is the model's
  :class:`NeuronModel` (so a config that names the params class names the model);
- a ``State``: a ``NamedTuple`` of tensors (..., N);
- a pure :meth:`NeuronModel.step` ``(drive (..., N), state, params, dt_s) -> (spikes, state)``;
- optionally a compiled :meth:`NeuronModel.compiled_run` (and the fused
  :meth:`NeuronModel.compiled_swing_traces`, :meth:`NeuronModel.compiled_product_swing_spikes` and
  :meth:`NeuronModel.compiled_settled_blocks`) beside its reference, used on the ``compiled``
  backend, its kernels in :mod:`cerebtorch.network.kernels`; a model without one runs the
  reference loop on every backend (and says so once).

:meth:`NeuronModel.run` is what the encoder and the Purkinje layer call, whatever the model:
``drive`` (B, T, N) -> spikes (B, T, N), final state (B, N), and the margin (B, T, N), the
signed distance to the spike decision at each step (for an escape-noise read-out of the cell).

A new neuron model is therefore one file holding its params, state, step and model, and a config
that names the params class (``class_path`` + ``init_args`` in the YAML).
"""

from __future__ import annotations

import abc
import dataclasses
import importlib
from typing import ClassVar, NamedTuple

import torch

from cerebtorch.network.backend import Backend, check_compiled_device, note_fallback
from cerebtorch.validation import ConfigError


class NeuronParams:
    """Base of every neuron model's parameters; subclasses are frozen dataclasses.

    Not itself a dataclass, so that a config field typed ``NeuronParams`` accepts any model's
    params (jsonargparse selects the subclass by ``class_path``).
    """

    model: ClassVar[NeuronModel]
    """the model these parameters belong to"""

    def check_dt(self, dt_s: float, name: str = "dt_s") -> None:
        """Raise :class:`~cerebtorch.validation.ConfigError` naming ``name`` unless ``dt_s``
        resolves the model's time constants."""
        raise NotImplementedError(f"{type(self).__name__} must define check_dt")


class NeuronModel(abc.ABC):
    """A neuron model's functions; one instance per model, held as ``Params.model``."""

    name: ClassVar[str]
    """short name of the model (for messages and tables)"""

    # ------------------------------------------------------------------ the pure core
    @abc.abstractmethod
    def step(self, drive: torch.Tensor, state: NamedTuple, params: NeuronParams, dt_s: float
             ) -> tuple[torch.Tensor, NamedTuple]:
        """One step for any batch shape: ``drive`` (..., N) -> (spikes (..., N) in {0, 1}, state)."""

    @abc.abstractmethod
    def margin(self, drive: torch.Tensor, state: NamedTuple, params: NeuronParams, dt_s: float
               ) -> torch.Tensor:
        """What :meth:`step` from ``state`` compares with 0 to decide a spike (spike where >= 0),
        by the step's own arithmetic: (..., N)."""

    @abc.abstractmethod
    def initial_state(self, params: NeuronParams, shape: tuple[int, ...],
                      dtype: torch.dtype = torch.float32, device=None) -> NamedTuple:
        """The resting state, each tensor of ``shape``."""

    @abc.abstractmethod
    def settled_state(self, params: NeuronParams, drive: torch.Tensor) -> NamedTuple:
        """The state in which the membrane has settled under ``drive`` (..., N) held from long
        before, without having spiked (adaptation at rest): where a trial's PCs start."""

    def constant_drive_interval_s(self, params: NeuronParams, drive: float) -> float | None:
        """The continuous-time inter-spike interval under a constant ``drive`` where the model has a
        closed form (None where it has none, the default, or the drive is below rheobase)."""
        return None

    # ------------------------------------------------------------------ optional accelerators
    def compiled_run(self, drive: torch.Tensor, params: NeuronParams, dt_s: float, state: NamedTuple,
                     record_margin: bool) -> tuple | None:
        """The compiled twin of :meth:`reference_run` on CPU tensors, or None where the model has
        none (the default): then :meth:`run` loops :meth:`step` on every backend."""
        return None

    def compiled_settled_blocks(self, drive: torch.Tensor, blocks, dt_s: float) -> tuple | None:
        """Column blocks of one drive (B, T, N) on the CPU, each a population of this model with
        its own params (``blocks``: ``[(params, first column, end column)]``, end to end over N),
        each from :meth:`settled_state` at its first step, run in one compiled call:
        ``(spikes, margin)``, both (B, T, N), equal to :meth:`compiled_run` of each block; or None
        where the model has no such kernel (the default: the caller runs the blocks one by one)."""
        return None

    def compiled_swing_traces(self, drive: torch.Tensor, params: NeuronParams, dt_s: float,
                              trace_tau_s: float) -> tuple | None:
        """Neurons from rest under ``drive`` (B, T, N) on the CPU, filtered into PF traces in one
        fused pass: ``(traces (B, T, N), [SpikeEvents] * B)``, or None where the model has no
        fused kernel (the default; the encoder then runs :meth:`run`, filters and lists)."""
        return None

    def compiled_product_swing_spikes(self, factors, params: NeuronParams, dt_s: float) -> list | None:
        """Neurons from rest on the CPU under the drive that ``factors``
        (:class:`~cerebtorch.network.receptive_fields.ProductFactors`, (B, T, ...)) stand for, made in
        the kernel one step at a time (:func:`cerebtorch.network.kernels.adaptive_threshold.product_swing_spikes`): their spikes,
        ``[SpikeEvents] * B``; or None where the model has no such kernel (the default; the
        encoder then materialises the drive and runs :meth:`run`)."""
        return None

    # ------------------------------------------------------------------ time loop
    def run(self, drive: torch.Tensor, params: NeuronParams, dt_s: float, state: NamedTuple | None = None,
            backend: Backend = Backend.REFERENCE, record_margin: bool = True):
        """Run over time: ``drive`` (B, T, N) -> ``(spikes (B, T, N), final state (B, N),
        margin (B, T, N) or None without record_margin)``.

        ``state`` None starts from :meth:`initial_state`; the caller's state tensors are never
        modified. ``backend`` ``compiled`` uses :meth:`compiled_run` where the model has one
        (CPU tensors only), every other case the reference loop. Raises
        :class:`~cerebtorch.validation.ConfigError` naming ``dt_s`` unless the step resolves the
        model's time constants (the step itself trusts its caller, to stay cheap in the loop).
        """
        params.check_dt(dt_s)
        B, T, N = drive.shape
        if state is None:
            state = self.initial_state(params, (B, N), drive.dtype, drive.device)
        if backend is Backend.COMPILED:
            check_compiled_device(backend, drive)
            out = self.compiled_run(drive, params, dt_s, state, record_margin)
            if out is not None:
                return out
            note_fallback(f"neuron model {self.name!r}", "has no compiled kernel; it runs its reference loop on "
                                                         "backend 'compiled'")
        return self.reference_run(drive, params, dt_s, state, record_margin)

    def reference_run(self, drive: torch.Tensor, params: NeuronParams, dt_s: float, state: NamedTuple,
                      record_margin: bool = True):
        """:meth:`step` looped over dim 1 of ``drive`` (B, T, N); returns as :meth:`run`."""
        spikes = torch.empty_like(drive)
        margin = torch.empty_like(drive) if record_margin else None
        for t in range(drive.shape[1]):
            if record_margin:
                margin[:, t] = self.margin(drive[:, t], state, params, dt_s)
            spikes[:, t], state = self.step(drive[:, t], state, params, dt_s)
        return spikes, state, margin


def neuron_params_classes() -> list[type]:
    """Every params class of a neuron model imported so far (subclasses of :class:`NeuronParams`
    that have a ``model``), in definition order."""
    found, stack = [], list(NeuronParams.__subclasses__())
    while stack:
        cls = stack.pop(0)
        if dataclasses.is_dataclass(cls) and isinstance(getattr(cls, "model", None), NeuronModel):
            found.append(cls)
        stack.extend(cls.__subclasses__())
    return found


def as_neuron_params(value, name: str, default: type) -> NeuronParams:
    """A config value for a neuron field -> the params instance it describes.

    An instance passes through; a mapping with ``class_path`` (and ``init_args``) builds that
    class, which must be a :class:`NeuronParams`; any other mapping builds ``default`` (the form
    a run's ``config.yaml`` has always had). Errors name the field ``name``.
    """
    if isinstance(value, NeuronParams):
        return value
    if not isinstance(value, dict):
        raise ConfigError(f"{name} must be neuron parameters (a mapping of fields, or class_path + "
                          f"init_args), got {value!r}")
    cls, fields = default, value
    if "class_path" in value:
        unknown = sorted(set(value) - {"class_path", "init_args"})
        if unknown:
            raise ConfigError(f"{name}: unknown key(s) {unknown} beside class_path; allowed: init_args")
        cls = _import_class(value["class_path"], name)
        fields = value.get("init_args") or {}
        if not isinstance(fields, dict):
            raise ConfigError(f"{name}.init_args must be a mapping of fields, got {fields!r}")
    allowed = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(fields) - allowed)
    if unknown:
        raise ConfigError(f"{name}: unknown key(s) {unknown} for {cls.__name__}; allowed: {sorted(allowed)}")
    return cls(**fields)


def _import_class(path: str, name: str) -> type:
    module, _, attr = str(path).rpartition(".")
    try:
        cls = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError, ValueError) as err:
        raise ConfigError(f"{name}.class_path: cannot import {path!r} ({err})") from None
    if not (isinstance(cls, type) and issubclass(cls, NeuronParams) and dataclasses.is_dataclass(cls)):
        raise ConfigError(f"{name}.class_path: {path!r} is not a neuron model's params class "
                          "(a dataclass deriving from cerebtorch.network.neuron_model.NeuronParams)")
    return cls
