# label: AB LTP, no CF forgetting
# Comparison run 'no_cf_forgetting' (docs/comparators.md; all five: python -m cerebtorch.studies.compare).
# Ablation: AB-PF LTP from every throw; the CF error no longer discards a miss's learning.
# Same task, curriculum, trial budget and seeds (learner b: seed 0 + b) as the other four.
model:
  n_learners: 32
  seed: 0
  n_trials: 1000
  config:
    learner:
      class_path: cerebtorch.learners.cerebellar.CerebellarParams
      init_args:
        rule:
          class_path: cerebtorch.learners.rules.AbPfLtpParams
          init_args: {cf_forgets: false}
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
  root: runs/compare
  name: no_cf_forgetting
  figures: false
