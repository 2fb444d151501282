r"""One throwing trial for B independent learners at once, in plain torch (no Lightning).

For every learner: the swing for its current torque gain -> the learner's release distribution
over the swing -> a release time drawn from it -> ballistic flight -> judged against the
learner's target window and the real target -> feedback to the learner (the climbing-fibre error
and the too-high signal; comparators may be allowed more) -> the window shrinks on a hit and grows
10 % on a miss, and a too-high throw lowers the gain 5 %.

:class:`ThrowingTask` is the task: arms, curricula, random streams and the judging. The learner
is a separate module (default: :class:`cerebtorch.learners.cerebellar.CerebellarLearner`, the paper's
model; ``config.learner`` picks a comparator) with two methods, ``release_probability(batch) ->
(p (B, T), context)`` and ``learn(batch, context, release_time_s, feedback)``, and a tuple
``observes`` naming the :class:`Feedback` fields it may see; the task hands it nothing else.

The learner protocol also asks, so that a checkpoint carries everything a learner is:

- all learned state lives in parameters or buffers whose first dimension is B (the task's
  checkpoint is ``state_dict()``), and whatever is not a tensor there (a ``torch.optim``
  optimiser's moments and step counts, a private random stream) is returned by the learner's
  ``get_extra_state()`` and restored by its ``set_extra_state()``; a learner holding an
  optimiser without them is refused (:class:`ConfigError`) rather than silently resumed with a
  fresh optimiser;
- optionally ``finite() -> (B,) bool``, True where the learner's state is finite (otherwise
  every floating parameter and buffer with a leading B dimension is checked).

Numerical guard: after every trial the task checks each learner's state, release distribution
and throw; a learner that is no longer finite is reported by index, seed and trial number, and
then either dropped (``on_nonfinite="drop_learner"``: it stops counting, its rows stop, the
others go on unaffected) or the trial raises :class:`NonFiniteError` (``on_nonfinite="stop"``).

Randomness: learner ``b`` owns ``torch.Generator`` seeded ``seed + b``; each trial draws the same
number of uniforms from it, so a learner's results do not depend on the batch it runs in.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import warnings
from typing import NamedTuple

import torch

from cerebtorch.network.cerebellum import PurkinjeParams, sample_release_step
from cerebtorch.network.encoding import EncodingParams
from cerebtorch.network.plasticity import PlasticityParams
from cerebtorch.physics.arm import ArmParams, SerialArm
from cerebtorch.physics.ballistics import flight_to_wall
from cerebtorch.physics.target import Outcome, TargetParams, classify
from cerebtorch.physics.trajectory import paper_torque, paper_trajectory, swing_times
from cerebtorch.physics.two_link import ElbowParams, two_link_joints
from cerebtorch.learners.comparator_params import ComparatorParams
from cerebtorch.task.curriculum import CurriculumParams, update_curriculum
from cerebtorch.task.targets import TargetHeights, aimed_heights
from cerebtorch.validation import ConfigError, check_choice, check_positive, check_range

NONFINITE_POLICIES = ("drop_learner", "stop")
"""what :class:`ThrowingTask` does when a learner's state becomes NaN or infinite"""

MIN_DT_S = 1e-4
"""smallest simulation step (s)"""

MAX_PARALLEL_FIBRES = 100_000
"""most granule + stellate cells (the paper: 3680 + 600)"""
MAX_TRACE_VALUES = 50_000_000
"""most steps x parallel fibres in one swing's traces (the paper: 500 x 4280 = 2.1e6)"""
MAX_STATE_CELLS = 64
"""most state Purkinje cells (the paper: 5)"""

N_UNIFORMS = 2
"""uniforms drawn per learner per trial: release bin, position within the bin"""


@dataclass(frozen=True)
class NoiseParams:
    """Noise in sensing, actuation and release timing; each learner draws it from its own stream."""

    sensory_sd: float = 0.0
    """sd of Gaussian noise added to every mossy-fibre value at every step, as a fraction of that
    variable's encoder range (0: none)"""
    motor_sd_nm: float = 0.0
    """sd of Gaussian noise added to the torque, held over each step (N m); the arm then follows
    forward dynamics of the noisy torque instead of the ideal swing (0: none)"""
    release_jitter_s: float = 0.0
    """sd of Gaussian jitter added to the chosen release time (s) (0: none)"""

    def __post_init__(self) -> None:
        check_positive("noise.sensory_sd", self.sensory_sd, upper=10.0, allow_zero=True)
        check_positive("noise.motor_sd_nm", self.motor_sd_nm, upper=1000.0, allow_zero=True)
        check_positive("noise.release_jitter_s", self.release_jitter_s, upper=0.1, allow_zero=True)

    @property
    def swing_is_noisy(self) -> bool:
        """True when learners' swings differ from trial to trial (no cached swings)."""
        return self.sensory_sd > 0 or self.motor_sd_nm > 0


