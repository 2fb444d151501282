"""Which implementation of the network's time loops runs, chosen once per learner.

Three backends give the same spikes (the tests hold them to it):

- ``reference``: the straightforward per-learner torch code, the definition the others are
  checked against;
- ``grouped``: device-generic torch (cached swings, one product per swing for the learners on
  it); what a GPU runs, and what a CPU runs when asked, so that this path can be checked there;
- ``compiled``: ``grouped`` with the time loops in the numba kernels of
  :mod:`cerebtorch.network.kernels` (CPU only).

The config's one switch, ``backend`` (:data:`BACKENDS`), adds ``auto``: ``compiled`` on the CPU,
``grouped`` on any other device. :func:`choose_backend` turns the switch and the device into a
:class:`Backend` once, one layer up (the learner), and the network's functions take it as an
argument. Where a backend cannot serve a setting, the code either runs another implementation of
the same model and says so once, in one line naming the setting (:func:`note_fallback`), or
refuses with a :class:`~cerebtorch.validation.ConfigError`.
"""

from __future__ import annotations

import enum
import logging

import torch

from cerebtorch.validation import ConfigError, check_choice

BACKENDS = ("auto", "reference", "grouped", "compiled")
"""the values of the config's ``backend`` switch"""

_log = logging.getLogger("cerebtorch")
_said: set[tuple[str, str]] = set()   # the fallbacks already reported by this process


class Backend(enum.Enum):
    """Execution backend of the network's time loops."""

    REFERENCE = "reference"
    """per-learner torch, the definition"""
    GROUPED = "grouped"
    """device-generic torch, learners grouped by swing (what a GPU runs)"""
    COMPILED = "compiled"
    """grouped, with numba CPU kernels for the time loops"""


def choose_backend(device: str | torch.device, setting: str = "auto") -> Backend:
    """The backend for tensors on ``device`` under the config's ``backend`` ``setting``.

    ``auto``: ``compiled`` on the CPU, ``grouped`` elsewhere; ``compiled`` on a GPU runs
    ``grouped`` and says so once (:func:`note_fallback`); ``reference`` and ``grouped`` are
    taken as they are. Raises :class:`~cerebtorch.validation.ConfigError` for another value.
    """
    check_choice("backend", setting, BACKENDS)
    on_cpu = torch.device(device).type == "cpu"
    if setting in ("reference", "grouped"):
        return Backend(setting)
    if on_cpu:
        return Backend.COMPILED
    if setting == "compiled":
        note_fallback("backend", f"'compiled' runs on the CPU only; on {torch.device(device)} the network "
                                 "runs 'grouped' (the same model in torch)")
    return Backend.GROUPED


def check_compiled_device(backend: Backend, tensor: torch.Tensor) -> None:
    """Raise unless the compiled backend is asked only for CPU tensors."""
    if backend is Backend.COMPILED and tensor.device.type != "cpu":
        raise ConfigError(f"backend 'compiled' runs on the CPU only, got tensors on {tensor.device}; "
                          "use choose_backend(device, ...) to pick the backend for a device")


def note_fallback(setting: str, message: str) -> None:
    """Report, once per process and in one line, that a backend does not serve ``setting`` and
    what runs instead (``"<setting>: <message>"``, a warning of the ``cerebtorch`` logger)."""
    key = (setting, message)
    if key in _said:
        return
    _said.add(key)
    _log.warning("%s: %s", setting, message)
