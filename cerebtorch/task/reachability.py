"""Which release times hit: the exact good window of a configuration's swing, and a warning for a
target that no release of the initial swing can hit."""

from __future__ import annotations

import dataclasses

from cerebtorch.physics.window import release_window as swing_window
from cerebtorch.task.config import ThrowingConfig
from cerebtorch.task.targets import aimed_heights


def release_window(config: ThrowingConfig, alpha_per_s: float, height_m: float | None = None):
    """The exact good release window (:class:`~cerebtorch.physics.window.GoodWindow`) of this
    configuration's noise-free swing at gain ``alpha_per_s``, for a target centre ``height_m``
    (default ``target.height_m``), along whatever swing the config drives."""
    target = config.target if height_m is None else dataclasses.replace(config.target, height_m=height_m)
    return swing_window(config.swing, config.arm, alpha_per_s, target)


def reachability_warning(config: ThrowingConfig) -> str | None:
    """A message when the good release window at ``curriculum.alpha0_per_s`` is empty for a target
    the run aims at, else None.

    Uses the exact window (:func:`release_window`, about a second per height), so it is called once
    at the entry point rather than in ``__post_init__``.
    """
    alpha0 = config.curriculum.alpha0_per_s
    empty = [h for h in aimed_heights(config.targets, config.target.height_m)
             if not release_window(config, alpha0, h).intervals_s]
    if not empty:
        return None
    field = ("targets.range_m" if config.targets.is_range else
             "targets.heights_m" if config.targets.heights_m else "target.height_m")
    heights = ", ".join(f"{h:g}" for h in empty)
    return (f"no release time on the swing of gain curriculum.alpha0_per_s={alpha0:g} 1/s hits the target "
            f"at {field}={heights} m (target.distance_m={config.target.distance_m:g} m; the good window is "
            "empty); the run starts with every throw at that height missing")