@dataclass(frozen=True)
class ThrowingConfig:
    """Everything that defines the model and the task (one frozen value per concern)."""

    dt_s: float = 0.001
    """simulation time step (s)"""
    arm: ArmParams = field(default_factory=ArmParams)
    """the arm: the paper's single link (default), or two links (shoulder + elbow, see ``elbow``)"""
    elbow: ElbowParams = field(default_factory=ElbowParams)
    """the elbow's desired swing (used only with a two-link arm)"""
    target: TargetParams = field(default_factory=TargetParams)
    """the wall and target"""
    targets: TargetHeights = field(default_factory=TargetHeights)
    """several target heights per learner or per trial (default: the one ``target.height_m``)"""
    encoding: EncodingParams = field(default_factory=EncodingParams)
    """mossy fibres -> granule and stellate cells"""
    purkinje: PurkinjeParams = field(default_factory=PurkinjeParams)
    """Purkinje layer, AB signals and release sampling"""
    plasticity: PlasticityParams = field(default_factory=PlasticityParams)
    """AB-PF learning rates"""
    curriculum: CurriculumParams = field(default_factory=CurriculumParams)
    """target window and gain heuristic"""
    noise: NoiseParams = field(default_factory=NoiseParams)
    """sensory, motor and release-timing noise (default: none, as in the paper)"""
    comparator: ComparatorParams = field(default_factory=ComparatorParams)
    """hyper-parameters of the comparator learners (used when learner is not 'cerebellum')"""
    learner: str = "cerebellum"
    """which learner chooses the release: 'cerebellum' (the paper's model and its ablations, see
    ``plasticity.rule`` / ``plasticity.cf_forgets``), or a comparator: 'gradient', 'reinforce'"""
    dtype: str = "float32"
    """dtype of the network tensors ('float32' or 'float64'); physics is always float64"""
    fast: bool = True
    """cached swings, grouped products and compiled kernels (False: the straightforward path)"""
    compiled_kernels: bool = True
    """with ``fast``, the compiled CPU kernels on the CPU (False: the device-generic torch fast path
    that a GPU runs, e.g. to check it on a CPU)"""

    def __post_init__(self) -> None:
        # below 0.1 ms a swing has > 5000 steps and its cached traces grow past memory (a hostile
        # dt_s = 1e-5 once took 21 GB for one learner); above 10 ms the neurons are not resolved
        check_range("dt_s", self.dt_s, MIN_DT_S, 0.01, reason="at most 5000 steps per 0.5 s swing")
        steps = 0.5 / self.dt_s
        if abs(steps - round(steps)) > 1e-6:
            raise ConfigError(f"dt_s must divide the 0.5 s swing into whole steps, got {self.dt_s!r}")
        self.encoding.check_dt(self.dt_s)
        self.purkinje.neuron.check_dt(self.dt_s, "dt_s (Purkinje cells)")
        self.purkinje.state_neuron.check_dt(self.dt_s, "dt_s (state Purkinje cells)")
        # counts against the paper's layout (3680 granule + 600 stellate cells, 6 Purkinje cells):
        # each grid is bounded on its own, these bound the whole, so a config cannot ask for more
        # memory than a workstation has (a cached swing holds steps x n_pf traces per gain level)
        n_pf = self.encoding.n_granule + self.encoding.n_stellate
        if n_pf > MAX_PARALLEL_FIBRES:
            raise ConfigError(f"encoding.granule_grids + encoding.stellate_grids: {n_pf} cells in all, allowed at "
                              f"most {MAX_PARALLEL_FIBRES} (the paper has 4280)")
        if round(0.5 / self.dt_s) * n_pf > MAX_TRACE_VALUES:
            raise ConfigError(f"dt_s={self.dt_s:g} with {n_pf} granule and stellate cells needs "
                              f"{round(0.5 / self.dt_s) * n_pf:.3g} trace values per swing, allowed at most "
                              f"{MAX_TRACE_VALUES:.3g} (raise dt_s or shrink encoding.*_grids)")
        if len(self.purkinje.state_cells) > MAX_STATE_CELLS:
            raise ConfigError(f"purkinje.state_cells: {len(self.purkinje.state_cells)} cells, allowed at most "
                              f"{MAX_STATE_CELLS} (the paper has 5)")
        check_choice("dtype", self.dtype, ("float32", "float64"))
        check_choice("learner", self.learner, LEARNERS)
        if len(self.arm.links) not in (1, 2):
            raise ConfigError("the throwing task drives a one-link (the paper's) or a two-link arm: arm.links "
                              f"must have 1 or 2 links, got {len(self.arm.links)}")
        names = [v.name for v in self.encoding.variables]
        for cell in self.purkinje.state_cells:
            if cell.variable not in names:
                raise ConfigError(f"purkinje.state_cells: variable {cell.variable!r} is not a mossy "
                                  f"variable {names}")
        produced = self.swing_variables
        for name in names:
            if name not in produced:
                raise ConfigError(f"encoding.variables: {name!r} is not produced by the task with a "
                                  f"{len(self.arm.links)}-link arm; choose from {list(produced)}")

    @property
    def n_joints(self) -> int:
        return len(self.arm.links)

    @property
    def swing_variables(self) -> tuple[str, ...]:
        """Mossy-fibre variables this configuration's task provides."""
        return KINEMATIC_VARIABLES[self.n_joints] + ("target_height",)

    @property
    def torch_dtype(self) -> torch.dtype:
        return getattr(torch, self.dtype)


