r"""The parallel-fibre trace: spikes low-pass filtered, :math:`y_t = d\,y_{t-1} + (1-d)\,x_t`.

Two implementations side by side: :func:`exponential_filter` (torch, any device, the
reference) and its compiled CPU twin :func:`exponential_filter_cpu` (the recursion itself). For
a swing known only by its spike lists (a one-off swing on the compiled backend), the traces at
chosen steps (:func:`traces_from_events`) and their sums over the swing
(:func:`trace_sums_from_events`) in closed form per spike.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import torch

from cerebtorch.network.compiled import compile_kernel, pick_kernel, kernel_thread_budget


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


def _filter_kernel_py(x, y, decay, one_minus_decay):
    B, T, N = x.shape
    for b in numba.prange(B):
        acc = np.zeros(N)                          # float64 state, cast on store
        for t in range(T):
            for n in range(N):
                acc[n] = decay * acc[n] + one_minus_decay * x[b, t, n]
                y[b, t, n] = acc[n]


_filter_kernel = compile_kernel(_filter_kernel_py)


def exponential_filter_cpu(x: torch.Tensor, tau_s: float, dt_s: float) -> torch.Tensor:
    r""":math:`y_t = d\,y_{t-1} + (1-d)\,x_t` along dim 1 of (B, T, N), by the recursion itself:
    O(T N) instead of the (T, T) kernel product's O(T^2 N); float64 state, so it is at least as
    close to the exact filter as :func:`exponential_filter`."""
    d = math.exp(-dt_s / tau_s)
    x = x.detach().contiguous()
    y = torch.empty_like(x)
    with kernel_thread_budget():
        pick_kernel(_filter_kernel, x.shape[0])(x.numpy(), y.numpy(), float(d), float(1.0 - d))
    return y


def _event_sums_kernel_py(ptr, index, weights, decay, scale_total, scale_weighted, total, weighted, per_step):
    S, T, K = weights.shape
    n = total.shape[1]
    tail = np.empty(T)
    remaining = 1.0                         # d^(T - s), from s = T down
    for s in range(T - 1, -1, -1):
        remaining *= decay
        tail[s] = 1.0 - remaining           # sum_{t >= s} (1 - d) d^(t - s)
    for q in numba.prange(S):
        w = weights[q]
        later = np.zeros((T + 1, K))        # later[s] = sum_{t >= s} d^(t - s) weights[t]
        for s in range(T - 1, -1, -1):
            for k in range(K):
                later[s, k] = w[s, k] + decay * later[s + 1, k]
        acc = np.zeros(n)                   # this swing's sums in float64, scaled and cast at the end
        acc_w = np.zeros((n, K))
        level = 0.0
        for s in range(T):
            for p in range(ptr[q, s], ptr[q, s + 1]):
                f = index[p]
                acc[f] += tail[s]
                for k in range(K):
                    acc_w[f, k] += later[s, k]
            level = decay * level + (1.0 - decay) * (ptr[q, s + 1] - ptr[q, s])
            per_step[q, s] = level
        for f in range(n):                  # stored in the outputs' dtype, rounded to nearest as torch's .to()
            total[q, f] = acc[f] * scale_total
            for k in range(K):
                weighted[q, f, k] = acc_w[f, k] * scale_weighted


_event_sums_kernel = compile_kernel(_event_sums_kernel_py)


def trace_sums_from_events(events: list, n: int, weights: torch.Tensor, tau_s: float, dt_s: float,
                           dtype: torch.dtype = torch.float64) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    r"""Sums of the traces of S swings' spikes, from their spike lists alone (no (T, n) pass):
    ``(dt sum_t y_t (S, n), dt y^T w (S, n, K), sum_n y_t (S, T))``, summed and scaled in float64
    and then stored in ``dtype`` (rounded to nearest, as ``.to(dtype)`` rounds), for ``events`` S
    :class:`~cerebtorch.network.events.SpikeEvents` of ``n`` fibres and ``weights`` (S, T, K).

    A spike at step s adds :math:`(1-d) d^{t-s}` to its fibre's trace at every :math:`t \ge s`
    (:func:`exponential_filter`, spikes in {0, 1}), so over the swing it adds
    :math:`1 - d^{T-s}` to the total and :math:`(1-d) \sum_{t \ge s} d^{t-s} w_t` to the weighted
    sum (an anti-causal filter of ``w``, once per swing); the total trace per step is the same
    recursion on the spike counts. O(spikes K + T K) instead of O(T n K), and in exact
    arithmetic what the sums of the traces give (float64, so to ~1e-15 of them). The swings run
    in parallel on the kernel threads, each in its own scratch: the same bits on any count.
    """
    d = math.exp(-dt_s / tau_s)
    S, T, K = weights.shape
    ptr = np.empty((S, T + 1), dtype=np.int64)
    offset = 0
    for q, ev in enumerate(events):
        ptr[q] = ev.ptr + offset
        offset += int(ev.ptr[-1])
    index = np.concatenate([ev.index for ev in events]) if S else np.empty(0, np.int64)
    total, weighted = torch.empty(S, n, dtype=dtype), torch.empty(S, n, K, dtype=dtype)
    per_step = torch.empty(S, T, dtype=dtype)
    with kernel_thread_budget():
        pick_kernel(_event_sums_kernel, S)(ptr, index, weights.detach().to(torch.float64).contiguous().numpy(),
                                           float(d), float(dt_s), float(dt_s * (1.0 - d)), total.numpy(),
                                           weighted.numpy(), per_step.numpy())
    return total, weighted, per_step


def _traces_at_kernel_py(ptr, index, rows, fibres, n_fibres, decay, one_minus_decay, out):
    T = ptr.shape[0] - 1
    weight = np.empty(T)                    # (1 - d) d^k, k steps after a spike
    w = one_minus_decay
    for k in range(T):
        weight[k] = w
        w *= decay
    acc = np.zeros(n_fibres)
    for r in range(rows.shape[0]):
        t = rows[r]
        acc[:] = 0.0
        for s in range(t + 1):              # every spike up to t, in time order
            w = weight[t - s]
            for p in range(ptr[s], ptr[s + 1]):
                acc[index[p]] += w
        for f in range(fibres.shape[0]):    # cast to out's dtype as torch's .to() rounds: to nearest
            out[r, f] = acc[fibres[f]]


_traces_at_kernel = numba.njit(cache=True)(_traces_at_kernel_py)


def traces_from_events(events, n: int, tau_s: float, dt_s: float, dtype: torch.dtype,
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
    d = math.exp(-dt_s / tau_s)
    out = torch.empty(steps.shape[0], chosen.shape[0], dtype=dtype)
    _traces_at_kernel(events.ptr, events.index, steps, chosen, n, float(d), float(1.0 - d), out.numpy())
    return out
