"""The paper's figures as TensorBoard images while a run trains (TensorBoard loggers only): ``figures/release_pc_rate``
(Fig. 3E, release-PC rate over the swing; ``figures/release_probability`` for a learner without
spikes) and ``figures/height_at_wall`` (Fig. 4C over the last ``history_trials`` trials).

The drawings are :mod:`cerebtorch.runfiles.plots`, the ones ``cerebtorch figures`` draws from the
run's files. Under DDP the release-rate figure holds rank 0's first ``learners`` learners.
"""

from __future__ import annotations

import torch

from cerebtorch.runfiles.plots import height_figure, release_rate_figure
from cerebtorch.runfiles.run import load_snapshots
from cerebtorch.task.throwing import snapshot
from cerebtorch.training.callbacks.base import EveryNTrials, callback_field
from cerebtorch.training.callbacks.loggers import tensorboard_writers
from cerebtorch.validation import check_int


class FigureImages(EveryNTrials):
    """Figure images every ``every_n_trials`` trials."""

    def __init__(self, every_n_trials: int = 250, learners: int = 64, history_trials: int = 2000):
        """
        Args:
            every_n_trials: image interval (trials).
            learners: how many learners the release-rate figure averages (the first ones).
            history_trials: how many of the latest trials the height figure shows.
        """
        super().__init__(every_n_trials)
        check_int(callback_field(self, "learners"), learners, 1, 10_000_000)
        check_int(callback_field(self, "history_trials"), history_trials, 1, 10_000_000)
        self.learners, self.history_trials = learners, history_trials
        self._before: dict | None = None
        self._heights: list[torch.Tensor] = []

    def on_train_start(self, trainer, module) -> None:
        if not trainer.is_global_zero:
            return
        if int(module.task.trial_count) == 0:
            self._before = snapshot(module.task, self.learners)
        elif (module.run_dir / "snapshots.pt").is_file():       # resumed: the run's own 'before'
            self._before = load_snapshots(module.run_dir / "snapshots.pt").get("before")

    def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx) -> None:
        result = module.last_result
        if result is None:
            return
        self._heights = [*self._heights[-(self.history_trials - 1):], result.height_at_wall_m.detach().cpu()]
        step = self.due(module)
        writers = tensorboard_writers(trainer)      # the same on every rank (the loggers are configured alike)
        if step is None or not writers:
            return
        active = module.whole(module.task.active).cpu()      # a collective: on every rank
        if not trainer.is_global_zero:
            return
        now = snapshot(module.task, self.learners)
        snaps = {"during" if step < module.n_trials else "after": now,
                 **({"before": self._before} if self._before is not None else {})}
        heights = torch.stack(self._heights)[:, active]      # (n, B')
        for tb in writers:
            tb.add_figure("figures/release_pc_rate" if "spikes" in now else "figures/release_probability",
                          release_rate_figure(snaps, module.config), global_step=step, close=True)
            tb.add_figure("figures/height_at_wall", height_figure(
                heights, module.config.target, first_trial=step - heights.shape[0]), global_step=step, close=True)
