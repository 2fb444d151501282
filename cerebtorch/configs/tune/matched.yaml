# A tune of the matched release rule's three rates (cerebtorch study tune --spec tune/matched):
# its Pareto front of final hit rate (worst of the conditions) against trials to 50 % (median of
# them), over the defaults and two conditions where the rule is weakest (docs/robustness.md), on
# seeds the robustness study does not use. 3 conditions x 8 learners x 300 trials an evaluation.
learners: 8
trials: 300
seed: 100
evaluations: 32
startup: 8
mechanism:
  learner.rule: {class_path: cerebtorch.learners.rules_matched.MatchedParams}
parameters:
  learner.rule.rate: {low: 1.0, high: 8.0, log: true}
  learner.rule.miss_rate: {low: 0.25, high: 6.0, log: true}
  learner.rule.teacher_mix: {low: 0.05, high: 0.95}
conditions:
  grid: robustness/default
  select: "defaults,release_ab_lead_s=-0.001,height_m=4"
objectives:
  final_hit: worst
  trials_to_50: median
