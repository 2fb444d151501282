"""A swing's spikes as per-step index lists (CSR), for the event-driven Purkinje drive."""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np
import torch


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


@numba.njit(inline="always", cache=True)
def list_fired(fired, fired_words, out, p):
    """Inside a compiled kernel: append the indices of the cells flagged in ``fired`` (uint8, a
    multiple of 8 long, the flags past the cells 0; ``fired_words`` its uint64 view) to ``out``
    from position ``p``, in ascending order; returns the new end. Spikes are ~0.2 % of cells, so
    a word of 8 silent cells is skipped with one compare."""
    for w in range(fired_words.shape[0]):
        if fired_words[w] != 0:
            for n in range(8 * w, 8 * w + 8):
                if fired[n]:
                    out[p] = n
                    p += 1
    return p
