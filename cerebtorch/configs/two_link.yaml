# The throwing task with a two-link arm (shoulder + elbow; docs/extensions.md). The shoulder follows
# the paper's profile at the curriculum's gain; the elbow extends from -45 deg to 0 with the same
# gain and timing; torques by inverse dynamics. Both joints' state is on the mossy fibres.
model:
  n_learners: 16
  seed: 0
  n_trials: 1000
  config:
    arm:
      links:
        - {length_m: 0.25, mass_kg: 0.5}
        - {length_m: 0.25, mass_kg: 0.5}
    swing:
      class_path: cerebtorch.physics.swings.TwoLinkSwing
      init_args: {start_rad: -0.7853982, end_rad: 0.0, gain_ratio: 1.0, lag_s: 0.0}
    encoding:
      # ranges cover the swing at the initial gain alpha = 30 /s (and so every lower gain), the
      # elbow's with room for a wider swing (-90 deg)
      variables:
        - {name: theta, low: 0.0, high: 3.14159265}
        - {name: theta_dot, low: 0.0, high: 48.0}
        - {name: theta_ddot, low: -1100.0, high: 1100.0}
        - {name: torque, low: -105.0, high: 95.0}
        - {name: theta2, low: -1.6, high: 0.05}
        - {name: theta2_dot, low: 0.0, high: 30.0}
      granule_grids:          # the paper's 3680 granule cells on the shoulder, 600 on the elbow
        - {variables: [theta, theta_dot], shape: [32, 40]}
        - {variables: [theta, theta_ddot], shape: [24, 25]}
        - {variables: [theta_dot, theta_ddot], shape: [24, 25]}
        - {variables: [theta, torque], shape: [24, 25]}
        - {variables: [theta_dot, torque], shape: [24, 25]}
        - {variables: [theta2, theta2_dot], shape: [24, 25]}
      stellate_grids:
        - {variables: [theta, theta_dot], shape: [10, 12]}
        - {variables: [theta, theta_ddot], shape: [10, 12]}
        - {variables: [theta_dot, theta_ddot], shape: [10, 12]}
        - {variables: [theta, torque], shape: [10, 12]}
        - {variables: [theta_dot, torque], shape: [10, 12]}
        - {variables: [theta2, theta2_dot], shape: [10, 12]}
    learner:
      class_path: cerebtorch.learners.cerebellar.CerebellarParams
      init_args:
        # the paper's rule; the default rule (self-timed) needs no lead (docs/robustness.md)
        rule: {class_path: cerebtorch.learners.rules.AbPfLtpParams}
        purkinje:
          # the release command leads the release by 3 ms, cancelling the release PC's membrane lag;
          # without it the two-link learners drift late and lose the target (docs/extensions.md)
          release_ab_lead_s: 0.003
trainer:
  accelerator: cpu
  callbacks:                # what the run logs and saves (cerebtorch.training.callbacks)
    - {class_path: cerebtorch.training.callbacks.TrialProgress}     # the console bar in trials
    - {class_path: cerebtorch.training.callbacks.RunInfo}           # run_info.json: version, commit
    - {class_path: cerebtorch.training.callbacks.ThrowScalars, init_args: {every_n_trials: 10}}
    - {class_path: cerebtorch.training.callbacks.ReleaseDrift, init_args: {every_n_trials: 10}}
    - {class_path: cerebtorch.training.callbacks.Health, init_args: {every_n_trials: 10}}
    - {class_path: cerebtorch.training.callbacks.WeightHistograms, init_args: {every_n_trials: 100}}
    - {class_path: cerebtorch.training.callbacks.FigureImages, init_args: {every_n_trials: 250, learners: 64}}
    - {class_path: cerebtorch.training.callbacks.HParams}
    - {class_path: cerebtorch.training.callbacks.Snapshots, init_args: {learners: 64}}
    - {class_path: cerebtorch.training.callbacks.RunCheckpoint, init_args: {every_n_trials: 100}}
run:
  root: runs
  name: two_link
