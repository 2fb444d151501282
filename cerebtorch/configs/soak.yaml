# The soak (docs/reliability.md): 64 learners for 100,000 trials with noise on, checkpointing as
# it goes. Run by:  bash scripts/test.sh -m slow tests/reliability/test_soak.py
# or directly:      cerebtorch fit --config configs/soak.yaml
# Noise: release-timing jitter only. Sensory and motor noise re-encode every swing (no cached
# swings): measured 18.9 s per trial at B = 64 on this host, i.e. weeks for 100,000 trials.
model:
  n_learners: 64
  seed: 1000
  n_trials: 100000
  on_nonfinite: drop_learner
  config:
    noise:
      release_jitter_s: 0.002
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
  name: soak
  figures: true
