"""The hyper-parameter table in TensorBoard: every scalar of the config (``a.b.c``), B, the seed and
the trial count, with the run's final metrics ``final/hit_rate_last100`` (from trials.csv),
``final/gain_alpha_per_s`` and ``final/window_half_width_m`` (mean over the active learners)."""

from __future__ import annotations

import dataclasses

import pytorch_lightning as pl

from cerebtorch.runfiles.run import load_trials
from cerebtorch.training.callbacks.base import tensorboard

FINAL_METRICS = ("final/hit_rate_last100", "final/gain_alpha_per_s", "final/window_half_width_m")


class HParams(pl.Callback):
    """The hyper-parameter table at the start of a run and its final metrics at the end."""

    def on_train_start(self, trainer, module) -> None:
        if trainer.is_global_zero and trainer.logger is not None and int(module.task.trial_count) == 0:
            trainer.logger.log_hyperparams(
                {**flatten_config(module.config), "n_learners": module.n_learners, "seed": module.seed,
                 "n_trials": module.n_trials}, {name: 0.0 for name in FINAL_METRICS})

    def on_train_end(self, trainer, module) -> None:
        trial = int(module.task.trial_count)
        if trial < module.n_trials:
            return
        state = module.learner_state()          # a collective: on every rank
        tb = tensorboard(trainer)
        if not trainer.is_global_zero or tb is None:
            return
        df = load_trials(module.run_dir)
        last = df[df.trial >= df.trial.max() - 99]
        active = state.active
        for tag, value in zip(FINAL_METRICS, (last.hit.mean(), state.alpha_per_s[active].mean(),
                                              state.half_width_m[active].mean())):
            tb.add_scalar(tag, float(value), trial)
        tb.flush()


def flatten_config(obj, prefix: str = "") -> dict:
    """Dataclass tree -> flat ``{"a.b": value}`` of scalars for the hyper-parameter table."""
    out = {}
    if dataclasses.is_dataclass(obj):
        for f in dataclasses.fields(obj):
            out.update(flatten_config(getattr(obj, f.name), f"{prefix}{f.name}."))
    elif isinstance(obj, (bool, int, float, str)) or obj is None:
        out[prefix[:-1]] = "None" if obj is None else obj
    elif isinstance(obj, (tuple, list)) and all(isinstance(x, (int, float, str)) for x in obj):
        out[prefix[:-1]] = str(list(obj))
    elif isinstance(obj, (tuple, list)):
        out[prefix[:-1] + ".count"] = len(obj)
    return out
