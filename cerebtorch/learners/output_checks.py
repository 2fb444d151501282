r"""What a learner returns, checked every trial: :func:`release_output` and :func:`check_distribution`.

The task relies on :meth:`~cerebtorch.learners.base.Learner.release_probability` returning a pair
``(p, context)`` with ``p`` a (B, T) float64 tensor whose rows are distributions over the swing's
T steps. A learner that breaks this would otherwise train to the end on a wrong distribution (a
row summing to 3 still gives a release time) or fail deep inside a callback. The checks here are
a handful of reductions per trial:

- **structure** (:func:`release_output`): a pair, its first element a tensor of shape (B, T)
  and dtype float64;
- **values** (:func:`check_distribution`), on the learners still running: no entry below 0, and
  :math:`|\sum_t p_{bt} - 1| \le` :data:`ROW_SUM_TOLERANCE` for every row ``b``.

Non-finite values are not checked here: the task's numerical guard sees them first and applies
``on_nonfinite`` (drop the learner, or stop). A violation raises :class:`LearnerOutputError`, a
:class:`~cerebtorch.validation.ConfigError` (``cerebtorch fit`` prints its one line and exits
2) naming the learner class, the check, the trial and the first learner that fails it.
"""

from __future__ import annotations

import torch

from cerebtorch.validation import ConfigError

ROW_SUM_TOLERANCE = 1e-6
"""largest allowed :math:`|\\sum_t p_{bt} - 1|` of a release distribution's row"""

EXPECTED_DTYPE = torch.float64
"""the dtype of a release distribution (the physics and the sampling are float64)"""


class LearnerOutputError(ConfigError):
    """A learner returned something the protocol does not allow (the message says what)."""


def _where(learner, trial: int | None) -> str:
    cls = type(learner)
    when = "for a snapshot" if trial is None else f"at trial {trial}"
    return f"learner {cls.__name__} ({cls.__module__}.{cls.__qualname__}): release_probability {when}"


def release_output(learner, batch, trial: int | None = None) -> tuple[torch.Tensor, object]:
    """``learner.release_probability(batch)``, refused unless it is a pair ``(p, context)`` with
    ``p`` (B, T) float64 (B the learner's ``n_learners``, T the swing's steps). ``trial`` names
    the trial in the message (None: a snapshot of the learners, outside a trial)."""
    out = learner.release_probability(batch)
    where = _where(learner, trial)
    if not isinstance(out, tuple) or len(out) != 2:
        got = (f"a {type(out).__name__}" if not isinstance(out, tuple)
               else f"a tuple of {len(out)}")
        raise LearnerOutputError(f"{where} returned {got}, not the pair (probabilities, context) the "
                                 "protocol asks for (return (p, None) when there is no context)")
    probs, context = out
    if not isinstance(probs, torch.Tensor):
        raise LearnerOutputError(f"{where}: the probabilities are a {type(probs).__name__}, not a tensor")
    expected = (learner.n_learners, batch.t_s.shape[0])
    if tuple(probs.shape) != expected:
        raise LearnerOutputError(f"{where}: shape {tuple(probs.shape)}, expected (B, T) = {expected} "
                                 "(one row per learner, one entry per time step of the swing)")
    if probs.dtype != EXPECTED_DTYPE:
        raise LearnerOutputError(f"{where}: dtype {probs.dtype}, expected {EXPECTED_DTYPE} "
                                 "(convert with p.to(torch.float64) before normalising)")
    return probs, context


def check_distribution(learner, probs: torch.Tensor, active: torch.Tensor | None, trial: int) -> None:
    """Refuse rows of ``probs`` (B, T) with a negative entry or a sum away from 1 by more than
    :data:`ROW_SUM_TOLERANCE`, among the ``active`` (B,) learners (None: all). Non-finite rows
    are the numerical guard's and are skipped here."""
    lowest = probs.amin(-1)                                              # (B,)
    total = probs.sum(-1)                                                # (B,)
    negative = lowest < 0
    off = (total - 1.0).abs() > ROW_SUM_TOLERANCE
    bad = (negative | off) & torch.isfinite(total)
    if active is not None:
        bad = bad & active.to(bad.device)
    if not bool(bad.any()):                                              # the one sync of a good trial
        return
    where = _where(learner, trial)
    if bool((negative & bad).any()):
        b = int((negative & bad).nonzero()[0])
        n = int((negative & bad).sum())
        raise LearnerOutputError(f"{where}: learner {b}'s distribution has a negative entry "
                                 f"({float(lowest[b]):.6g}); probabilities must be >= 0"
                                 f"{_others(n)}")
    b = int(bad.nonzero()[0])
    n = int(bad.sum())
    raise LearnerOutputError(f"{where}: learner {b}'s distribution sums to {float(total[b]):.6g}, not 1 "
                             f"(tolerance {ROW_SUM_TOLERANCE:g}; normalise each row){_others(n)}")


def _others(n: int) -> str:
    return "" if n <= 1 else f" ({n - 1} other learner(s) too)"
