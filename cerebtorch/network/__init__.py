"""The cerebellar network: the model in plain torch, one concept per module, and in
:mod:`cerebtorch.network.kernels` its compiled (numba) twins under the same module names.

- :mod:`~cerebtorch.network.neuron_model`: the neuron-model contract;
- :mod:`~cerebtorch.network.adaptive_threshold`: the adaptive-threshold neuron (every unit);
- :mod:`~cerebtorch.network.encoding`: the encoding's config (mossy variables, field grids);
- :mod:`~cerebtorch.network.receptive_fields`: mossy state -> granule and stellate drive;
- :mod:`~cerebtorch.network.mossy_fibres`: the encoder, drive -> spikes -> PF traces;
- :mod:`~cerebtorch.network.pf_traces`: the PF trace filter and spike lists;
- :mod:`~cerebtorch.network.purkinje`: the Purkinje layer's drive and spikes;
- :mod:`~cerebtorch.network.release`: the release command, distribution and sampling;
- :mod:`~cerebtorch.network.plasticity`: AB-PF LTP, CF-LTD and the CF gate;
- :mod:`~cerebtorch.network.backend`: which implementation runs, and the door to the kernels;
- :mod:`~cerebtorch.network.threads`: how many threads torch and the kernels use.
"""
