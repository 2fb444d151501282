"""A learner that releases uniformly and, when asked, breaks one promise of the protocol.

``fault`` picks the broken promise (``"none"``: a correct learner, which the contract tests may
find and hold like any other). Used by ``tests/task/test_output_checks.py`` to see that the task
stops each broken variant with its one line.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from cerebtorch.learners.base import Learner, LearnerParams
from cerebtorch.validation import check_choice

FAULTS = ("none", "sum3", "negative", "zeros", "float32", "shape", "no_context", "nan")


@dataclass(frozen=True)
class FaultyParams(LearnerParams):
    fault: str = "none"
    """which promise to break (one of FAULTS)"""
    from_trial: int = 0
    """the first trial that breaks it"""

    def __post_init__(self):
        check_choice("learner.fault", self.fault, FAULTS)


class FaultyLearner(Learner):
    def __init__(self, params, task, n_learners, seed=0, device="cpu"):
        super().__init__(params, task, n_learners, seed, device)
        self.register_buffer("trials_seen", torch.zeros(n_learners, dtype=torch.float64, device=device))

    def release_probability(self, batch):
        T = batch.t_s.shape[0]
        p = torch.full((self.n_learners, T), 1.0 / T, dtype=torch.float64, device=batch.t_s.device)
        fault = self.params.fault if int(self.trials_seen[0]) >= self.params.from_trial else "none"
        if fault == "sum3":
            p = 3 * p
        elif fault == "negative":                 # still sums to 1
            p[:, 0] -= 0.1
            p[:, 1] += 0.1
        elif fault == "zeros":
            p = torch.zeros_like(p)
        elif fault == "float32":
            p = p.float()
        elif fault == "shape":
            p = p[:, 5:]
        elif fault == "no_context":
            return p
        elif fault == "nan":
            p[-1] = float("nan")
        return p, None

    def learn(self, batch, context, release_time_s, feedback):
        self.trials_seen += 1


FaultyParams.learner_class = FaultyLearner


@dataclass(frozen=True)
class Sum3Params(FaultyParams):
    """Rows that sum to 3 from the first trial: a plug-in the contract checks must fail."""

    fault: str = "sum3"
