"""A swing's spikes as per-step index lists (CSR), for the event-driven Purkinje drive."""

from __future__ import annotations

from typing import NamedTuple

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
