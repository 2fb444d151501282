# Comparison run 'no_cf_forgetting' (docs/comparators.md; all five: python -m cerebtorch.studies.compare).
# Ablation: AB-PF LTP from every throw; the CF error no longer discards a miss's learning.
# Same task, curriculum, trial budget and seeds (learner b: seed 0 + b) as the other four.
model:
  n_learners: 32
  seed: 0
  n_trials: 1000
  log_every_n_trials: 10
  histogram_every_n_trials: 100
  figure_every_n_trials: 250
  checkpoint_every_n_trials: 100
  config:
    learner:
      class_path: cerebtorch.learners.cerebellar.CerebellarParams
      init_args:
        rule:
          class_path: cerebtorch.learners.rules.AbPfLtpParams
          init_args: {cf_forgets: false}
trainer:
  accelerator: cpu
  enable_progress_bar: false
run:
  root: runs/compare
  name: no_cf_forgetting
  figures: false
