r"""One throwing trial for B independent learners at once, in plain torch (no Lightning).

For every learner: the swing for its current torque gain -> the learner's release distribution
over the swing -> a release time drawn from it -> ballistic flight -> judged against the
learner's target window and the real target -> feedback to the learner (the climbing-fibre error
and the too-high signal; comparators may be allowed more) -> the window shrinks on a hit and grows
10 % on a miss, and a too-high throw lowers the gain 5 %.

:class:`ThrowingTask` is the task: arms (:class:`~cerebtorch.task.arm_swings.ArmSwings`),
curricula, random streams and the judging. The learner is a plug-in
(:mod:`cerebtorch.learners.base`), built from ``config.learner``; the task hands it the swings
(:class:`~cerebtorch.task.batch.SwingBatch`) and, after the throw, only the
:class:`~cerebtorch.task.batch.Feedback` fields it ``observes``. The task's checkpoint is
``state_dict()``, the learner's included.

Output checks (:mod:`cerebtorch.learners.output_checks`): a (B, T) float64 release distribution
of rows >= 0 summing to 1, with a context; anything else stops the trial (``LearnerOutputError``).

Numerical guard: after every trial the task checks each learner's state, release distribution
and throw; a learner that is no longer finite is reported by index, seed and trial number, and
then either dropped (``on_nonfinite="drop_learner"``: it stops counting, its rows stop, the
others go on unaffected) or the trial raises :class:`NonFiniteError` (``on_nonfinite="stop"``).

Randomness: learner ``b`` owns ``torch.Generator`` seeded ``seed + b``; each trial draws the same
number of uniforms from it, so a learner's results do not depend on the batch it runs in.
"""

from __future__ import annotations

import warnings

from typing import Literal

import torch

from cerebtorch.learners.base import Learner, check_checkpointable
from cerebtorch.learners.output_checks import check_distribution, release_output
from cerebtorch.network.release import sample_release_step
from cerebtorch.network.backend import row_threads
from cerebtorch.physics.target import Outcome, classify, hits
from cerebtorch.task.arm_swings import ArmSwings
from cerebtorch.task.batch import (NONFINITE_CHECKS, Feedback, NonFiniteError, NonFiniteWarning, SwingBatch,
                                   TrialResult, UnreachableTargetWarning, rows_finite)
from cerebtorch.task.checkpoint_upgrades import upgrade_task_state_dict
from cerebtorch.physics.swings import swing_steps
from cerebtorch.task.config import NoiseParams, ThrowingConfig
from cerebtorch.task.curriculum import update_curriculum
from cerebtorch.task.reachability import reachability_warning, release_window
from cerebtorch.validation import ConfigError, check_choice

__all__ = ["Feedback", "NoiseParams", "NonFiniteError", "NonFiniteWarning", "SwingBatch",
           "ThrowingConfig", "ThrowingTask", "TrialResult", "UnreachableTargetWarning", "reachability_warning",
           "release_window", "snapshot"]

NONFINITE_POLICIES = ("drop_learner", "stop")
"""what :class:`ThrowingTask` does when a learner's state becomes NaN or infinite"""

N_UNIFORMS = 2
"""uniforms drawn per learner per trial: release bin, position within the bin"""


