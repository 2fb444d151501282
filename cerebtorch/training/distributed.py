"""Runs across processes: each rank owns a contiguous slice of the B learners.

Learners are independent (SPEC §4), so a sweep shards them instead of replicating a model:
rank ``r`` of ``W`` owns learners ``[lo_r, hi_r)`` and builds
``ThrowingTask(n_learners=hi_r - lo_r, seed=seed + lo_r)``, which reproduces those learners
exactly (learner ``b``'s stream is seeded ``seed + b`` and its results do not depend on the batch
it runs in). Nothing is averaged between ranks; results, health values and checkpoint state are
*gathered* so that rank 0 writes the same run directory a single-process run writes.

:class:`LearnerShardStrategy` is Lightning's ``DDPStrategy`` (its launcher, its process
group over gloo or NCCL, its ``broadcast`` and ``barrier``; tensors are gathered with
``torch.distributed`` on that group) with one change: the module is *not*
wrapped in :class:`torch.nn.parallel.DistributedDataParallel`. DDP would broadcast rank 0's buffers
(overwriting every other rank's learners) and all-reduce gradients (mixing the per-learner
parameters of a gradient comparator, whose leading dimension is B); it also refuses a module with
no parameter that requires grad, which is what the cerebellar learner is.
"""

from __future__ import annotations

import logging
from typing import Any

import torch
import torch.distributed as dist
from lightning_fabric.strategies import _StrategyRegistry
from pytorch_lightning.strategies import DDPStrategy, StrategyRegistry
from pytorch_lightning.trainer.states import TrainerFn

from cerebtorch.task.batch import NONFINITE_CHECKS, TrialResult
from cerebtorch.validation import ConfigError

log = logging.getLogger(__name__)

STRATEGY_NAME = "ddp_learners"
"""``--trainer.strategy`` name of :class:`LearnerShardStrategy` (chosen by the CLI for any
multi-process run whose strategy is ``auto``)"""


class LearnerShardStrategy(DDPStrategy):
    """DDP's processes and collectives without the ``DistributedDataParallel`` wrapper.

    Only fitting is supported: evaluation would call Lightning's ``_sync_module_states``, which
    broadcasts rank 0's buffers over every rank's own learners.
    """

    strategy_name = STRATEGY_NAME

    def setup(self, trainer) -> None:
        if trainer.state.fn != TrainerFn.FITTING:
            raise ConfigError(f"trainer.strategy={STRATEGY_NAME!r} only fits; each rank holds different "
                              "learners, so it cannot validate, test or predict")
        super().setup(trainer)

    def configure_ddp(self) -> None:
        log.debug(f"{type(self).__name__}: module left unwrapped (each rank owns its learners)")

    @classmethod
    def register_strategies(cls, strategy_registry: _StrategyRegistry) -> None:
        strategy_registry.register(STRATEGY_NAME, cls, description="DDP processes, each rank owns a slice "
                                   "of the learners; no gradient all-reduce, no buffer broadcast",
                                   start_method="popen")


if STRATEGY_NAME not in StrategyRegistry:
    LearnerShardStrategy.register_strategies(StrategyRegistry)


def learner_slices(n_learners: int, world_size: int) -> list[tuple[int, int]]:
    """Contiguous ``[lo, hi)`` learner ranges, one per rank, sizes differing by at most one
    (the first ``n_learners % world_size`` ranks take one more)."""
    if world_size > n_learners:
        raise ConfigError(f"model.n_learners={n_learners} is fewer than the {world_size} processes "
                          "(trainer.devices x trainer.num_nodes): every rank needs at least one learner")
    base, extra = divmod(n_learners, world_size)
    out, lo = [], 0
    for r in range(world_size):
        hi = lo + base + (1 if r < extra else 0)
        out.append((lo, hi))
        lo = hi
    return out


