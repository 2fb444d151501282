r"""Gradient-trained comparator: an MLP release distribution trained by backpropagation through
the differentiable arm and ballistics.

The soft relaxation of the release is the expected squared miss under the learner's release
distribution :math:`p_b` (:mod:`cerebtorch.learners.release_mlp`),

.. math::

    L_b = \sum_t p_b(t)\,\ell_b(t), \qquad
    \ell_b(t) = \Big(D \tanh\frac{h_b(t) - c}{D}\Big)^2,

with :math:`h_b(t)` the height at the wall of a ball released at the middle of step t of learner
b's swing: the arm's tip position and velocity (:meth:`SerialArm.forward_kinematics`,
:meth:`SerialArm.tip_velocity`) at the swing state, then the closed-form flight
(:func:`flight_to_wall`, its ``parabola_height_at_wall_m``, the unclipped parabola, smooth in the
release state). :math:`c` is the target's centre, :math:`D` = ``miss_scale_m``: the
``tanh`` soft-saturates the penalty of a ball that falls short (the parabola passes the wall plane
below the ground, often far below) or flies away (:math:`v_x \le 0`, counted at height 0), so
every step's cost is at most :math:`D^2` and smooth. Adam (``learning_rate``) takes
``updates_per_trial`` steps on :math:`\sum_b L_b` after every throw.

What it is told: much more than the CF gives. Besides the CF error and the too-high signal it
observes the throw's height at the wall (the signed miss distance) and the target's height, and
it carries a differentiable model of its own arm and of the ball's flight, so it knows the miss
distance of *every* possible release of the swing, not just of the one it made. ``observes``
lists the Feedback fields; the forward model is the rest of the advantage.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from cerebtorch.learners.base import TaskSpec
from cerebtorch.learners.release_mlp import MlpReleaseLearner, MlpReleaseParams
from cerebtorch.physics.arm import SerialArm
from cerebtorch.physics.ballistics import flight_to_wall
from cerebtorch.validation import ConfigError, check_positive


def release_heights(arm: SerialArm, theta_rad: torch.Tensor, theta_dot_rad_s: torch.Tensor,
                    wall_distance_m: float, gravity_m_s2: float) -> torch.Tensor:
    """Height at the wall (m) of the unclipped parabola for releases at joint states (...) -> (...).

    Differentiable in ``theta_rad`` and ``theta_dot_rad_s`` (0 with zero gradient where v_x <= 0).
    """
    q, qd = theta_rad[..., None], theta_dot_rad_s[..., None]                      # (..., 1)
    flight = flight_to_wall(arm.forward_kinematics(q), arm.tip_velocity(q, qd), wall_distance_m, gravity_m_s2)
    return flight.parabola_height_at_wall_m


def soft_squared_miss(height_m: torch.Tensor, centre_m: torch.Tensor, scale_m: float) -> torch.Tensor:
    r""":math:`(D \tanh((h - c)/D))^2`, elementwise (m^2)."""
    return (scale_m * torch.tanh((height_m - centre_m) / scale_m)) ** 2


def expected_squared_miss(log_p: torch.Tensor, squared_miss: torch.Tensor) -> torch.Tensor:
    r"""(B, T) log-probabilities and (B, T) per-step costs -> (B,) :math:`\sum_t p(t)\,\ell(t)`."""
    return (log_p.exp() * squared_miss).sum(-1)


@dataclass(frozen=True)
class GradientParams(MlpReleaseParams):
    """The gradient-trained comparator (module docstring)."""

    miss_scale_m: float = 3.0
    """the squared miss is soft-saturated, ``(D tanh(d / D))^2`` with ``d = h - c`` and D this
    scale (m), so a ball that falls short (the unclipped parabola far below the ground) or flies
    away (counted at height 0) costs at most D^2 and keeps a finite, smooth gradient"""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_positive("learner.miss_scale_m", self.miss_scale_m, upper=1000.0)

    def check_task(self, task: TaskSpec) -> None:
        if task.n_joints != 1:
            raise ConfigError(f"learner GradientParams differentiates the paper's one-link swing; arm.links has "
                              f"{task.n_joints} links (use a learner that serves a {task.n_joints}-link arm, e.g. "
                              "ReinforceParams or CerebellarParams)")


class GradientComparator(MlpReleaseLearner):
    """B MLP release distributions trained with Adam on the expected squared miss."""

    observes = ("cf_error", "too_high", "height_at_wall_m", "window_centre_m")
    """more than the CF: the throw's height at the wall and the target's height (see module doc)"""

    def __init__(self, params: GradientParams, task: TaskSpec, n_learners: int, seed: int = 0,
                 device: str | torch.device = "cpu"):
        super().__init__(params, task, n_learners, seed, device)
        self.arm = SerialArm(task.arm)

    def swing_states(self, batch) -> tuple[torch.Tensor, torch.Tensor]:
        """(θ, θ̇) (B, T) at the middle of each step of each learner's swing: the desired swing, or
        the one the arm really followed (motor noise), not the (possibly noisy) mossy values."""
        if batch.actual is not None:
            mid = 0.5 * (batch.actual[:, :-1] + batch.actual[:, 1:])                # (B, T, 2)
            return mid[..., 0], mid[..., 1]
        t_mid = batch.t_s + 0.5 * self.task_spec.dt_s                                 # (T,)
        q, qd, _ = self.task_spec.swing.joints(t_mid, batch.alpha_per_s[:, None])   # (B, T, 1)
        return q[..., 0], qd[..., 0]

    def squared_miss(self, batch, centre_m: torch.Tensor) -> torch.Tensor:
        """Per-step cost (B, T) float64 for target centres (B,) m."""
        task = self.task_spec
        theta, theta_dot = self.swing_states(batch)
        h = release_heights(self.arm, theta, theta_dot, task.target.distance_m, task.arm.gravity_m_s2)
        return soft_squared_miss(h, centre_m[:, None], self.params.miss_scale_m)

    def learn(self, batch, context, release_time_s: torch.Tensor, feedback) -> None:
        """Adam step(s) on the summed expected squared miss (runs under ``torch.enable_grad``)."""
        with torch.enable_grad():
            cost = self.squared_miss(batch, feedback.window_centre_m)               # (B, T)
            for _ in range(self.params.updates_per_trial):
                self.optimizer.zero_grad(set_to_none=True)
                loss = expected_squared_miss(self.policy.log_probability(batch.mossy), cost)  # (B,)
                loss.sum().backward()       # a sum: each learner's gradient is its own
                self.optimizer.step()


GradientParams.learner_class = GradientComparator
