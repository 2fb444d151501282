"""TensorBoard scalars of the throws, aggregated over the learners and the trials since the last point.

Tags (x axis: trial number): ``throw/hit_rate`` (real target), ``throw/window_hit_rate``,
``throw/too_high_rate``, ``throw/height_at_wall_m`` (mean) and ``throw/height_at_wall_sd_m``,
``window/half_width_m``, ``arm/gain_alpha_per_s``, ``arm/gain_level``, ``release/time_mean_ms``,
``release/time_sd_ms`` (sd over the trials, mean over learners), ``pc/rate_hz/<j>_<cell>`` per
Purkinje cell of the last trial (learners with spikes), and ``throw/hit_rate/target_<h>m`` per
target height when there are several (``config.targets``). Dropped learners are left out.
"""

from __future__ import annotations

import torch

from cerebtorch.training.callbacks.base import EveryNTrials, tensorboard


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
        tb = tensorboard(trainer)
        if tb is None:
            return
        state = module.learner_state()          # a collective: on every rank
        if not trainer.is_global_zero:
            return
        for tag, value in throw_scalars(results, state, module.config, module.task.learner.cell_names()).items():
            tb.add_scalar(tag, float(value), global_step=step)


def throw_scalars(results: list, state, config, cell_names: list[str]) -> dict[str, torch.Tensor]:
    """``{tag: value}`` over ``results`` (the whole run's TrialResults since the last point) and
    ``state`` (:class:`~cerebtorch.training.lit_module.LearnerState`), the active learners only."""
    active = state.active
    stack = lambda name: torch.stack([getattr(r, name).double().cpu()[active] for r in results])  # (n, B')
    release_ms = stack("release_time_s") * 1e3
    height = stack("height_at_wall_m")
    last = results[-1]
    scalars = {
        "throw/hit_rate": stack("hit").mean(), "throw/window_hit_rate": stack("window_hit").mean(),
        "throw/too_high_rate": stack("too_high").mean(), "throw/height_at_wall_m": height.mean(),
        "throw/height_at_wall_sd_m": height.std() if height.numel() > 1 else torch.tensor(0.0),
        "window/half_width_m": state.half_width_m[active].mean(),
        "arm/gain_alpha_per_s": state.alpha_per_s[active].mean(),
        "arm/gain_level": state.gain_level[active].double().mean(),
        "release/time_mean_ms": release_ms.mean(),
        "release/time_sd_ms": release_ms.std(0).mean() if release_ms.shape[1] > 0 and release_ms.shape[0] > 1
        else release_ms.std(),
    }
    targets = config.targets
    if targets.draws and last.target_height_m is not None:    # per slot; a range's named by its centre
        slots = targets.slot_of(stack("target_height_m"), config.target.height_m)
        hits = stack("hit")
        for k, h in enumerate(targets.slot_heights(config.target.height_m)):
            if bool((slots == k).any()):
                scalars[f"throw/hit_rate/target_{h:g}m"] = hits[slots == k].mean()
    if last.spikes is not None:
        rate_hz = last.spikes.cpu()[active].sum(1).double().mean(0) / (last.spikes.shape[1] * config.dt_s)
        for j, name in enumerate(cell_names):
            scalars[f"pc/rate_hz/{j}_{name}"] = rate_hz[j]
    return scalars