KINEMATIC_VARIABLES = {1: ("theta", "theta_dot", "theta_ddot", "torque"),
                       2: ("theta", "theta_dot", "theta_ddot", "torque",
                           "theta2", "theta2_dot", "theta2_ddot", "torque2")}
"""the arm's state and command along the swing, per number of joints (joint 1 is the shoulder,
``*2`` the elbow); the columns of :meth:`ThrowingTask.kinematics`"""
SWING_VARIABLES = KINEMATIC_VARIABLES[2] + ("target_height",)
"""every mossy-fibre variable the task can provide: the kinematics and the trial's target height"""
LEARNERS = ("cerebellum", "gradient", "reinforce")


class SwingBatch(NamedTuple):
    """This trial's swings: what a learner may observe of the arm before the release."""

    t_s: torch.Tensor             # (T,) float64, swing times
    alpha_per_s: torch.Tensor     # (B,) float64, each learner's torque gain
    mossy: torch.Tensor           # (B, T, n_vars) float64, mossy-fibre values along the swing
    groups: list                  # [(key, learner indices)]: learners whose swings are identical;
    #                               key None: a one-off (noisy) swing that must not be cached
    actual: torch.Tensor | None   # (B, T + 1, 2) θ, θ̇ the arm really followed (motor noise), else None


class Feedback(NamedTuple):
    """What the task tells a learner after its throw, (B,) each. A field the learner does not
    list in its ``observes`` is ``None``."""

    cf_error: torch.Tensor | None           # bool: outside the target window (the CF's signal)
    too_high: torch.Tensor | None           # bool: above the real target's top
    height_at_wall_m: torch.Tensor | None   # float64: where the ball crossed the wall (0: did not)
    window_centre_m: torch.Tensor | None    # float64: the target window's centre
    window_half_width_m: torch.Tensor | None  # float64: the window the throw was judged against


class TrialResult(NamedTuple):
    """One trial's outcome for every learner, each (B,) unless noted."""

    trial: int
    alpha_per_s: torch.Tensor
    gain_level: torch.Tensor
    release_step: torch.Tensor
    release_time_s: torch.Tensor
    release_theta_rad: torch.Tensor   # joint 1 (the shoulder of a two-link arm)
    release_theta_dot_rad_s: torch.Tensor
    height_at_wall_m: torch.Tensor
    outcome: torch.Tensor         # Outcome code against the real target
    hit: torch.Tensor             # real target hit
    too_high: torch.Tensor
    window_hit: torch.Tensor      # inside the learner's target window: learning kept
    window_half_width_m: torch.Tensor  # the window the throw was judged against
    spikes: torch.Tensor | None   # (B, T, n_pc) Purkinje spikes of this trial (cerebellar learners)
    active: torch.Tensor | None = None  # bool: learners still running after this trial (None: all)
    target_height_m: torch.Tensor | None = None  # float64: the target centre this trial aimed at


