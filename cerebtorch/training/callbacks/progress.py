"""The console while a run trains: one bar in trials, ``trial 450/1000 · hit 0.85 · α 18.0``.

:class:`TrialProgress` takes the place of Lightning's bar (which counts "batches" of an "epoch"
and shows ``v_num``): at ``setup`` it disables the Trainer's own progress bar through its API
(``ProgressBar.disable``), so ``trainer.enable_progress_bar`` stays the one switch (false: no bar
at all). ``hit`` is the real-target hit rate over the last ``hit_trials`` trials and ``α`` the
mean torque gain (1/s) of the last trial, both over the active learners. On a terminal the bar
redraws in place (stderr); into a file or pipe it prints a plain line every tenth of the run.

A resumed run that had already finished says so and trains nothing. Lightning's messages that do
not apply to this trainer are dropped where they are logged (:func:`quiet_lightning`), one by its
exact text each; every other warning and message still shows.
"""

from __future__ import annotations

import logging
import sys
import time
import warnings
from collections import deque

import pytorch_lightning as pl
from tqdm import tqdm

from cerebtorch.training.callbacks.base import callback_field
from cerebtorch.validation import check_int, check_range
from cerebtorch.task.batch import active_mask

LIGHTNING_NOISE = (
    "💡 Tip:",                              # advertisements for Lightning's cloud services
    "`Trainer.fit` stopped: `max_epochs=",  # the run stops at its own trial count (or a signal)
)
"""Starts of the Lightning info messages dropped (logger ``pytorch_lightning.utilities.rank_zero``)"""


class _DropMessages(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return not str(record.getMessage()).startswith(LIGHTNING_NOISE)


_FILTER = _DropMessages()


def quiet_lightning() -> None:
    """Drop :data:`LIGHTNING_NOISE` and Lightning's own use of a torch API torch deprecated
    (``isinstance(treespec, LeafSpec)`` in ``pytorch_lightning.utilities._pytree``, which a user
    cannot act on). Idempotent; called when a :class:`TrialProgress` is made (before the Trainer
    prints its tips) and again at ``setup`` (the CLI builds the callbacks inside a
    ``warnings.catch_warnings`` block, which restores the warning filters when it ends)."""
    for name in ("pytorch_lightning.utilities.rank_zero", "lightning.pytorch.utilities.rank_zero"):
        logger = logging.getLogger(name)
        if _FILTER not in logger.filters:
            logger.addFilter(_FILTER)
    warnings.filterwarnings("ignore", message=r"`isinstance\(treespec, LeafSpec\)` is deprecated",
                            module=r"(pytorch_lightning|lightning\.pytorch)\.utilities\._pytree")


class TrialProgress(pl.Callback):
    """A progress bar in trials with the hit rate and the torque gain (rank 0)."""

    def __init__(self, hit_trials: int = 100, refresh_s: float = 0.5):
        """
        Args:
            hit_trials: the hit rate shown is over this many latest trials.
            refresh_s: least time between two redraws on a terminal (s).
        """
        check_int(callback_field(self, "hit_trials"), hit_trials, 1, 10_000_000)
        check_range(callback_field(self, "refresh_s"), refresh_s, 0.0, 3600.0)
        self.hit_trials, self.refresh_s = hit_trials, refresh_s
        self.enabled = True
        self.already_finished = False
        """True when the run resumed had done all its trials already (nothing was trained)"""
        self._hits: deque[float] = deque(maxlen=hit_trials)
        self._bar: tqdm | None = None
        self._next_line = 0
        self._start_time = self._described_at = 0.0
        quiet_lightning()

    def setup(self, trainer, module, stage: str) -> None:
        quiet_lightning()
        lightning_bar = trainer.progress_bar_callback
        self.enabled = lightning_bar is not None and trainer.is_global_zero
        if lightning_bar is not None:
            lightning_bar.disable()

    def on_train_start(self, trainer, module) -> None:
        start = int(module.task.trial_count)
        self.already_finished = start >= module.n_trials
        if not trainer.is_global_zero:
            return
        if self.already_finished:
            print(f"cerebtorch fit: this run has already done its {module.n_trials} trials (its checkpoint is at "
                  f"trial {start}); nothing to train. To train it further, resume with a larger "
                  f"--model.n_trials", file=sys.stderr)
            return
        if not self.enabled:
            return
        self._start_time = time.monotonic()
        self._next_line = start + max(1, module.n_trials // 10)
        if sys.stderr.isatty():
            self._bar = tqdm(total=module.n_trials, initial=start, file=sys.stderr, dynamic_ncols=True,
                             mininterval=self.refresh_s, smoothing=0.1, unit="trial", leave=True,
                             bar_format="{desc} {bar:24} {elapsed}<{remaining}, {rate_fmt}")
            self._bar.set_description_str(self.line(start, module.n_trials, None, None), refresh=False)

    def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx) -> None:
        result = module.last_result
        if result is None or not self.enabled:
            return
        active = active_mask(result)
        self._hits.append(float(result.hit.cpu()[active.cpu()].double().mean()) if bool(active.any()) else 0.0)
        done = result.trial + 1
        if self._bar is not None:
            now = time.monotonic()
            if now - self._described_at >= self.refresh_s or done == module.n_trials:
                self._described_at = now
                self._bar.set_description_str(self.line(done, module.n_trials, self._hit_rate(),
                                                        _mean_alpha(result, active)), refresh=False)
            self._bar.update(1)
        elif done >= self._next_line or done == module.n_trials:
            self._next_line = done + max(1, module.n_trials // 10)
            print(f"{self.line(done, module.n_trials, self._hit_rate(), _mean_alpha(result, active))} · "
                  f"{time.monotonic() - self._start_time:.0f} s", file=sys.stderr, flush=True)

    def _hit_rate(self) -> float:
        return sum(self._hits) / max(len(self._hits), 1)

    @staticmethod
    def line(done: int, total: int, hit: float | None, alpha: float | None) -> str:
        """``trial 450/1000 · hit 0.85 · α 18.0`` (``-`` before the first trial)."""
        width = len(str(total))
        hit_s = "-" if hit is None else f"{hit:.2f}"
        alpha_s = "-" if alpha is None else f"{alpha:.1f}"
        return f"trial {done:>{width}}/{total} · hit {hit_s} · α {alpha_s}"

    def _close(self) -> None:
        if self._bar is not None:
            self._bar.refresh()
            self._bar.close()
            self._bar = None

    def on_train_end(self, trainer, module) -> None:
        self._close()

    def on_exception(self, trainer, module, exception) -> None:
        self._close()


def _mean_alpha(result, active) -> float:
    """Mean torque gain (1/s) of this trial over the active learners."""
    alpha = result.alpha_per_s.cpu()[active.cpu()]
    return float(alpha.double().mean()) if alpha.numel() else float("nan")
