# Seconds: used by the tests and for smoke checks (2 learners, 12 trials).
model:
  n_learners: 2
  seed: 0
  n_trials: 12
trainer:
  accelerator: cpu
  callbacks:                # what the run logs and saves (cerebtorch.training.callbacks)
    - {class_path: cerebtorch.training.callbacks.TrialProgress}     # the console bar in trials
    - {class_path: cerebtorch.training.callbacks.RunInfo}           # run_info.json: version, commit
    - {class_path: cerebtorch.training.callbacks.ThrowScalars, init_args: {every_n_trials: 2}}
    - {class_path: cerebtorch.training.callbacks.ReleaseDrift, init_args: {every_n_trials: 2}}
    - {class_path: cerebtorch.training.callbacks.Health, init_args: {every_n_trials: 2}}
    - {class_path: cerebtorch.training.callbacks.WeightHistograms, init_args: {every_n_trials: 4}}
    - {class_path: cerebtorch.training.callbacks.FigureImages, init_args: {every_n_trials: 6, learners: 2}}
    - {class_path: cerebtorch.training.callbacks.HParams}
    - {class_path: cerebtorch.training.callbacks.Snapshots, init_args: {learners: 2}}
    - {class_path: cerebtorch.training.callbacks.RunCheckpoint, init_args: {every_n_trials: 4}}
run:
  root: runs
  name: tiny
  figures: false
