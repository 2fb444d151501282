"""Whether a learner's weights are all finite, without scanning them every trial.

A full scan of the weights reads every weight each trial, memory-bound work that a second thread
barely shortens (docs/performance.md). On the compiled backend the cerebellar learner scans only
when its last verdict may no longer hold: some write to the weights was not checked. Every torch
in-place op advances a tensor's version counter; the compiled LTP kernel checks the values it
writes and hands its verdict on. Code that writes the weights through a NumPy view must advance
the counters too (``torch.autograd.graph.increment_version``), as
:func:`cerebtorch.network.plasticity.ltp_commit` does.
"""

from __future__ import annotations

import torch


class FiniteMemo:
    """The last (B,) finiteness verdict on some weight tensors, valid while they are the same
    tensors at the same versions."""

    def __init__(self):
        self._memo: tuple | None = None

    def known(self, weights: tuple[torch.Tensor, ...]) -> torch.Tensor | None:
        """The verdict last given to :meth:`remember` for ``weights``, if nothing has written
        them since; else None (a scan is needed)."""
        if self._memo is None or self._memo[0] != _key(weights):
            return None
        return self._memo[1]

    def remember(self, weights: tuple[torch.Tensor, ...], verdict: torch.Tensor) -> None:
        """Record ``verdict`` (B,) as the finiteness of ``weights`` as they are now."""
        key = _key(weights)
        self._memo = None if key is None else (key, verdict)


def _key(weights) -> tuple | None:
    """Which tensors these are and at which versions (no reference held, so a learner still
    pickles); None for inference-mode tensors, which keep no version counter."""
    if any(w.is_inference() for w in weights):
        return None
    return tuple((id(w), w.data_ptr(), w._version) for w in weights)
