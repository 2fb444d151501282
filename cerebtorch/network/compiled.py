"""What every numba kernel of the network shares: compiling a parallel and a serial version,
picking one for the batch size, and running on the kernel thread budget
(:mod:`cerebtorch.network.threads`).

Kernels run the reference arithmetic in the tensor's own dtype (float32 stays float32, no fused
multiply-add) on zero-copy NumPy views of the tensors' memory, so that their results agree
exactly with the torch code they accelerate.
"""

from __future__ import annotations

import contextlib
import threading
import types

import numba
import numpy as np
import torch

from cerebtorch.network.threads import kernel_threads

PARALLEL_MIN_ITEMS = 4
"""outer-loop length (learners) from which the parallel version is used"""


def compile_kernel(kernel, divides: bool = False):
    """(parallel, serial) compiled versions of a kernel whose outer loop is ``numba.prange``.

    The serial one is for small batches: waking numba's thread pool costs more than a one-learner
    loop, and on a shared 2-core host far more (a descheduled worker stalls the whole call).
    ``divides``: the kernel divides in its inner loop and a zero divisor is to give IEEE inf/NaN, as
    in torch, rather than raise (numba's default checks every division, which keeps the loop from
    vectorising: ~10x slower).
    """
    options = dict(cache=True, fastmath=False, error_model="numpy" if divides else "python")
    return (numba.njit(parallel=True, **options)(_named(kernel, "_parallel")),
            numba.njit(**options)(_named(kernel, "_serial")))


def _named(kernel, suffix: str):
    """``kernel`` as a function of its own name (``kernel`` + ``suffix``), so that the two compiled
    versions get separate entries in numba's on-disk cache. numba names a cache entry after the
    function and its line, not after ``parallel=``: with one function behind both, whichever
    version compiled first was loaded for the other, and the parallel kernels ran the serial code
    (a second thread bought nothing, 1.0x, until this)."""
    named = types.FunctionType(kernel.__code__, kernel.__globals__, kernel.__name__ + suffix,
                               kernel.__defaults__, kernel.__closure__)
    named.__qualname__ = kernel.__qualname__ + suffix
    named.__module__ = kernel.__module__
    named.__doc__ = kernel.__doc__
    return named


def pick_kernel(kernels, n_items: int):
    """The parallel version of :func:`compile_kernel`'s pair for ``n_items`` outer iterations
    when that many are worth the thread pool and the kernels have more than one thread
    (:func:`kernel_thread_budget`'s count), else the serial."""
    parallel, serial = kernels
    return parallel if n_items >= PARALLEL_MIN_ITEMS and _budget() > 1 else serial


def _budget() -> int:
    """Threads the kernels' parallel loops get: :func:`kernel_threads`, at most numba's pool."""
    return max(1, min(kernel_threads(), numba.config.NUMBA_NUM_THREADS))


def numpy_dtype(dtype: torch.dtype):
    """The NumPy scalar type of a float32 / float64 torch dtype (the kernels' arguments are cast to it)."""
    try:
        return {torch.float32: np.float32, torch.float64: np.float64}[dtype]
    except KeyError:
        raise TypeError(f"compiled kernels take float32 or float64 tensors, got {dtype}") from None


_applied = threading.local()   # the count this thread last gave numba (set_num_threads is per thread)


@contextlib.contextmanager
def kernel_thread_budget():
    """Run numba's parallel loop on :func:`cerebtorch.network.threads.kernel_threads` threads
    (torch's count unless a run set its own) and leave torch's setting as it was.

    numba's OpenMP layer shares libgomp with torch and, when it launches, sets the OpenMP thread
    count to its own (all cores). That silently overrode ``torch.set_num_threads`` /
    ``OMP_NUM_THREADS`` for every later torch op, and on a busy machine the extra spinning
    threads made small torch ops (a 0.1 ms ``bmm``) take ~8 ms.

    numba is told the count only when it changes: ``numba.set_num_threads`` costs a few
    microseconds, and a one-learner trial enters this block five times.
    """
    n_torch = torch.get_num_threads()
    n = _budget()
    if getattr(_applied, "n", None) != n:
        numba.set_num_threads(n)
        _applied.n = n
    try:
        yield
    finally:
        if torch.get_num_threads() != n_torch:
            torch.set_num_threads(n_torch)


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


def row_threads(n_rows: int):
    """Run a block of torch ops over ``n_rows`` independent rows on the kernels' thread budget
    (:func:`kernel_thread_budget`'s count), then put torch's count back (also on an exception).

    Only for ops whose every output element comes out the same whichever thread computes it, and
    wherever a thread's chunk starts. Checked for (tests/network/test_threads.py, and by hand from
    2 x 100,003 to 256 x 501 elements on 1-16 threads):

    - exact IEEE arithmetic, comparisons, ``abs``, ``clamp``, ``where``, dtype casts;
    - ``exp``: torch's CPU kernel gives each element the same bits at any offset (it does not
      agree with libm's ``exp``, nor need it);
    - reductions (``sum``, ``amax``) and scans (``cumsum``) along the last dimension of two or more
      rows, which torch splits over the rows and never within one; ``searchsorted`` (per query).

    Not for matrix products (BLAS splits the sums between threads), a reduction of one row (torch
    sums its halves on two threads), nor other transcendental ops without a test of their own:
    ``sigmoid``, ``softplus``, ``exp2`` and ``pow`` do change bits with the thread count, from
    their vectorised main loop against the scalar tail at each chunk's end. torch's own grain
    sizes decide whether an op is split at all (32,768 elements for most, fewer for some).
    """
    return torch_threads(_budget() if n_rows >= 2 else 1)
