"""Lightning as plumbing: the trial loop, TensorBoard logging, trials.csv and snapshots.

The model and the task are plain torch (:class:`cerebtorch.task.throwing.ThrowingTask`); this
module only wires them to Lightning's loop. ``automatic_optimization = False`` and no optimiser:
learning is local and happens inside :meth:`ThrowingTask.trial`. Each training "batch" is one
trial for all learners.

TensorBoard (x axis: trial number), every ``log_every_n_trials`` trials, aggregated over the
learners and the trials since the last point:
``throw/hit_rate`` (real target), ``throw/window_hit_rate``, ``throw/too_high_rate``,
``throw/height_at_wall_m`` (mean) and ``throw/height_at_wall_sd_m``, ``window/half_width_m``,
``arm/gain_alpha_per_s``, ``arm/gain_level``, ``release/time_mean_ms``, ``release/time_sd_ms``,
``pc/rate_hz/<cell>`` per Purkinje cell, ``throw/hit_rate/target_<h>m`` per target height when there
are several (``config.targets``); weight histograms ``weights/release_excitatory`` and
``weights/release_inhibitory`` every ``histogram_every_n_trials``; figure images
``figures/release_pc_rate`` and ``figures/height_at_wall`` every ``figure_every_n_trials``; and the
hyper-parameter table with the final metrics. Health, at the scalar interval:
``health/active_learners``, ``health/weight_min`` and ``health/weight_max`` (over the active
learners' weights), ``health/rss_mb`` and ``health/peak_rss_mb`` (this process).

Reliability: a learner that becomes non-finite is reported on stderr (index, seed, trial) and,
with ``on_nonfinite="drop_learner"``, its rows stop while the others go on; with ``"stop"`` the
run stops with that message. :meth:`request_stop` (the CLI's SIGINT/SIGTERM handler) makes the
next training step save ``checkpoints/last.ckpt`` at the trial boundary and end the fit, so an
interrupted run resumes exactly where it stopped.

Across processes (``trainer.strategy="ddp_learners"``, :mod:`cerebtorch.training.distributed`):
:meth:`setup` replaces the task by this rank's slice of the learners; every trial's result, the
per-learner state behind the scalars and the checkpoint are gathered, so rank 0 writes the same
trials.csv, TensorBoard scalars and checkpoint a single process writes. Snapshots and the
release-rate figure hold rank 0's first learners.
"""

from __future__ import annotations

import dataclasses
import math
import os
import resource
import signal
import sys
import warnings
from pathlib import Path
from typing import NamedTuple

import pytorch_lightning as pl
import torch
from pytorch_lightning.utilities.exceptions import SIGTERMException

from cerebtorch.task.throwing import (NonFiniteError, NonFiniteWarning, ThrowingConfig, ThrowingTask,
                                      TrialResult, UnreachableTargetWarning, reachability_warning, snapshot)
from cerebtorch.training.distributed import LearnerShard, LearnerShardStrategy, merge_events
from cerebtorch.runfiles.trials import TrialCsv, result_rows
from cerebtorch.validation import ConfigError, check_int


