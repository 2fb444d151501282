"""A comparator written as a user would write one, outside the package: one file, selected by
``class_path`` from ``release_memory.yaml`` beside it (docs/extending.md walks through it).

Each learner remembers the release times that hit its target window and releases from a Gaussian
around their running mean; before any hit it releases uniformly. It is told what the cerebellar
learner is told (the CF error and the too-high signal) and nothing about the arm, so it serves the
paper's one-link swing only: a swing whose kept releases move with the gain would need more.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from cerebtorch.learners.base import Learner, LearnerParams, TaskSpec
from cerebtorch.validation import ConfigError, check_positive, check_range


@dataclass(frozen=True)
class ReleaseMemoryParams(LearnerParams):
    """Release around the running mean of the releases that hit the window."""

    memory_rate: float = 0.3
    """weight of the newest kept release in the running mean (0..1]"""
    spread_s: float = 0.004
    """sd of the Gaussian release distribution around the mean (s)"""
    release_floor: float = 0.02
    """probability mass of the uniform floor mixed into the release distribution"""

    def __post_init__(self) -> None:
        check_range("learner.memory_rate", self.memory_rate, 0.0, 1.0, lower_open=True)
        check_positive("learner.spread_s", self.spread_s, upper=0.5)
        check_range("learner.release_floor", self.release_floor, 0.0, 1.0)

    def check_task(self, task: TaskSpec) -> None:
        if task.n_joints != 1:
            raise ConfigError(f"learner ReleaseMemoryParams serves the paper's one-link swing; arm.links has "
                              f"{task.n_joints} links")


class ReleaseMemory(Learner):
    observes = ("cf_error", "too_high")

    def __init__(self, params: ReleaseMemoryParams, task: TaskSpec, n_learners: int, seed: int = 0,
                 device: str | torch.device = "cpu"):
        super().__init__(params, task, n_learners, seed, device)
        self.register_buffer("mean_s", torch.zeros(n_learners, dtype=torch.float64, device=device))
        self.register_buffer("has_memory", torch.zeros(n_learners, dtype=torch.bool, device=device))

    def release_probability(self, batch):
        p = self.params
        t = batch.t_s[None, :] + 0.5 * self.task_spec.dt_s                          # (1, T) step centres
        bump = torch.exp(-0.5 * ((t - self.mean_s[:, None]) / p.spread_s) ** 2)    # (B, T)
        bump = bump / bump.sum(-1, keepdim=True)
        T = batch.t_s.shape[0]
        learned = (1 - p.release_floor) * bump + p.release_floor / T
        uniform = torch.full_like(learned, 1.0 / T)
        return torch.where(self.has_memory[:, None], learned, uniform), None

    def learn(self, batch, context, release_time_s, feedback) -> None:
        hit = ~feedback.cf_error
        rate = torch.where(self.has_memory, self.params.memory_rate, 1.0)
        moved = self.mean_s + rate * (release_time_s - self.mean_s)
        self.mean_s = torch.where(hit, moved, self.mean_s)
        self.has_memory = self.has_memory | hit


ReleaseMemoryParams.learner_class = ReleaseMemory
