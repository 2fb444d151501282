r"""Mossy fibres -> granule cells (excitatory PFs) and stellate cells (inhibitory PFs).

The mossy fibres carry the arm's state and the motor command (by default :math:`\theta` (rad),
:math:`\dot\theta` (rad/s), :math:`\ddot\theta` (rad/s²) and the torque :math:`\tau` (N m)); each
granule and stellate cell is driven through its Gaussian receptive field
(:mod:`cerebtorch.network.receptive_fields`). In ``spiking`` mode (the paper's, and the default)
the drive feeds neurons of the configured model (adaptive-threshold by default); in ``rate`` mode
the activity is the Gaussian itself (a documented shortcut, no spikes).

What the Purkinje cells see of a parallel fibre is its *trace*, the spike train low-pass filtered
with time constant ``trace_tau_s`` (:math:`x_t = x_{t-1} e^{-dt/\tau_x} + (1 - e^{-dt/\tau_x}) s_t`,
in spikes per step, so :math:`0 \le x \le 1`; :mod:`cerebtorch.network.pf_traces`). The same
trace is the synaptic current and the presynaptic term of the plasticity rule.

Default layout (the paper's counts; its Figure 2 is lost, so the split is ours): 3680 GCs on
five pairs — (θ, θ̇) 32×40 = 1280, and (θ, θ̈), (θ̇, θ̈), (θ, τ), (θ̇, τ) 24×25 = 600 each — and
600 SCs on the same five pairs at 10×12 = 120 each. (θ, θ̇) gets the finest grid because the
release's outcome depends on exactly that pair (Fig. 3B).

:meth:`MossyFibreEncoder.population_traces` makes a swing's traces (cached swings);
:meth:`MossyFibreEncoder.one_off_spikes` makes only the spike lists of swings that are used once
(noisy swings, compiled backend); :meth:`MossyFibreEncoder.spikes` gives the raw spikes.
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from cerebtorch.network.backend import Backend, check_compiled_device, choose_backend
from cerebtorch.network.encoding import EncodingParams
from cerebtorch.network.neuron_model import NeuronParams
from cerebtorch.network.pf_traces import SpikeEvents, exponential_filter, exponential_filter_cpu, spike_events
from cerebtorch.network.receptive_fields import ReceptiveFields

ONE_OFF_SWINGS_PER_CALL = 16
"""one-off swings whose drive factors :meth:`MossyFibreEncoder.one_off_spikes` makes at a time
(a few MB of factors; the kernel runs them in parallel)"""


class MossyFibreEncoder(ReceptiveFields):
    """Mossy-fibre state (B, T, n_vars) -> parallel-fibre traces (B, T, n_pf), granule cells first.

    Its receptive fields are those of :class:`~cerebtorch.network.receptive_fields.ReceptiveFields`;
    fixed buffers only: nothing here learns.
    """

    def __init__(self, params: EncodingParams, dt_s: float):
        params.check_dt(dt_s)
        super().__init__(params)
        self.dt_s = dt_s

    def _populations(self):
        """((name, neuron params), ...) of granule then stellate cells."""
        p = self.params
        return (("granule", p.granule_neuron), ("stellate", p.stellate_neuron))

    @torch.no_grad()
    def population_traces(self, mossy: torch.Tensor, backend: Backend) -> PFTraces:
        r"""Mossy values (B, T, n_vars) -> :class:`PFTraces` of the B swings.

        ``rate`` mode: the field activity itself, on every backend. ``spiking`` mode: each
        population's neuron model runs from rest under its drive
        (:meth:`~cerebtorch.network.neuron_model.NeuronModel.run`) and its spikes are filtered
        with time constant ``trace_tau_s``. On the ``compiled`` backend (CPU) the drive is
        :meth:`~cerebtorch.network.receptive_fields.ReceptiveFields.drive_by_pair`, the neurons and the filter run compiled (in one fused pass where
        the model has one, :meth:`~cerebtorch.network.neuron_model.NeuronModel.compiled_swing_traces`)
        and the spikes are also listed for the event-driven PC drive; on the other backends the
        drive is :meth:`~cerebtorch.network.receptive_fields.ReceptiveFields.drive` and the filter
        :func:`~cerebtorch.network.pf_traces.exponential_filter`.
        """
        n_gc = self.n_granule
        if self.params.mode == "rate":
            a = self.receptive_fields(mossy)
            return PFTraces(a[..., :n_gc].contiguous(), a[..., n_gc:].contiguous(), None)
        if backend is Backend.COMPILED:
            check_compiled_device(backend, mossy)
            (g, g_events), (s, s_events) = (self._compiled_traces(self.drive_by_pair(mossy, name, reuse_buffer=True), neuron)
                                            for name, neuron in self._populations())
            return PFTraces(g, s, (g_events, s_events))
        u = self.drive(mossy)
        spikes = torch.cat([neuron.model.run(part.contiguous(), neuron, self.dt_s, None, backend,
                                             record_margin=False)[0]
                            for part, (_, neuron) in zip((u[..., :n_gc], u[..., n_gc:]), self._populations())],
                           dim=-1)
        traces = exponential_filter(spikes, self.params.trace_tau_s, self.dt_s)      # (B, T, n_pf)
        return PFTraces(traces[..., :n_gc].contiguous(), traces[..., n_gc:].contiguous(), None)

    def _compiled_traces(self, drive: torch.Tensor, neuron: NeuronParams):
        """One population on the CPU: drive (B, T, n) -> (traces (B, T, n), [SpikeEvents] * B)."""
        fused = neuron.model.compiled_swing_traces(drive, neuron, self.dt_s, self.params.trace_tau_s)
        if fused is not None:
            return fused
        spikes, _, _ = neuron.model.run(drive, neuron, self.dt_s, None, Backend.COMPILED, record_margin=False)
        return (exponential_filter_cpu(spikes, self.params.trace_tau_s, self.dt_s),
                [spike_events(spikes[b]) for b in range(spikes.shape[0])])

    @torch.no_grad()
    def one_off_spikes(self, mossy: torch.Tensor) -> tuple[list[SpikeEvents], list[SpikeEvents]]:
        """Granule and stellate spikes of swings computed once and not kept (noisy swings), on the
        CPU in ``spiking`` mode: ``([SpikeEvents] * B, [SpikeEvents] * B)`` for mossy (B, T, n_vars).

        The drive is :meth:`product_factors`'s product, made step by step inside the neuron model's
        kernel (:meth:`~cerebtorch.network.neuron_model.NeuronModel.compiled_product_swing_spikes`;
        materialised by :meth:`product_drive` for a model without one): no ``exp`` per cell-step
        and nothing of size (B, T, n) in memory. The traces follow from the spike lists
        (:func:`~cerebtorch.network.pf_traces.traces_from_events`).
        """
        if self.params.mode != "spiking":
            raise ValueError("one_off_spikes needs encoding.mode 'spiking'")
        check_compiled_device(Backend.COMPILED, mossy)
        events = ([], [])
        for lo in range(0, mossy.shape[0], ONE_OFF_SWINGS_PER_CALL):
            part = mossy[lo:lo + ONE_OFF_SWINGS_PER_CALL]
            for k, (name, neuron) in enumerate(self._populations()):
                factors = self.product_factors(part, name, reuse_buffer=True)
                spikes = neuron.model.compiled_product_swing_spikes(factors, neuron, self.dt_s)
                if spikes is None:
                    fired = neuron.model.run(self.product_drive(factors), neuron, self.dt_s, None, Backend.COMPILED,
                                             record_margin=False)[0]
                    spikes = [spike_events(fired[b]) for b in range(fired.shape[0])]
                events[k].extend(spikes)
        return events

    @torch.no_grad()
    def spikes(self, mossy: torch.Tensor, backend: Backend | None = None) -> torch.Tensor:
        """Granule then stellate spikes, (B, T, n_pf) in {0, 1} (``spiking`` mode only), on
        ``backend`` (default: the one ``auto`` gives for ``mossy``'s device): on ``compiled``,
        :meth:`~cerebtorch.network.receptive_fields.ReceptiveFields.drive_by_pair` and the neuron models' compiled kernels; otherwise :meth:`~cerebtorch.network.receptive_fields.ReceptiveFields.drive` and their reference loops."""
        backend = choose_backend(mossy.device) if backend is None else backend
        if backend is Backend.COMPILED:
            check_compiled_device(backend, mossy)
            drives = [self.drive_by_pair(mossy, name) for name, _ in self._populations()]
        else:
            u = self.drive(mossy)
            drives = [u[..., : self.n_granule].contiguous(), u[..., self.n_granule:].contiguous()]
        return torch.cat([neuron.model.run(u, neuron, self.dt_s, None, backend, record_margin=False)[0]
                          for u, (_, neuron) in zip(drives, self._populations())], dim=-1)


class PFTraces(NamedTuple):
    """The parallel-fibre traces of B swings, per population."""

    granule: torch.Tensor         # (B, T, n_gc) excitatory PF traces, contiguous
    stellate: torch.Tensor        # (B, T, n_sc) inhibitory PF traces, contiguous
    events: tuple[list[SpikeEvents], list[SpikeEvents]] | None
    """(granule, stellate) spikes as per-swing :class:`~cerebtorch.network.pf_traces.SpikeEvents`:
    on the compiled backend in spiking mode, None otherwise"""
