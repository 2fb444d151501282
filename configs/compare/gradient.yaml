# Comparison run 'gradient' (docs/comparators.md; all five: python -m cerebtorch.studies.compare).
# Comparator: MLP release distribution trained with Adam through the arm and ballistics (told the miss distance: more than the CF).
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
      class_path: cerebtorch.learners.gradient.GradientParams
trainer:
  accelerator: cpu
  enable_progress_bar: false
run:
  root: runs/compare
  name: gradient
  figures: false