class ThrowingTask(torch.nn.Module):
    """B independent learners and their arms; :meth:`trial` runs one trial each."""

    def __init__(self, config: ThrowingConfig = ThrowingConfig(), n_learners: int = 1,
                 seed: int = 0, device: str | torch.device = "cpu", learner: Learner | None = None,
                 on_nonfinite: Literal["drop_learner", "stop"] = "drop_learner"):
        super().__init__()
        check_choice("on_nonfinite", on_nonfinite, NONFINITE_POLICIES)
        if not isinstance(n_learners, int) or isinstance(n_learners, bool) or not 1 <= n_learners <= 1 << 20:
            raise ConfigError(f"n_learners must be an integer in [1, 1048576], got {n_learners!r}")
        if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2**62:
            raise ConfigError(f"seed must be an integer in [0, 2**62), got {seed!r}")
        self.config, self.n_learners, self.seed = config, n_learners, seed
        self.on_nonfinite = on_nonfinite
        self.swings = ArmSwings(config, device)
        self.learner = learner if learner is not None else config.learner.build(
            config.task_spec(), n_learners, seed, device)
        check_checkpointable(self.learner)
        B, K = n_learners, config.targets.n_slots
        # one target window and one gain level per curriculum slot (a target height, see
        # cerebtorch.task.targets); the paper has one slot
        self.register_buffer("half_widths_m", torch.full(
            (B, K), config.curriculum.initial_half_width_m, dtype=torch.float64, device=device))
        self.register_buffer("gain_levels", torch.zeros(B, K, dtype=torch.int64, device=device))
        self.register_buffer("trial_count", torch.zeros((), dtype=torch.int64))
        self.generators = [torch.Generator().manual_seed(seed + b) for b in range(B)]
        # the target each learner aims at now, and its slot
        # (slot 0's height until the first draw; one height draws nothing)
        self.register_buffer("target_height_m", torch.full(
            (B,), config.targets.slot_heights(config.target.height_m)[0], dtype=torch.float64, device=device))
        self.register_buffer("target_slot", torch.zeros(B, dtype=torch.int64, device=device))
        if config.targets.draws and not config.targets.per_trial:
            self._draw_targets()
        self.register_load_state_dict_pre_hook(upgrade_task_state_dict)
        # learners still running (False: dropped after becoming non-finite); the checkpoint
        # carries it in the extra state, so checkpoints from before the guard still load
        self.register_buffer("active", torch.ones(B, dtype=torch.bool, device=device), persistent=False)
        self.nonfinite_events: list[tuple[int, int, str]] = []
        """(learner, trial, what) for every learner dropped so far, in order"""

    # ------------------------------------------------------------------ state
    @property
    def device(self) -> torch.device:
        return self.half_widths_m.device

    def _current(self, table: torch.Tensor) -> torch.Tensor:
        """(B, K) per-slot values -> (B,) each learner's value for its current target (one slot: a view)."""
        if table.shape[1] == 1:
            return table[:, 0]
        return table.gather(1, self.target_slot[:, None])[:, 0]

    @property
    def gain_level(self) -> torch.Tensor:
        """(B,) int64: each learner's gain level for its current target."""
        return self._current(self.gain_levels)

    @property
    def half_width_m(self) -> torch.Tensor:
        """(B,) float64: each learner's target window for its current target."""
        return self._current(self.half_widths_m)

    @property
    def alpha_per_s(self) -> torch.Tensor:  # (B,) float64
        return self.config.curriculum.alpha(self.gain_level)

    def _draw_targets(self) -> None:
        """Each learner draws its target from its own stream (one uniform)."""
        u = torch.stack([torch.rand((), generator=g, dtype=torch.float64) for g in self.generators])
        height, slot = self.config.targets.pick(u.to(self.device), self.config.target.height_m)
        self.target_height_m, self.target_slot = height, slot

    def get_extra_state(self) -> dict:
        return {"generators": [g.get_state() for g in self.generators],
                "active": self.active.cpu().clone(), "nonfinite_events": list(self.nonfinite_events)}

    def set_extra_state(self, state: dict) -> None:
        if not isinstance(state, dict) or "generators" not in state:
            raise ConfigError("checkpoint: the task's extra state holds no random streams")
        states = state["generators"]
        if len(states) != self.n_learners:
            raise ConfigError(f"checkpoint holds {len(states)} learners' random streams, this run has "
                              f"n_learners={self.n_learners}")
        for g, s in zip(self.generators, states):
            g.set_state(s)
        if "active" in state:              # checkpoints before the non-finite guard: all active
            self.active = state["active"].to(dtype=torch.bool, device=self.device).clone()
        self.nonfinite_events = [tuple(e) for e in state.get("nonfinite_events", [])]

    # ------------------------------------------------------------------ numerical guard
    def learner_finite(self) -> torch.Tensor:
        """(B,) True where the learner's state and the task's own per-learner state are finite."""
        return self.learner.finite().to(self.device) & torch.isfinite(self.half_width_m)

    def _guard(self, finite: torch.Tensor, trial: int, what: str) -> bool:
        """Report learners that are active but no longer ``finite`` (B,); drop them (and return
        True) or raise. False: nobody was dropped."""
        bad = self.active & ~finite
        if not bool(bad.any()):
            return False
        idx = bad.nonzero().flatten().tolist()
        who = ", ".join(f"{b} (seed {self.seed + b})" for b in idx)
        message = (f"learner{'s' if len(idx) > 1 else ''} {who}: {what} became non-finite (NaN or inf) "
                   f"at trial {trial}")
        if self.on_nonfinite == "stop" or bool((self.active & finite).sum() == 0):
            none_left = self.on_nonfinite != "stop"
            if none_left:
                message += "; no learner is left"
            raise NonFiniteError(message, idx, trial, what=what, no_learner_left=none_left)
        self.active = self.active & finite
        self.nonfinite_events.extend((b, trial, what) for b in idx)
        warnings.warn(message + f"; dropped, {int(self.active.sum())} learner(s) go on", NonFiniteWarning,
                      stacklevel=3)
        return True

    def clear_cache(self) -> None:
        """Forget cached swings (after moving to another device)."""
        self.swings.clear()
        self.learner.clear_cache()

    # ------------------------------------------------------------------ the arm (ArmSwings)
    @property
    def arm(self):
        return self.swings.arm

    def kinematics(self, t_s: torch.Tensor, alpha_per_s: float | torch.Tensor) -> torch.Tensor:
        """:meth:`ArmSwings.kinematics <cerebtorch.task.arm_swings.ArmSwings.kinematics>`."""
        return self.swings.kinematics(t_s, alpha_per_s)

    def swing_batch(self, noise: torch.Tensor | None = None) -> SwingBatch:
        """This trial's swings (:meth:`ArmSwings.batch <cerebtorch.task.arm_swings.ArmSwings.batch>`)."""
        return self.swings.batch(self, noise)

    def noisy_swing(self, t_s: torch.Tensor, alpha_per_s: torch.Tensor, torque_noise_nm: torch.Tensor):
        """:meth:`ArmSwings.noisy_swing <cerebtorch.task.arm_swings.ArmSwings.noisy_swing>`."""
        return self.swings.noisy_swing(t_s, alpha_per_s, torque_noise_nm)

    def throw(self, state: torch.Tensor):
        """Release at arm states (q, q̇) (B, 2 J) -> the ball's flight to the wall."""
        return self.swings.throw(state)

    def mossy_names(self) -> list[str]:
        return [v.name for v in self.config.encoding.variables]

    def feedback(self, **values) -> Feedback:
        """A :class:`Feedback` holding only the fields the learner observes."""
        allowed = set(self.learner.observes)
        return Feedback(**{name: (values[name] if name in allowed else None) for name in Feedback._fields})

    def _draws(self) -> tuple[torch.Tensor, torch.Tensor | None]:
        """This trial's random numbers from each learner's own stream: (B, 2 or 3) for the release
        (bin, position in the bin, jitter), and (B, T, J + n_vars) normals for a noisy swing (J joints)."""
        noise, T = self.config.noise, swing_steps(self.config.dt_s)
        jitter = noise.release_jitter_s > 0
        # each learner's draws in the order torch.rand(2), torch.randn(1), torch.randn(T, width) would
        # make them (the same kernels on the same sizes: the same numbers), written in place into
        # rows of one tensor: half the time of a tensor per draw and a stack
        uniforms = torch.empty(self.n_learners, N_UNIFORMS + int(jitter), dtype=torch.float64)
        normals = torch.empty(self.n_learners, T, self.config.n_joints + len(self.config.encoding.variables),
                              dtype=torch.float64) if noise.swing_is_noisy else None
        for b, (row, g) in enumerate(zip(uniforms.unbind(0), self.generators, strict=True)):
            if jitter:
                row[:N_UNIFORMS].uniform_(generator=g)
                row[N_UNIFORMS:].normal_(generator=g)
            else:
                row.uniform_(generator=g)
            if normals is not None:
                normals[b].normal_(generator=g)
        return uniforms.to(self.device), None if normals is None else normals.to(self.device)

    # ------------------------------------------------------------------ trial
    @torch.no_grad()
    def trial(self) -> TrialResult:
        """Run one trial for every learner, let each learn, and return what happened."""
        cfg = self.config
        if cfg.targets.per_trial:            # this trial's target, before the trial's other draws
            self._draw_targets()
        uniforms, normals = self._draws()
        batch = self.swing_batch(normals)
        trial = int(self.trial_count)
        probs, context = release_output(self.learner, batch, trial)              # (B, T), checked
        self._guard(rows_finite(probs), trial, NONFINITE_CHECKS[0])
        check_distribution(self.learner, probs, self.active, trial)   # >= 0, rows sum to 1
        everyone = bool(self.active.all())  # only a guard drops a learner
        if not everyone:                    # dropped learners draw as before, from a harmless uniform
            probs = torch.where(self.active[:, None], probs, torch.ones_like(probs))
        with row_threads(probs.shape[0]):  # a scan and a search per row: the same bits on any thread count
            step = sample_release_step(probs, uniforms[:, 0])                      # (B,)
        release_time = batch.t_s[step] + uniforms[:, 1] * cfg.dt_s                 # (B,) s
        if cfg.noise.release_jitter_s > 0:
            release_time = (release_time + cfg.noise.release_jitter_s * uniforms[:, 2]).clamp(
                float(batch.t_s[0]), float(batch.t_s[-1]) + cfg.dt_s * (1 - 1e-9))
        alpha = batch.alpha_per_s
        state = self.swings.state_at(batch, release_time)                                # (B, 2)
        flight = self.throw(state)
        centre = self.target_height_m.clone()
        outcome = classify(flight, centre, cfg.target.radius_m)
        window, level = self.half_width_m.clone(), self.gain_level.clone()
        window_hit = hits(flight, centre, window)
        too_high = outcome == int(Outcome.TOO_HIGH)
        feedback = self.feedback(cf_error=~window_hit, too_high=too_high,
                                 height_at_wall_m=flight.height_at_wall_m,
                                 window_centre_m=centre, window_half_width_m=window)
        with torch.enable_grad():           # gradient-trained comparators learn here
            self.learner.learn(batch, context, release_time, feedback)
        new_window, new_level = update_curriculum(cfg.curriculum, window, level, window_hit, too_high,
                                                  cfg.target.radius_m)
        slot = self.target_slot[:, None]
        self.half_widths_m = self.half_widths_m.scatter(1, slot, new_window[:, None])
        self.gain_levels = self.gain_levels.scatter(1, slot, new_level[:, None])
        thrown = torch.cat([state, torch.stack([release_time, flight.height_at_wall_m], -1)], -1)   # one check, by rows
        dropped = self._guard(self.learner_finite() & rows_finite(thrown), trial, NONFINITE_CHECKS[1])
        self.trial_count.add_(1)                       # in place, as += is (without Module.__setattr__)
        return TrialResult(
            trial=trial, alpha_per_s=alpha, gain_level=level, release_step=step,
            release_time_s=release_time, release_theta_rad=state[:, 0],
            release_theta_dot_rad_s=state[:, cfg.n_joints],
            height_at_wall_m=flight.height_at_wall_m, outcome=outcome,
            hit=outcome == int(Outcome.HIT), too_high=too_high, window_hit=window_hit,
            window_half_width_m=window, spikes=self.learner.trial_spikes(context),
            active=None if everyone and not dropped else self.active.clone(), target_height_m=centre,
            release_probability=probs)


@torch.no_grad()
def snapshot(task: ThrowingTask, learners: int | None = None) -> dict:
    """What the paper's figures need of the learners now, for the first ``learners`` of them.

    Deterministic (no random draws, no learning). Always: the swing times, each learner's gain,
    level, window and release distribution; a cerebellar learner adds its release PC's synaptic
    currents, all PCs' spikes and drive, the state PCs' AB signals and the release PC's weights.
    CPU tensors.
    """
    n = task.n_learners if learners is None else min(learners, task.n_learners)
    batch = task.swing_batch()
    out = {"trial": int(task.trial_count), "t_s": batch.t_s.cpu(), "dt_s": task.config.dt_s,
           "alpha_per_s": task.alpha_per_s[:n].cpu(), "gain_level": task.gain_level[:n].cpu(),
           "half_width_m": task.half_width_m[:n].cpu()}
    out.update(task.learner.snapshot(batch, n))
    return out
