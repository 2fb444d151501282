# The robustness study's wide grid (cerebtorch study robustness --grid robustness/wide; docs/robustness.md):
# every release-PC, encoding and plasticity-rule parameter at four factors between x0.5 and x2 (not only
# the ends), pairs of the five parameters the default rule is most sensitive to changed together, the
# release command's lead +-1.5 ms, sensory and motor noise, the two-link arm and target heights 2-4 m.
# A rule's own parameters run only for the mechanism that has them.
learners: 16
trials: 1000
seed: 100                 # other seeds than the default grid's
mechanisms:
  paper:
    learner.rule: {class_path: cerebtorch.learners.rules.AbPfLtpParams}
  matched:
    learner.rule: {class_path: cerebtorch.learners.rules_matched.MatchedParams}
  self_timed:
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
        - learner.purkinje.neuron.threshold_jump
        - learner.purkinje.release_noise_beta
        - learner.purkinje.release_floor
        - learner.purkinje.ab_spontaneous
        - encoding.trace_tau_s
        - encoding.granule_width
        - encoding.stellate_width
        - encoding.granule_gain
        - encoding.stellate_gain
        - learner.rule.state_rate_per_s
        - learner.rule.inhibitory_rate_scale
      factors: [0.5, 0.71, 1.41, 2.0]
  - scale: {keys: [learner.rule.release_rate_per_s], factors: [0.5, 0.71, 1.41, 2.0]}
    mechanisms: [paper]
  - scale:
      keys: [learner.rule.rate, learner.rule.miss_rate, learner.rule.teacher_mix, learner.rule.excitability_rate,
             learner.rule.peak_margin]
      factors: [0.5, 0.71, 1.41, 2.0]
    mechanisms: [matched]
  - scale:
      keys: [learner.rule.rate, learner.rule.uncertainty_gain, learner.rule.miss_rate,
             learner.rule.miss_uncertainty_gain, learner.rule.teacher_sigma_s, learner.rule.teacher_mix,
             learner.rule.headroom_nats, learner.rule.cap_nats, learner.rule.excitability_rate]
      factors: [0.5, 0.71, 1.41, 2.0]
    mechanisms: [self_timed]
  # pairs of the five parameters the default rule's speed is most sensitive to (trials to 50 % on the
  # single-parameter scan), each changed by x0.5 or x2 together
  - name: "granule_width x0.5, tau_membrane_s x0.5"
    set: {encoding.granule_width: 0.5, learner.purkinje.neuron.tau_membrane_s: 0.0025}
  - name: "granule_width x0.5, tau_membrane_s x2"
    set: {encoding.granule_width: 0.5, learner.purkinje.neuron.tau_membrane_s: 0.01}
  - name: "granule_width x2, tau_membrane_s x0.5"
    set: {encoding.granule_width: 2, learner.purkinje.neuron.tau_membrane_s: 0.0025}
  - name: "granule_width x2, tau_membrane_s x2"
    set: {encoding.granule_width: 2, learner.purkinje.neuron.tau_membrane_s: 0.01}
  - name: "granule_width x0.5, release_floor x0.5"
    set: {encoding.granule_width: 0.5, learner.purkinje.release_floor: 0.01}
  - name: "granule_width x0.5, release_floor x2"
    set: {encoding.granule_width: 0.5, learner.purkinje.release_floor: 0.04}
  - name: "granule_width x2, release_floor x0.5"
    set: {encoding.granule_width: 2, learner.purkinje.release_floor: 0.01}
  - name: "granule_width x2, release_floor x2"
    set: {encoding.granule_width: 2, learner.purkinje.release_floor: 0.04}
  - name: "granule_width x0.5, trace_tau_s x0.5"
    set: {encoding.granule_width: 0.5, encoding.trace_tau_s: 0.0025}
  - name: "granule_width x0.5, trace_tau_s x2"
    set: {encoding.granule_width: 0.5, encoding.trace_tau_s: 0.01}
  - name: "granule_width x2, trace_tau_s x0.5"
    set: {encoding.granule_width: 2, encoding.trace_tau_s: 0.0025}
  - name: "granule_width x2, trace_tau_s x2"
    set: {encoding.granule_width: 2, encoding.trace_tau_s: 0.01}
  - name: "granule_width x0.5, release_noise_beta x0.5"
    set: {encoding.granule_width: 0.5, learner.purkinje.release_noise_beta: 0.025}
  - name: "granule_width x0.5, release_noise_beta x2"
    set: {encoding.granule_width: 0.5, learner.purkinje.release_noise_beta: 0.1}
  - name: "granule_width x2, release_noise_beta x0.5"
    set: {encoding.granule_width: 2, learner.purkinje.release_noise_beta: 0.025}
  - name: "granule_width x2, release_noise_beta x2"
    set: {encoding.granule_width: 2, learner.purkinje.release_noise_beta: 0.1}
  - name: "tau_membrane_s x0.5, release_floor x0.5"
    set: {learner.purkinje.neuron.tau_membrane_s: 0.0025, learner.purkinje.release_floor: 0.01}
  - name: "tau_membrane_s x0.5, release_floor x2"
    set: {learner.purkinje.neuron.tau_membrane_s: 0.0025, learner.purkinje.release_floor: 0.04}
  - name: "tau_membrane_s x2, release_floor x0.5"
    set: {learner.purkinje.neuron.tau_membrane_s: 0.01, learner.purkinje.release_floor: 0.01}
  - name: "tau_membrane_s x2, release_floor x2"
    set: {learner.purkinje.neuron.tau_membrane_s: 0.01, learner.purkinje.release_floor: 0.04}
  - name: "tau_membrane_s x0.5, trace_tau_s x0.5"
    set: {learner.purkinje.neuron.tau_membrane_s: 0.0025, encoding.trace_tau_s: 0.0025}
  - name: "tau_membrane_s x0.5, trace_tau_s x2"
    set: {learner.purkinje.neuron.tau_membrane_s: 0.0025, encoding.trace_tau_s: 0.01}
  - name: "tau_membrane_s x2, trace_tau_s x0.5"
    set: {learner.purkinje.neuron.tau_membrane_s: 0.01, encoding.trace_tau_s: 0.0025}
  - name: "tau_membrane_s x2, trace_tau_s x2"
    set: {learner.purkinje.neuron.tau_membrane_s: 0.01, encoding.trace_tau_s: 0.01}
  - name: "tau_membrane_s x0.5, release_noise_beta x0.5"
    set: {learner.purkinje.neuron.tau_membrane_s: 0.0025, learner.purkinje.release_noise_beta: 0.025}
  - name: "tau_membrane_s x0.5, release_noise_beta x2"
    set: {learner.purkinje.neuron.tau_membrane_s: 0.0025, learner.purkinje.release_noise_beta: 0.1}
  - name: "tau_membrane_s x2, release_noise_beta x0.5"
    set: {learner.purkinje.neuron.tau_membrane_s: 0.01, learner.purkinje.release_noise_beta: 0.025}
  - name: "tau_membrane_s x2, release_noise_beta x2"
    set: {learner.purkinje.neuron.tau_membrane_s: 0.01, learner.purkinje.release_noise_beta: 0.1}
  - name: "release_floor x0.5, trace_tau_s x0.5"
    set: {learner.purkinje.release_floor: 0.01, encoding.trace_tau_s: 0.0025}
  - name: "release_floor x0.5, trace_tau_s x2"
    set: {learner.purkinje.release_floor: 0.01, encoding.trace_tau_s: 0.01}
  - name: "release_floor x2, trace_tau_s x0.5"
    set: {learner.purkinje.release_floor: 0.04, encoding.trace_tau_s: 0.0025}
  - name: "release_floor x2, trace_tau_s x2"
    set: {learner.purkinje.release_floor: 0.04, encoding.trace_tau_s: 0.01}
  - name: "release_floor x0.5, release_noise_beta x0.5"
    set: {learner.purkinje.release_floor: 0.01, learner.purkinje.release_noise_beta: 0.025}
  - name: "release_floor x0.5, release_noise_beta x2"
    set: {learner.purkinje.release_floor: 0.01, learner.purkinje.release_noise_beta: 0.1}
  - name: "release_floor x2, release_noise_beta x0.5"
    set: {learner.purkinje.release_floor: 0.04, learner.purkinje.release_noise_beta: 0.025}
  - name: "release_floor x2, release_noise_beta x2"
    set: {learner.purkinje.release_floor: 0.04, learner.purkinje.release_noise_beta: 0.1}
  - name: "trace_tau_s x0.5, release_noise_beta x0.5"
    set: {encoding.trace_tau_s: 0.0025, learner.purkinje.release_noise_beta: 0.025}
  - name: "trace_tau_s x0.5, release_noise_beta x2"
    set: {encoding.trace_tau_s: 0.0025, learner.purkinje.release_noise_beta: 0.1}
  - name: "trace_tau_s x2, release_noise_beta x0.5"
    set: {encoding.trace_tau_s: 0.01, learner.purkinje.release_noise_beta: 0.025}
  - name: "trace_tau_s x2, release_noise_beta x2"
    set: {encoding.trace_tau_s: 0.01, learner.purkinje.release_noise_beta: 0.1}
  - set: {learner.purkinje.release_ab_lead_s: [-0.0015, 0.0015]}
  - set: {noise.sensory_sd: [0.01]}
  - set: {noise.motor_sd_nm: [1.0]}
  - set: {target.height_m: [2.0, 2.5, 3.5, 4.0]}
  - config: heights
    set: {learner.purkinje.release_ab_lead_s: 0.0}
  - config: two_link
    set: {learner.purkinje.release_ab_lead_s: 0.0}
