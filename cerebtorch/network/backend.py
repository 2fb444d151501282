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

This module is also the one door from the model's definitions to the compiled kernels:
:func:`kernels` imports :mod:`cerebtorch.network.kernels` on first use, and
:func:`kernel_thread_budget` runs them on the thread count of :mod:`cerebtorch.network.threads`.
"""

from __future__ import annotations

import contextlib
import enum
import functools
import importlib
import logging

import numpy as np
import torch

from cerebtorch.network.threads import kernel_threads, torch_threads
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


# ---------------------------------------------------------------------------- the compiled kernels
@functools.cache
def kernels():
    """The package :mod:`cerebtorch.network.kernels` (numba), imported on first use."""
    return importlib.import_module("cerebtorch.network.kernels")


def array_dtype(dtype: torch.dtype):
    """The NumPy scalar type the kernels use for a float32 / float64 torch dtype."""
    try:
        return {torch.float32: np.float32, torch.float64: np.float64}[dtype]
    except KeyError:
        raise TypeError(f"compiled kernels take float32 or float64 tensors, got {dtype}") from None


def kernel_budget() -> int:
    """Threads the kernels' parallel loops get now: :func:`~cerebtorch.network.threads.kernel_threads`,
    at most numba's pool."""
    return kernels().runtime.budget(kernel_threads())


@contextlib.contextmanager
def kernel_thread_budget():
    """Run the kernels called in the block on :func:`kernel_budget` threads and leave torch's
    thread count as it was.

    numba's OpenMP layer shares libgomp with torch and, when it launches, sets the OpenMP thread
    count to its own (all cores); left alone, that would override ``torch.set_num_threads`` /
    ``OMP_NUM_THREADS`` for every later torch op, and spinning threads make small torch ops on a
    busy machine many times slower.
    """
    n_torch = torch.get_num_threads()
    kernels().runtime.use_threads(kernel_budget())
    try:
        yield
    finally:
        if torch.get_num_threads() != n_torch:
            torch.set_num_threads(n_torch)


def row_threads(n_rows: int):
    """Run a block of torch ops over ``n_rows`` independent rows on the kernels' thread budget
    (:func:`kernel_budget`), then put torch's count back (also on an exception).

    Only for ops whose every output element comes out the same whichever thread computes it, and
    wherever a thread's chunk starts (tests/network/test_threads.py holds them to it):

    - exact IEEE arithmetic, comparisons, ``abs``, ``clamp``, ``where``, dtype casts;
    - ``exp``: torch's CPU kernel gives each element the same bits at any offset;
    - reductions (``sum``, ``amax``) and scans (``cumsum``) along the last dimension of two or more
      rows, which torch splits over the rows and never within one; ``searchsorted`` (per query).

    Not for matrix products (BLAS splits the sums between threads), a reduction of one row (torch
    sums its halves on two threads), nor other transcendental ops without a test of their own:
    ``sigmoid``, ``softplus``, ``exp2`` and ``pow`` change bits with the thread count (their
    vectorised main loop against the scalar tail at each chunk's end).
    """
    return torch_threads(kernel_budget() if n_rows >= 2 else 1)
