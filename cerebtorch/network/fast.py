"""Compiled CPU kernels for the time loops (numba), giving the same spikes as the torch loop.

A Python loop over 500 time steps costs several microseconds per torch op, which dominates a
trial for small batches. These kernels run the identical per-step arithmetic of
:func:`cerebtorch.network.neurons.adaptive_threshold_step` in the tensor's own dtype (float32
stays float32, no fused multiply-add), so spikes agree exactly with the reference path; the tests
hold them to that. They operate on the tensors' memory through zero-copy NumPy views.
"""

from __future__ import annotations

import contextlib

import numba
import numpy as np
import torch

from cerebtorch.network.neurons import AdaptiveThresholdParams, AdaptiveThresholdState


@numba.njit(cache=True, parallel=True, fastmath=False)
def _run_kernel(drive, v, thr, spikes, margin, record, d_m, one_minus_d_m, d_th, rest, jump, reset,
                v_reset):
    B, T, N = drive.shape
    for b in numba.prange(B):
        for t in range(T):
            for n in range(N):
                vb = v[b, n] * d_m + drive[b, t, n] * one_minus_d_m
                th = rest + (thr[b, n] - rest) * d_th
                if record:
                    margin[b, t, n] = vb - th
                if vb >= th:
                    spikes[b, t, n] = 1.0
                    th = th + jump
                    if reset:
                        vb = v_reset
                else:
                    spikes[b, t, n] = 0.0
                v[b, n] = vb
                thr[b, n] = th


def adaptive_threshold_run_cpu(drive: torch.Tensor, params: AdaptiveThresholdParams, dt_s: float,
                               state: AdaptiveThresholdState, record_margin: bool = False):
    """``drive`` (B, T, N) on the CPU -> spikes (B, T, N), final state (, margin); as the torch loop."""
    np_dtype = {torch.float32: np.float32, torch.float64: np.float64}[drive.dtype]
    cast = np_dtype
    d_m, d_th = params.decays(dt_s)
    drive_np = drive.detach().contiguous().numpy()
    v = state.v.detach().clone().contiguous()
    thr = state.threshold.detach().clone().contiguous()
    spikes = torch.empty_like(drive)
    margin = torch.empty_like(drive) if record_margin else torch.empty((1, 1, 1), dtype=drive.dtype)
    with _torch_thread_budget():
        _run_kernel(drive_np, v.numpy(), thr.numpy(), spikes.numpy(), margin.numpy(), bool(record_margin),
                    cast(d_m), cast(1.0 - d_m),
                    cast(d_th), cast(params.threshold_rest), cast(params.threshold_jump),
                    bool(params.reset), cast(params.v_reset))
    state = AdaptiveThresholdState(v, thr)
    return (spikes, state, margin) if record_margin else (spikes, state)


@contextlib.contextmanager
def _torch_thread_budget():
    """Run numba's parallel loop on torch's thread budget and leave torch's setting as it was.

    numba's OpenMP layer shares libgomp with torch and, when it launches, sets the OpenMP thread
    count to its own (all cores). That silently overrode ``torch.set_num_threads`` /
    ``OMP_NUM_THREADS`` for every later torch op, and on a busy machine the extra spinning
    threads made small torch ops (a 0.1 ms ``bmm``) take ~8 ms.
    """
    n_torch = torch.get_num_threads()
    numba.set_num_threads(max(1, min(n_torch, numba.config.NUMBA_NUM_THREADS)))
    try:
        yield
    finally:
        if torch.get_num_threads() != n_torch:
            torch.set_num_threads(n_torch)
