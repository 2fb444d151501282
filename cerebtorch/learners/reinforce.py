r"""REINFORCE comparator: the same MLP release distribution, told only what the CF tells.

After each throw learner b gets the CF error (outside its target window) and the too-high signal,
nothing else (``observes``). Its reward is

.. math::  r_b = \mathbb 1[\text{no CF error}] - \lambda\,\mathbb 1[\text{too high}]

(:math:`\lambda` = ``too_high_penalty``, default 0: the hit/miss alone), and the
score-function (REINFORCE) update with a per-learner running-mean baseline :math:`\bar r_b`,

.. math::

    \nabla_\phi J_b = (r_b - \bar r_b)\,\nabla_\phi \log p_b(k_b), \qquad
    \bar r_b \leftarrow \bar r_b + \beta (r_b - \bar r_b),

with :math:`k_b` the step it released at (the task drew it from :math:`p_b`) and :math:`\beta`
= ``baseline_rate``; Adam ascends :math:`\sum_b J_b`. The baseline starts at 0.

:math:`k_b` is recovered from the release time the task hands to ``learn``; with release jitter
(``noise.release_jitter_s > 0``) that is the step the jittered time fell in, not the step drawn
from :math:`p_b`, so the update is then slightly off-policy (the task does not pass the drawn step).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from cerebtorch.learners.base import TaskSpec
from cerebtorch.learners.release_mlp import MlpReleaseLearner, MlpReleaseParams, released_step
from cerebtorch.validation import check_positive, check_range


def cf_reward(feedback, too_high_penalty: float) -> torch.Tensor:
    """(B,) float64 ``r = 1[no CF error] - too_high_penalty * 1[too high]``: what a learner told only
    the CF error and the too-high signal can be rewarded with."""
    hit = (~feedback.cf_error).to(torch.float64)
    return hit - too_high_penalty * feedback.too_high.to(torch.float64)


@dataclass(frozen=True)
class ReinforceParams(MlpReleaseParams):
    """The REINFORCE comparator (module docstring)."""

    baseline_rate: float = 0.05
    """rate of the per-learner running-mean baseline, ``b <- b + rate (r - b)``"""
    too_high_penalty: float = 0.0
    """reward ``r = window_hit - too_high_penalty * too_high`` (0: the CF's hit/miss only)"""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_range("learner.baseline_rate", self.baseline_rate, 0.0, 1.0, lower_open=True)
        check_positive("learner.too_high_penalty", self.too_high_penalty, upper=100.0, allow_zero=True)


class ReinforceComparator(MlpReleaseLearner):
    """B MLP release distributions trained by REINFORCE with a running-mean baseline."""

    observes = ("cf_error", "too_high")
    """exactly what the cerebellar learner is told"""

    def __init__(self, params: ReinforceParams, task: TaskSpec, n_learners: int, seed: int = 0,
                 device: str | torch.device = "cpu"):
        super().__init__(params, task, n_learners, seed, device)
        self.register_buffer("baseline", torch.zeros(n_learners, dtype=torch.float64, device=device))

    def get_extra_state(self) -> dict:
        return {**super().get_extra_state(), "baseline": self.baseline.clone()}

    def set_extra_state(self, state: dict) -> None:
        super().set_extra_state(state)
        self.baseline.copy_(state["baseline"])

    def reward(self, feedback) -> torch.Tensor:
        """(B,) float64 reward from the CF error and the too-high signal."""
        return cf_reward(feedback, self.params.too_high_penalty)

    def learn(self, batch, context, release_time_s: torch.Tensor, feedback) -> None:
        """One (or ``updates_per_trial``) REINFORCE step(s), then the baseline moves toward r."""
        reward = self.reward(feedback)                                              # (B,)
        advantage = reward - self.baseline                                          # (B,)
        step = released_step(batch.t_s, release_time_s)                            # (B,)
        with torch.enable_grad():
            for _ in range(self.params.updates_per_trial):
                self.optimizer.zero_grad(set_to_none=True)
                log_p = self.policy.log_probability(batch.mossy)                   # (B, T)
                chosen = log_p.gather(1, step[:, None])[:, 0]                       # (B,)
                (-(advantage * chosen).sum()).backward()
                self.optimizer.step()
        self.baseline += self.params.baseline_rate * (reward - self.baseline)


ReinforceParams.learner_class = ReinforceComparator
