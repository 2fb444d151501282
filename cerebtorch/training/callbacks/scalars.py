"""Scalars of the throws, aggregated over the learners and the trials since the last point.

Tags (x axis: trial number). The outcome rates come first in TensorBoard's alphabetical order
(``accuracy/`` sorts before ``arm/``): ``accuracy/hit_rate`` (real target),
``accuracy/window_hit_rate`` (the learner's own window), ``accuracy/too_high_rate``,
``accuracy/too_low_rate``, ``accuracy/short_rate`` (lands before the wall),
``accuracy/away_rate`` (never gets there), and ``accuracy/hit_rate/target_<h>m`` per target height
when there are several (``config.targets``). ``throw/height_at_wall_m`` (mean) and
``throw/height_at_wall_sd_m`` are over the throws that reached the wall (hit, too high, too low;
a short or away throw has no height, and none is averaged in as 0 m; an interval without one logs
neither). Then ``window/half_width_m``, ``arm/gain_alpha_per_s``, ``arm/gain_level``,
``release/time_mean_ms``, ``release/time_sd_ms`` (sd over the trials, mean over learners) and
``pc/rate_hz/<j>_<cell>`` per Purkinje cell of the last trial (learners with spikes). Dropped
learners are left out. Every value goes to every logger (:mod:`.loggers`).
"""

from __future__ import annotations

import torch

from cerebtorch.physics.target import Outcome
from cerebtorch.training.callbacks.base import EveryNTrials
from cerebtorch.training.callbacks.loggers import log_metrics

REACHED_WALL = (int(Outcome.HIT), int(Outcome.TOO_HIGH), int(Outcome.TOO_LOW))


class ThrowScalars(EveryNTrials):
    """Throw, window, arm, release and Purkinje-rate scalars every ``every_n_trials`` trials."""

    def __init__(self, every_n_trials: int = 10):
        """
        Args:
            every_n_trials: logging interval (trials); each point aggregates the trials since the last.
        """
        super().__init__(every_n_trials)
        self._pending = []

    def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx) -> None:
        if module.last_result is None:
            return
        self._pending.append(module.last_result)
        step = self.due(module)
        if step is None:
            return
        results, self._pending = self._pending, []
        if not trainer.loggers:
            return
        state = module.learner_state()          # a collective: on every rank
        if trainer.is_global_zero:
            log_metrics(trainer, throw_scalars(results, state, module.config, module.task.learner.cell_names()), step)


def throw_scalars(results: list, state, config, cell_names: list[str]) -> dict[str, torch.Tensor]:
    """``{tag: value}`` over ``results`` (the whole run's TrialResults since the last point) and
    ``state`` (:class:`~cerebtorch.training.lit_module.LearnerState`), the active learners only."""
    active = state.active
    stack = lambda name: torch.stack([getattr(r, name).double().cpu()[active] for r in results])  # (n, B')
    release_ms = stack("release_time_s") * 1e3
    outcome = torch.stack([r.outcome.cpu()[active] for r in results])                              # (n, B')
    reached = torch.isin(outcome, torch.tensor(REACHED_WALL))
    height = stack("height_at_wall_m")[reached]         # throws that crossed the wall plane
    last = results[-1]
    scalars = {
        "accuracy/hit_rate": stack("hit").mean(), "accuracy/window_hit_rate": stack("window_hit").mean(),
        **{f"accuracy/{o.name.lower()}_rate": (outcome == int(o)).double().mean() for o in Outcome if o != Outcome.HIT},
    }
    if height.numel():
        scalars["throw/height_at_wall_m"] = height.mean()
        scalars["throw/height_at_wall_sd_m"] = height.std() if height.numel() > 1 else torch.tensor(0.0)
    scalars.update({
        "window/half_width_m": state.half_width_m[active].mean(),
        "arm/gain_alpha_per_s": state.alpha_per_s[active].mean(),
        "arm/gain_level": state.gain_level[active].double().mean(),
        "release/time_mean_ms": release_ms.mean(),
        "release/time_sd_ms": release_ms.std(0).mean() if release_ms.shape[1] > 0 and release_ms.shape[0] > 1
        else release_ms.std(),
    })
    targets = config.targets
    if targets.draws and last.target_height_m is not None:    # per slot; a range's named by its centre
        slots = targets.slot_of(stack("target_height_m"), config.target.height_m)
        hits = stack("hit")
        for k, h in enumerate(targets.slot_heights(config.target.height_m)):
            if bool((slots == k).any()):
                scalars[f"accuracy/hit_rate/target_{h:g}m"] = hits[slots == k].mean()
    if last.spikes is not None:
        rate_hz = last.spikes.cpu()[active].sum(1).double().mean(0) / (last.spikes.shape[1] * config.dt_s)
        for j, name in enumerate(cell_names):
            scalars[f"pc/rate_hz/{j}_{name}"] = rate_hz[j]
    return scalars
