"""One step of a row of adaptive-threshold cells, and of their spike traces, for the swing kernels
(:mod:`cerebtorch.network.neurons`, :mod:`cerebtorch.network.field_swings`), which call them once
per learner and step."""

from __future__ import annotations

import numba


@numba.njit(fastmath=False, cache=True)
def cells_step(x, v, thr, fired, d_m, one_minus_d_m, d_th, rest, jump, reset, v_reset, zero, one):
    """One step of a row of cells under drive ``x`` (N,), in place on their ``v`` and ``thr``:
    :func:`cerebtorch.network.neurons.neuron_step`'s arithmetic, branch-free (the jump is added
    as ``th + J * spike``; adding J * 0 leaves th as it is, bit for bit), and ``fired[n]`` = 1
    where cell n fired, else 0 (``fired`` may be longer than the row).

    A function of its own, called once per step by the swing kernels: compiled alone, its loop
    vectorises; written inside a kernel's loops over learners and steps, LLVM left the same loop
    scalar, ~5x slower per cell-step (docs/performance.md)."""
    for n in range(x.shape[0]):
        vb = v[n] * d_m + x[n] * one_minus_d_m
        th = rest + (thr[n] - rest) * d_th
        spiked = vb >= th
        thr[n] = th + jump * (one if spiked else zero)
        v[n] = v_reset if (reset and spiked) else vb
        fired[n] = 1 if spiked else 0


@numba.njit(fastmath=False, cache=True)
def trace_step(fired, acc, out, decay, one_minus_decay):
    """The cells' spike traces one step on, ``acc <- decay acc + (1 - decay) spike`` in float64
    (``acc``), stored into ``out`` in its dtype; ``fired`` as :func:`cells_step` leaves it. A
    function of its own for the same reason."""
    for n in range(acc.shape[0]):
        a = decay * acc[n] + one_minus_decay * (1.0 if fired[n] else 0.0)
        acc[n] = a
        out[n] = a