class LearnerShard:
    """This rank's slice of the learners and the collectives that put the slices back together.

    Every method that gathers is a collective: all ranks must call it at the same point.
    """

    def __init__(self, strategy, n_learners: int):
        self.strategy = strategy
        self.rank, self.world_size = strategy.global_rank, strategy.world_size
        self.slices = learner_slices(n_learners, self.world_size)
        self.lo, self.hi = self.slices[self.rank]
        self.counts = [hi - lo for lo, hi in self.slices]
        self.n_learners = n_learners

    @property
    def n_local(self) -> int:
        return self.hi - self.lo

    # --------------------------------------------------------------- tensors
    def gather(self, local: torch.Tensor) -> torch.Tensor:
        """(B_r, ...) on every rank -> (B, ...) in learner order, on this rank's device.

        ``all_gather`` needs equal shapes, so each slice is padded to the largest one and the
        padding dropped again; bool goes over the wire as uint8 (gloo has no bool all-gather).
        """
        if local.shape[0] != self.n_local:
            raise ValueError(f"gather: leading dimension {local.shape[0]}, this rank owns {self.n_local} learners")
        dtype = local.dtype
        wire = local.to(torch.uint8) if dtype == torch.bool else local
        wire = wire.to(self.strategy.root_device)
        size = max(self.counts)
        if self.n_local < size:
            pad = torch.zeros((size - self.n_local, *wire.shape[1:]), dtype=wire.dtype, device=wire.device)
            wire = torch.cat([wire, pad])
        whole = torch.cat([part[:n] for part, n in zip(self._all_gather(wire), self.counts)])  # (B, ...)
        return whole.to(dtype)

    def _all_gather(self, tensor: torch.Tensor) -> list[torch.Tensor]:
        """``torch.distributed.all_gather`` on Lightning's process group. Not
        ``strategy.all_gather``: that goes through the autograd-aware, deprecated
        ``torch.distributed.nn.functional.all_gather`` and warns on every call; nothing here
        needs gradients."""
        tensor = tensor.contiguous()
        out = [torch.empty_like(tensor) for _ in range(self.world_size)]
        dist.all_gather(out, tensor)
        return out

    def gather_result(self, result: TrialResult) -> TrialResult:
        """Every tensor field of a trial's result gathered by name; ``active`` always gathered
        (a rank whose learners are all active reports None) and None again when all are."""
        active = result.active if result.active is not None else torch.ones(
            self.n_local, dtype=torch.bool, device=result.hit.device)
        fields = {}
        for name, value in result._asdict().items():
            if name == "active":
                whole = self.gather(active)
                fields[name] = None if bool(whole.all()) else whole
            elif isinstance(value, torch.Tensor):       # every tensor field is (B, ...) by contract
                fields[name] = self.gather(value)
            else:
                fields[name] = value
        return TrialResult(**fields)

    def gather_values(self, values: list[float]) -> torch.Tensor:
        """A few numbers per rank -> (W, n) float64 on the CPU."""
        local = torch.tensor(values, dtype=torch.float64, device=self.strategy.root_device)
        return torch.stack(self._all_gather(local)).cpu()

    # --------------------------------------------------------------- objects
    def gather_objects(self, obj: Any) -> list:
        """Any picklable object from every rank, in rank order (tensors must be on the CPU)."""
        out = [None] * self.world_size
        dist.all_gather_object(out, obj)
        return out

    # --------------------------------------------------------------- checkpoint state
    def gather_state_dict(self, local: dict, per_learner: set[str]) -> dict:
        """This rank's module ``state_dict`` -> the whole run's, as a single-process run saves it.

        ``per_learner``: keys whose first dimension is B (found by comparing the module's shapes
        with a full-B build, see ``ThrowingModule.setup``); these are concatenated in learner order,
        the others are rank 0's (the same on every rank). ``task._extra_state`` (random streams,
        active mask, non-finite events) is merged field by field, and any other ``_extra_state``
        (a comparator's optimiser state) by :func:`merge_extra_state`.
        """
        cpu = {k: _to_cpu(v) for k, v in local.items()}
        everyone = self.gather_objects(cpu)
        out = {}
        for key, value in cpu.items():
            parts = [d[key] for d in everyone]
            if key in per_learner:
                out[key] = torch.cat(parts)
            elif key == "task._extra_state":
                out[key] = merge_task_extra_state(parts, self.slices)
            elif key.endswith("_extra_state"):
                out[key] = merge_extra_state(parts, self.counts)
            else:
                out[key] = value
        return out

    def slice_state_dict(self, whole: dict, per_learner: set[str]) -> dict:
        """The inverse of :meth:`gather_state_dict`: this rank's part of a whole run's state."""
        out = {}
        for key, value in whole.items():
            if key in per_learner:
                out[key] = value[self.lo:self.hi].clone()
            elif key == "task._extra_state":
                out[key] = slice_task_extra_state(value, self.lo, self.hi)
            elif key.endswith("_extra_state"):
                out[key] = slice_extra_state(value, self.n_learners, self.lo, self.hi)
            else:
                out[key] = value
        return out


