r"""The parallel-fibre trace: spikes low-pass filtered, :math:`y_t = d\,y_{t-1} + (1-d)\,x_t`.

Two implementations side by side: :func:`exponential_filter` (torch, any device, the
reference) and its compiled CPU twin :func:`exponential_filter_cpu` (the recursion itself).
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
