"""Where the reference network's fast path spends its time, pass by pass.

``python -m cerebtorch.bench.profile_reference [B] [repeats]`` runs the fast kernel's passes
(:mod:`cerebtorch.bench.reference`) serially on B learners, stopping after each pass in turn,
and prints the thread CPU time each pass adds per learner-trial (the minimum over ``repeats``
runs: CPU time, so a busy shared host's descheduling is left out, and the minimum, so the least
disturbed run counts). A measurement script, not a test.
"""

from __future__ import annotations

import sys
import time

import numba
import numpy as np
import torch

from cerebtorch.bench import reference as ref

PASSES = ("draw the input spikes (gap table, splitmix64)", "drive: one weight row per spike, as drawn",
          "cells (adaptive threshold, T steps)", "post-spike filter Q", "Hebbian sums + weight update")


@numba.njit(cache=True)
def _staged_kernel(draw, trial, c, w, spikes, cell_lanes, stop_after):
    """The fast kernel (serial), stopping after pass ``stop_after`` (0 .. 4) for every learner."""
    seeds, cells, cum, capacity = draw
    T, gain, d_x, eta = trial
    B, n_in, _ = w.shape
    n_cells = len(cell_lanes)
    for b in range(B):
        times = np.empty(capacity, np.int32)
        starts = np.empty(n_in + 1, np.int64)
        y = np.zeros((T, n_cells))
        if stop_after == 0:                                  # the walk alone
            ref.draw_input_spikes(seeds[b], cells, cum, n_in, T, times[:0], times, starts, w[b, :, :0], y[:, :0],
                                  ())
            continue
        ref.draw_input_spikes(seeds[b], cells, cum, n_in, T, times[:0], times, starts, w[b], y, cell_lanes)
        if stop_after == 1:
            continue
        ref.cells_pass(y, gain, c, spikes[b], cell_lanes)
        if stop_after == 2:
            continue
        q = np.empty((T + 1, n_cells))
        post = np.empty(n_cells)
        ref.post_filter(spikes[b], d_x, q, post, cell_lanes)
        if stop_after == 3:
            continue
        ref.hebbian_pass(w[b], times, starts, q, post, eta, d_x, cell_lanes)


def profile(n_learners: int = 16, repeats: int = 10, params: ref.ReferenceParams = ref.ReferenceParams()) -> dict:
    """{pass name: ms of thread CPU time per learner-trial} and the total, for the fast kernel."""
    w = ref.initial_weights(params, n_learners)
    spikes = torch.empty(n_learners, params.n_steps, params.n_cells, dtype=w.dtype)
    seeds = ref.trial_seeds(n_learners, torch.Generator().manual_seed(0))
    args = ref.kernel_args(params, w, seeds, spikes)
    cumulative = []
    for stop in range(len(PASSES)):
        _staged_kernel(*args, stop)                              # compile / load, and warm the caches
        best = np.inf
        for _ in range(repeats):
            t0 = time.thread_time()
            _staged_kernel(*args, stop)
            best = min(best, time.thread_time() - t0)
        cumulative.append(1000.0 * best / n_learners)
    out = {name: cumulative[i] - (cumulative[i - 1] if i else 0.0) for i, name in enumerate(PASSES)}
    out["total"] = cumulative[-1]
    return out


def main(argv: list[str]) -> int:
    n = int(argv[0]) if argv else 16
    repeats = int(argv[1]) if len(argv) > 1 else 10
    torch.set_num_threads(1)
    result = profile(n, repeats)
    print(f"reference network fast path, {n} learners, thread CPU time per learner-trial (min of {repeats}):")
    for name, ms in result.items():
        print(f"  {name:48s} {1000.0 * ms:8.1f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
