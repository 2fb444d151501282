"""The throwing task's configuration: one frozen, validated value per concern.

:class:`ThrowingConfig` holds the task (time step, arm and its desired swing, target, curriculum,
noise, the mossy-fibre encoding every learner sees) and the learner, a plug-in chosen by its
params class (:class:`~cerebtorch.learners.base.LearnerParams`). The learner is told only its own
params and :meth:`ThrowingConfig.task_spec`; it may refuse the task when the config is built.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from typing import Literal

import torch

from cerebtorch.learners.base import LearnerParams, TaskSpec
from cerebtorch.learners.cerebellar import CerebellarParams
from cerebtorch.network.backend import BACKENDS
from cerebtorch.network.encoding import EncodingParams
from cerebtorch.physics.arm import ArmParams
from cerebtorch.physics.target import TargetParams
from cerebtorch.physics.swings import PaperSwing, SwingParams
from cerebtorch.task.curriculum import CurriculumParams
from cerebtorch.task.targets import TargetHeights
from cerebtorch.validation import ConfigError, check_choice, check_positive, check_range

MIN_DT_S = 1e-4
"""smallest simulation step (s)"""

MAX_PARALLEL_FIBRES = 100_000
"""most granule + stellate cells (the paper: 3680 + 600)"""
MAX_TRACE_VALUES = 50_000_000
"""most steps x parallel fibres in one swing's traces (the paper: 500 x 4280 = 2.1e6)"""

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
    """the arm: the paper's single link (default), or two links (shoulder + elbow)"""
    swing: SwingParams = field(default_factory=PaperSwing)
    """the desired swing the arm is driven along, as many joints as the arm has links: the paper's
    one-link swing (``PaperSwing``, default) or ``TwoLinkSwing`` (cerebtorch.physics.swings)"""
    target: TargetParams = field(default_factory=TargetParams)
    """the wall and target"""
    targets: TargetHeights = field(default_factory=TargetHeights)
    """several target heights per learner or per trial (default: the one ``target.height_m``)"""
    encoding: EncodingParams = field(default_factory=EncodingParams)
    """mossy fibres -> granule and stellate cells"""
    curriculum: CurriculumParams = field(default_factory=CurriculumParams)
    """target window and gain heuristic"""
    noise: NoiseParams = field(default_factory=NoiseParams)
    """sensory, motor and release-timing noise (default: none, as in the paper)"""
    learner: LearnerParams = field(default_factory=CerebellarParams)
    """the learner that chooses the release, by its params class: the paper's cerebellar model
    (``CerebellarParams``, default; its ``rule`` selects the ablations) or a comparator
    (``GradientParams``, ``ReinforceParams``), or any LearnerParams subclass"""
    dtype: Literal["float32", "float64"] = "float32"
    """dtype of the network tensors ('float32' or 'float64'); physics is always float64"""
    backend: Literal["auto", "reference", "grouped", "compiled"] = "auto"
    """how the network runs, the same model on each (:mod:`cerebtorch.network.backend`): 'auto'
    (compiled kernels on the CPU, grouped torch elsewhere), 'reference' (the straightforward
    per-learner torch code), 'grouped' (the device-generic torch path a GPU runs, e.g. to check it
    on a CPU) or 'compiled' (numba CPU kernels)"""

    def __post_init__(self) -> None:
        # below 0.1 ms a swing has > 5000 steps and its cached traces grow past memory (at
        # dt_s = 1e-5 one learner's would take tens of GB); above 10 ms the neurons are not resolved
        check_range("dt_s", self.dt_s, MIN_DT_S, 0.01, reason="at most 5000 steps per 0.5 s swing")
        steps = 0.5 / self.dt_s
        if abs(steps - round(steps)) > 1e-6:
            raise ConfigError(f"dt_s must divide the 0.5 s swing into whole steps, got {self.dt_s!r}")
        self.encoding.check_dt(self.dt_s)
        # counts against the paper's layout (3680 granule + 600 stellate cells): each grid is
        # bounded on its own, these bound the whole, so a config cannot ask for more memory than a
        # workstation has (a cached swing holds steps x n_pf traces per gain level)
        n_pf = self.encoding.n_granule + self.encoding.n_stellate
        if n_pf > MAX_PARALLEL_FIBRES:
            raise ConfigError(f"encoding.granule_grids + encoding.stellate_grids: {n_pf} cells in all, allowed at "
                              f"most {MAX_PARALLEL_FIBRES} (the paper has 4280)")
        if round(0.5 / self.dt_s) * n_pf > MAX_TRACE_VALUES:
            raise ConfigError(f"dt_s={self.dt_s:g} with {n_pf} granule and stellate cells needs "
                              f"{round(0.5 / self.dt_s) * n_pf:.3g} trace values per swing, allowed at most "
                              f"{MAX_TRACE_VALUES:.3g} (raise dt_s or shrink encoding.*_grids)")
        check_choice("dtype", self.dtype, ("float32", "float64"))
        check_choice("backend", self.backend, BACKENDS)
        if not isinstance(self.swing, SwingParams):
            raise ConfigError(f"swing must be a desired swing, given as class_path + init_args (e.g. "
                              f"{{class_path: cerebtorch.physics.swings.TwoLinkSwing}}), got {self.swing!r}")
        self.swing.check_arm(self.arm)
        produced = self.swing_variables
        for name in (v.name for v in self.encoding.variables):
            if name not in produced:
                raise ConfigError(f"encoding.variables: {name!r} is not produced by the task with the swing "
                                  f"{type(self.swing).__name__}; choose from {list(produced)}")
        if not isinstance(self.learner, LearnerParams):
            raise ConfigError(f"learner must be a learner's params, given as class_path + init_args (e.g. "
                              f"{{class_path: cerebtorch.learners.gradient.GradientParams}}), got {self.learner!r}")
        self.learner.check_task(self.task_spec())

    @property
    def n_joints(self) -> int:
        return len(self.arm.links)

    @property
    def swing_variables(self) -> tuple[str, ...]:
        """Mossy-fibre variables this configuration's task provides."""
        return self.swing.variables() + ("target_height",)

    @property
    def torch_dtype(self) -> torch.dtype:
        return getattr(torch, self.dtype)

    def task_spec(self) -> TaskSpec:
        """What the learner is told about this task."""
        return TaskSpec(dt_s=self.dt_s, dtype=self.torch_dtype, encoding=self.encoding, arm=self.arm,
                        swing=self.swing, target=self.target, backend=self.backend)
