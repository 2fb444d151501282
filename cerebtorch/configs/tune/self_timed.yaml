# A tune of the self-timed release rule, the default (cerebtorch study tune --spec tune/self_timed):
# its Pareto front of final hit rate (worst of the conditions) against trials to 50 % (median of
# them), over the defaults and two conditions that slow it most in the robustness study, on seeds
# the study does not use. 3 conditions x 8 learners x 300 trials an evaluation.
learners: 8
trials: 300
seed: 100
evaluations: 32
startup: 8
mechanism:
  learner.rule: {class_path: cerebtorch.learners.rules_self_timed.SelfTimedParams}
parameters:
  learner.rule.uncertainty_gain: {low: 8.0, high: 64.0, log: true}
  learner.rule.miss_uncertainty_gain: {low: 2.0, high: 32.0, log: true}
  learner.rule.teacher_mix: {low: 0.05, high: 0.8}
  learner.rule.rate: {low: 0.5, high: 6.0, log: true}
conditions:
  grid: robustness/default
  select: "defaults,tau_membrane_s x2,height_m=4"
objectives:
  final_hit: worst
  trials_to_50: median
