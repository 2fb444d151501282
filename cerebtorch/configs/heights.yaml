# Three target heights learned together (docs/extensions.md): every trial aims at 2, 3 or 4 m, drawn
# from each learner's own stream; each height keeps its own target window and torque gain. The
# target height is a mossy-fibre variable, and granule/stellate cells tuned to (height, theta) and
# (height, theta_dot) let the Purkinje cells learn height-specific release states.
# The release command leads the release by 2 ms: at 0 (the paper's value) the learners first learn
# the three heights and then lose them (docs/extensions.md).
# The same configuration as cerebtorch.studies.heights.heights_config(lead_s=0.002). It pins the paper's
# rule: the default rule (self-timed) needs no lead (docs/robustness.md covers 2-4 m targets with it).
model:
  n_learners: 16
  seed: 0
  n_trials: 1500
  config:
    targets:
      heights_m: [2.0, 3.0, 4.0]
      per: trial
    encoding:
      variables:
        - {name: theta, low: 0.0, high: 3.14159265}
        - {name: theta_dot, low: 0.0, high: 48.0}
        - {name: theta_ddot, low: -1100.0, high: 1100.0}
        - {name: torque, low: -95.0, high: 95.0}
        - {name: target_height, low: 1.5, high: 4.5}
      granule_grids:
        - {variables: [theta, theta_dot], shape: [32, 40]}
        - {variables: [theta, theta_ddot], shape: [24, 25]}
        - {variables: [theta_dot, theta_ddot], shape: [24, 25]}
        - {variables: [theta, torque], shape: [24, 25]}
        - {variables: [theta_dot, torque], shape: [24, 25]}
        - {variables: [target_height, theta], shape: [7, 60]}
        - {variables: [target_height, theta_dot], shape: [7, 60]}
      stellate_grids:
        - {variables: [theta, theta_dot], shape: [10, 12]}
        - {variables: [theta, theta_ddot], shape: [10, 12]}
        - {variables: [theta_dot, theta_ddot], shape: [10, 12]}
        - {variables: [theta, torque], shape: [10, 12]}
        - {variables: [theta_dot, torque], shape: [10, 12]}
        - {variables: [target_height, theta], shape: [7, 12]}
    learner:
      class_path: cerebtorch.learners.cerebellar.CerebellarParams
      init_args:
        rule: {class_path: cerebtorch.learners.rules.AbPfLtpParams}   # the paper's rule, which needs the lead
        purkinje:
          release_ab_lead_s: 0.002
trainer:
  accelerator: cpu
  callbacks:                # what the run logs and saves (cerebtorch.training.callbacks)
    - {class_path: cerebtorch.training.callbacks.TrialProgress}     # the console bar in trials
    - {class_path: cerebtorch.training.callbacks.RunInfo}           # run_info.json: version, commit
    - {class_path: cerebtorch.training.callbacks.ThrowScalars, init_args: {every_n_trials: 10}}
    - {class_path: cerebtorch.training.callbacks.ReleaseDrift, init_args: {every_n_trials: 10}}
    - {class_path: cerebtorch.training.callbacks.Health, init_args: {every_n_trials: 10}}
    - {class_path: cerebtorch.training.callbacks.WeightHistograms, init_args: {every_n_trials: 100}}
    - {class_path: cerebtorch.training.callbacks.FigureImages, init_args: {every_n_trials: 500, learners: 64}}
    - {class_path: cerebtorch.training.callbacks.HParams}
    - {class_path: cerebtorch.training.callbacks.Snapshots, init_args: {learners: 64}}
    - {class_path: cerebtorch.training.callbacks.RunCheckpoint, init_args: {every_n_trials: 100}}
run:
  root: runs
  name: heights
