r"""The reference network's input spikes: Poisson inputs drawn fibre by fibre from an exact
inverse-CDF table of the silent gap before the next spike, from a splitmix64 stream per learner
and trial (so the compiled kernel and the eager path see the same spikes), and their dense and
CSR forms for the eager path and the peers.
"""

from __future__ import annotations

import functools
import math

import numba
import numpy as np
import torch

from cerebtorch.bench.lanes import add_row


def trial_seeds(n_learners: int, generator: torch.Generator) -> np.ndarray:
    """One seed per learner for this trial's inputs, drawn from ``generator``."""
    return torch.randint(0, 2**62, (n_learners,), generator=generator).numpy()


_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
GAP_OUTCOMES = 256
"""outcomes of one gap draw: 0..254 silent input-steps then a spike, or 255: 255 silent input-steps
and draw again"""
GAP_CELLS_LOG2 = 14
"""the inverse-CDF lookup table has 2**14 cells (16 kB of uint8)"""
_CELL_SHIFT = np.uint64(64 - GAP_CELLS_LOG2)


@functools.lru_cache(maxsize=16)
def gap_table(p_spike: float) -> tuple[np.ndarray, np.ndarray]:
    r"""Inverse-CDF table of the silent run before the next input spike, ``(cells, cum)``.

    Input-steps spike i.i.d. with probability :math:`p`, so the number of silent input-steps
    before the next spike is geometric, :math:`P(r) = p q^r`, :math:`q = 1 - p`. The table holds
    outcomes :math:`r = 0 \ldots K-1` (:math:`K = 255`) with those probabilities and an overflow
    outcome :math:`K` (probability :math:`q^K`) meaning "K silent steps, then draw again": by
    memorylessness that is exactly the geometric law, with a bounded table.

    ``cum`` (K + 2,) uint64 holds the cumulative masses in units of :math:`2^{-64}`:
    outcome r takes the uniform 64-bit integers :math:`u` with ``cum[r] <= u < cum[r + 1]``
    (a bound of :math:`2^{64}` is stored as :math:`2^{64} - 1`; the last is never compared). The masses
    are the exact probabilities of the float ``p_spike`` (rational arithmetic) rounded to
    multiples of :math:`2^{-64}`, so each outcome is within :math:`2^{-56}` of the closed form.
    ``cells`` (2**14,) uint8 gives the outcome of the lowest ``u`` of each cell of the top 14
    bits, so a draw is one table read and (for the ~1 % of cells a boundary crosses) a step or
    two along ``cum``: no logarithm, and no unpredictable branch.
    """
    from fractions import Fraction

    if not 0.0 < p_spike < 1.0:
        raise ValueError(f"gap_table: p_spike must be in (0, 1), got {p_spike!r}")
    K = GAP_OUTCOMES - 1
    p = Fraction(p_spike)
    q = 1 - p
    exact = [p * q**r for r in range(K)] + [q**K]
    total = 1 << 64
    mass = [int(round(x * total)) for x in exact]
    mass[0] += total - sum(mass)                      # rounding residue (< 2^-56) to the likeliest
    cum = [0]
    for m in mass:
        cum.append(cum[-1] + m)
    shift = 64 - GAP_CELLS_LOG2
    cells, r = [], 0
    for c in range(1 << GAP_CELLS_LOG2):
        while cum[r + 1] <= c << shift:
            r += 1
        cells.append(r)
    # bounds of 2^64 (the last, and outcomes that round to zero mass) stored as 2^64 - 1: at most
    # 2^-64 moves to such an outcome, within the 2^-56 above
    cum = [min(c, total - 1) for c in cum]
    return np.array(cells, np.uint8), np.array(cum, np.uint64)


_DRAW_BLOCK = 256
"""uniforms hashed per block: splitmix64 is a hashed counter, so a block is one vectorised loop"""


