r"""The parallel-fibre trace: spikes low-pass filtered, :math:`y_t = d\,y_{t-1} + (1-d)\,x_t`.

:func:`exponential_filter` is the definition (torch, any device). A swing's spikes can also be
held as per-step index lists (:class:`SpikeEvents`, what the compiled backend keeps of a one-off
swing and what the event-driven PC drive reads); from them the traces at chosen steps
(:func:`traces_from_events`) and their sums over the swing (:func:`trace_sums_from_events`)
follow in closed form per spike. Those, and :func:`exponential_filter_cpu` (the recursion
itself), run in :mod:`cerebtorch.network.kernels.pf_traces`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import torch

from cerebtorch.network.backend import kernel_thread_budget, kernels


class SpikeEvents(NamedTuple):
    """A swing's spikes as per-step lists (CSR): fibre ``index[ptr[t]:ptr[t+1]]`` spiked at step t."""

    ptr: np.ndarray               # (T + 1,) int64
    index: np.ndarray             # (n_spikes,) int64, fibre index within its population


def spike_events(spikes: torch.Tensor) -> SpikeEvents:
    """(T, n) spikes in {0, 1} -> :class:`SpikeEvents` (row-major, so sorted by step)."""
    T = spikes.shape[0]
    nz = torch.nonzero(spikes.detach().cpu() > 0)                                  # (n_spikes, 2)
    counts = torch.bincount(nz[:, 0], minlength=T)
    ptr = torch.zeros(T + 1, dtype=torch.int64)
    ptr[1:] = torch.cumsum(counts, 0)
    return SpikeEvents(ptr.numpy(), nz[:, 1].contiguous().numpy())


def exponential_filter(x: torch.Tensor, tau_s: float, dt_s: float) -> torch.Tensor:
    r"""Causal unit-gain low-pass along dim 1: :math:`y_t = d\,y_{t-1} + (1-d)\,x_t`, (B, T, N).

    Computed as a matrix product with the (T, T) lower-triangular kernel, which is exact to
    rounding and far faster than a Python loop over T.
    """
    T = x.shape[1]
    d = math.exp(-dt_s / tau_s)
    t = torch.arange(T, device=x.device, dtype=x.dtype)
    lag = t[:, None] - t[None, :]                                        # (T, T)
    kernel = torch.where(lag >= 0, (1 - d) * torch.pow(torch.tensor(d, dtype=x.dtype), lag.clamp(min=0)),
                         torch.zeros((), dtype=x.dtype, device=x.device))
    return torch.einsum("ts,bsn->btn", kernel, x)


def _decay(tau_s: float, dt_s: float):
    d = math.exp(-dt_s / tau_s)
    return kernels().runtime.Decay(float(d), float(1.0 - d))


def exponential_filter_cpu(x: torch.Tensor, tau_s: float, dt_s: float) -> torch.Tensor:
    r""":math:`y_t = d\,y_{t-1} + (1-d)\,x_t` along dim 1 of (B, T, N) on the CPU, by the recursion
    itself: O(T N) instead of the (T, T) kernel product's O(T^2 N); float64 state, so it is at
    least as close to the exact filter as :func:`exponential_filter`."""
    x = x.detach().contiguous()
    y = torch.empty_like(x)
    with kernel_thread_budget():
        kernels().pf_traces.exponential_filter(x.numpy(), y.numpy(), _decay(tau_s, dt_s))
    return y


def trace_sums_from_events(events: list, n: int, weights: torch.Tensor, tau_s: float, dt_s: float,
                           dtype: torch.dtype = torch.float64) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    r"""Sums of the traces of S swings' spikes, from their spike lists alone (no (T, n) pass):
    ``(dt sum_t y_t (S, n), dt y^T w (S, n, K), sum_n y_t (S, T))``, summed and scaled in float64
    and then stored in ``dtype`` (rounded to nearest, as ``.to(dtype)`` rounds), for ``events`` S
    :class:`SpikeEvents` of ``n`` fibres and ``weights`` (S, T, K).

    A spike at step s adds :math:`(1-d) d^{t-s}` to its fibre's trace at every :math:`t \ge s`
    (:func:`exponential_filter`, spikes in {0, 1}), so over the swing it adds
    :math:`1 - d^{T-s}` to the total and :math:`(1-d) \sum_{t \ge s} d^{t-s} w_t` to the weighted
    sum (an anti-causal filter of ``w``, once per swing); the total trace per step is the same
    recursion on the spike counts. O(spikes K + T K) instead of O(T n K), and in exact
    arithmetic what the sums of the traces give (float64, so to ~1e-15 of them). The swings run
    in parallel on the kernel threads, each in its own scratch: the same bits on any count.
    """
    k = kernels().pf_traces
    S, T, K = weights.shape
    ptr = np.empty((S, T + 1), dtype=np.int64)
    offset = 0
    for q, ev in enumerate(events):
        ptr[q] = ev.ptr + offset
        offset += int(ev.ptr[-1])
    index = np.concatenate([ev.index for ev in events]) if S else np.empty(0, np.int64)
    out = k.TraceSums(torch.empty(S, n, dtype=dtype), torch.empty(S, n, K, dtype=dtype), torch.empty(S, T, dtype=dtype))
    with kernel_thread_budget():
        k.trace_sums(ptr, index, weights.detach().to(torch.float64).contiguous().numpy(), _decay(tau_s, dt_s), dt_s,
                     k.TraceSums(*(x.numpy() for x in out)))
    return tuple(out)


def traces_from_events(events: SpikeEvents, n: int, tau_s: float, dt_s: float, dtype: torch.dtype,
                       rows: torch.Tensor | None = None, fibres: torch.Tensor | None = None) -> torch.Tensor:
    r"""A swing's PF traces rebuilt from its spike lists at steps ``rows`` (L,) (default: every
    step) for fibres ``fibres`` (F,) (default: all n): (L, F) in ``dtype``.

    Each value is :math:`\sum_{s \le t} (1-d) d^{t-s}` over the fibre's spikes, summed in float64
    in time order and then cast: the trace filter of :func:`exponential_filter` in closed form
    (its recursion gives the same number to float64 rounding). A row costs the spikes before it,
    not a pass over all n fibres per step, so a few rows (a release window) are cheap; asking for
    the fibres that spiked only (as the LTP does) gives ``traces_from_events(...)[:, fibres]`` bit
    for bit without writing the silent ones.
    """
    T = events.ptr.shape[0] - 1
    steps = np.arange(T, dtype=np.int64) if rows is None else rows.detach().cpu().to(torch.int64).numpy()
    chosen = np.arange(n, dtype=np.int64) if fibres is None else fibres.detach().cpu().to(torch.int64).numpy()
    out = torch.empty(steps.shape[0], chosen.shape[0], dtype=dtype)
    kernels().pf_traces.traces_at(events.ptr, events.index, steps, chosen, n, _decay(tau_s, dt_s), out.numpy())
    return out
