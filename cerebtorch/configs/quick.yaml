# A minute on a laptop CPU: the paper model with 8 learners for 300 trials.
model:
  n_learners: 8
  seed: 0
  n_trials: 300
trainer:
  accelerator: cpu
  callbacks:                # what the run logs and saves (cerebtorch.training.callbacks)
    - {class_path: cerebtorch.training.callbacks.TrialProgress}     # the console bar in trials
    - {class_path: cerebtorch.training.callbacks.RunInfo}           # run_info.json: version, commit
    - {class_path: cerebtorch.training.callbacks.ThrowScalars, init_args: {every_n_trials: 10}}
    - {class_path: cerebtorch.training.callbacks.ReleaseDrift, init_args: {every_n_trials: 10}}
    - {class_path: cerebtorch.training.callbacks.Health, init_args: {every_n_trials: 10}}
    - {class_path: cerebtorch.training.callbacks.WeightHistograms, init_args: {every_n_trials: 50}}
    - {class_path: cerebtorch.training.callbacks.FigureImages, init_args: {every_n_trials: 100, learners: 64}}
    - {class_path: cerebtorch.training.callbacks.HParams}
    - {class_path: cerebtorch.training.callbacks.Snapshots, init_args: {learners: 64}}
    - {class_path: cerebtorch.training.callbacks.RunCheckpoint, init_args: {every_n_trials: 50}}
run:
  root: runs
  name: quick
