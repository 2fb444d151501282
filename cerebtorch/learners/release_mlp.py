r"""The comparators' shared release-distribution parameterisation: B independent MLPs.

Each learner b has its own two-layer MLP that scores every step of the swing from what the mossy
fibres carry at that step, :math:`x_b(t)` (the task's ``SwingBatch.mossy``, each variable scaled
from its encoder range ``encoding.variables`` to [-1, 1]):

.. math::

    s_b(t) = w^{(2)}_b \cdot \tanh\big(W^{(1)}_b x_b(t) + c_b\big), \qquad
    p_b(t) = (1 - \varepsilon)\,\mathrm{softmax}_t\, s_b(t) + \varepsilon / T,

a distribution over the swing's T steps with a uniform floor :math:`\varepsilon`
(``release_floor``), like the release PC's. The output weights start at zero, so every
learner starts from uniform release (the paper's untrained state).

Batching: the parameters are ``(B, ...)`` tensors and the MLPs run as batched matmuls
(``torch.baddbmm``); learner b's initial parameters come from its own ``torch.Generator`` seeded
``seed + b``, and every loss is a *sum* over learners, so with Adam (element-wise) a learner's
trajectory does not depend on which other learners share its batch.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import torch

from cerebtorch.learners.base import Learner, LearnerParams, TaskSpec
from cerebtorch.validation import check_int, check_positive, check_range


@dataclass(frozen=True)
class MlpReleaseParams(LearnerParams):
    """What the MLP comparators share: the release MLP and its Adam optimiser."""

    hidden: int = 32
    """hidden units of the MLP that scores each step of the swing from the arm state"""
    learning_rate: float = 0.03
    """Adam learning rate; how 0.03 was chosen: docs/comparators.md"""
    init_scale: float = 4.0
    """sd of the first-layer weights at initialisation, times 1/sqrt(n_vars) (inputs are the mossy
    values scaled to [-1, 1]); large enough that the tanh units have kinks across the swing. The
    output layer starts at zero, so every comparator starts from uniform release, like the PC"""
    release_floor: float = 0.02
    """mixture weight of the uniform distribution in the release distribution,
    ``p = (1 - floor) softmax(logits) + floor / T`` (the cerebellar default
    ``purkinje.release_floor`` is 0.02 too)"""
    updates_per_trial: int = 1
    """optimiser steps per trial (one: one update per throw, the cerebellar model's budget)"""

    def __post_init__(self) -> None:
        check_int("learner.hidden", self.hidden, 1, 4096)
        check_positive("learner.learning_rate", self.learning_rate, upper=10.0)
        check_positive("learner.init_scale", self.init_scale, upper=1000.0, allow_zero=True)
        check_range("learner.release_floor", self.release_floor, 0.0, 1.0)
        check_int("learner.updates_per_trial", self.updates_per_trial, 1, 1000)


def log_release_distribution(scores: torch.Tensor, floor: float) -> torch.Tensor:
    r"""Scores (B, T) -> :math:`\log p` (B, T) of ``(1 - floor) softmax(scores) + floor / T``, float64."""
    scores = scores.to(torch.float64)
    T = scores.shape[-1]
    log_soft = torch.log_softmax(scores, dim=-1)
    if floor == 0.0:
        return log_soft
    if floor == 1.0:
        return torch.full_like(log_soft, -math.log(T))
    return torch.logaddexp(log_soft + math.log1p(-floor), torch.full_like(log_soft, math.log(floor / T)))


class ReleaseMLP(torch.nn.Module):
    """B per-learner MLPs, mossy values (B, T, n_vars) -> release log-probabilities (B, T)."""

    def __init__(self, p: MlpReleaseParams, task: TaskSpec, n_learners: int, seed: int,
                 device: str | torch.device = "cpu"):
        super().__init__()
        self.floor = p.release_floor
        variables = task.encoding.variables
        n_in, H, B = len(variables), p.hidden, n_learners
        dtype = task.dtype
        w1, c1 = [], []
        for b in range(B):
            g = torch.Generator().manual_seed(seed + b)
            w1.append(torch.randn(n_in, H, generator=g, dtype=torch.float64) * (p.init_scale / math.sqrt(n_in)))
            # biases spread the units' kinks over the [-1, 1] input range
            c1.append((2.0 * torch.rand(H, generator=g, dtype=torch.float64) - 1.0) * p.init_scale)
        self.w1 = torch.nn.Parameter(torch.stack(w1).to(dtype=dtype, device=device))        # (B, n_in, H)
        self.c1 = torch.nn.Parameter(torch.stack(c1)[:, None, :].to(dtype=dtype, device=device))  # (B, 1, H)
        self.w2 = torch.nn.Parameter(torch.zeros(B, H, 1, dtype=dtype, device=device))      # (B, H, 1)
        low = torch.tensor([v.low for v in variables], dtype=torch.float64)
        high = torch.tensor([v.high for v in variables], dtype=torch.float64)
        self.register_buffer("centre", (0.5 * (low + high)).to(device), persistent=False)   # (n_in,)
        self.register_buffer("half_span", (0.5 * (high - low)).to(device), persistent=False)

    def features(self, mossy: torch.Tensor) -> torch.Tensor:
        """(B, T, n_vars) mossy values -> (B, T, n_vars) scaled to [-1, 1] over the encoder ranges."""
        return ((mossy - self.centre) / self.half_span).to(self.w1.dtype)

    def scores(self, mossy: torch.Tensor) -> torch.Tensor:
        """Per-step scores s (B, T) (the logits before the floor)."""
        x = self.features(mossy)                                                    # (B, T, n_in)
        hidden = torch.tanh(torch.baddbmm(self.c1, x, self.w1))                     # (B, T, H)
        return torch.bmm(hidden, self.w2)[..., 0]                                   # (B, T)

    def log_probability(self, mossy: torch.Tensor) -> torch.Tensor:
        """Release log-probabilities (B, T) float64 (differentiable in the parameters)."""
        return log_release_distribution(self.scores(mossy), self.floor)


def released_step(t_s: torch.Tensor, release_time_s: torch.Tensor) -> torch.Tensor:
    """The step (B,) int64 whose interval [t_k, t_k + dt) holds each release time (B,) s.

    ``searchsorted`` on the step starts is exact for a release at a step's start (no division by
    dt); with release jitter it is the step the jittered time fell in.
    """
    k = torch.searchsorted(t_s.contiguous(), release_time_s.contiguous(), right=True) - 1
    return k.clamp(0, t_s.shape[0] - 1)


class MlpReleaseLearner(Learner):
    """B release MLPs with a per-learner Adam; the optimiser's state travels in ``state_dict``
    via ``get_extra_state`` / ``set_extra_state``, so a resumed run continues exactly."""

    def __init__(self, params: MlpReleaseParams, task: TaskSpec, n_learners: int, seed: int = 0,
                 device: str | torch.device = "cpu"):
        super().__init__(params, task, n_learners, seed, device)
        self.policy = ReleaseMLP(params, task, n_learners, seed, device)
        self.optimizer = torch.optim.Adam(self.policy.parameters(), lr=params.learning_rate)

    @torch.no_grad()
    def release_probability(self, batch) -> tuple[torch.Tensor, None]:
        return self.policy.log_probability(batch.mossy).exp(), None

    def finite(self) -> torch.Tensor:
        """(B,) True where every parameter of the learner's MLP is finite."""
        ok = torch.ones(self.n_learners, dtype=torch.bool, device=self.policy.w1.device)
        for param in self.policy.parameters():
            ok &= torch.isfinite(param.detach()).reshape(self.n_learners, -1).all(1)
        return ok

    def get_extra_state(self) -> dict:
        return {"optimizer": self.optimizer.state_dict()}

    def set_extra_state(self, state: dict) -> None:
        # a deep copy: Optimizer.load_state_dict keeps same-dtype tensors by reference, and an
        # in-memory state_dict must not be shared with the learner it came from
        self.optimizer.load_state_dict(copy.deepcopy(state["optimizer"]))
