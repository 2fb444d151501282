"""Which implementation of the network's time loops runs, chosen once per learner.

Three backends give the same spikes (the tests hold them to it):

- ``reference``: the straightforward per-learner torch code, the definition the others are
  checked against (``config.fast = False``);
- ``grouped``: the device-generic torch fast path (cached swings, grouped products); what a GPU
  runs, and what a CPU runs with ``compiled_kernels = False`` so that path can be checked there;
- ``compiled``: ``grouped`` with the time loops in numba kernels (CPU only).

The choice is made once, by :func:`choose_backend`, from the device and the two config switches,
and handed to the network's functions as an argument; a neuron model without a compiled kernel
runs its reference loop whatever the backend (:class:`cerebtorch.network.neuron_model.NeuronModel`).
"""

from __future__ import annotations

import enum

import torch

from cerebtorch.validation import ConfigError


class Backend(enum.Enum):
    """Execution backend of the network's time loops."""

    REFERENCE = "reference"
    """per-learner torch, the definition"""
    GROUPED = "grouped"
    """device-generic torch fast path (what a GPU runs)"""
    COMPILED = "compiled"
    """fast path with numba CPU kernels"""

    @property
    def fast(self) -> bool:
        """True for the fast paths (cached swings, grouped products): ``grouped`` and ``compiled``."""
        return self is not Backend.REFERENCE

    @property
    def compiled(self) -> bool:
        """True where the compiled CPU kernels run."""
        return self is Backend.COMPILED


def choose_backend(device: str | torch.device, fast: bool, compiled_kernels: bool = True) -> Backend:
    """The backend for tensors on ``device``: ``fast=False`` -> reference; fast on the CPU with
    ``compiled_kernels`` -> compiled; any other fast case (a GPU, or the CPU without compiled
    kernels) -> grouped."""
    if not isinstance(fast, bool):
        raise ConfigError(f"fast must be true or false, got {fast!r}")
    if not isinstance(compiled_kernels, bool):
        raise ConfigError(f"compiled_kernels must be true or false, got {compiled_kernels!r}")
    if not fast:
        return Backend.REFERENCE
    if torch.device(device).type == "cpu" and compiled_kernels:
        return Backend.COMPILED
    return Backend.GROUPED


def check_compiled_device(backend: Backend, tensor: torch.Tensor) -> None:
    """Raise unless the compiled backend is asked only for CPU tensors."""
    if backend is Backend.COMPILED and tensor.device.type != "cpu":
        raise ConfigError(f"backend 'compiled' runs on the CPU only, got tensors on {tensor.device}; "
                          "use choose_backend(device, ...) to pick the backend for a device")
