# configs/tiny.yaml's model with the logging intervals changed and one callback that lives only here.
model:
  n_learners: 2
  seed: 0
  n_trials: 12
trainer:
  accelerator: cpu
  enable_progress_bar: false
  callbacks:
    - {class_path: cerebtorch.training.callbacks.ThrowScalars, init_args: {every_n_trials: 3}}
    - {class_path: cerebtorch.training.callbacks.ReleaseDrift, init_args: {every_n_trials: 3}}
    - {class_path: cerebtorch.training.callbacks.Health, init_args: {every_n_trials: 4}}
    - {class_path: cerebtorch.training.callbacks.WeightHistograms, init_args: {every_n_trials: 5}}
    - {class_path: cerebtorch.training.callbacks.FigureImages, init_args: {every_n_trials: 8, learners: 2}}
    - {class_path: cerebtorch.training.callbacks.HParams}
    - {class_path: cerebtorch.training.callbacks.Snapshots, init_args: {learners: 2}}
    - {class_path: cerebtorch.training.callbacks.RunCheckpoint, init_args: {every_n_trials: 5}}
    - {class_path: release_median.ReleaseMedian, init_args: {every_n_trials: 4}}
run:
  root: runs
  name: extra_scalar
  figures: false
