# Comparison run 'cerebellum' (docs/comparators.md; all five: python -m cerebtorch.studies.compare).
# The full model (AB-PF LTP, the CF discards a miss's learning): the reference.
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
trainer:
  accelerator: cpu
  enable_progress_bar: false
run:
  root: runs/compare
  name: cerebellum
  figures: false
