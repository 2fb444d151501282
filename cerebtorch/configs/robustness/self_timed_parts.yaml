# What each part of the self-timed release rule buys (docs/robustness.md, "Why each part is there"):
# the rule, then the rule with one part turned off, on the defaults and on four conditions that
# stress the parts (a slower release membrane, a 4 m target, half the excitatory gain, the paper's
# time step halved).
learners: 16
trials: 1000
seed: 0
mechanisms:
  self_timed:
    learner.rule: {class_path: cerebtorch.learners.rules_self_timed.SelfTimedParams}
  no_uncertainty_step:    # every kept step at the base rate
    learner.rule: {class_path: cerebtorch.learners.rules_self_timed.SelfTimedParams, init_args: {uncertainty_gain: 0.0}}
  no_uncertainty_ltd:     # CF LTD at its base rate
    learner.rule: {class_path: cerebtorch.learners.rules_self_timed.SelfTimedParams, init_args: {miss_uncertainty_gain: 0.0}}
  no_cf_ltd:              # a miss only discards (the paper's CF)
    learner.rule: {class_path: cerebtorch.learners.rules_self_timed.SelfTimedParams, init_args: {miss_rate: 0.0, miss_uncertainty_gain: 0.0}}
  no_gated_teacher:       # the teacher is the kernel alone
    learner.rule: {class_path: cerebtorch.learners.rules_self_timed.SelfTimedParams, init_args: {teacher_mix: 1.0}}
  no_excitability:        # the release PC's bias stays as configured
    learner.rule: {class_path: cerebtorch.learners.rules_self_timed.SelfTimedParams, init_args: {excitability_rate: 0.0}}
  command_width_teacher:  # the teacher as wide as the AB's release command (2 ms)
    learner.rule: {class_path: cerebtorch.learners.rules_self_timed.SelfTimedParams, init_args: {teacher_sigma_s: 0.002}}
conditions:
  - name: defaults
  - set: {learner.purkinje.neuron.tau_membrane_s: [0.01]}
  - set: {target.height_m: [4.0]}
  - set: {learner.purkinje.release_excitatory_gain: [2.0]}
  - set: {dt_s: [0.0005]}