class NonFiniteError(RuntimeError):
    """A learner's state became NaN or infinite (the message names learner, seed and trial)."""

    def __init__(self, message: str, learners: list[int], trial: int):
        super().__init__(message)
        self.learners, self.trial = learners, trial


def build_learner(config: ThrowingConfig, n_learners: int, seed: int, device) -> torch.nn.Module:
    """The learner ``config.learner`` names, for ``n_learners`` learners."""
    if config.learner == "cerebellum":
        from cerebtorch.learners.cerebellar import CerebellarLearner

        return CerebellarLearner(config, n_learners, device)
    try:
        from cerebtorch.learners import build_comparator
    except ImportError as e:
        raise ConfigError(f"learner {config.learner!r} is not available in this installation ({e})") from e

    return build_comparator(config, n_learners, seed, device)


class ThrowingTask(torch.nn.Module):
    """B independent learners and their arms; :meth:`trial` runs one trial each."""

    def __init__(self, config: ThrowingConfig = ThrowingConfig(), n_learners: int = 1,
                 seed: int = 0, device: str | torch.device = "cpu", learner: torch.nn.Module | None = None,
                 on_nonfinite: str = "drop_learner"):
        super().__init__()
        check_choice("on_nonfinite", on_nonfinite, NONFINITE_POLICIES)
        if not isinstance(n_learners, int) or isinstance(n_learners, bool) or not 1 <= n_learners <= 1 << 20:
            raise ConfigError(f"n_learners must be an integer in [1, 1048576], got {n_learners!r}")
        if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2**62:
            raise ConfigError(f"seed must be an integer in [0, 2**62), got {seed!r}")
        self.config, self.n_learners, self.seed = config, n_learners, seed
        self.on_nonfinite = on_nonfinite
        self.arm = SerialArm(config.arm)
        self.learner = learner if learner is not None else build_learner(config, n_learners, seed, device)
        _check_checkpointable(self.learner)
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
        self.register_load_state_dict_pre_hook(_upgrade_state_dict)
        # learners still running (False: dropped after becoming non-finite); the checkpoint
        # carries it in the extra state, so checkpoints from before the guard still load
        self.register_buffer("active", torch.ones(B, dtype=torch.bool, device=device), persistent=False)
        self.nonfinite_events: list[tuple[int, int, str]] = []
        """(learner, trial, what) for every learner dropped so far, in order"""
        self._kinematics: dict = {}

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
        if hasattr(self.learner, "finite"):
            ok = self.learner.finite().to(self.device)
        else:
            ok = torch.ones(self.n_learners, dtype=torch.bool, device=self.device)
            for t in list(self.learner.parameters()) + list(self.learner.buffers()):
                if t.is_floating_point() and t.dim() >= 1 and t.shape[0] == self.n_learners:
                    ok &= torch.isfinite(t.detach()).reshape(self.n_learners, -1).all(1).to(self.device)
        return ok & torch.isfinite(self.half_width_m)

    def _guard(self, finite: torch.Tensor, trial: int, what: str) -> None:
        """Report learners that are active but no longer ``finite`` (B,); drop them or raise."""
        bad = self.active & ~finite
        if not bool(bad.any()):
            return
        idx = bad.nonzero().flatten().tolist()
        who = ", ".join(f"{b} (seed {self.seed + b})" for b in idx)
        message = (f"learner{'s' if len(idx) > 1 else ''} {who}: {what} became non-finite (NaN or inf) "
                   f"at trial {trial}")
        if self.on_nonfinite == "stop" or bool((self.active & finite).sum() == 0):
            if self.on_nonfinite != "stop":
                message += "; no learner is left"
            raise NonFiniteError(message, idx, trial)
        self.active = self.active & finite
        self.nonfinite_events.extend((b, trial, what) for b in idx)
        warnings.warn(message + f"; dropped, {int(self.active.sum())} learner(s) go on", NonFiniteWarning,
                      stacklevel=3)

    def clear_cache(self) -> None:
        """Forget cached swings (after moving to another device)."""
        self._kinematics.clear()
        if hasattr(self.learner, "clear_cache"):
            self.learner.clear_cache()

    # ------------------------------------------------------------------ the arm
    def kinematics(self, t_s: torch.Tensor, alpha_per_s: float | torch.Tensor) -> torch.Tensor:
        """Times -> (..., 4 per joint): θ, θ̇, θ̈ and the torque τ of each joint along the desired
        swing (columns :data:`KINEMATIC_VARIABLES`), float64.

        One link: the paper's swing and torque. Two links: the shoulder follows the paper's profile,
        the elbow :class:`~cerebtorch.physics.two_link.ElbowParams`; torques by inverse dynamics.
        """
        if self.config.n_joints == 1:
            link = self.config.arm.links[0]
            theta, theta_dot, theta_ddot = paper_trajectory(t_s, alpha_per_s)
            torque = paper_torque(theta, theta_ddot, link, self.config.arm.gravity_m_s2)
            return torch.stack([theta, theta_dot, theta_ddot, torque], dim=-1)
        q, qd, qdd = two_link_joints(t_s, alpha_per_s, self.config.elbow)            # (..., 2) each
        tau = self.arm.inverse_dynamics(q, qd, qdd)
        return torch.stack([q[..., 0], qd[..., 0], qdd[..., 0], tau[..., 0],
                            q[..., 1], qd[..., 1], qdd[..., 1], tau[..., 1]], dim=-1)

    def mossy_names(self) -> list[str]:
        return [v.name for v in self.config.encoding.variables]

    def swing_batch(self, noise: torch.Tensor | None = None) -> SwingBatch:
        """This trial's swings, grouped by gain level and target (identical swings share their work).

        ``noise`` (B, T, J + n_vars) standard normals per learner: the first J columns perturb the
        J joint torques (motor noise), the rest the mossy values (sensory noise); None for
        noise-free swings.
        """
        cfg = self.config
        t = swing_times(cfg.dt_s, device=self.device)                              # (T,)
        names = self.mossy_names()
        kin_names = KINEMATIC_VARIABLES[cfg.n_joints]
        kin_cols = [kin_names.index(n) for n in names if n != "target_height"]
        levels = self.gain_level.tolist()
        kin = torch.empty(self.n_learners, t.shape[0], len(kin_cols), dtype=torch.float64, device=self.device)
        for level in set(levels):
            if level not in self._kinematics:
                alpha = float(cfg.curriculum.alpha(torch.tensor(level)))
                self._kinematics[level] = self.kinematics(t, alpha)[:, kin_cols]
            kin[torch.tensor([b for b, lv in enumerate(levels) if lv == level], device=self.device)] = \
                self._kinematics[level]
        noisy = noise is not None and cfg.noise.swing_is_noisy
        # a swing is fixed by its gain level, and by the target when the mossy fibres carry it; a
        # noisy swing, or a height drawn from a range, is every learner's own (key None: not cached)
        sees_height = "target_height" in names
        if noisy or (sees_height and cfg.targets.is_range):
            out = [(None, torch.tensor([b], device=self.device)) for b in range(self.n_learners)]
        else:
            keys = zip(levels, self.target_slot.tolist()) if sees_height else levels
            groups: dict = {}
            for b, key in enumerate(keys):
                groups.setdefault(key, []).append(b)
            out = [(key, torch.tensor(idx, device=self.device)) for key, idx in groups.items()]
        actual = None
        if noisy and cfg.noise.motor_sd_nm > 0:
            full, actual = self.noisy_swing(t, self.alpha_per_s, cfg.noise.motor_sd_nm * noise[..., :cfg.n_joints])
            kin = full[..., kin_cols]
        mossy = self._with_height(kin, names)
        if noisy and cfg.noise.sensory_sd > 0:
            span = torch.tensor([v.high - v.low for v in cfg.encoding.variables], dtype=torch.float64,
                                device=self.device)
            mossy = mossy + cfg.noise.sensory_sd * span * noise[..., cfg.n_joints:]
        return SwingBatch(t_s=t, alpha_per_s=self.alpha_per_s, mossy=mossy, groups=out, actual=actual)

    def _with_height(self, kin: torch.Tensor, names: list[str]) -> torch.Tensor:
        """(B, T, n_kin) kinematics -> (B, T, n_vars) mossy values, the target height inserted."""
        if "target_height" not in names:
            return kin
        k = names.index("target_height")
        height = self.target_height_m[:, None, None].expand(-1, kin.shape[1], 1)
        return torch.cat([kin[..., :k], height, kin[..., k:]], dim=-1)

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

    def _state_at(self, batch: SwingBatch, release_time_s: torch.Tensor) -> torch.Tensor:
        """(q, q̇) (B, 2 J) at the release, J joints: the ideal swing, or the real one interpolated."""
        if batch.actual is None:
            return joint_state(self.kinematics(release_time_s[:, None], batch.alpha_per_s[:, None])[:, 0])
        dt = self.config.dt_s
        x = ((release_time_s - batch.t_s[0]) / dt).clamp(0, batch.t_s.shape[0] - 1e-9)
        k = x.floor().long()
        f = (x - k)[:, None]
        rows = torch.arange(self.n_learners, device=self.device)
        return (1 - f) * batch.actual[rows, k] + f * batch.actual[rows, k + 1]

    def throw(self, state: torch.Tensor):
        """Release at arm states (q, q̇) (B, 2 J) -> the ball's flight to the wall."""
        cfg = self.config
        J = cfg.n_joints
        theta, theta_dot = state[:, :J], state[:, J:]
        return flight_to_wall(self.arm.forward_kinematics(theta), self.arm.tip_velocity(theta, theta_dot),
                              cfg.target.distance_m, cfg.arm.gravity_m_s2)

    def feedback(self, **values) -> Feedback:
        """A :class:`Feedback` holding only the fields the learner observes."""
        allowed = set(getattr(self.learner, "observes", ()))
        return Feedback(**{name: (values[name] if name in allowed else None) for name in Feedback._fields})

    def _draws(self) -> tuple[torch.Tensor, torch.Tensor | None]:
        """This trial's random numbers from each learner's own stream: (B, 2 or 3) for the release
        (bin, position in the bin, jitter), and (B, T, J + n_vars) normals for a noisy swing (J joints)."""
        noise, T = self.config.noise, round(0.5 / self.config.dt_s)
        uniforms, normals = [], []
        for g in self.generators:
            u = torch.rand(N_UNIFORMS, generator=g, dtype=torch.float64)
            if noise.release_jitter_s > 0:
                u = torch.cat([u, torch.randn(1, generator=g, dtype=torch.float64)])
            uniforms.append(u)
            if noise.swing_is_noisy:
                normals.append(torch.randn(T, self.config.n_joints + len(self.config.encoding.variables), generator=g,
                                           dtype=torch.float64))
        normals = torch.stack(normals).to(self.device) if normals else None
        return torch.stack(uniforms).to(self.device), normals

    # ------------------------------------------------------------------ trial
    @torch.no_grad()
    def trial(self) -> TrialResult:
        """Run one trial for every learner, let each learn, and return what happened."""
        cfg = self.config
        if cfg.targets.per_trial:            # this trial's target, before the trial's other draws
            self._draw_targets()
        uniforms, normals = self._draws()
        batch = self.swing_batch(normals)
        probs, context = self.learner.release_probability(batch)                 # (B, T)
        trial = int(self.trial_count)
        self._guard(torch.isfinite(probs).all(-1), trial, "release probability")
        if not bool(self.active.all()):     # dropped learners draw as before, from a harmless uniform
            probs = torch.where(self.active[:, None], probs, torch.ones_like(probs))
        step = sample_release_step(probs, uniforms[:, 0])                          # (B,)
        release_time = batch.t_s[step] + uniforms[:, 1] * cfg.dt_s                 # (B,) s
        if cfg.noise.release_jitter_s > 0:
            release_time = (release_time + cfg.noise.release_jitter_s * uniforms[:, 2]).clamp(
                float(batch.t_s[0]), float(batch.t_s[-1]) + cfg.dt_s * (1 - 1e-9))
        alpha = batch.alpha_per_s
        state = self._state_at(batch, release_time)                                # (B, 2)
        flight = self.throw(state)
        centre = self.target_height_m.clone()
        outcome = classify(flight, centre, cfg.target.radius_m)
        window, level = self.half_width_m.clone(), self.gain_level.clone()
        window_hit = classify(flight, centre, window) == int(Outcome.HIT)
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
        self._guard(self.learner_finite() & torch.isfinite(release_time) & torch.isfinite(state).all(-1)
                    & torch.isfinite(flight.height_at_wall_m), trial, "state")
        self.trial_count += 1
        return TrialResult(
            trial=trial, alpha_per_s=alpha, gain_level=level, release_step=step,
            release_time_s=release_time, release_theta_rad=state[:, 0],
            release_theta_dot_rad_s=state[:, cfg.n_joints],
            height_at_wall_m=flight.height_at_wall_m, outcome=outcome,
            hit=outcome == int(Outcome.HIT), too_high=too_high, window_hit=window_hit,
            window_half_width_m=window, spikes=getattr(context, "spikes", None),
            active=None if bool(self.active.all()) else self.active.clone(), target_height_m=centre)


