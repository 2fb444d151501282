"""The hyper-parameter table, written once at the end of a finished run with its real final metrics.

Columns (what tells runs apart, not the whole config): ``learner`` and every other plug-in chosen
in the config (``learner.rule``, ``swing``, ``learner.purkinje.neuron`` ... as class names),
``n_learners``, ``seed``, ``n_trials``, and each config scalar that differs from the default of the
same plug-ins (``a.b.c``). Metrics: ``final/hit_rate_last100`` (from trials.csv),
``final/gain_alpha_per_s`` and ``final/window_half_width_m`` (mean over the active learners).

Nothing is logged at the start: a placeholder metric would be drawn as a curve from 0 to the real
value. An interrupted run logs its table when it is resumed and finishes. Every logger gets
``log_hyperparams(params)`` and the metrics through ``log_metrics`` at the last trial (one point,
x = the trial count); a TensorBoard logger also gets the HPARAMS tab's summaries, naming those
metrics (Lightning's ``log_hyperparams(params, metrics)`` would draw them at step 0 instead).
"""

from __future__ import annotations

import dataclasses

import pytorch_lightning as pl
from pytorch_lightning.loggers import TensorBoardLogger
from torch.utils.tensorboard.summary import hparams

from cerebtorch.plugins import is_plugin
from cerebtorch.runfiles.run import load_trials
from cerebtorch.task.config import ThrowingConfig

FINAL_METRICS = ("final/hit_rate_last100", "final/gain_alpha_per_s", "final/window_half_width_m")


class HParams(pl.Callback):
    """The hyper-parameter table and the final metrics, at the end of a finished run."""

    def on_train_end(self, trainer, module) -> None:
        trial = int(module.task.trial_count)
        if trial < module.n_trials or not trainer.loggers:
            return
        state = module.learner_state()          # a collective: on every rank
        if not trainer.is_global_zero:
            return
        df = load_trials(module.run_dir)
        last = df[df.trial >= df.trial.max() - 99]
        active = state.active
        metrics = dict(zip(FINAL_METRICS, (float(last.hit.mean()), float(state.alpha_per_s[active].mean()),
                                           float(state.half_width_m[active].mean()))))
        params = {**run_columns(module.config), "n_learners": module.n_learners, "seed": module.seed,
                  "n_trials": module.n_trials}
        for logger in trainer.loggers:
            logger.log_hyperparams(params)
            logger.log_metrics(metrics, step=trial)
            if isinstance(logger, TensorBoardLogger):
                writer = logger.experiment._get_file_writer()   # as TensorBoardLogger.log_hyperparams does
                for summary in hparams(params, metrics):
                    writer.add_summary(summary)
            logger.save()


def run_columns(config: ThrowingConfig) -> dict:
    """The plug-ins chosen (class names) and the config scalars that differ from their defaults."""
    return {**plugin_classes(config), **changed_scalars(config, ThrowingConfig())}


def plugin_classes(obj, prefix: str = "") -> dict:
    """``{"learner": "CerebellarParams", "learner.rule": "AbPfLtpParams", ...}``: every plug-in's
    class in the tree."""
    out = {}
    if dataclasses.is_dataclass(obj):
        if prefix and is_plugin(type(obj)):
            out[prefix[:-1]] = type(obj).__name__
        for f in dataclasses.fields(obj):
            out.update(plugin_classes(getattr(obj, f.name), f"{prefix}{f.name}."))
    return out


def changed_scalars(value, default, prefix: str = "") -> dict:
    """Flat scalars of ``value`` that differ from ``default`` (its counterpart in the default config);
    where ``value`` holds another plug-in than ``default``, it is compared with that plug-in's own
    defaults. Compared field by field, so no mixed config is ever built (and validated)."""
    if dataclasses.is_dataclass(value):
        if type(value) is not type(default):
            default = type(value)()
        out = {}
        for f in dataclasses.fields(value):
            out.update(changed_scalars(getattr(value, f.name), getattr(default, f.name), f"{prefix}{f.name}."))
        return out
    mine, theirs = flatten_config(value, prefix), flatten_config(default, prefix)
    return {k: v for k, v in mine.items() if theirs.get(k, _MISSING) != v}


_MISSING = object()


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
