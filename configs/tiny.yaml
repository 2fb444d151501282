# Seconds: used by the tests and for smoke checks (2 learners, 12 trials).
model:
  n_learners: 2
  seed: 0
  n_trials: 12
  log_every_n_trials: 2
  histogram_every_n_trials: 4
  figure_every_n_trials: 6
  checkpoint_every_n_trials: 4
  snapshot_learners: 2
trainer:
  accelerator: cpu
  enable_progress_bar: false
run:
  root: runs
  name: tiny
  figures: false
