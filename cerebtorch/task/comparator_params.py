"""Hyper-parameters of the comparator learners (``config.learner`` = 'gradient' or 'reinforce').

Kept in the task layer so that :class:`cerebtorch.task.throwing.ThrowingConfig` can hold them
without importing the comparators; the comparators themselves live in :mod:`cerebtorch.comparators`.
"""

from __future__ import annotations

from dataclasses import dataclass

from cerebtorch.validation import check_int, check_positive


@dataclass(frozen=True)
class ComparatorParams:
    """Shared by the gradient-trained and the REINFORCE comparators."""

    hidden: int = 32
    """hidden units of the MLP that scores each step of the swing from the arm state"""
    learning_rate: float = 0.01
    """Adam learning rate"""

    def __post_init__(self) -> None:
        check_int("comparator.hidden", self.hidden, 1, 4096)
        check_positive("comparator.learning_rate", self.learning_rate, upper=10.0)
