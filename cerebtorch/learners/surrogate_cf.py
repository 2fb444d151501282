r"""The surrogate-gradient spiking comparator told only what the CF tells.

The same network as :mod:`cerebtorch.learners.surrogate` (granule/stellate traces, per-learner
PF weights, the adaptive-threshold release PC, its escape-noise release distribution), but after
each throw learner b is told only the CF error and the too-high signal (``observes``), exactly as
the cerebellar learner and the REINFORCE comparator. With no miss distance to differentiate, the
loss is the score-function (REINFORCE) estimator of the :mod:`cerebtorch.learners.reinforce`
comparator on the spiking network,

.. math::

    L_b = -(r_b - \bar r_b)\,\log p_b(k_b), \qquad
    r_b = \mathbb 1[\text{no CF error}] - \lambda\,\mathbb 1[\text{too high}], \qquad
    \bar r_b \leftarrow \bar r_b + \beta (r_b - \bar r_b),

with :math:`k_b` the step it released at, :math:`\lambda` = ``too_high_penalty``, :math:`\beta`
= ``baseline_rate`` and the baseline starting at 0; :math:`\nabla \log p_b(k_b)` is
backpropagated through the swing's steps with the surrogate spike derivative, as in the rich
regime. The baseline is a (B,) buffer and also travels in the extra state.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from cerebtorch.learners.reinforce import cf_reward
from cerebtorch.learners.release_mlp import released_step
from cerebtorch.learners.surrogate import SurrogateLearner, SurrogateParams
from cerebtorch.validation import check_positive, check_range


@dataclass(frozen=True)
class SurrogateCfParams(SurrogateParams):
    """The surrogate-gradient comparator told only the CF error and too-high (module docstring)."""

    learning_rate: float = 0.03
    """Adam learning rate on the weights (in [0, 1]); how 0.03 was chosen: docs/comparators.md"""
    baseline_rate: float = 0.05
    """rate of the per-learner running-mean baseline, ``b <- b + rate (r - b)``"""
    too_high_penalty: float = 0.0
    """reward ``r = window_hit - too_high_penalty * too_high`` (0: the CF's hit/miss only)"""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_range("learner.baseline_rate", self.baseline_rate, 0.0, 1.0, lower_open=True)
        check_positive("learner.too_high_penalty", self.too_high_penalty, upper=100.0, allow_zero=True)


class SurrogateCfLearner(SurrogateLearner):
    """B spiking release PCs trained by REINFORCE with BPTT through the spikes (module docstring)."""

    observes = ("cf_error", "too_high")
    """exactly what the cerebellar learner is told"""

    def __init__(self, params: SurrogateCfParams, task, n_learners: int, seed: int = 0,
                 device: str | torch.device = "cpu"):
        super().__init__(params, task, n_learners, seed, device)
        self.register_buffer("baseline", torch.zeros(n_learners, dtype=torch.float64, device=device))

    def reward(self, feedback) -> torch.Tensor:
        """(B,) float64 reward from the CF error and the too-high signal."""
        return cf_reward(feedback, self.params.too_high_penalty)

    def loss(self, batch, probs: torch.Tensor, release_time_s: torch.Tensor, feedback) -> torch.Tensor:
        """(B,) the score-function surrogate loss ``-(r - b) log p(k)``."""
        step = released_step(batch.t_s, release_time_s)                            # (B,)
        chosen = probs.log().gather(1, step[:, None])[:, 0]                         # (B,)
        return -(self.reward(feedback) - self.baseline) * chosen

    def after_learning(self, feedback) -> None:
        self.baseline += self.params.baseline_rate * (self.reward(feedback) - self.baseline)

    def get_extra_state(self) -> dict:
        return {**super().get_extra_state(), "baseline": self.baseline.clone()}

    def set_extra_state(self, state: dict) -> None:
        super().set_extra_state(state)
        self.baseline.copy_(state["baseline"])


SurrogateCfParams.learner_class = SurrogateCfLearner
