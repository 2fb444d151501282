"""The compiled (numba) twins of the network's definitions, one module per definition, same stem.

Each module imports numpy, numba and :mod:`~cerebtorch.network.kernels.runtime` (and a sibling's
argument types) only: kernels take and return NumPy arrays, with their arguments grouped in
NamedTuples. The definitions reach them through :func:`cerebtorch.network.backend.kernels`, which
imports this package on first use; they hand over views of their tensors' memory.

Every kernel runs its reference's arithmetic in the arrays' dtype, and a test holds the two equal
(kernel: reference; test):

- ``adaptive_threshold.run``: :func:`~cerebtorch.network.adaptive_threshold.adaptive_threshold_step`, looped by :meth:`~cerebtorch.network.neuron_model.NeuronModel.reference_run`;
  ``tests/network/test_adaptive_threshold.py::test_compiled_run_equals_the_torch_loop``
- ``adaptive_threshold.cells_step``: ``adaptive_threshold.neuron_step``, the same step for one cell;
  ``tests/network/test_cell_step.py::test_row_step_is_the_scalar_neuron_step``
- ``adaptive_threshold.trace_step``: one step of :func:`~cerebtorch.network.pf_traces.exponential_filter`;
  ``tests/network/test_cell_step.py::test_trace_step_is_the_float64_filter_of_the_spikes``
- ``adaptive_threshold.settled_blocks``: each block's :meth:`~cerebtorch.network.neuron_model.NeuronModel.run` from the settled state;
  ``tests/network/test_purkinje.py::test_settled_blocks_kernel_equals_each_population_run_on_its_own``
- ``adaptive_threshold.swing_traces``: the neurons' run, :func:`~cerebtorch.network.pf_traces.exponential_filter`, :func:`~cerebtorch.network.pf_traces.spike_events`;
  ``tests/network/test_noisy_swings.py::test_fused_swing_kernel_equals_neurons_then_filter_then_spike_lists``
- ``adaptive_threshold.product_swing_spikes``: :meth:`~cerebtorch.network.receptive_fields.ReceptiveFields.product_drive` through the neurons' run;
  ``tests/network/test_field_swings.py::test_fused_product_kernel_equals_the_materialised_drive_through_the_swing_kernel``
- ``receptive_fields.pair_exponents``, ``receptive_fields.finish_fields``: :meth:`~cerebtorch.network.receptive_fields.ReceptiveFields.drive_by_pair` in torch ops;
  ``tests/network/test_noisy_swings.py::test_drive_by_pair_torch_ops_equal_the_compiled_kernel``
- ``receptive_fields.axis_exponents``: the torch expression in :meth:`~cerebtorch.network.receptive_fields.ReceptiveFields.product_factors`;
  ``tests/network/test_field_swings.py::test_axis_exponents_kernel_is_the_torch_expression``
- ``pf_traces.exponential_filter``: :func:`~cerebtorch.network.pf_traces.exponential_filter`;
  ``tests/network/test_mossy_fibres.py::test_exponential_filter_and_its_compiled_twin_equal_a_loop``
- ``pf_traces.trace_sums``: the sums of :func:`~cerebtorch.network.pf_traces.exponential_filter` of the spikes;
  ``tests/network/test_field_swings.py::test_trace_sums_from_spike_lists_are_the_sums_of_the_filtered_spikes``
- ``pf_traces.traces_at``: :func:`~cerebtorch.network.pf_traces.exponential_filter` of the spikes;
  ``tests/network/test_field_swings.py::test_one_off_swing_traces_are_its_filtered_spikes``
- ``purkinje.event_drive``: :func:`~cerebtorch.network.purkinje.purkinje_drive`;
  ``tests/network/test_event_drive.py::test_one_call_over_several_swings_is_each_learners_dense_product``
- ``purkinje.column_blocks``: slicing and ``torch.cat``;
  ``tests/network/test_purkinje.py::test_column_block_kernels_equal_slicing_and_cat``
- ``plasticity.ltp_commit``: :func:`~cerebtorch.network.plasticity.instar_update` and :func:`~cerebtorch.network.plasticity.commit`;
  ``tests/network/test_active_fibres.py::test_ltp_kernel_writes_only_kept_synapses_of_active_fibres``
- ``plasticity.all_finite``: ``torch.isfinite`` over each learner's weights;
  ``tests/network/test_plasticity.py::test_compiled_finite_check_is_torch_isfinite_per_learner``
- ``release_matching.membrane``: :func:`~cerebtorch.learners.release_matching.membrane_features`;
  ``tests/learners/test_self_timed_rule.py::test_the_compiled_membrane_filter_is_the_recursion``
- ``release_matching.learn``: :meth:`~cerebtorch.learners.rules_self_timed.SelfTimedRelease.errors`, the torch commit and the excitability step of the self-timed rule;
  ``tests/learners/test_self_timed_rule.py::test_the_compiled_commit_is_the_torch_path``

End to end, ``tests/task/test_throwing.py`` and ``tests/network/test_noisy_swings.py`` hold whole
trials on the compiled backend to the reference backend's, and ``tests/task/test_generic_path.py``
to the grouped one's.
"""

from cerebtorch.network.kernels import (adaptive_threshold, pf_traces, plasticity, purkinje, receptive_fields,
                                        release_matching, runtime)

__all__ = ["adaptive_threshold", "pf_traces", "plasticity", "purkinje", "receptive_fields", "release_matching",
           "runtime"]