def joint_state(kinematics: torch.Tensor) -> torch.Tensor:
    """(..., 4 J) columns of :meth:`ThrowingTask.kinematics` -> (..., 2 J) arm state (q, q̇), the
    layout :meth:`ThrowingTask.throw` takes."""
    return torch.cat([kinematics[..., 0::4], kinematics[..., 1::4]], dim=-1)


class UnreachableTargetWarning(UserWarning):
    """No release time on the initial swing hits the target: the run can still learn to lower
    the gain, but the configuration is probably not what was meant."""


def release_window(config: ThrowingConfig, alpha_per_s: float, height_m: float | None = None):
    """The exact good release window (:class:`~cerebtorch.physics.window.GoodWindow`) of this
    configuration's noise-free swing at gain ``alpha_per_s``, for a target centre ``height_m``
    (default ``target.height_m``): one link or two, the same root-finding along the swing."""
    import dataclasses

    from cerebtorch.physics.two_link import two_link_window_at
    from cerebtorch.physics.window import good_window

    target = config.target if height_m is None else dataclasses.replace(config.target, height_m=height_m)
    if config.n_joints == 2:
        return two_link_window_at(alpha_per_s, target, config.elbow, config.arm)
    return good_window(alpha_per_s, target, config.arm)


def reachability_warning(config: ThrowingConfig) -> str | None:
    """A message when the good release window at ``curriculum.alpha0_per_s`` is empty for a target
    the run aims at, else None.

    Uses the exact window (:func:`release_window`, about a second per height), so it is called once
    at the entry point rather than in ``__post_init__``.
    """
    alpha0 = config.curriculum.alpha0_per_s
    empty = [h for h in aimed_heights(config.targets, config.target.height_m)
             if not release_window(config, alpha0, h).intervals_s]
    if not empty:
        return None
    field = ("targets.range_m" if config.targets.is_range else
             "targets.heights_m" if config.targets.heights_m else "target.height_m")
    heights = ", ".join(f"{h:g}" for h in empty)
    return (f"no release time on the swing of gain curriculum.alpha0_per_s={alpha0:g} 1/s hits the target "
            f"at {field}={heights} m (target.distance_m={config.target.distance_m:g} m; the good window is "
            "empty); the run starts with every throw at that height missing")


