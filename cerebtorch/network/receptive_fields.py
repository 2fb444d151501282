r"""Receptive fields: the mossy-fibre state -> the drive of every granule and stellate cell.

Mossy fibres carry the arm's state and the motor command, one value per variable per time step,
in SI units (:class:`~cerebtorch.network.encoding.EncodingParams`). Each granule cell (GC)
has a two-dimensional Gaussian receptive field over one *pair* of variables; the centres of a
pair's cells lie on a regular grid spanning both variables' ranges, so the fields overlap and tile
the pair's plane uniformly. Stellate cells (SC) are the same on coarser grids. A cell's drive is

.. math::  u_i(t) = g \exp\Big(-\tfrac12 \sum_{d \in \text{pair}_i}
           \big(\tfrac{z_d(t) - c_{id}}{\sigma_d}\big)^2\Big),
           \qquad \sigma_d = w \cdot \Delta_d,

with :math:`\Delta_d` the grid spacing along variable :math:`d`, :math:`w` the width in grid
spacings and :math:`g` the peak drive in units of the cell's resting threshold.

:class:`ReceptiveFields` computes it in three forms, the same values to the last place or to
:math:`g\,\text{tiny}`: :meth:`~ReceptiveFields.drive` (the formula, per cell; the reference),
:meth:`~ReceptiveFields.drive_by_pair` (grid by grid from the two 1-D axes, what a cached swing
uses on the CPU) and :meth:`~ReceptiveFields.product_factors` (the separable form
:math:`g\,e^{h_0} e^{h_1}`, what a one-off noisy swing uses: ``exp`` on the axes only).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import torch

from cerebtorch.network.backend import array_dtype, kernel_thread_budget, kernels
from cerebtorch.network.encoding import EncodingParams


def _grid_axes(grids, variables, width, offset=0):
    """Per grid, the 1-D axes its cells are the outer product of: [(first cell, last cell + 1,
    (var index 0, var index 1), centres 0 (n0,) f64, centres 1 (n1,) f64, sigma 0 (1,) f64,
    sigma 1 (1,) f64)], the same numbers :func:`_grid_fields` lays out per cell (cell ``i n1 + j``
    is centre ``(c0[i], c1[j])``)."""
    names = [v.name for v in variables]
    out = []
    for g in grids:
        axes = []
        for name, n in zip(g.variables, g.shape):
            v = variables[names.index(name)]
            axes.append((names.index(name), torch.linspace(v.low, v.high, n, dtype=torch.float64),
                         torch.tensor([(v.high - v.low) / (n - 1) * width], dtype=torch.float64)))
        (i0, c0, s0), (i1, c1, s1) = axes
        out.append((offset, offset + g.n_cells, (i0, i1), c0, c1, s0, s1))
        offset += g.n_cells
    return out


def _grid_fields(grids, variables, width):
    """Centres and sigmas per cell over all grids: index (n, 2), centre (n, 2), sigma (n, 2)."""
    names = [v.name for v in variables]
    idx, centres, sigmas = [], [], []
    for g in grids:
        axes = []
        for name, n in zip(g.variables, g.shape):
            v = variables[names.index(name)]
            axes.append((names.index(name), torch.linspace(v.low, v.high, n, dtype=torch.float64),
                         (v.high - v.low) / (n - 1) * width))
        (i0, c0, s0), (i1, c1, s1) = axes
        cc0, cc1 = torch.meshgrid(c0, c1, indexing="ij")
        n_cells = cc0.numel()
        idx.append(torch.tensor([[i0, i1]]).expand(n_cells, 2))
        centres.append(torch.stack([cc0.reshape(-1), cc1.reshape(-1)], dim=1))
        sigmas.append(torch.tensor([[s0, s1]], dtype=torch.float64).expand(n_cells, 2))
    return torch.cat(idx), torch.cat(centres), torch.cat(sigmas)


class ReceptiveFields(torch.nn.Module):
    """The granule and stellate cells' Gaussian fields over the mossy variables (fixed buffers):
    mossy state (..., n_vars) -> drive (..., n_pf), granule cells first.

    The first ``n_granule`` fibres are excitatory (granule cells), the rest inhibitory (stellate
    cells); the buffer ``is_excitatory`` (n_pf,) says which.
    """

    def __init__(self, params: EncodingParams):
        super().__init__()
        self.params = params
        gi, gc, gs = _grid_fields(params.granule_grids, params.variables, params.granule_width)
        si, sc, ss = _grid_fields(params.stellate_grids, params.variables, params.stellate_width)
        # field geometry is kept in float64 and cast to the input's dtype when used, so that a
        # float64 run sees the configured centres exactly
        self.register_buffer("field_index", torch.cat([gi, si]))                 # (n_pf, 2)
        self.register_buffer("field_centre", torch.cat([gc, sc]))                # (n_pf, 2) f64
        self.register_buffer("field_sigma", torch.cat([gs, ss]))                 # (n_pf, 2) f64
        gain = torch.cat([torch.full((params.n_granule,), params.granule_gain, dtype=torch.float64),
                          torch.full((params.n_stellate,), params.stellate_gain, dtype=torch.float64)])
        self.register_buffer("field_gain", gain)                                 # (n_pf,)
        self.register_buffer("is_excitatory", torch.arange(params.n_parallel_fibres) < params.n_granule)
        self.n_granule, self.n_stellate = params.n_granule, params.n_stellate
        self._axes = (_grid_axes(params.granule_grids, params.variables, params.granule_width)
                      + _grid_axes(params.stellate_grids, params.variables, params.stellate_width,
                                   offset=params.n_granule))
        self._drive_buffers: dict = {}      # drive buffers of the compiled path (:meth:`drive_by_pair`)
        self._axis_tables: dict = {}        # :meth:`product_factors`' distinct axes, per population

    @property
    def variable_names(self) -> list[str]:
        return [v.name for v in self.params.variables]

    def receptive_fields(self, mossy: torch.Tensor) -> torch.Tensor:
        """Gaussian field activation in [0, 1]: mossy (..., n_vars) -> (..., n_pf)."""
        z = mossy[..., self.field_index]                                # (..., n_pf, 2)
        d = (z - self.field_centre.to(mossy.dtype)) / self.field_sigma.to(mossy.dtype)
        return torch.exp(-0.5 * (d * d).sum(-1))

    def drive(self, mossy: torch.Tensor) -> torch.Tensor:
        """Neuron drive in threshold units: (B, T, n_vars) -> (B, T, n_pf)."""
        return self.receptive_fields(mossy) * self.field_gain.to(mossy.dtype)

    def drive_by_pair(self, mossy: torch.Tensor, population: str, compiled: bool = True,
                      reuse_buffer: bool = False) -> torch.Tensor:
        r""":meth:`drive` of one population (``"granule"`` or ``"stellate"``) computed grid by grid,
        with activations below the dtype's smallest normal number set to 0:
        mossy (..., n_vars) -> (..., n_cells of the population).

        A grid's cells are the outer product of two 1-D axes, so the scaled distances
        :math:`d_0 = (z_0 - c_{0i})/\sigma_0` are computed on (..., n0) and (..., n1) and only
        :math:`-\tfrac12 d_{0i}^2 + (-\tfrac12 d_{1j}^2)` on (..., n0, n1). That is the same
        floating-point arithmetic as :meth:`drive` (halving is exact, so
        :math:`-\tfrac12(a + b) = (-\tfrac12 a) + (-\tfrac12 b)` bit for bit), without its
        (..., n_pf, 2) gather (on the CPU the sum runs in a compiled kernel,
        :func:`cerebtorch.network.kernels.receptive_fields.pair_exponents`, and ``exp`` is still torch's): every kept
        value is bit-identical to :meth:`drive`'s. Where the exponent is below :math:`\ln(\text{tiny})`
        (tiny = ``torch.finfo(dtype).tiny``, 1.18e-38 in float32) the activation is set to 0
        rather than evaluated: it would be sub-normal or 0 anyway, and ``exp`` into the sub-normal
        range costs many times more than elsewhere on the CPU (and about half the fibre-steps of a
        swing lie that far from their field). The change is below ``gain * tiny`` per drive value.
        ``compiled=False`` (and any non-CPU device) does the same in torch ops. ``reuse_buffer``
        (compiled path only): write into this encoder's buffer for the population, which the next
        such call overwrites; for a caller that consumes the drive at once.
        """
        first, n_cells, peak = self._population(population)
        gain = torch.tensor(peak, dtype=torch.float64).to(mossy)
        floor = math.log(torch.finfo(mossy.dtype).tiny)
        rows = mossy.reshape(-1, mossy.shape[-1])                                  # (R, n_vars)
        axes, halves = self._exponents(rows, first, n_cells)
        if compiled and mossy.device.type == "cpu":
            out = (self._buffer(population, rows.shape[0] * n_cells, mossy.dtype).view(rows.shape[0], n_cells)
                   if reuse_buffer else torch.empty(rows.shape[0], n_cells, dtype=mossy.dtype))
            self._pair_drive_compiled(halves, self._layout(axes, first), floor, float(gain), out)
            return out.reshape(mossy.shape[:-1] + (n_cells,))
        out = torch.empty(rows.shape[0], n_cells, dtype=mossy.dtype, device=mossy.device)
        for (start, stop, *_), (h0, h1) in zip(axes, halves):
            out[:, start - first: stop - first] = (h0[:, :, None] + h1[:, None, :]).flatten(1)
        far = out < floor
        out.masked_fill_(far, 0.0).exp_().masked_fill_(far, 0.0).mul_(gain)
        return out.reshape(mossy.shape[:-1] + (n_cells,))

    @staticmethod
    def _pair_drive_compiled(halves, layout, floor: float, gain: float, out: torch.Tensor) -> None:
        """:meth:`drive_by_pair` on the CPU into ``out`` (R, n_cells): the exponents' sums and the
        cut-off in a kernel, torch's own ``exp`` (so each kept value is the torch expression's),
        then the gain."""
        k = kernels().receptive_fields
        cast = array_dtype(out.dtype)
        h0, h1 = (torch.cat([h[d] for h in halves], 1).contiguous() for d in (0, 1))
        x = out.numpy()
        with kernel_thread_budget():
            k.pair_exponents(h0.numpy(), h1.numpy(), k.grid_layout(layout), cast(floor), x)
            out.exp_()
            k.finish_fields(x, cast(gain))

    def _population(self, population: str) -> tuple[int, int, float]:
        """(first fibre, number of cells, peak drive) of ``"granule"`` or ``"stellate"``."""
        if population not in ("granule", "stellate"):
            raise ValueError(f"population must be 'granule' or 'stellate', got {population!r}")
        p = self.params
        if population == "granule":
            return 0, self.n_granule, p.granule_gain
        return self.n_granule, self.n_stellate, p.stellate_gain

    def _exponents(self, rows: torch.Tensor, first: int, n_cells: int):
        """The grids of the population starting at fibre ``first`` and, per grid, -d^2/2 along its
        two axes for mossy rows (R, n_vars): (axes, [((R, n0), (R, n1)), ...])."""
        axes = [a for a in self._axes if first <= a[0] < first + n_cells]
        halves = []
        for start, stop, (i0, i1), c0, c1, s0, s1 in axes:
            d0 = (rows[:, i0, None] - c0.to(rows)) / s0.to(rows)                     # (R, n0)
            d1 = (rows[:, i1, None] - c1.to(rows)) / s1.to(rows)                     # (R, n1)
            halves.append((-0.5 * (d0 * d0), -0.5 * (d1 * d1)))
        return axes, halves

    @staticmethod
    def _layout(axes, first: int) -> list[tuple[int, int, int, int, int]]:
        """Per grid (offset in the row exponents, offset in the column exponents, n0, n1, first
        cell within the population), the grids' axes laid side by side."""
        layout, o0, o1 = [], 0, 0
        for (start, _, _, c0, c1, _, _) in axes:
            layout.append((o0, o1, c0.shape[0], c1.shape[0], start - first))
            o0, o1 = o0 + c0.shape[0], o1 + c1.shape[0]
        return layout

    def product_factors(self, mossy: torch.Tensor, population: str, reuse_buffer: bool = False) -> ProductFactors:
        r"""The drive of ``population`` as products of per-axis factors, for mossy (B, T, n_vars):
        the factors :math:`e^{\max(h, c/2)}` of every distinct axis (B, T, K), held as both
        ``row`` and ``column``, the peak drive g and the grids' layout
        (:math:`c` = ln of the dtype's smallest normal number). Cell ``first + i n1 + j`` of a grid is driven by
        ``(g * row[..., offset0 + i]) * column[..., offset1 + j]``: :meth:`drive_by_pair`'s value to a
        few units in the last place where that is at least :math:`g\,e^{c/2}`, within
        :math:`g\,e^{c/2}` below (where a factor is floored, or :meth:`drive_by_pair` cuts to 0).
        The exponents are :meth:`drive_by_pair`'s; on the CPU they run in a compiled kernel
        (:func:`cerebtorch.network.kernels.receptive_fields.axis_exponents`), the ``exp`` is torch's.
        ``reuse_buffer`` (CPU): the factors live in this encoder's buffer for the population, which
        the next such call overwrites.
        """
        first, n_cells, gain = self._population(population)
        half_floor = 0.5 * math.log(torch.finfo(mossy.dtype).tiny)
        rows = mossy.reshape(-1, mossy.shape[-1])
        if population not in self._axis_tables:       # fixed per encoder: built once, not per call
            axes = [a for a in self._axes if first <= a[0] < first + n_cells]
            self._axis_tables[population] = self._axis_table(axes, first)
        segments, centre, sigma, layout = self._axis_tables[population]
        centre, sigma = centre.to(rows), sigma.to(rows)
        if mossy.device.type == "cpu":
            n = rows.shape[0] * centre.shape[0]
            h = (self._buffer(population + " factors", n, mossy.dtype).view(rows.shape[0], -1) if reuse_buffer
                 else torch.empty(rows.shape[0], centre.shape[0], dtype=mossy.dtype))
            k = kernels().receptive_fields
            with kernel_thread_budget():
                k.axis_exponents(rows.contiguous().numpy(), k.Axes(segments, centre.contiguous().numpy(),
                                                                   sigma.contiguous().numpy()),
                                 array_dtype(mossy.dtype)(half_floor), h.numpy())
        else:
            h = torch.cat([-0.5 * torch.square((rows[:, v, None] - centre[lo:hi]) / sigma[lo:hi])
                           for v, lo, hi in segments.tolist()], 1).clamp_(min=half_floor)
        factors = h.exp_().reshape(mossy.shape[:-1] + (-1,))
        return ProductFactors(factors, factors, gain, layout, n_cells)

    @staticmethod
    def _axis_table(axes, first: int):
        """The distinct axes of the grids ``axes`` side by side (grids that share a variable at the
        same resolution share its axis: 170 granule and 56 stellate factors instead of 268 and 110 in
        the default layout), for :func:`cerebtorch.network.kernels.receptive_fields.axis_exponents`: (segments (S, 3) int64 of
        (variable, first, end), centres (K,) f64, sigmas (K,) f64, the grids' layout into them)."""
        segments, centres, sigmas, where, layout, k = [], [], [], {}, [], 0
        for (start, _, variables, c0, c1, s0, s1) in axes:
            offsets = []
            for var, c, sd in ((variables[0], c0, s0), (variables[1], c1, s1)):
                key = (var, c.shape[0], float(sd))
                if key not in where:
                    where[key] = k
                    segments.append((var, k, k + c.shape[0]))
                    centres.append(c)
                    sigmas.append(sd.expand(c.shape[0]))
                    k += c.shape[0]
                offsets.append(where[key])
            layout.append((offsets[0], offsets[1], c0.shape[0], c1.shape[0], start - first))
        return np.asarray(segments, dtype=np.int64), torch.cat(centres), torch.cat(sigmas), layout

    def product_drive(self, factors: ProductFactors) -> torch.Tensor:
        """The drive (..., n_cells) that :meth:`product_factors` stand for, materialised (for a
        neuron model without a fused product kernel): each cell's factor product."""
        row, column = factors.row * factors.gain, factors.column
        out = torch.empty(row.shape[:-1] + (factors.n_cells,), dtype=row.dtype, device=row.device)
        for o0, o1, n0, n1, start in factors.layout:
            cells = row[..., o0:o0 + n0, None] * column[..., None, o1:o1 + n1]
            out[..., start:start + n0 * n1] = cells.flatten(-2)
        return out

    def _buffer(self, population: str, numel: int, dtype: torch.dtype) -> torch.Tensor:
        """This module's reusable (numel,) CPU buffer for ``population``'s drive, grown as needed."""
        key = (population, dtype)
        buffer = self._drive_buffers.get(key)
        if buffer is None or buffer.numel() < numel:
            buffer = self._drive_buffers[key] = torch.empty(numel, dtype=dtype)
        return buffer[:numel]


class ProductFactors(NamedTuple):
    """A population's drive as per-axis factors (:meth:`ReceptiveFields.product_factors`)."""

    row: torch.Tensor             # (..., K0) exp(max(h0, c/2)) of the grids' row axes
    column: torch.Tensor          # (..., K1) exp(max(h1, c/2)) of their column axes (may be ``row``)
    gain: float                   # the population's peak drive g
    layout: list                  # per grid (offset in row, offset in column, n0, n1, first cell)
    n_cells: int
