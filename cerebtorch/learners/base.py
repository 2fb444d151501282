r"""The learner protocol: what chooses the release and learns from the throw.

A learner is a ``torch.nn.Module`` holding B independent learners (dimension 0 of every learned
tensor) and its typed config, a frozen subclass of :class:`LearnerParams` that a YAML selects by
``class_path`` (:mod:`cerebtorch.plugins`). The task calls, every trial:

1. :meth:`Learner.release_probability` ``(batch) -> (p, context)``: the release distribution
   ``p`` (B, T) float64 over the swing's T steps (each row sums to 1), for this trial's swings
   (:class:`cerebtorch.task.batch.SwingBatch`), and whatever the learner wants back in step 2;
2. :meth:`Learner.learn` ``(batch, context, release_time_s, feedback)``: after the throw, with
   the release times (B,) s and a :class:`cerebtorch.task.batch.Feedback` holding only the fields
   named in :attr:`Learner.observes` (the others are ``None``).

A learner is told about the task only through :class:`TaskSpec` (time step, dtype, mossy-fibre
variables and encoding, the arm, its desired swing, the target, the execution backend), never the
whole task config; :meth:`LearnerParams.check_task` refuses, at config time, a task it cannot
serve.

Checkpoints hold ``state_dict()``: all learned state lives in parameters or buffers whose first
dimension is B, and what is not a tensor there (an optimiser's moments, a private random stream)
travels through ``get_extra_state``/``set_extra_state``; a learner holding an optimiser without
them is refused. The remaining methods have defaults and may be overridden.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Any, ClassVar

import torch

from cerebtorch.network.encoding import EncodingParams
from cerebtorch.physics.arm import ArmParams
from cerebtorch.physics.target import TargetParams
from cerebtorch.plugins import plugin_base
from cerebtorch.validation import ConfigError


@dataclass(frozen=True)
class TaskSpec:
    """What a learner is told about the task it serves (everything but its own config)."""

    dt_s: float
    """simulation time step (s)"""
    dtype: torch.dtype
    """dtype of the learner's network tensors (physics is float64)"""
    encoding: EncodingParams
    """the mossy-fibre variables (names, ranges) and their granule/stellate encoding"""
    arm: ArmParams
    """the arm"""
    swing: Any
    """the desired swing (:mod:`cerebtorch.physics.swings`), with ``n_joints``"""
    target: TargetParams
    """the wall and the target"""
    backend: str = "auto"
    """the config's ``backend`` switch (:data:`cerebtorch.network.backend.BACKENDS`); the learner
    turns it into a :class:`~cerebtorch.network.backend.Backend` for its device"""

    @property
    def n_joints(self) -> int:
        return len(self.arm.links)

    @property
    def mossy_names(self) -> list[str]:
        """Names of the mossy-fibre variables, in the order of ``SwingBatch.mossy``'s last axis."""
        return [v.name for v in self.encoding.variables]


@plugin_base
@dataclass(frozen=True)
class LearnerParams:
    """Base of every learner's typed config; a subclass sets :attr:`learner_class`."""

    learner_class: ClassVar[type["Learner"]]

    def check_task(self, task: TaskSpec) -> None:
        """Raise :class:`~cerebtorch.validation.ConfigError` if this learner cannot serve ``task``
        (called when the config is built, before anything runs). Default: any task."""

    def build(self, task: TaskSpec, n_learners: int, seed: int, device: str | torch.device) -> "Learner":
        """The learner for ``n_learners`` learners seeded ``seed .. seed + n_learners - 1``."""
        return self.learner_class(self, task, n_learners, seed, device)


class Learner(torch.nn.Module, abc.ABC):
    """B learners that choose a release distribution over the swing and learn from the throw."""

    observes: ClassVar[tuple[str, ...]] = ("cf_error", "too_high")
    """the :class:`~cerebtorch.task.batch.Feedback` fields this learner is told"""

    def __init__(self, params: LearnerParams, task: TaskSpec, n_learners: int, seed: int,
                 device: str | torch.device = "cpu"):
        super().__init__()
        self.params, self.task_spec, self.n_learners, self.seed = params, task, n_learners, seed

    @abc.abstractmethod
    def release_probability(self, batch) -> tuple[torch.Tensor, Any]:
        """This trial's release distribution (B, T) float64 and a context for :meth:`learn`."""

    @abc.abstractmethod
    def learn(self, batch, context, release_time_s: torch.Tensor, feedback) -> None:
        """Learn from the throw: release times (B,) s and the observed feedback."""

    # ------------------------------------------------------------------ optional, with defaults
    def finite(self) -> torch.Tensor:
        """(B,) True where the learner's state is finite (default: every floating parameter and
        buffer whose first dimension is B)."""
        ok = None
        for t in list(self.parameters()) + list(self.buffers()):
            if t.is_floating_point() and t.dim() >= 1 and t.shape[0] == self.n_learners:
                part = torch.isfinite(t.detach()).reshape(self.n_learners, -1).all(1)
                ok = part if ok is None else ok & part.to(ok.device)
        if ok is None:
            return torch.ones(self.n_learners, dtype=torch.bool)
        return ok

    def trial_spikes(self, context) -> torch.Tensor | None:
        """(B, T, n_cells) spikes of this trial's network (None: the learner has no spiking cells)."""
        return None

    def cell_names(self) -> list[str]:
        """Names of the cells of :meth:`trial_spikes`' last axis."""
        return []

    def weight_histograms(self) -> dict[str, torch.Tensor]:
        """Name -> per-learner (B, ...) tensor, drawn as TensorBoard histograms ``weights/<name>``
        (default: every parameter by name)."""
        return {name: p.detach() for name, p in self.named_parameters()}

    def synaptic_weights(self) -> list[torch.Tensor]:
        """The learner's weights, (B, ...) each (health: smallest and largest weight)."""
        return [p.detach() for p in self.parameters() if p.dim() >= 1 and p.shape[0] == self.n_learners]

    @torch.no_grad()
    def snapshot(self, batch, learners: int) -> dict:
        """What the figures need of the first ``learners`` learners now (CPU tensors; no learning,
        no randomness). Default: the release distribution."""
        from cerebtorch.learners.output_checks import release_output

        probs, _ = release_output(self, batch)
        return {"release_probability": probs[:learners].detach().cpu()}

    def clear_cache(self) -> None:
        """Forget cached work (after the learner moved to another device)."""


def check_checkpointable(learner: torch.nn.Module) -> None:
    """Refuse a learner holding an optimiser that its checkpoint would not carry."""
    holds = [name for name, value in vars(learner).items() if isinstance(value, torch.optim.Optimizer)]
    overrides = type(learner).get_extra_state is not torch.nn.Module.get_extra_state
    if holds and not overrides:
        raise ConfigError(f"learner {type(learner).__name__} holds optimiser(s) {holds} but defines no "
                          "get_extra_state/set_extra_state, so a checkpoint would lose their state")
