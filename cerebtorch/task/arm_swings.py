"""The arm's side of a trial: the desired swing of each learner, what the mossy fibres carry
along it, the swing a noisy torque really produces, and the throw from the release state.

:class:`ArmSwings` belongs to a :class:`~cerebtorch.task.throwing.ThrowingTask`; it caches the
noise-free kinematics per gain level (a swing is fixed by its gain) and groups learners whose
swings are identical, so a learner can share work between them.
"""

from __future__ import annotations

import torch

from cerebtorch.physics.arm import SerialArm
from cerebtorch.physics.ballistics import flight_to_wall
from cerebtorch.physics.swings import swing_times
from cerebtorch.task.batch import SwingBatch
from cerebtorch.task.config import ThrowingConfig


class ArmSwings:
    """Desired swings, mossy values and throws for B learners of one configuration."""

    def __init__(self, config: ThrowingConfig, device: torch.device | str = "cpu"):
        self.config = config
        self.arm = SerialArm(config.arm)
        self._kinematics: dict = {}

    def clear(self) -> None:
        self._kinematics.clear()

    def kinematics(self, t_s: torch.Tensor, alpha_per_s: float | torch.Tensor) -> torch.Tensor:
        """Times -> (..., 4 per joint): θ, θ̇, θ̈ and the torque τ of each joint along the desired
        swing (columns ``config.swing.variables()``), float64: the swing's own
        :meth:`~cerebtorch.physics.swings.DesiredSwing.kinematics` on this arm."""
        return self.config.swing.kinematics(t_s, alpha_per_s, self.arm)

    def batch(self, task, noise: torch.Tensor | None = None) -> SwingBatch:
        """This trial's swings of ``task``'s learners, grouped by gain level and target (identical
        swings share their work).

        ``noise`` (B, T, J + n_vars) standard normals per learner: the first J columns perturb the
        J joint torques (motor noise), the rest the mossy values (sensory noise); None for
        noise-free swings.
        """
        cfg, device, B = self.config, task.device, task.n_learners
        t = self._times(device)                                                     # (T,)
        names = [v.name for v in cfg.encoding.variables]
        levels = task.gain_level.tolist()
        noisy = noise is not None and cfg.noise.swing_is_noisy
        # a swing is fixed by its gain level, and by the target when the mossy fibres carry it; a
        # noisy swing, or a height drawn from a range, is every learner's own (key None: not cached)
        sees_height = "target_height" in names
        if noisy or (sees_height and cfg.targets.is_range):
            groups = [(None, torch.tensor([b], device=device)) for b in range(B)]
        else:
            keys = zip(levels, task.target_slot.tolist()) if sees_height else levels
            by_key: dict = {}
            for b, key in enumerate(keys):
                by_key.setdefault(key, []).append(b)
            groups = [(key, torch.tensor(idx, device=device)) for key, idx in by_key.items()]
        height = task.target_height_m.clone() if sees_height else None   # as it is now, if read later

        def mossy_values() -> torch.Tensor:
            return with_height(self._desired(t, levels, device), names, height)

        if not noisy:                      # built only if a learner reads it (cached swings do not)
            return SwingBatch(t_s=t, alpha_per_s=task.alpha_per_s, mossy=mossy_values, groups=groups)
        actual = None
        if cfg.noise.motor_sd_nm > 0:
            full, actual = self.noisy_swing(t, task.alpha_per_s, cfg.noise.motor_sd_nm * noise[..., :cfg.n_joints])
            mossy = with_height(full[..., self._kin_columns()], names, height)
        else:
            mossy = mossy_values()
        if cfg.noise.sensory_sd > 0:
            span = torch.tensor([v.high - v.low for v in cfg.encoding.variables], dtype=torch.float64, device=device)
            mossy = mossy + cfg.noise.sensory_sd * span * noise[..., cfg.n_joints:]
        return SwingBatch(t_s=t, alpha_per_s=task.alpha_per_s, mossy=mossy, groups=groups, actual=actual)

    def _times(self, device) -> torch.Tensor:
        """The swing's step times (T,) on ``device``, made once (callers do not write to them)."""
        key = ("times", str(device))
        if key not in self._kinematics:
            self._kinematics[key] = swing_times(self.config.dt_s, device=device)
        return self._kinematics[key]

    def _kin_columns(self) -> list[int]:
        """Columns of :meth:`kinematics` that are mossy variables, in the encoder's order."""
        kin_names = self.config.swing.variables()
        return [kin_names.index(v.name) for v in self.config.encoding.variables if v.name != "target_height"]

    def _desired(self, t: torch.Tensor, levels: list[int], device) -> torch.Tensor:
        """(B, T, n_kin) mossy kinematics of the desired swings at gain ``levels`` (cached per level)."""
        cfg = self.config
        kin_cols = self._kin_columns()
        kin = torch.empty(len(levels), t.shape[0], len(kin_cols), dtype=torch.float64, device=device)
        for level in set(levels):
            if level not in self._kinematics:
                alpha = float(cfg.curriculum.alpha(torch.tensor(level)))
                self._kinematics[level] = self.kinematics(t, alpha)[:, kin_cols]
            kin[torch.tensor([b for b, lv in enumerate(levels) if lv == level], device=device)] = \
                self._kinematics[level]
        return kin

    def noisy_swing(self, t_s: torch.Tensor, alpha_per_s: torch.Tensor, torque_noise_nm: torch.Tensor):
        """The swing under a noisy torque: the desired swing's torque at each step's midpoint plus
        ``torque_noise_nm`` (B, T, J), held over the step, integrated by RK4 from the desired start.

        Returns the kinematics the mossy fibres see (B, T, 4 J) (q, q̇ and q̈ of the real motion
        at the step starts, and the torque applied, per joint) and the real (q, q̇) (B, T + 1, 2 J)
        at all T + 1 step edges.
        """
        dt = self.config.dt_s
        a = alpha_per_s[:, None]                                                    # (B, 1)
        mid = self.kinematics(t_s + 0.5 * dt, a)                                   # (B, T, 4 J)
        tau = mid[..., 3::4] + torque_noise_nm                                     # (B, T, J)
        start = self.kinematics(t_s[:1], a)[:, 0]                                  # (B, 4 J)
        q, qd = self.arm.rollout(*joint_state(start).chunk(2, dim=-1), tau, dt)    # (B, T+1, J)
        qdd = self.arm.forward_dynamics(q[:, :-1], qd[:, :-1], tau)                 # (B, T, J)
        kin = torch.stack([q[:, :-1], qd[:, :-1], qdd, tau], dim=-1).flatten(-2)   # (B, T, 4 J)
        return kin, torch.cat([q, qd], dim=-1)

    def state_at(self, batch: SwingBatch, release_time_s: torch.Tensor) -> torch.Tensor:
        """(q, q̇) (B, 2 J) at the release, J joints: the ideal swing, or the real one interpolated."""
        if batch.actual is None:        # the desired swing's q and q̇ (its kinematics' first two of each four)
            q, qd, _ = self.config.swing.joints(release_time_s, batch.alpha_per_s)
            return torch.cat([q, qd], dim=-1)
        dt = self.config.dt_s
        x = ((release_time_s - batch.t_s[0]) / dt).clamp(0, batch.t_s.shape[0] - 1e-9)
        k = x.floor().long()
        f = (x - k)[:, None]
        rows = torch.arange(release_time_s.shape[0], device=release_time_s.device)
        return (1 - f) * batch.actual[rows, k] + f * batch.actual[rows, k + 1]

    def throw(self, state: torch.Tensor):
        """Release at arm states (q, q̇) (B, 2 J) -> the ball's flight to the wall."""
        cfg = self.config
        J = cfg.n_joints
        theta, theta_dot = state[:, :J], state[:, J:]
        return flight_to_wall(*self.arm.tip_state(theta, theta_dot), cfg.target.distance_m, cfg.arm.gravity_m_s2)


def with_height(kin: torch.Tensor, names: list[str], target_height_m: torch.Tensor) -> torch.Tensor:
    """(B, T, n_kin) kinematics -> (B, T, n_vars) mossy values, the target height (B,) inserted."""
    if "target_height" not in names:
        return kin
    k = names.index("target_height")
    height = target_height_m[:, None, None].expand(-1, kin.shape[1], 1)
    return torch.cat([kin[..., :k], height, kin[..., k:]], dim=-1)


def joint_state(kinematics: torch.Tensor) -> torch.Tensor:
    """(..., 4 J) columns of :meth:`ArmSwings.kinematics` -> (..., 2 J) arm state (q, q̇), the
    layout :meth:`ArmSwings.throw` takes."""
    return torch.cat([kinematics[..., 0::4], kinematics[..., 1::4]], dim=-1)
