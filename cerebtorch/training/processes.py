"""How many processes a ``cerebtorch fit`` starts, and the strategy that keeps their learners apart.

:func:`processes_per_node` reads ``trainer.accelerator`` and ``trainer.devices`` as Lightning
would; :func:`choose_strategy` picks ``ddp_learners`` (:mod:`cerebtorch.training.distributed`)
when there is more than one process, and refuses a strategy that would mix learners.
"""

from __future__ import annotations

from pytorch_lightning.accelerators import CPUAccelerator, CUDAAccelerator

from cerebtorch.training.distributed import STRATEGY_NAME
from cerebtorch.validation import ConfigError

__all__ = ["choose_strategy", "processes_per_node"]


def processes_per_node(accelerator, devices) -> int | None:
    """How many processes Lightning starts per node for ``trainer.accelerator`` and
    ``trainer.devices`` (None: an accelerator this function does not know; Lightning decides)."""
    if not isinstance(accelerator, str):
        return None
    kind = {"gpu": "cuda"}.get(accelerator, accelerator)
    if kind == "auto":
        kind = "cuda" if CUDAAccelerator.is_available() else "cpu"
    cls = {"cpu": CPUAccelerator, "cuda": CUDAAccelerator}.get(kind)
    if cls is None:
        return None
    if devices == "auto":
        return cls.auto_device_count()
    try:
        parsed = cls.parse_devices(devices)
    except Exception as e:  # Lightning's MisconfigurationException or ValueError, worded for the Trainer
        raise ConfigError(f"trainer.devices: {devices!r} is not a device count or list for accelerator "
                          f"{accelerator!r} ({' '.join(str(e).split())})") from e
    return parsed if isinstance(parsed, int) else len(parsed or ())


def choose_strategy(trainer_cfg) -> int:
    """More than one process in all: pick ``ddp_learners`` for ``trainer.strategy: auto`` and
    refuse any other strategy, which would average gradients or broadcast buffers across
    processes and so mix different learners. Trial indices are not data to shard, so Lightning's
    distributed sampler is turned off (every process runs every trial for its own learners).
    Returns the number of processes in all (1 where this function cannot tell)."""
    per_node = processes_per_node(trainer_cfg.accelerator, trainer_cfg.devices)
    nodes = trainer_cfg.num_nodes
    if (per_node is None or per_node <= 1) and nodes == 1:
        return 1
    strategy = trainer_cfg.strategy
    if strategy == "auto":
        trainer_cfg.strategy = STRATEGY_NAME
    elif strategy != STRATEGY_NAME and not str(getattr(strategy, "class_path", "")).endswith("LearnerShardStrategy"):
        name = strategy if isinstance(strategy, str) else type(strategy).__name__
        raise ConfigError(f"trainer.strategy: {name!r} with {per_node} device(s) x {nodes} node(s) would average "
                          f"gradients or broadcast buffers across processes, mixing different learners; use "
                          f"{STRATEGY_NAME!r} (or leave it 'auto')")
    trainer_cfg.use_distributed_sampler = False
    return (per_node or 1) * nodes