class NonFiniteWarning(UserWarning):
    """A learner became non-finite and was dropped (the others go on)."""


def _check_checkpointable(learner: torch.nn.Module) -> None:
    """Refuse a learner holding an optimiser that its checkpoint would not carry."""
    holds = [name for name, value in vars(learner).items() if isinstance(value, torch.optim.Optimizer)]
    overrides = type(learner).get_extra_state is not torch.nn.Module.get_extra_state
    if holds and not overrides:
        raise ConfigError(f"learner {type(learner).__name__} holds optimiser(s) {holds} but defines no "
                          "get_extra_state/set_extra_state, so a checkpoint would lose their state")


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
    if hasattr(task.learner, "snapshot"):
        out.update(task.learner.snapshot(batch, n))
    else:
        probs, _ = task.learner.release_probability(batch)
        out["release_probability"] = probs[:n].detach().cpu()
    return out


def _upgrade_state_dict(module, state_dict, prefix, local_metadata, strict, missing_keys, unexpected_keys,
                        error_msgs) -> None:
    """Checkpoints from before several targets held one window and one gain per learner (B,)."""
    for old, new in (("half_width_m", "half_widths_m"), ("gain_level", "gain_levels")):
        if prefix + old in state_dict and prefix + new not in state_dict:
            state_dict[prefix + new] = state_dict.pop(prefix + old)[:, None]
    if prefix + "target_height_m" not in state_dict and prefix + "half_widths_m" in state_dict:
        B = state_dict[prefix + "half_widths_m"].shape[0]
        state_dict[prefix + "target_height_m"] = torch.full((B,), module.config.target.height_m,
                                                            dtype=torch.float64)
        state_dict[prefix + "target_slot"] = torch.zeros(B, dtype=torch.int64)
