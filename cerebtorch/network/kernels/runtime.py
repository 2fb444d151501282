"""What every kernel of :mod:`cerebtorch.network.kernels` shares: a parallel and a serial version
of each, the choice between them, and the thread count of numba's pool.

Kernels run the reference arithmetic in the arrays' own dtype (float32 stays float32, no fused
multiply-add, no fast-math reassociation) on NumPy views of the tensors' memory, so that their
results agree exactly with the torch code they stand in for. This module imports numpy and numba
only; the torch side (which tensors, which thread count) is :mod:`cerebtorch.network.backend`.
"""

from __future__ import annotations

import threading
import types
from typing import NamedTuple

import numba
import numpy as np

PARALLEL_MIN_ITEMS = 4
"""outer-loop length (learners) from which the parallel version is used"""

_applied = threading.local()   # the count this thread last gave numba (set_num_threads is per thread)


class Decay(NamedTuple):
    """A first-order filter's per-step factors, ``y <- decay y + one_minus_decay x`` (float64)."""

    decay: float
    one_minus_decay: float


class SpikeLists(NamedTuple):
    """Spikes of B swings as per-step index lists (CSR): swing b's cells
    ``index[b, ptr[b, t]:ptr[b, t + 1]]`` spiked at step t."""

    ptr: np.ndarray               # (B, T + 1) int64
    index: np.ndarray             # (B, T N) int64, only the first ptr[b, -1] of each row written


def compile_kernel(kernel, divides: bool = False):
    """(parallel, serial) compiled versions of a kernel whose outer loop is ``numba.prange``.

    The serial one is for small batches: waking numba's thread pool costs more than a one-learner
    loop, and on a shared host far more (a descheduled worker stalls the whole call).
    ``divides``: the kernel divides in its inner loop and a zero divisor is to give IEEE inf/NaN, as
    in torch, rather than raise (numba's default checks every division, which keeps the loop from
    vectorising).
    """
    options = dict(cache=True, fastmath=False, error_model="numpy" if divides else "python")
    return (numba.njit(parallel=True, **options)(_named(kernel, "_parallel")),
            numba.njit(**options)(_named(kernel, "_serial")))


def _named(kernel, suffix: str):
    """``kernel`` as a function of its own name (``kernel`` + ``suffix``), so that the two compiled
    versions get separate entries in numba's on-disk cache: numba names a cache entry after the
    function and its line, not after ``parallel=``, and with one function behind both, whichever
    version compiled first would be loaded for the other."""
    named = types.FunctionType(kernel.__code__, kernel.__globals__, kernel.__name__ + suffix,
                               kernel.__defaults__, kernel.__closure__)
    named.__qualname__ = kernel.__qualname__ + suffix
    named.__module__ = kernel.__module__
    named.__doc__ = kernel.__doc__
    return named


def budget(requested: int) -> int:
    """Threads the parallel loops can have for ``requested``: at least 1, at most numba's pool."""
    return max(1, min(requested, numba.config.NUMBA_NUM_THREADS))


def use_threads(n: int) -> None:
    """Run this thread's parallel kernels on ``n`` threads (:func:`budget`'s count). numba is told
    only when the count changes: ``numba.set_num_threads`` costs a few microseconds, and a
    one-learner trial calls kernels several times."""
    if getattr(_applied, "n", None) != n:
        numba.set_num_threads(n)
        _applied.n = n


def pick(kernels, n_items: int):
    """The parallel version of :func:`compile_kernel`'s pair for ``n_items`` outer iterations when
    that many are worth the thread pool and this thread's kernels have more than one thread
    (:func:`use_threads`), else the serial one."""
    parallel, serial = kernels
    return parallel if n_items >= PARALLEL_MIN_ITEMS and getattr(_applied, "n", 1) > 1 else serial


def spike_lists(B: int, T: int, N: int) -> SpikeLists:
    """Empty :class:`SpikeLists` for B swings of T steps and N cells (the index pages are touched
    only as spikes are written)."""
    return SpikeLists(np.empty((B, T + 1), dtype=np.int64), np.empty((B, T * N), dtype=np.int64))


def split_lists(lists: SpikeLists) -> list[tuple[np.ndarray, np.ndarray]]:
    """Each swing's ``(ptr (T + 1,), index (n_spikes,))``, copied out of ``lists``."""
    return [(lists.ptr[b].copy(), lists.index[b, : lists.ptr[b, -1]].copy()) for b in range(lists.ptr.shape[0])]


@numba.njit(inline="always", cache=True)
def list_fired(fired, fired_words, out, p):
    """Inside a kernel: append the indices of the cells flagged in ``fired`` (uint8, a multiple of
    8 long, the flags past the cells 0; ``fired_words`` its uint64 view) to ``out`` from position
    ``p``, in ascending order; returns the new end. Spikes are rare among cell-steps, so a word of
    8 silent cells is skipped with one compare."""
    for w in range(fired_words.shape[0]):
        if fired_words[w] != 0:
            for n in range(8 * w, 8 * w + 8):
                if fired[n]:
                    out[p] = n
                    p += 1
    return p
