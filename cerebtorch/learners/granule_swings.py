r"""What a swing does to the granule and stellate layer, computed once per swing and cached.

Without noise a swing, and so every granule and stellate spike, depends only on the gain level
(and the target, when the mossy fibres carry it), so the cerebellar learner computes it once per
key and learners on the same swing share it: the PF traces, their normalisers, the state PCs' AB
inputs and the per-swing sums the grouped plasticity path needs (:class:`Swing`). A noisy swing
(key None) is computed for its learner alone and not kept.
"""

from __future__ import annotations

import numpy as np
import torch

from cerebtorch.network.backend import Backend
from cerebtorch.network.mossy_fibres import MossyFibreEncoder
from cerebtorch.network.pf_traces import trace_sums_from_events, traces_from_events
from cerebtorch.network.purkinje import NORMALISATION_EPS, inverse_norm
from cerebtorch.network.threads import kernel_threads, torch_threads

SWINGS_PER_THREAD = 2
"""one-off swings per kernel thread that go through the encoder together (compiled backend)"""
DEVICE_SWINGS_PER_CALL = 256
"""one-off swings per encoder call on a GPU (~9 MB of drive and traces per swing in float32)"""


class Swing:
    """Everything about one swing that does not depend on the weights.

    A cached swing holds its PF traces; a one-off swing on the compiled backend holds only its
    spike lists (``events``) and rebuilds traces from them on demand (:meth:`trace_rows`, or
    :attr:`granule` / :attr:`stellate` in full, computed once), since a trial needs them only in
    the release window."""

    __slots__ = ("t_s", "_granule", "_stellate", "inv_norm_granule", "inv_norm_stellate", "state_ab",
                 "A_exc", "G_exc", "A_inh", "G_inh", "events", "_rebuild", "_fibres", "_active")

    def __init__(self, t_s, granule, stellate, inv_norm_granule, inv_norm_stellate, state_ab, A_exc, G_exc,
                 A_inh, G_inh, events=None, rebuild=None):
        self.t_s = t_s                          # (T,) float64
        self._granule = granule                 # (T, n_gc) PF traces, or None: rebuilt from events
        self._stellate = stellate               # (T, n_sc)
        self.inv_norm_granule = inv_norm_granule    # (T,) 1 / (eps + sum of granule traces)
        self.inv_norm_stellate = inv_norm_stellate  # (T,)
        self.state_ab = state_ab                # (T, n_state) AB inputs of the state PCs
        self.A_exc = A_exc                      # (n_gc, n_state)  dt * granule^T state_ab
        self.G_exc = G_exc                      # (n_gc,)          dt * granule^T 1
        self.A_inh = A_inh                      # (n_sc, n_state)  dt * stellate^T (1 - state_ab)
        self.G_inh = G_inh                      # (n_sc,)
        self.events = events                    # (granule, stellate) SpikeEvents on the compiled
        #                                         backend in spiking mode, for the event-driven drive
        self._rebuild = rebuild                 # (population 0/1, rows or None, fibres or None) -> traces, when not held
        self._fibres = None                     # :meth:`active_fibres`, made once
        self._active = None                     # :meth:`active_traces` of a held swing, made once

    @property
    def holds_traces(self) -> bool:
        """True when the traces are held (cached swings), False when rebuilt from the spike lists."""
        return self._granule is not None

    @property
    def granule(self) -> torch.Tensor:
        """(T, n_gc) granule PF traces (rebuilt once from the spike lists where not held)."""
        if self._granule is None:
            self._granule = self._rebuild(0, None)
        return self._granule

    @property
    def stellate(self) -> torch.Tensor:
        """(T, n_sc) stellate PF traces (rebuilt once from the spike lists where not held)."""
        if self._stellate is None:
            self._stellate = self._rebuild(1, None)
        return self._stellate

    def trace_rows(self, rows: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Granule and stellate traces at steps ``rows`` (L,): (L, n_gc), (L, n_sc)."""
        if self._rebuild is None or self._granule is not None:
            return self.granule[rows], self.stellate[rows]
        return self._rebuild(0, rows), self._rebuild(1, rows)

    def active_fibres(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Granule and stellate fibres with a positive summed trace (``G > 0``: those that spike on
        the swing), ascending (int64; made once): the only ones whose synapses AB-PF LTP changes,
        and the weight rows the event-driven drive reads."""
        if self._fibres is None:
            self._fibres = (torch.nonzero(self.G_exc > 0).flatten(), torch.nonzero(self.G_inh > 0).flatten())
        return self._fibres

    def active_traces(self, rows: torch.Tensor | None = None):
        """``(active granule, their traces, active stellate, their traces)``: :meth:`active_fibres`
        and the traces of those fibres only, contiguous, at every step (``rows`` None; computed
        once for a held swing) or at steps ``rows`` (L,) (rebuilt from the spike lists where the
        traces are not held). Four fifths of the granule fibres are silent on a swing."""
        if rows is None and self._active is not None:
            return self._active
        act_e, act_i = self.active_fibres()
        if rows is not None and not self.holds_traces:     # rebuilt for those fibres only
            return act_e, self._rebuild(0, rows, act_e), act_i, self._rebuild(1, rows, act_i)
        gran, stel = (self.granule, self.stellate) if rows is None else self.trace_rows(rows)
        out = (act_e, gran.index_select(1, act_e).contiguous(), act_i, stel.index_select(1, act_i).contiguous())
        if rows is None and self.holds_traces:
            self._active = out
        return out


class GranuleSwings:
    """The granule/stellate layer of B learners and its cache of :class:`Swing` per key."""

    def __init__(self, encoder: MossyFibreEncoder, purkinje, task, dtype: torch.dtype):
        self.encoder, self.purkinje, self.task, self.dtype = encoder, purkinje, task, dtype
        self._cache: dict[tuple, Swing] = {}
        self._scratch: dict[tuple, torch.Tensor] = {}   # :meth:`_scaled`'s buffers
        self.backend = Backend.REFERENCE      # set by the learner, which owns the choice
        self.device_type = "cpu"              # likewise: where the learner's tensors live

    def clear(self) -> None:
        self._cache.clear()

    def is_cached(self, swing: Swing) -> bool:
        """True when ``swing`` is one of the cached swings (work derived from it may be kept too)."""
        return any(s is swing for s in self._cache.values())

    @property
    def batched(self) -> bool:
        """True when a trial's one-off swings go through the encoder together: on the compiled
        backend in spiking mode (its kernels run the swings in parallel), and on the grouped
        backend off the CPU (a GPU, where one swing at a time leaves it idle)."""
        if self.task.encoding.mode != "spiking":
            return False
        return self.backend is Backend.COMPILED or (self.backend is Backend.GROUPED and self.device_type != "cpu")

    def chunk(self) -> int:
        """One-off swings per encoder call: :data:`SWINGS_PER_THREAD` per kernel thread on the
        compiled backend, :data:`DEVICE_SWINGS_PER_CALL` elsewhere."""
        return SWINGS_PER_THREAD * kernel_threads() if self.backend is Backend.COMPILED else DEVICE_SWINGS_PER_CALL

    def get(self, key, t_s: torch.Tensor, mossy: torch.Tensor, device) -> Swing:
        """The cached swing for ``key`` from its mossy values (T, n_vars); None: not cached."""
        if key is None:
            return self.compute(t_s, mossy)
        swing = self.cached(key, device)
        if swing is None:
            swing = self._cache[(key, device)] = self.compute_many(t_s, mossy[None], one_off=False)[0]
        return swing

    def cached(self, key, device) -> Swing | None:
        """The cached swing for ``key`` on ``device``, or None where it is not (yet) cached."""
        return self._cache.get((key, device))

    def compute(self, t_s: torch.Tensor, mossy: torch.Tensor) -> Swing:
        """One one-off swing from its mossy values (T, n_vars)."""
        return self.compute_many(t_s, mossy[None])[0]

    def compute_many(self, t_s: torch.Tensor, mossy: torch.Tensor, one_off: bool = True) -> list[Swing]:
        """Swings of n learners at once, (n, T, n_vars) mossy values -> n :class:`Swing`, each as
        :meth:`compute` would make it alone: the encoder's neurons and trace filter run once on
        (n, T, n_cells), which lets the compiled kernels run the n swings in parallel; on the
        compiled backend in spiking mode the spikes are also listed for the event-driven drive.

        ``one_off`` (a noisy swing, computed for one trial and thrown away): on the compiled
        backend in spiking mode the encoder's product drive and spike lists
        (:meth:`~cerebtorch.network.mossy_fibres.MossyFibreEncoder.one_off_spikes`), from which the
        swing sums follow in closed form and the traces are rebuilt where needed, all n swings in
        one call. A cached swing (``one_off=False``, and any other backend) is
        :meth:`~cerebtorch.network.mossy_fibres.MossyFibreEncoder.population_traces` and the dense
        sums, the n swings :meth:`chunk` at a time: each swing's result is the same whatever the
        chunk, and the encoder's temporaries stay a few swings large (all of B = 256 at once would
        be ~2 GB of fresh pages to fault in)."""
        if one_off and self.backend is Backend.COMPILED and self.task.encoding.mode == "spiking":
            return self._from_events(t_s, self.state_ab(mossy).to(self.dtype),
                                     self.encoder.one_off_spikes(mossy.to(self.dtype)))
        chunk = self.chunk()
        swings = []
        for lo in range(0, mossy.shape[0], chunk):
            part = mossy[lo:lo + chunk]
            tr = self.encoder.population_traces(part.to(self.dtype), self.backend)  # (c, T, n_gc), (c, T, n_sc)
            # the sums on one torch thread whatever count the caller set: BLAS splits a matrix
            # product's sums between threads, and a swing has the same bits on any count
            # (cerebtorch's own runs have torch on one thread already: cerebtorch.network.threads)
            with torch_threads(1):
                swings += [self._from_traces(t_s, part[k], tr.granule[k], tr.stellate[k],
                                             None if tr.events is None else (tr.events[0][k], tr.events[1][k]))
                           for k in range(part.shape[0])]
        return swings

    def _from_events(self, t_s, state_ab, events) -> list[Swing]:
        """:class:`Swing` s known by their spike lists, ``events`` = (granule, stellate) lists of
        :class:`~cerebtorch.network.pf_traces.SpikeEvents`, one per swing, with ``state_ab``
        (n, T, n_state) in the learner's dtype: ``G``, ``A`` and the norms are the sums of their
        traces in closed form per spike (:func:`~cerebtorch.network.pf_traces.trace_sums_from_events`,
        all swings in one call), the traces themselves are rebuilt where needed
        (:func:`~cerebtorch.network.pf_traces.traces_from_events`)."""
        dt, tau, dtype = self.task.dt_s, self.task.encoding.trace_tau_s, self.dtype
        sizes = (self.encoder.n_granule, self.encoder.n_stellate)
        sums = [trace_sums_from_events(ev, n, w, tau, dt, dtype)
                for ev, n, w in zip(events, sizes, (state_ab, 1.0 - state_ab))]
        (G_exc, A_exc, total_exc), (G_inh, A_inh, total_inh) = sums
        inv_exc = 1.0 / (NORMALISATION_EPS + total_exc)
        inv_inh = 1.0 / (NORMALISATION_EPS + total_inh)

        def rebuilder(k: int):
            def rebuild(population: int, rows, fibres=None):
                return traces_from_events(events[population][k], sizes[population], tau, dt, dtype, rows, fibres)
            return rebuild

        return [Swing(t_s=t_s, granule=None, stellate=None, inv_norm_granule=inv_exc[k], inv_norm_stellate=inv_inh[k],
                      state_ab=state_ab[k], A_exc=A_exc[k], G_exc=G_exc[k], A_inh=A_inh[k], G_inh=G_inh[k],
                      events=(events[0][k], events[1][k]), rebuild=rebuilder(k)) for k in range(state_ab.shape[0])]

    def _from_traces(self, t_s, mossy, granule, stellate, events) -> Swing:
        """A :class:`Swing` from one swing's mossy values (T, n_vars) and its contiguous PF
        traces, granule (T, n_gc) and stellate (T, n_sc).

        ``A`` is computed as ``(ab^T (dt x))^T``, the same dot products over T as ``(dt x)^T ab`` (and
        the same bits, which a test holds), in a third of the time: BLAS streams the (T, n) traces once
        along their rows instead of through a transposed operand."""
        state_ab = self.state_ab(mossy).to(self.dtype)                             # (T, n_state)
        dt = self.task.dt_s
        return Swing(t_s=t_s, granule=granule, stellate=stellate,
                     inv_norm_granule=inverse_norm(granule), inv_norm_stellate=inverse_norm(stellate),
                     state_ab=state_ab, A_exc=(state_ab.T @ self._scaled(granule, dt)).T, G_exc=dt * granule.sum(0),
                     A_inh=((1.0 - state_ab).T @ self._scaled(stellate, dt)).T, G_inh=dt * stellate.sum(0),
                     events=events)

    def _scaled(self, traces: torch.Tensor, dt: float) -> torch.Tensor:
        """``dt * traces`` in a buffer reused from swing to swing (valid until the next call): the
        product is needed only for the next matrix product, and a fresh (T, n) tensor per swing
        costs its page faults."""
        key = (traces.shape, traces.dtype, traces.device)
        buffer = self._scratch.get(key)
        if buffer is None:
            buffer = self._scratch[key] = torch.empty_like(traces)
        return torch.mul(traces, dt, out=buffer)

    def state_ab(self, mossy: torch.Tensor) -> torch.Tensor:
        """AB inputs of the state PCs, (..., T, n_vars) mossy values -> (..., T, n_state) in [a_0, 1].

        A cell with ``lead_s > 0`` gets its variable ``round(lead_s / dt)`` steps ahead (held at
        the swing's last value past its end), so it learns to predict it.
        """
        p = self.purkinje
        names = self.encoder.variable_names
        ranges = {v.name: (v.low, v.high) for v in self.task.encoding.variables}
        T = mossy.shape[-2]
        columns = []
        for cell in p.state_cells:
            ahead = torch.clamp(torch.arange(T, device=mossy.device) + round(cell.lead_s / self.task.dt_s),
                                max=T - 1)
            value = mossy[..., ahead, names.index(cell.variable)]
            lo, hi = ranges[cell.variable]
            nu = ((value - lo) / (hi - lo)).clamp(0.0, 1.0)
            columns.append(p.ab_spontaneous + (1.0 - p.ab_spontaneous) * nu)
        return torch.stack(columns, dim=-1)

    def groups(self, batch, device) -> list[tuple[Swing, torch.Tensor]]:
        """[(Swing, learner indices)] for a :class:`~cerebtorch.task.batch.SwingBatch`.

        On the compiled backend all one-off (noisy) swings of the trial are computed in one batched
        call (:meth:`compute_many`); each is what :meth:`get` would compute alone.
        """
        one_off = [int(idx[0]) for key, idx in batch.groups if key is None]
        computed = {}
        if len(one_off) > 1 and self.batched:
            rows = torch.tensor(one_off, device=batch.mossy.device)
            computed = dict(zip(one_off, self.compute_many(batch.t_s, batch.mossy[rows])))
        out = []
        for key, idx in batch.groups:
            first = int(idx[0])
            swing = computed.get(first) if key is None else self.cached(key, device)
            if swing is None:              # the mossy values are read only for a swing to compute
                swing = self.get(key, batch.t_s, batch.mossy[first], device)
            out.append((swing, idx))
        return out


def learners_by_swing(groups, positions=None) -> tuple[np.ndarray, np.ndarray]:
    """The learners of ``groups`` [(swing, learner indices)] end to end and, for each, where its
    swing lies in a kernel call's layout (``positions[g]`` for group g; default g), as int64
    arrays: the compiled kernels' one-call layout over all of a trial's swings."""
    positions = np.arange(len(groups), dtype=np.int64) if positions is None else np.asarray(positions, np.int64)
    if len(groups) == 1:
        learners = groups[0][1].cpu().numpy().astype(np.int64, copy=False)
        return learners, np.full(len(learners), positions[0], np.int64)
    learners = np.concatenate([idx.cpu().numpy() for _, idx in groups]).astype(np.int64, copy=False)
    return learners, np.repeat(positions, [len(idx) for _, idx in groups])
