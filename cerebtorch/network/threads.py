r"""How many CPU threads a run uses: chosen from the work, overridable, the same results either way.

The model's time is spent in numba kernels whose outer loop runs over learners
(``numba.prange``); each learner's arithmetic is the same whichever thread runs it, so a trial's
spikes and weights do not depend on the thread count (``tests/network/test_threads.py`` holds
them to it). torch's own intra-op threads are another matter: a trial is a few hundred small
torch ops, and on a small shared host each parallel op waits at an OpenMP barrier for a worker the
scheduler may have parked (docs/performance.md). So the plan here is:

- torch runs on **one** intra-op thread (:func:`apply_threads` sets it on the CPU), except in
  blocks of row-wise ops over the learners (the release distribution, its sampling, the finite
  check), which run on the kernels' count (:func:`cerebtorch.network.backend.row_threads`):
  torch splits those over rows, so their bits do not depend on it (and small ops not at all);
  a cached swing's matrix product runs on one torch thread whatever the caller set
  (:func:`torch_threads`), so a task scripted without :func:`apply_threads` on several torch
  threads gets the same bits too;
- the compiled kernels run on :func:`default_threads` threads: one per
  :data:`LEARNERS_PER_THREAD` learners, at most the cores this process may run on, at least one.

The choice, highest first: an explicit count (``cerebtorch bench --threads N``), the environment
variable :data:`ENV_VAR`, the default from the work. ``0`` or ``auto`` means "choose".
"""

from __future__ import annotations

import contextlib
import os

import torch

from cerebtorch.validation import ConfigError

ENV_VAR = "CEREBTORCH_THREADS"
"""environment variable with the thread count (a positive integer, or ``auto``)"""

LEARNERS_PER_THREAD = 16
"""learners per kernel thread. Each kernel runs once per trial over all learners (all swings in
one call), and below a few dozen learners a parallel region's start-up and barrier cost about what
a second thread saves (docs/performance.md, "Threads")"""

MAX_THREADS = 1024
"""largest accepted thread count"""

_kernel_threads: int | None = None   # set by :func:`set_kernel_threads`; None: torch's thread count


def available_cores() -> int:
    """CPU cores this process may run on (its affinity mask, else ``os.cpu_count()``)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def default_threads(n_learners: int, cores: int | None = None) -> int:
    """Kernel threads for ``n_learners`` learners on ``cores`` cores (default: this process's):
    ``clamp(n_learners // LEARNERS_PER_THREAD, 1, cores)``."""
    cores = available_cores() if cores is None else cores
    if not (isinstance(n_learners, int) and n_learners >= 1):
        raise ConfigError(f"n_learners must be an integer >= 1, got {n_learners!r}")
    return max(1, min(cores, n_learners // LEARNERS_PER_THREAD))


def parse_threads(value, name: str = "threads") -> int | None:
    """A thread count from a config value or an environment string: a positive integer up to
    :data:`MAX_THREADS`, or ``0`` / ``auto`` / ``None`` / ``""`` for "choose from the work" (None)."""
    if value is None or (isinstance(value, str) and value.strip().lower() in ("", "auto", "0")):
        return None
    try:
        n = int(value.strip()) if isinstance(value, str) else value
    except ValueError:
        n = None
    if isinstance(n, bool) or not isinstance(n, int) or not 0 <= n <= MAX_THREADS:
        raise ConfigError(f"{name} must be an integer in [0, {MAX_THREADS}] (0: auto) or 'auto', got {value!r}")
    return None if n == 0 else n


def resolve_threads(n_learners: int, requested=None) -> int:
    """The kernel thread count: ``requested`` if set, else :data:`ENV_VAR` if set, else
    :func:`default_threads`."""
    n = parse_threads(requested)
    if n is None:
        n = parse_threads(os.environ.get(ENV_VAR), ENV_VAR)
    return default_threads(n_learners) if n is None else n


def set_kernel_threads(n: int | None) -> None:
    """Threads of the compiled kernels' parallel loops from now on (None: follow torch's count)."""
    global _kernel_threads
    if n is not None and not (isinstance(n, int) and 1 <= n <= MAX_THREADS):
        raise ConfigError(f"kernel threads must be an integer in [1, {MAX_THREADS}], got {n!r}")
    _kernel_threads = n


def kernel_threads() -> int:
    """Threads the compiled kernels may use now: :func:`set_kernel_threads`'s count, else torch's."""
    return torch.get_num_threads() if _kernel_threads is None else _kernel_threads


def apply_threads(n_learners: int, requested=None, device: str | torch.device = "cpu") -> int:
    """Apply the plan of the module docstring for a run of ``n_learners`` learners on ``device``
    and return the kernel thread count: torch on one intra-op thread (CPU runs only) and the
    compiled kernels on :func:`resolve_threads`'s count. Call once at a run's start."""
    n = resolve_threads(n_learners, requested)
    if torch.device(device).type == "cpu":
        torch.set_num_threads(1)
    set_kernel_threads(n)
    return n


@contextlib.contextmanager
def torch_threads(n: int):
    """Run a block on ``n`` torch intra-op threads, then put torch's count back (also on an
    exception). ``torch_threads(1)`` is for work whose bits would depend on the count a user set:
    a matrix product (BLAS splits its sums between threads)."""
    n_torch = torch.get_num_threads()
    if n == n_torch:
        yield
        return
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(n_torch)
