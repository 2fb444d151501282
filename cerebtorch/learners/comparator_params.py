"""Hyper-parameters of the comparator learners (``config.learner`` = 'gradient' or 'reinforce').

Kept in the task layer so that :class:`cerebtorch.task.throwing.ThrowingConfig` can hold them
without importing the comparators; the comparators themselves live in :mod:`cerebtorch.learners`.
"""

from __future__ import annotations

from dataclasses import dataclass

from cerebtorch.validation import check_int, check_positive, check_range


@dataclass(frozen=True)
class ComparatorParams:
    """Shared by the gradient-trained and the REINFORCE comparators."""

    hidden: int = 32
    """hidden units of the MLP that scores each step of the swing from the arm state"""
    learning_rate: float = 0.03
    """Adam learning rate (0.03: the better of 0.01 and 0.03 for both comparators in a 300-trial
    pilot on 32 learners; see docs/comparators.md)"""
    init_scale: float = 4.0
    """sd of the first-layer weights at initialisation, times 1/sqrt(n_vars) (inputs are the mossy
    values scaled to [-1, 1]); large enough that the tanh units have kinks across the swing. The
    output layer starts at zero, so every comparator starts from uniform release, like the PC"""
    release_floor: float = 0.02
    """mixture weight of the uniform distribution in the release distribution,
    ``p = (1 - floor) softmax(logits) + floor / T`` (the cerebellar default
    ``purkinje.release_floor`` is 0.02 too)"""
    updates_per_trial: int = 1
    """optimiser steps per trial (one: one update per throw, the cerebellar model's budget)"""
    miss_scale_m: float = 3.0
    """gradient comparator: the squared miss is soft-saturated, ``(D tanh(d / D))^2`` with
    ``d = h - c`` and D this scale (m), so a ball that falls short (the unclipped parabola far
    below the ground) or flies away (counted at height 0) costs at most D^2 and keeps a finite,
    smooth gradient"""
    baseline_rate: float = 0.05
    """REINFORCE: rate of the per-learner running-mean baseline, ``b <- b + rate (r - b)``"""
    too_high_penalty: float = 0.0
    """REINFORCE: reward ``r = window_hit - too_high_penalty * too_high`` (0: the CF's hit/miss only)"""

    def __post_init__(self) -> None:
        check_int("comparator.hidden", self.hidden, 1, 4096)
        check_positive("comparator.learning_rate", self.learning_rate, upper=10.0)
        check_positive("comparator.init_scale", self.init_scale, upper=1000.0, allow_zero=True)
        check_range("comparator.release_floor", self.release_floor, 0.0, 1.0)
        check_int("comparator.updates_per_trial", self.updates_per_trial, 1, 1000)
        check_positive("comparator.miss_scale_m", self.miss_scale_m, upper=1000.0)
        check_range("comparator.baseline_rate", self.baseline_rate, 0.0, 1.0, lower_open=True)
        check_positive("comparator.too_high_penalty", self.too_high_penalty, upper=100.0, allow_zero=True)
