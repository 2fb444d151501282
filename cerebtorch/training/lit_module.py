"""Lightning as plumbing: the trial loop, trials.csv and stop requests; nothing else.

The model and the task are plain torch (:class:`cerebtorch.task.throwing.ThrowingTask`); this
module only wires them to Lightning's loop. ``automatic_optimization = False`` and no optimiser:
learning is local and happens inside :meth:`ThrowingTask.trial`. Each training "batch" is one
trial for all learners; its rows go to ``trials.csv`` and its result (the whole run's, gathered
under DDP) is :attr:`ThrowingModule.last_result` for the callbacks.

Everything else a run writes is a callback (:mod:`cerebtorch.training.callbacks`, listed under
``trainer.callbacks`` in the YAML): TensorBoard scalars, health, histograms, figure images,
hyper-parameters, snapshots and the checkpoint. Callbacks read the task (``task``), the run
directory (:attr:`ThrowingModule.run_dir`), :attr:`ThrowingModule.last_result`, and gather per-learner
tensors with :meth:`ThrowingModule.whole`, :meth:`ThrowingModule.learner_state` and
:meth:`ThrowingModule.gather_values` (collectives under DDP: call them
on every rank at the same trial).

Reliability: a learner that becomes non-finite is reported on stderr (index, seed, trial) and,
with ``on_nonfinite="drop_learner"``, its rows stop while the others go on; with ``"stop"`` the
run stops with :class:`~cerebtorch.task.throwing.NonFiniteError`. :meth:`request_stop` (the
CLI's SIGINT/SIGTERM handler) makes the next training step run no trial and end the fit (the
checkpoint callback saves at that trial boundary), so an interrupted run resumes where it stopped.

Across processes (``trainer.strategy="ddp_learners"``, :mod:`cerebtorch.training.distributed`):
:meth:`ThrowingModule.setup` replaces the task by this rank's slice of the learners; every trial's result and
the checkpoint are gathered, so rank 0 writes what a single process writes.
"""

from __future__ import annotations

import signal
import sys
import warnings
from pathlib import Path
from typing import Literal, NamedTuple

import pytorch_lightning as pl
import torch

from cerebtorch.runfiles.trials import TrialCsv, active_rows
from cerebtorch.task.throwing import (NonFiniteError, NonFiniteWarning, ThrowingConfig, ThrowingTask,
                                      TrialResult, UnreachableTargetWarning, reachability_warning)
from cerebtorch.training.distributed import LearnerShard, LearnerShardStrategy, merge_events
from cerebtorch.validation import ConfigError, check_int, check_memory
from cerebtorch.task.batch import active_mask


class LearnerState(NamedTuple):
    """Per-learner curriculum state of the whole run, (B,) each (gathered under DDP), on the CPU."""

    active: torch.Tensor          # bool
    half_width_m: torch.Tensor    # float64, target window half-width
    alpha_per_s: torch.Tensor     # float64, torque gain
    gain_level: torch.Tensor      # int64


