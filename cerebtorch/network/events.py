"""A swing's spikes as per-step index lists (CSR), for the event-driven Purkinje drive."""

from __future__ import annotations

import numba
import numpy as np
import torch


class SpikeEvents:
    """A swing's spikes as per-step lists (CSR): fibre ``index[ptr[t]:ptr[t+1]]`` spiked at step t."""

    __slots__ = ("ptr", "index", "_active")

    def __init__(self, ptr: np.ndarray, index: np.ndarray):
        self.ptr = ptr                # (T + 1,) int64
        self.index = index            # (n_spikes,) int64, fibre index within its population
        self._active = None

    @property
    def active(self) -> np.ndarray:
        """The fibres that spike at least once, ascending (int64; computed once)."""
        if self._active is None:
            self._active = _distinct(self.index)
        return self._active


@numba.njit(cache=True)
def _distinct(index):
    """The distinct values of a non-negative int64 array, ascending: O(n + max), no sort."""
    n = 0
    for i in index:
        n = max(n, i + 1)
    seen = np.zeros(n, np.bool_)
    for i in index:
        seen[i] = True
    return np.flatnonzero(seen).astype(np.int64)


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
