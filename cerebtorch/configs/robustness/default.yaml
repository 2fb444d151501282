# The robustness study's default grid (python -m cerebtorch.studies.robustness; docs/robustness.md):
# every release-PC and encoding parameter at x0.5 and x2, the release command's lead +-1 ms, the
# time step, target heights 2.0-4.0 m, and the heights and two-link configs without their lead.
# One parameter moves at a time; each condition runs for every mechanism listed.
learners: 16
trials: 1000
seed: 0
mechanisms:
  paper:                  # the paper's AB-LTP with the CF discarding a miss's learning
    learner.rule: {class_path: cerebtorch.learners.rules.AbPfLtpParams}
  matched:                # the release PC matches its own output to the kept release (docs/robustness.md)
    learner.rule: {class_path: cerebtorch.learners.rules_matched.MatchedParams}
  self_timed:             # the default: matching timed by the release spike, steps scaled by uncertainty
    learner.rule: {class_path: cerebtorch.learners.rules_self_timed.SelfTimedParams}
conditions:
  - name: defaults
  - scale:
      keys:
        - learner.purkinje.release_excitatory_gain
        - learner.purkinje.release_inhibitory_gain
        - learner.purkinje.release_bias
        - learner.purkinje.release_ab_sigma_s
        - learner.purkinje.neuron.tau_membrane_s
        - learner.purkinje.neuron.tau_threshold_s
        - encoding.trace_tau_s
        - learner.purkinje.release_noise_beta
        - learner.rule.release_rate_per_s
        - learner.purkinje.release_floor
      factors: [0.5, 2.0]
  - set: {learner.purkinje.release_ab_lead_s: [-0.001, 0.001]}
  - set: {dt_s: [0.00025, 0.0005, 0.002]}
  - name: dt 2 ms, state PCs' membrane 4 ms  # 2 ms steps do not resolve the state PCs' 2 ms membrane
    set: {dt_s: 0.002, learner.purkinje.state_neuron.tau_membrane_s: 0.004}
  - set: {target.height_m: [2.0, 2.5, 3.5, 4.0]}
  - config: heights
    set: {learner.purkinje.release_ab_lead_s: 0.0}
  - config: two_link
    set: {learner.purkinje.release_ab_lead_s: 0.0}
