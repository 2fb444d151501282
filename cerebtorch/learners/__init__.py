"""Learners: what chooses the release and learns from the throw, all behind one protocol
(:mod:`cerebtorch.learners.base`).

- :mod:`~cerebtorch.learners.cerebellar` (``CerebellarParams``): the paper's model; its plasticity
  rule is a plug-in (:mod:`~cerebtorch.learners.rules`: ``AbPfLtpParams``, the paper's, with
  ``cf_forgets: false`` an ablation; ``CfLtdParams``, the classic Marr-Albus ablation).
- :mod:`~cerebtorch.learners.gradient` (``GradientParams``): an MLP release distribution trained
  by backpropagation through the arm and ballistics; told the miss distance (more than the CF).
- :mod:`~cerebtorch.learners.reinforce` (``ReinforceParams``): the same MLP, REINFORCE with a
  baseline; told only the CF error and too-high.
- :mod:`~cerebtorch.learners.surrogate` (``SurrogateParams``) and
  :mod:`~cerebtorch.learners.surrogate_cf` (``SurrogateCfParams``): the cerebellar learner's
  spiking release PC trained end to end by backpropagation through time with a surrogate spike
  derivative, told the miss distance, or only the CF error and too-high (a score-function estimator).
- the cerebellar learner's ``rule`` also selects :mod:`~cerebtorch.learners.rules_matched`
  (``MatchedParams``), the release rule that holds across settings (docs/robustness.md).

A config selects one by its params class, ``learner: {class_path: ..., init_args: {...}}``; a
learner of your own is one file with a params subclass and its module (docs/extending.md).
"""