class ThrowingModule(pl.LightningModule):
    """B learners learning to throw, one trial per training step."""

    def __init__(self, config: ThrowingConfig = ThrowingConfig(), n_learners: int = 32, seed: int = 0,
                 n_trials: int = 1000, on_nonfinite: Literal["drop_learner", "stop"] = "drop_learner"):
        """
        Args:
            config: the model and the task.
            n_learners: B, independent learners run at once (seeds ``seed .. seed + B - 1``).
            seed: seed of learner 0.
            n_trials: trials per learner in this run.
            on_nonfinite: a learner whose state becomes NaN/inf is reported and then
                ``"drop_learner"`` (its rows stop, the others go on) or ``"stop"`` (the run stops).
        """
        super().__init__()
        check_int("n_trials", n_trials, 1, 10_000_000)
        if isinstance(n_learners, int) and n_learners >= 1:     # a bad count is named by the task
            check_memory(config, n_learners)                    # before any learner is allocated
        self.automatic_optimization = False
        self.config, self.n_trials = config, n_trials
        self.n_learners, self.seed, self.on_nonfinite = n_learners, seed, on_nonfinite
        self.task = ThrowingTask(config, n_learners=n_learners, seed=seed, on_nonfinite=on_nonfinite)
        self.shard: LearnerShard | None = None      # this rank's learners, set by setup() under DDP
        self.per_learner_keys: set[str] = set()     # state_dict keys whose first dimension is B
        self._run_dir: Path | None = None
        self._assigned_run_dir: Path | None = None
        message = reachability_warning(config)
        if message is not None:
            warnings.warn(message, UnreachableTargetWarning, stacklevel=2)
        self.stop_requested: str | None = None      # set by request_stop (a signal handler)
        self.last_result: TrialResult | None = None  # this step's trial, all B learners; None: no trial ran
        self.csv: TrialCsv | None = None

    # --------------------------------------------------------------- run directory and learners
    @property
    def run_dir(self) -> Path:
        """The run directory the CLI made (:meth:`assign_run_dir`); without one (a notebook
        driving the Trainer by hand), ``trainer.log_dir``, read once in :meth:`setup`."""
        if self._run_dir is None:
            self._run_dir = Path(self.trainer.log_dir or ".")
        return self._run_dir

    def assign_run_dir(self, path: str | Path) -> None:
        """Write the run into ``path`` whatever the logger says (``cerebtorch fit`` made it, under
        ``run.root``); under DDP, set on rank 0 and sent to the others in :meth:`setup`."""
        self._assigned_run_dir = Path(path)
        self._run_dir = self._assigned_run_dir

    @property
    def learner_offset(self) -> int:
        """Global number of this process's learner 0."""
        return 0 if self.shard is None else self.shard.lo

    def setup(self, stage: str) -> None:
        """Under several processes: agree on the run directory and keep only this rank's learners.

        Rank ``r`` rebuilds its task as learners ``[lo_r, hi_r)`` with seed ``seed + lo_r``; the
        state_dict keys whose shape changed from the full-B build are the per-learner ones that the
        checkpoint gathers and slices.
        """
        if self.trainer.world_size > 1 and self.shard is None:
            strategy = self.trainer.strategy
            if not isinstance(strategy, LearnerShardStrategy):
                raise ConfigError(f"trainer.strategy: {type(strategy).__name__} would average gradients or "
                                  "broadcast buffers across processes, mixing different learners; use "
                                  "'ddp_learners' (the default when trainer.devices > 1)")
            assigned = strategy.broadcast(None if self._assigned_run_dir is None else str(self._assigned_run_dir))
            if assigned is not None:
                self._assigned_run_dir = Path(assigned)
            for logger in self.trainer.loggers:         # a child's logger would count versions itself
                if hasattr(logger, "_version"):
                    logger._version = strategy.broadcast(logger.version)
            shard = LearnerShard(strategy, self.n_learners)
            full = {k: v.shape for k, v in self.state_dict().items() if isinstance(v, torch.Tensor)}
            self.task = ThrowingTask(self.config, n_learners=shard.n_local, seed=self.seed + shard.lo,
                                     on_nonfinite=self.on_nonfinite)
            local = {k: v.shape for k, v in self.state_dict().items() if isinstance(v, torch.Tensor)}
            self.per_learner_keys = {k for k in full if local.get(k) != full[k]}
            self.shard = shard
        self._run_dir = self._assigned_run_dir or Path(self.trainer.log_dir or ".")

    def whole(self, local: torch.Tensor) -> torch.Tensor:
        """A per-learner (B_r, ...) tensor -> the whole run's (B, ...) (a collective under DDP)."""
        return local if self.shard is None else self.shard.gather(local)

    def gather_values(self, values: list[float]) -> torch.Tensor:
        """A few numbers of this process -> (W, n) float64, one row per process (a collective)."""
        if self.shard is None:
            return torch.tensor([values], dtype=torch.float64)
        return self.shard.gather_values(values)

    def learner_state(self) -> LearnerState:
        """The whole run's curriculum state (a collective under DDP: call it on every rank)."""
        task = self.task
        active, half, level = (self.whole(t) for t in (task.active, task.half_width_m, task.gain_level))
        return LearnerState(active.cpu(), half.cpu(), self.config.curriculum.alpha(level).cpu(), level.cpu())

    def _global_events(self) -> list[tuple[int, int, str]]:
        """Non-finite events with global learner numbers (a collective under DDP)."""
        if self.shard is None:
            return list(self.task.nonfinite_events)
        return merge_events(self.shard.gather_objects(list(self.task.nonfinite_events)), self.shard.slices)

    def on_fit_start(self) -> None:
        self.task.clear_cache()              # swings are cached per device
        start = int(self.task.trial_count)
        events = self._global_events()
        if self.trainer.is_global_zero:
            self.run_dir.mkdir(parents=True, exist_ok=True)
            self.csv = TrialCsv(self.run_dir / "trials.csv")
            if start > 0 and not self.csv.path.exists():
                print(f"cerebtorch fit: warning: resuming at trial {start} into {self.run_dir}, which has no "
                      "trials.csv: the new one starts at that trial", file=sys.stderr)
            self.csv.open(resume_from_trial=start, expected_rows=self._expected_rows(start, events))

    def _expected_rows(self, start: int, events: list[tuple[int, int, str]]) -> int:
        """Rows trials.csv holds for trials ``< start``: B per trial, less the dropped learners'."""
        rows = start * self.n_learners
        for _, trial, _ in events:
            rows -= start - trial
        return rows

    # --------------------------------------------------------------- the loop
    def request_stop(self, reason: str) -> None:
        """Ask the loop to stop at the next trial boundary (safe from a signal handler)."""
        self.stop_requested = reason

    def training_step(self, batch, batch_idx):
        self.last_result = None
        if self.shard is not None:          # every rank stops at the same trial boundary
            codes = self.shard.gather_values([_signal_number(self.stop_requested)])
            if self.stop_requested is None and float(codes.max()) > 0:
                self.stop_requested = signal.Signals(int(codes.max())).name
        if self.stop_requested is not None or int(self.task.trial_count) >= self.n_trials:
            self.trainer.should_stop = True
            return None
        n_events = len(self.task.nonfinite_events)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NonFiniteWarning)     # reported below, whatever the filters
            result = self._trial()
        active = active_mask(result)
        for b, at, what in self.task.nonfinite_events[n_events:]:
            b += self.learner_offset
            print(f"cerebtorch fit: learner {b} (seed {self.seed + b}): {what} became non-finite "
                  f"(NaN or inf) at trial {at}; dropped, {int(active.sum())} of "
                  f"{self.n_learners} learners go on", file=sys.stderr)
        if self.csv is not None:
            self.csv.write(active_rows(result))
        self.last_result = result           # all B learners; the callbacks mask the dropped ones
        if result.trial + 1 >= self.n_trials:
            self.trainer.should_stop = True
        return None

    def _trial(self) -> TrialResult:
        """One trial of this process's learners; under DDP the whole run's result, gathered.

        A rank whose task raises :class:`NonFiniteError` (``on_nonfinite="stop"``, or its last
        learner dropped) makes every rank raise it at this trial, so no rank waits in a collective.
        """
        if self.shard is None:
            return self.task.trial()
        error = None
        try:
            result = self.task.trial()
        except NonFiniteError as e:
            error = e
        failures = [f for f in self.shard.gather_objects(None if error is None else self._global_failure(error))
                    if f is not None]
        if failures:
            first = failures[0]
            raise NonFiniteError("; ".join(f.message for f in failures), sorted(b for f in failures for b in f.learners),
                                 first.trial, what=first.what, no_learner_left=any(f.no_learner_left for f in failures))
        return self.shard.gather_result(result)

    def _global_failure(self, error: NonFiniteError) -> "_Failure":
        """``error`` with its learners renumbered globally (the task numbers its own from 0)."""
        learners = [b + self.learner_offset for b in error.learners]
        who = ", ".join(f"{b} (seed {self.seed + b})" for b in learners)
        message = (f"learner{'s' if len(learners) > 1 else ''} {who}: {error.what} became non-finite "
                   f"(NaN or inf) at trial {error.trial}")
        if error.no_learner_left:
            message += (f"; no learner is left (every learner of process {self.shard.rank}, learners "
                        f"{self.shard.lo}..{self.shard.hi - 1}, is gone: a process cannot go on without learners)")
        return _Failure(message, learners, error.trial, error.what, error.no_learner_left)

    # --------------------------------------------------------------- checkpoint state
    def on_save_checkpoint(self, checkpoint: dict) -> None:
        """Under DDP, replace this rank's state by the whole run's (every rank calls it)."""
        if self.shard is not None:
            checkpoint["state_dict"] = self.shard.gather_state_dict(checkpoint["state_dict"], self.per_learner_keys)

    def on_load_checkpoint(self, checkpoint: dict) -> None:
        """The task's trial counter is the loop's state: Lightning's batch counters are not
        restored (a checkpoint saved at a batch's end, or by a run with fewer trials, would make
        Lightning skip batches or end the epoch); every step runs the task's next trial until
        ``n_trials``. Under DDP, keep this rank's learners of the whole run's saved state."""
        checkpoint.pop("loops", None)
        if self.shard is not None:
            checkpoint["state_dict"] = self.shard.slice_state_dict(checkpoint["state_dict"], self.per_learner_keys)

    def on_train_end(self) -> None:
        if self.csv is not None:
            self.csv.close()

    def configure_optimizers(self):
        return []                           # learning is local, inside the task: no optimiser


class _Failure(NamedTuple):
    """One rank's :class:`NonFiniteError`, with global learner numbers (sent to every rank)."""

    message: str
    learners: list[int]
    trial: int
    what: str
    no_learner_left: bool


def _signal_number(reason: str | None) -> float:
    """A stop reason (a signal's name) as its number; 0 for none."""
    return 0.0 if reason is None else float(getattr(signal, reason, signal.SIGINT))

