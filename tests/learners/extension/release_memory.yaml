# A learner from outside the package, selected by its params class (tests/learners/test_extension.py).
model:
  n_learners: 4
  seed: 0
  n_trials: 150
  config:
    learner:
      class_path: release_memory.ReleaseMemoryParams
      init_args: {memory_rate: 0.3, spread_s: 0.004}
trainer:
  accelerator: cpu
  enable_progress_bar: false
  callbacks:
    - {class_path: cerebtorch.training.callbacks.RunCheckpoint, init_args: {every_n_trials: 50}}
run:
  root: runs
  name: release_memory
  figures: false
