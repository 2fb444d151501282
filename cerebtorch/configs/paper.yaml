# The paper's settings: 6 Purkinje cells, 4280 parallel fibres, 1 ms steps, 1000 trials,
# torque gain 30 /s lowered 5 % after each too-high throw, target window that shrinks on a hit and
# grows 10 % on a miss. 32 independent learners (seeds 0..31) so the statistics come from one run.
model:
  n_learners: 32
  seed: 0
  n_trials: 1000
  config:
    dt_s: 0.001
    learner:                    # the paper's learner and rule, pinned (they are also the defaults)
      class_path: cerebtorch.learners.cerebellar.CerebellarParams
      init_args:
        rule: {class_path: cerebtorch.learners.rules.AbPfLtpParams}
    curriculum:
      alpha0_per_s: 30.0
      gain_factor: 0.95
      initial_half_width_m: 2.5
      shrink_factor: 0.9
      growth_factor: 1.1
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
  name: paper