@numba.njit(cache=True)
def draw_input_spikes(seed, cells, cum, n_in, T, fibres, times, starts, w, y, cell_lanes):
    """One learner's input spikes, fibre-major: spike ``m`` is fibre ``fibres[m]`` at step
    ``times[m]``, sorted by fibre, then step; fibre i's spikes are ``starts[i]:starts[i + 1]``
    (starts (n_in + 1,)). Walks the flattened (n_in, T) grid by silent runs drawn from
    :func:`gap_table`, so each input-step spikes i.i.d. with probability p.
    Returns the spike count (-1: the buffers are too small).

    Each spike also adds its fibre's row of ``w`` (n_in, n_cells) into ``y[step]`` (T, n_cells) as
    it is drawn: the reference network's drive, in fibre order, while the fibre's row is at hand.
    ``cell_lanes`` is a tuple of n_cells zeros (the loop over cells unrolls); with ``()`` (and
    ``w`` (n_in, 0), ``y`` (T, 0)) nothing is added. An empty ``fibres`` is not written.

    Uniform n (n = 1, 2, ...) is splitmix64's output for ``seed + n * golden`` (a counter hashed;
    passes BigCrush): one per spike and one per 255 silent input-steps.
    """
    K = cum.shape[0] - 2
    base = np.uint64(seed)
    uniforms = np.empty(_DRAW_BLOCK, np.uint64)
    i, t, k = 0, -1, 0                             # fibre, step within it, spikes so far
    starts[0] = 0
    record = fibres.shape[0] > 0
    while True:
        for m in range(_DRAW_BLOCK):
            z = base + np.uint64(m + 1) * _GOLDEN
            z = (z ^ (z >> np.uint64(30))) * _MIX1
            z = (z ^ (z >> np.uint64(27))) * _MIX2
            uniforms[m] = z ^ (z >> np.uint64(31))
        base = base + np.uint64(_DRAW_BLOCK) * _GOLDEN
        for m in range(_DRAW_BLOCK):
            u = uniforms[m]
            r = np.int64(cells[np.int64(u >> _CELL_SHIFT)])
            while r < K and u >= cum[r + 1]:
                r += 1
            if r == K:                             # K silent input-steps, then draw again
                t += K
                continue
            t += r + 1
            if t >= T:                             # past this fibre's last step: on to the next fibres
                while t >= T:
                    t -= T
                    i += 1
                    starts[i] = k
                    if i == n_in:
                        return k
            if k == times.shape[0]:
                return -1
            if record:
                fibres[k] = i
            times[k] = t
            add_row(y, t, w, i, cell_lanes)        # y[t] += w[i], as one vector op per 4 cells
            k += 1
    return k


def _capacity(params: ReferenceParams) -> int:
    mean = params.n_steps * params.n_inputs * params.p_spike
    return int(mean + 12 * math.sqrt(mean) + 64)        # exceeded with probability < 1e-30


def input_spikes(params: ReferenceParams, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """One learner's input spikes, ``(fibres, times)`` (n_spikes,) int32 each, sorted by fibre
    then step: the draws :func:`run_fast` makes inside its kernel."""
    cells, cum = gap_table(params.p_spike)
    fibres = np.empty(_capacity(params), np.int32)
    times = np.empty(_capacity(params), np.int32)
    starts = np.empty(params.n_inputs + 1, np.int64)
    k = draw_input_spikes(int(seed), cells, cum, params.n_inputs, params.n_steps, fibres, times, starts,
                          np.zeros((params.n_inputs, 0), np.float32), np.zeros((params.n_steps, 0)), ())
    if k < 0:
        raise RuntimeError("input_spikes: spike buffer too small")
    return fibres[:k].copy(), times[:k].copy()


def poisson_events(params: ReferenceParams, seeds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One trial's input spikes of B learners as CSR over (learner, step): ``(ptr, index)``,
    ptr (B * T + 1,), fibres ``index[ptr[b T + t]:ptr[b T + t + 1]]`` spike at step t of learner b.
    The same draws as :func:`run_fast` makes inside its kernel (:func:`input_spikes`)."""
    T = params.n_steps
    ptrs, idx = [np.zeros(1, np.int64)], []
    for seed in seeds:
        fibres, times = input_spikes(params, int(seed))
        order = np.argsort(times, kind="stable")                 # by step, then fibre
        ptrs.append(ptrs[-1][-1] + np.cumsum(np.bincount(times, minlength=T)))
        idx.append(fibres[order].astype(np.int64))
    return np.concatenate(ptrs), np.concatenate(idx) if idx else np.zeros(0, np.int64)


def dense_inputs(params: ReferenceParams, events, dtype=torch.float32) -> torch.Tensor:
    """The events as a dense (B, T, n_inputs) 0/1 tensor (for the eager path)."""
    ptr, index = events
    T = params.n_steps
    B = (ptr.shape[0] - 1) // T
    rows = np.repeat(np.arange(B * T), np.diff(ptr))
    out = torch.zeros(B * T, params.n_inputs, dtype=dtype)
    out[torch.from_numpy(rows), torch.from_numpy(index)] = 1.0
    return out.reshape(B, T, params.n_inputs)