def atomic_torch_save(obj, path: str | os.PathLike) -> None:
    """``torch.save`` to a temporary file, then rename: the file is whole or absent."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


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


class LearnerState(NamedTuple):
    """Per-learner curriculum state of the whole run, (B,) each (gathered under DDP)."""

    active: torch.Tensor          # bool
    half_width_m: torch.Tensor    # float64, target window half-width
    alpha_per_s: torch.Tensor     # float64, torque gain
    gain_level: torch.Tensor      # int64


class ThrowingModule(pl.LightningModule):
    """B cerebellar learners learning to throw, one trial per training step."""

    def __init__(self, config: ThrowingConfig = ThrowingConfig(), n_learners: int = 32, seed: int = 0,
                 n_trials: int = 1000, log_every_n_trials: int = 10, histogram_every_n_trials: int = 100,
                 figure_every_n_trials: int = 250, checkpoint_every_n_trials: int = 100,
                 snapshot_learners: int = 64, on_nonfinite: str = "drop_learner"):
        """
        Args:
            config: the model and the task.
            n_learners: B, independent learners run at once (seeds ``seed .. seed + B - 1``).
            seed: seed of learner 0.
            n_trials: trials per learner in this run.
            log_every_n_trials: scalar logging interval (trials).
            histogram_every_n_trials: weight-histogram interval (trials).
            figure_every_n_trials: interval of the figure images in TensorBoard (trials).
            checkpoint_every_n_trials: interval of ``checkpoints/last.ckpt`` (trials).
            snapshot_learners: how many learners' network snapshots are kept for the figures.
            on_nonfinite: a learner whose state becomes NaN/inf is reported and then
                ``"drop_learner"`` (its rows stop, the others go on) or ``"stop"`` (the run stops).
        """
        super().__init__()
        check_int("n_trials", n_trials, 1, 10_000_000)
        for name, value in (("log_every_n_trials", log_every_n_trials),
                            ("histogram_every_n_trials", histogram_every_n_trials),
                            ("figure_every_n_trials", figure_every_n_trials),
                            ("checkpoint_every_n_trials", checkpoint_every_n_trials),
                            ("snapshot_learners", snapshot_learners)):
            check_int(name, value, 1, 10_000_000)
        self.automatic_optimization = False
        self.config, self.n_trials = config, n_trials
        self.log_every, self.hist_every = log_every_n_trials, histogram_every_n_trials
        self.figure_every, self.ckpt_every = figure_every_n_trials, checkpoint_every_n_trials
        self.snapshot_learners = snapshot_learners
        self.n_learners_total, self.base_seed, self.on_nonfinite = n_learners, seed, on_nonfinite
        self.task = ThrowingTask(config, n_learners=n_learners, seed=seed, on_nonfinite=on_nonfinite)
        self.shard: LearnerShard | None = None      # this rank's learners, set by setup() under DDP
        self._per_learner_keys: set[str] = set()    # state_dict keys whose first dimension is B
        self._run_dir: Path | None = None
        message = reachability_warning(config)
        if message is not None:
            warnings.warn(message, UnreachableTargetWarning, stacklevel=2)
        self.stop_requested: str | None = None      # set by request_stop (a signal handler)
        self.saved_at_stop: int | None = None       # trial counter of the checkpoint saved on stop
        self.csv: TrialCsv | None = None
        self.snapshots: dict = {}
        self._pending: list[TrialResult] = []
        self._history_height: list[torch.Tensor] = []

    # --------------------------------------------------------------- run directory
    @property
    def run_dir(self) -> Path:
        """``trainer.log_dir``, read once in :meth:`setup` (under DDP reading it is a collective)."""
        if self._run_dir is None:
            self._run_dir = Path(self.trainer.log_dir or ".")
        return self._run_dir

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
            for logger in self.trainer.loggers:         # a child's logger would count versions itself
                if hasattr(logger, "_version"):
                    logger._version = strategy.broadcast(logger.version)
            shard = LearnerShard(strategy, self.n_learners_total)
            full = {k: v.shape for k, v in self.state_dict().items() if isinstance(v, torch.Tensor)}
            self.task = ThrowingTask(self.config, n_learners=shard.n_local, seed=self.base_seed + shard.lo,
                                     on_nonfinite=self.on_nonfinite)
            local = {k: v.shape for k, v in self.state_dict().items() if isinstance(v, torch.Tensor)}
            self._per_learner_keys = {k for k in full if local.get(k) != full[k]}
            self.shard = shard
            if shard.rank == 0 and self.snapshot_learners > shard.n_local:
                print(f"cerebtorch fit: note: snapshots.pt and the release-rate figures hold the first "
                      f"{shard.n_local} learners (those of process 0), not model.snapshot_learners="
                      f"{self.snapshot_learners}", file=sys.stderr)
        self._run_dir = Path(self.trainer.log_dir or ".")

    @property
    def learner_offset(self) -> int:
        """Global number of this process's learner 0."""
        return 0 if self.shard is None else self.shard.lo

    def _learner_state(self) -> LearnerState:
        """The whole run's curriculum state (a collective under DDP: call it on every rank)."""
        task = self.task
        active, half, level = task.active, task.half_width_m, task.gain_level
        if self.shard is not None:
            active, half, level = (self.shard.gather(t) for t in (active, half, level))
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
            path = self.run_dir / "snapshots.pt"
            if start > 0 and path.exists():
                from cerebtorch.runfiles.run import load_snapshots

                self.snapshots = load_snapshots(path)
            if self.logger is not None and start == 0:
                self.logger.log_hyperparams(
                    {**flatten_config(self.config), "n_learners": self.n_learners_total,
                     "seed": self.base_seed, "n_trials": self.n_trials},
                    {"final/hit_rate_last100": 0.0, "final/gain_alpha_per_s": 0.0,
                     "final/window_half_width_m": 0.0})
        if start == 0 and self.trainer.is_global_zero:     # snapshots are rank 0's first learners
            self.snapshots["before"] = snapshot(self.task, self.snapshot_learners)

    def _expected_rows(self, start: int, events: list[tuple[int, int, str]]) -> int:
        """Rows trials.csv holds for trials ``< start``: B per trial, less the dropped learners'."""
        rows = start * self.n_learners_total
        for _, trial, _ in events:
            rows -= start - trial
        return rows

    # --------------------------------------------------------------- the loop
    def request_stop(self, reason: str) -> None:
        """Ask the loop to save at the next trial boundary and stop (safe from a signal handler)."""
        self.stop_requested = reason

    def training_step(self, batch, batch_idx):
        trial = int(self.task.trial_count)
        if self.shard is not None:          # every rank stops at the same trial boundary
            codes = self.shard.gather_values([_signal_number(self.stop_requested)])
            if self.stop_requested is None and float(codes.max()) > 0:
                self.stop_requested = signal.Signals(int(codes.max())).name
        if self.stop_requested is not None:
            if trial > 0 and self.saved_at_stop is None:
                self.save_run_state()
                self.saved_at_stop = trial
            self.trainer.should_stop = True
            return None
        if trial >= self.n_trials:
            self.trainer.should_stop = True
            return None
        n_events = len(self.task.nonfinite_events)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NonFiniteWarning)     # reported below, whatever the filters
            result = self._trial()
        active = self.task.active if result.active is None else result.active
        for b, at, what in self.task.nonfinite_events[n_events:]:
            b += self.learner_offset
            print(f"cerebtorch fit: learner {b} (seed {self.base_seed + b}): {what} became non-finite "
                  f"(NaN or inf) at trial {at}; dropped, {int(active.sum())} of "
                  f"{self.n_learners_total} learners go on", file=sys.stderr)
        if self.csv is not None:
            self.csv.write(result_rows(_active_only(result), index=_active_index(result)))
        self._pending.append(result)            # all B learners; the aggregates mask the dropped ones
        self._history_height.append(result.height_at_wall_m.detach().cpu())
        self._history_height = self._history_height[-2000:]
        done = trial + 1
        if done % self.log_every == 0 or done == self.n_trials:
            self._log_scalars(done)
        if done % self.hist_every == 0 or done == self.n_trials:
            self._log_histograms(done)
        if done == self.n_trials // 2 and self.trainer.is_global_zero:
            self.snapshots["during"] = snapshot(self.task, self.snapshot_learners)
        if done % self.figure_every == 0 or done == self.n_trials:
            self._log_figures(done)
        if done % self.ckpt_every == 0 or done == self.n_trials:
            self.save_run_state()
        if done >= self.n_trials:
            self.trainer.should_stop = True
        return None

    def _trial(self) -> TrialResult:
        """One trial of this process's learners; under DDP the whole run's result, gathered.

        A rank whose task raises :class:`NonFiniteError` (``on_nonfinite="stop"``, or its last
        learner dropped) makes every rank raise it at this trial, so no rank waits in a collective.
        """
        if self.shard is None:
            return self.task.trial()
        trial, error = int(self.task.trial_count), None
        try:
            result = self.task.trial()
        except NonFiniteError as e:
            error = e
        failures = self.shard.gather_objects(None if error is None else self._global_failure(error))
        failures = [f for f in failures if f is not None]
        if failures:
            raise NonFiniteError("; ".join(m for m, _ in failures), sorted(b for _, bs in failures for b in bs),
                                 trial)
        return self.shard.gather_result(result)

    def _global_failure(self, error: NonFiniteError) -> tuple[str, list[int]]:
        """``error``'s message and learners renumbered globally (the task numbers its own from 0)."""
        lo = self.learner_offset
        learners = [b + lo for b in error.learners]
        what = str(error).split(": ", 1)[1] if ": " in str(error) else str(error)
        who = ", ".join(f"{b} (seed {self.base_seed + b})" for b in learners)
        message = f"learner{'s' if len(learners) > 1 else ''} {who}: {what}"
        if "no learner is left" in what:
            message += (f" (every learner of process {self.shard.rank}, learners {self.shard.lo}.."
                        f"{self.shard.hi - 1}, is gone: a process cannot go on without learners)")
        return message, learners

    def _experiment(self):
        return None if self.logger is None else self.logger.experiment

    def _log_scalars(self, step: int) -> None:
        results, self._pending = self._pending, []
        tb = self._experiment()
        if tb is None or not results:
            return
        state = self._learner_state()           # collectives first, on every rank
        weight_min, weight_max = self._weight_range()
        if not self.trainer.is_global_zero:
            return
        active = state.active
        stack = lambda name: torch.stack([getattr(r, name).double().cpu()[active] for r in results])  # (n, B')
        release_ms = stack("release_time_s") * 1e3
        height = stack("height_at_wall_m")
        last = results[-1]
        scalars = {
            "health/active_learners": active.sum(),
            "health/weight_min": weight_min, "health/weight_max": weight_max,
            "health/rss_mb": _rss_mb(), "health/peak_rss_mb": _peak_rss_mb(),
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
        targets = self.config.targets
        if targets.draws and last.target_height_m is not None:    # per slot; a range's named by its centre
            slots = targets.slot_of(stack("target_height_m"), self.config.target.height_m)
            hits = stack("hit")
            for k, h in enumerate(targets.slot_heights(self.config.target.height_m)):
                if bool((slots == k).any()):
                    scalars[f"throw/hit_rate/target_{h:g}m"] = hits[slots == k].mean()
        if last.spikes is not None:
            rate_hz = last.spikes.cpu()[active].sum(1).double().mean(0) / (last.spikes.shape[1] * self.config.dt_s)
            for j, name in enumerate(self.task.learner.cell_names()):
                scalars[f"pc/rate_hz/{j}_{name}"] = rate_hz[j]
        for tag, value in scalars.items():
            tb.add_scalar(tag, float(value), global_step=step)

    def _weight_range(self) -> tuple[float, float]:
        """Smallest and largest synaptic weight over the active learners (0, 0: no weights);
        a collective under DDP."""
        weights = [w[self.task.active] for w in _weights(self.task.learner)]
        lo = min((float(w.min()) for w in weights if w.numel()), default=math.inf)
        hi = max((float(w.max()) for w in weights if w.numel()), default=-math.inf)
        if self.shard is not None:
            both = self.shard.gather_values([lo, hi])                  # (W, 2)
            lo, hi = float(both[:, 0].min()), float(both[:, 1].max())
        return (lo, hi) if math.isfinite(lo) else (0.0, 0.0)

    def _whole(self, local: torch.Tensor) -> torch.Tensor:
        """A per-learner (B_r, ...) tensor -> the whole run's (B, ...) (a collective under DDP)."""
        return local if self.shard is None else self.shard.gather(local)

    def _log_histograms(self, step: int) -> None:
        tb = self._experiment()
        learner = self.task.learner
        if tb is None:
            return
        active = self._whole(self.task.active)
        if hasattr(learner, "w_exc"):
            hists = {"weights/release_excitatory": self._whole(learner.w_exc[:, :, 0]),
                     "weights/release_inhibitory": self._whole(learner.w_inh[:, :, 0])}
            hists = {tag: w[active] for tag, w in hists.items()}
        else:
            # per-learner parameters by name (the same on every rank, so every rank gathers alike)
            hists = {f"weights/{name}": self._whole(p.detach()) if f"task.learner.{name}" in self._per_learner_keys
                     else p.detach() for name, p in learner.named_parameters()}
        if not self.trainer.is_global_zero or not hasattr(tb, "add_histogram"):
            return
        for tag, values in hists.items():
            tb.add_histogram(tag, values.float().cpu(), step)

    def _log_figures(self, step: int) -> None:
        tb = self._experiment()
        if tb is None:
            return
        active = self._whole(self.task.active).cpu()
        if not self.trainer.is_global_zero or not hasattr(tb, "add_figure"):
            return
        from cerebtorch.analysis import figures

        now = snapshot(self.task, self.snapshot_learners)
        snaps = {"during" if step < self.n_trials else "after": now,
                 **({"before": self.snapshots["before"]} if "before" in self.snapshots else {})}
        tb.add_figure("figures/release_pc_rate" if "spikes" in now else "figures/release_probability",
                      figures.release_rate_figure(snaps, self.config), global_step=step, close=True)
        heights = torch.stack(self._history_height[-2000:])[:, active]  # (n, B')
        tb.add_figure("figures/height_at_wall", figures.height_figure(
            heights, self.config.target, first_trial=step - heights.shape[0]), global_step=step, close=True)
        self._history_height = self._history_height[-2000:]

    # --------------------------------------------------------------- saving
    def save_run_state(self) -> None:
        """Atomic ``checkpoints/last.ckpt`` and ``snapshots.pt`` (rank 0 writes)."""
        if self.trainer is None:
            return
        ckpt = self.run_dir / "checkpoints" / "last.ckpt"
        tmp = ckpt.with_name("last.ckpt.tmp")
        if self.trainer.is_global_zero:
            ckpt.parent.mkdir(parents=True, exist_ok=True)
        self.trainer.save_checkpoint(tmp)       # a collective: on_save_checkpoint gathers under DDP
        if self.trainer.is_global_zero:
            os.replace(tmp, ckpt)
            atomic_torch_save(self.snapshots, self.run_dir / "snapshots.pt")

    def on_save_checkpoint(self, checkpoint: dict) -> None:
        """Under DDP, replace this rank's state by the whole run's (every rank calls it)."""
        if self.shard is not None:
            checkpoint["state_dict"] = self.shard.gather_state_dict(checkpoint["state_dict"], self._per_learner_keys)

    def on_load_checkpoint(self, checkpoint: dict) -> None:
        """Under DDP, keep this rank's learners of the whole run's saved state."""
        if self.shard is not None:
            checkpoint["state_dict"] = self.shard.slice_state_dict(checkpoint["state_dict"], self._per_learner_keys)

    def on_train_end(self) -> None:
        if int(self.task.trial_count) >= self.n_trials:
            state = self._learner_state()
            if self.trainer.is_global_zero:
                self.snapshots["after"] = snapshot(self.task, self.snapshot_learners)
                atomic_torch_save(self.snapshots, self.run_dir / "snapshots.pt")
                self._log_final(state)
        if self.csv is not None:
            self.csv.close()

    def _log_final(self, state: LearnerState) -> None:
        tb = self._experiment()
        if tb is None:
            return
        import pandas as pd

        df = pd.read_csv(self.run_dir / "trials.csv")
        last = df[df.trial >= df.trial.max() - 99]
        tb.add_scalar("final/hit_rate_last100", float(last.hit.mean()), int(self.task.trial_count))
        active = state.active
        tb.add_scalar("final/gain_alpha_per_s", float(state.alpha_per_s[active].mean()),
                      int(self.task.trial_count))
        tb.add_scalar("final/window_half_width_m", float(state.half_width_m[active].mean()),
                      int(self.task.trial_count))
        tb.flush()

    def configure_optimizers(self):
        return None

    def configure_callbacks(self):
        return [SaveOnInterrupt()]


class SaveOnInterrupt(pl.Callback):
    """Save ``checkpoints/last.ckpt`` when Lightning stops the fit for SIGTERM.

    Lightning raises its ``SIGTERMException`` at the end of the batch in which SIGTERM came, so
    the trial has finished and its rows are written: the state is at a trial boundary and safe to
    save. A ``KeyboardInterrupt`` can come mid-trial, so it is never saved (the CLI turns the
    first Ctrl-C into a stop at the next boundary; a second one leaves the last periodic
    checkpoint, which resume trims trials.csv back to).
    """

    def on_exception(self, trainer, pl_module, exception) -> None:
        # under DDP the save is a collective that the other ranks may never join: not attempted
        # (the CLI's SIGINT/SIGTERM handler stops every rank at one trial boundary instead)
        if (isinstance(exception, SIGTERMException) and isinstance(pl_module, ThrowingModule)
                and pl_module.shard is None
                and pl_module.saved_at_stop is None and int(pl_module.task.trial_count) > 0):
            pl_module.save_run_state()
            pl_module.saved_at_stop = int(pl_module.task.trial_count)


def _active_index(result: TrialResult) -> list[int] | None:
    """Learner numbers of the learners still active after ``result`` (None: all are active)."""
    return None if result.active is None else result.active.nonzero().flatten().tolist()


def _signal_number(reason: str | None) -> float:
    """A stop reason (a signal's name) as its number; 0 for none."""
    return 0.0 if reason is None else float(getattr(signal, reason, signal.SIGINT))


def _active_only(result: TrialResult) -> TrialResult:
    """``result`` restricted to the learners still active after it (dropped ones have no rows)."""
    if result.active is None:
        return result
    keep = result.active
    return result._replace(**{name: value[keep] for name, value in result._asdict().items()
                              if isinstance(value, torch.Tensor) and name != "active"})


def _weights(learner) -> list[torch.Tensor]:
    """The learner's synaptic weights, (B, ...) each (for the health scalars)."""
    if hasattr(learner, "w_exc"):
        return [learner.w_exc, learner.w_inh]
    B = getattr(learner, "n_learners", None)
    return [p.detach() for p in learner.parameters() if p.dim() >= 1 and p.shape[0] == B]


def _rss_mb() -> float:
    """Resident set size of this process now (MiB; 0 where /proc is missing)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError, IndexError):
        return 0.0


def _peak_rss_mb() -> float:
    """Peak resident set size of this process so far (MiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