def _to_cpu(obj):
    if isinstance(obj, torch.Tensor):
        return obj.detach().cpu()
    if isinstance(obj, dict):
        return {k: _to_cpu(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(_to_cpu(v) for v in obj)
    return obj


def merge_task_extra_state(parts: list[dict], slices: list[tuple[int, int]]) -> dict:
    """Ranks' ``ThrowingTask.get_extra_state()`` -> the whole run's: streams and active mask in
    learner order, non-finite events with global learner numbers in the order one process
    records them (by trial, the release-probability check before the state check, then learner)."""
    return {"generators": [g for part in parts for g in part["generators"]],
            "active": torch.cat([part["active"] for part in parts]),
            "nonfinite_events": merge_events([part["nonfinite_events"] for part in parts], slices)}


def merge_events(parts: list[list], slices: list[tuple[int, int]]) -> list[tuple[int, int, str]]:
    """Ranks' ``(learner, trial, what)`` non-finite events -> global learner numbers, in the order
    one process records them: by trial, then in the task's order of checks
    (:data:`~cerebtorch.task.batch.NONFINITE_CHECKS`), then by learner."""
    events = [(b + lo, trial, what) for part, (lo, _) in zip(parts, slices) for b, trial, what in part]
    events.sort(key=lambda e: (e[1], NONFINITE_CHECKS.index(e[2]), e[0]))
    return events


def slice_task_extra_state(whole: dict, lo: int, hi: int) -> dict:
    """Learners ``[lo, hi)`` of a whole run's task extra state, renumbered from 0."""
    out = dict(whole)
    out["generators"] = list(whole["generators"][lo:hi])
    if "active" in whole:
        out["active"] = whole["active"][lo:hi].clone()
    out["nonfinite_events"] = [(b - lo, trial, what) for b, trial, what in whole.get("nonfinite_events", [])
                               if lo <= b < hi]
    return out


def merge_extra_state(parts: list, counts: list[int]):
    """Ranks' copies of a learner's extra state (nested dicts / lists) -> one.

    A tensor leaf whose first dimension is that rank's learner count on every rank is per learner
    and is concatenated; any other leaf is rank 0's. (Documented limit: a shared tensor whose first
    dimension happens to equal every rank's learner count would be concatenated too.)
    """
    first = parts[0]
    if isinstance(first, torch.Tensor):
        if first.dim() >= 1 and all(p.dim() >= 1 and p.shape[0] == n for p, n in zip(parts, counts)):
            return torch.cat(parts)
        return first
    if isinstance(first, dict):
        return {k: merge_extra_state([p[k] for p in parts], counts) for k in first}
    if isinstance(first, (list, tuple)):
        return type(first)(merge_extra_state([p[i] for p in parts], counts) for i in range(len(first)))
    return first


def slice_extra_state(whole, n_learners: int, lo: int, hi: int):
    """The inverse of :func:`merge_extra_state`: leaves with first dimension B are sliced."""
    if isinstance(whole, torch.Tensor):
        return whole[lo:hi].clone() if whole.dim() >= 1 and whole.shape[0] == n_learners else whole
    if isinstance(whole, dict):
        return {k: slice_extra_state(v, n_learners, lo, hi) for k, v in whole.items()}
    if isinstance(whole, (list, tuple)):
        return type(whole)(slice_extra_state(v, n_learners, lo, hi) for v in whole)
    return whole
