"""What passes between the task and a learner in one trial, and what a trial reports.

:class:`SwingBatch` is what a learner may observe of the arm before the release,
:class:`Feedback` what it is told after the throw (only the fields it ``observes``), and
:class:`TrialResult` is the trial's outcome for every learner, the rows of trials.csv.
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from cerebtorch.network.backend import row_threads


class SwingBatch:
    """This trial's swings: what a learner may observe of the arm before the release.

    ``mossy`` is built on first access where the task gives a builder instead of a tensor: a
    learner whose swings are all cached never reads it, and at one learner building it would be
    a noticeable part of a trial."""

    __slots__ = ("t_s", "alpha_per_s", "_mossy", "groups", "actual")

    def __init__(self, t_s: torch.Tensor, alpha_per_s: torch.Tensor, mossy, groups: list,
                 actual: torch.Tensor | None = None):
        self.t_s = t_s                    # (T,) float64, swing times
        self.alpha_per_s = alpha_per_s    # (B,) float64, each learner's torque gain
        self._mossy = mossy               # the tensor below, or a function of no arguments making it
        self.groups = groups              # [(key, learner indices)]: learners whose swings are identical;
        #                                   key None: a one-off (noisy) swing that must not be cached
        self.actual = actual              # (B, T + 1, 2 J) q, q̇ the arm really followed (motor noise), else None

    @property
    def mossy(self) -> torch.Tensor:
        """(B, T, n_vars) float64, mossy-fibre values along the swing."""
        if callable(self._mossy):
            self._mossy = self._mossy()
        return self._mossy

    def __repr__(self) -> str:
        return (f"SwingBatch(B={self.alpha_per_s.shape[0]}, T={self.t_s.shape[0]}, groups={len(self.groups)}, "
                f"motor noise={self.actual is not None})")


class Feedback(NamedTuple):
    """What the task tells a learner after its throw, (B,) each. A field the learner does not
    list in its ``observes`` is ``None``."""

    cf_error: torch.Tensor | None           # bool: outside the target window (the CF's signal)
    too_high: torch.Tensor | None           # bool: above the real target's top
    height_at_wall_m: torch.Tensor | None   # float64: where the ball crossed the wall (0: did not)
    window_centre_m: torch.Tensor | None    # float64: the target window's centre
    window_half_width_m: torch.Tensor | None  # float64: the window the throw was judged against


class TrialResult(NamedTuple):
    """One trial's outcome for every learner, each (B,) unless noted."""

    trial: int
    alpha_per_s: torch.Tensor
    gain_level: torch.Tensor
    release_step: torch.Tensor
    release_time_s: torch.Tensor
    release_theta_rad: torch.Tensor   # joint 1 (the shoulder of a two-link arm)
    release_theta_dot_rad_s: torch.Tensor
    height_at_wall_m: torch.Tensor
    outcome: torch.Tensor         # Outcome code against the real target
    hit: torch.Tensor             # real target hit
    too_high: torch.Tensor
    window_hit: torch.Tensor      # inside the learner's target window: learning kept
    window_half_width_m: torch.Tensor  # the window the throw was judged against
    spikes: torch.Tensor | None   # (B, T, n_cells) the learner's spikes this trial (spiking learners)
    active: torch.Tensor | None = None  # bool: learners still running after this trial (None: all)
    target_height_m: torch.Tensor | None = None  # float64: the target centre this trial aimed at
    release_probability: torch.Tensor | None = None  # (B, T) float64: the distribution the release was drawn from


NONFINITE_CHECKS = ("release probability", "state")
"""what the task checks for NaN/inf after each trial, in the order it checks them (an event's
``what``): the learner's release distribution, then its state and the throw"""


def rows_finite(x: torch.Tensor) -> torch.Tensor:
    """(..., n) -> (...,) bool: True where every element of the last dimension is finite.

    The same verdict as ``torch.isfinite(x).all(-1)``, for a real floating tensor in one pass
    instead of five (the largest magnitude is finite exactly when every element is: ``amax``
    propagates NaN), on the trial's serial path. Other tensors
    (integer, complex, 0-d, empty rows) take ``isfinite().all(-1)`` itself.
    """
    if not x.is_floating_point() or x.dim() == 0 or x.shape[-1] == 0:
        return torch.isfinite(x).all(-1)
    with row_threads(x.numel() // x.shape[-1]):              # elementwise, then along the rows
        return torch.isfinite(x.abs().amax(-1))


def active_mask(result: TrialResult) -> torch.Tensor:
    """(B,) bool: the learners of ``result`` still running after its trial (all of them where
    ``result.active`` is None); B is the result's own, also for a result gathered over processes."""
    return torch.ones_like(result.hit, dtype=torch.bool) if result.active is None else result.active


class NonFiniteError(RuntimeError):
    """A learner's state became NaN or infinite.

    Fields, so that callers need not read the message: ``learners`` (the task's learner numbers),
    ``trial``, ``what`` (the quantity that failed, e.g. "release probability") and
    ``no_learner_left`` (True when the error came because the last active learner failed, under
    ``on_nonfinite="drop_learner"``).
    """

    def __init__(self, message: str, learners: list[int], trial: int, what: str = "state",
                 no_learner_left: bool = False):
        super().__init__(message)
        self.learners, self.trial, self.what, self.no_learner_left = learners, trial, what, no_learner_left


class NonFiniteWarning(UserWarning):
    """A learner became non-finite and was dropped (the others go on)."""


class UnreachableTargetWarning(UserWarning):
    """No release time on the initial swing hits the target: the run can still learn to lower
    the gain, but the configuration is probably not what was meant."""
