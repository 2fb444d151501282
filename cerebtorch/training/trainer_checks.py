"""Trainer values Lightning would refuse with a traceback, or with advice that does not apply
here, as one line naming ``trainer.<option>`` (:class:`~cerebtorch.validation.ConfigError`).

- :func:`check_trainer_values` (before anything is built): ``trainer.num_nodes`` a positive
  integer; ``trainer.accelerator`` a name this package runs on (:data:`ACCELERATORS`) or a class;
- :func:`trainer_value_error`: any other ``ValueError``/``TypeError`` Lightning raises while the
  Trainer is built (``trainer.strategy abc``, ...) as one line naming ``trainer``.
"""

from __future__ import annotations

from cerebtorch.validation import ConfigError, check_int

ACCELERATORS = ("auto", "cpu", "gpu", "cuda", "mps")
"""``trainer.accelerator`` names accepted (TPU, HPU and IPU need libraries this package does not use)"""


def _value(trainer_cfg, name: str):
    return trainer_cfg.get(name) if hasattr(trainer_cfg, "get") else getattr(trainer_cfg, name, None)


def check_trainer_values(trainer_cfg) -> None:
    """Refuse a ``trainer.num_nodes`` below 1 and an accelerator name this package cannot run on."""
    nodes = _value(trainer_cfg, "num_nodes")
    if nodes is not None:
        check_int("trainer.num_nodes", nodes, 1, 1_000_000)
    accelerator = _value(trainer_cfg, "accelerator")
    if isinstance(accelerator, str) and accelerator not in ACCELERATORS:
        raise ConfigError(f"trainer.accelerator must be one of {', '.join(ACCELERATORS)}, got {accelerator!r}")


def trainer_value_error(error: BaseException) -> ConfigError:
    """``error``, raised by Lightning while it built the Trainer, as one line naming ``trainer``."""
    if isinstance(error, ConfigError):
        return error
    text = " ".join(str(error).split())
    cut = text.find(" Find a complete list")          # Lightning's pointer to its web documentation
    return ConfigError(f"trainer: {text[:cut] if cut > 0 else text}")
