# The noisy soak (docs/reliability.md): 64 learners for 20,000 trials with sensory noise (sd 0.01
# of each mossy variable's range) and motor noise (1 N m per step): every learner's swing is
# re-encoded every trial (no cached swings). Run by:
#   SOAK_CONFIG=soak_noisy.yaml bash scripts/test.sh -m slow tests/reliability/test_soak.py -s
# or directly:      cerebtorch fit --config configs/soak_noisy.yaml
model:
  n_learners: 64
  seed: 1000
  n_trials: 20000
  on_nonfinite: drop_learner
  config:
    noise:
      sensory_sd: 0.01
      motor_sd_nm: 1.0
trainer:
  accelerator: cpu
  callbacks:                # what the run logs and saves (cerebtorch.training.callbacks)
    - {class_path: cerebtorch.training.callbacks.TrialProgress}     # the console bar in trials
    - {class_path: cerebtorch.training.callbacks.RunInfo}           # run_info.json: version, commit
    - {class_path: cerebtorch.training.callbacks.ThrowScalars, init_args: {every_n_trials: 100}}
    - {class_path: cerebtorch.training.callbacks.ReleaseDrift, init_args: {every_n_trials: 100}}
    - {class_path: cerebtorch.training.callbacks.Health, init_args: {every_n_trials: 100}}
    - {class_path: cerebtorch.training.callbacks.WeightHistograms, init_args: {every_n_trials: 5000}}
    - {class_path: cerebtorch.training.callbacks.FigureImages, init_args: {every_n_trials: 10000, learners: 8}}
    - {class_path: cerebtorch.training.callbacks.HParams}
    - {class_path: cerebtorch.training.callbacks.Snapshots, init_args: {learners: 8}}
    - {class_path: cerebtorch.training.callbacks.RunCheckpoint, init_args: {every_n_trials: 500}}
run:
  root: runs
  name: soak_noisy
  figures: true
