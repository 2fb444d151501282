# label: cerebellum, self-timed release rule (the default)
# Comparison run 'self_timed' (docs/comparators.md; all of them: cerebtorch compare).
# The cerebellar learner with the library's default release rule (docs/robustness.md): the release PC matches its
# own output to a teacher timed by its release spike, in steps scaled by its uncertainty; CF LTD after a miss; an
# excitability that holds its peak below threshold.
# Same task, curriculum, trial budget and seeds (learner b: seed 0 + b) as the others.
model:
  n_learners: 32
  seed: 0
  n_trials: 1000
  config:
    learner:
      class_path: cerebtorch.learners.cerebellar.CerebellarParams
      init_args:
        rule: {class_path: cerebtorch.learners.rules_self_timed.SelfTimedParams}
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
  name: self_timed
  figures: false
