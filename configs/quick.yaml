# A minute on a laptop CPU: the paper model with 8 learners for 300 trials.
model:
  n_learners: 8
  seed: 0
  n_trials: 300
  log_every_n_trials: 10
  histogram_every_n_trials: 50
  figure_every_n_trials: 100
  checkpoint_every_n_trials: 50
trainer:
  accelerator: cpu
run:
  root: runs
  name: quick
