"""A :class:`~cerebtorch.task.config.ThrowingConfig` from a nested dict (a YAML's ``model.config``)
and back, with the parser ``cerebtorch fit`` uses (jsonargparse), so a config file, a run's
``config.yaml`` and a study's YAML are read by one set of rules: unknown keys and wrong types are
refused with the key named, plug-ins are chosen by ``class_path`` + ``init_args``.
"""

from __future__ import annotations

import functools

from cerebtorch.plugins import to_plain
from cerebtorch.task.config import ThrowingConfig
from cerebtorch.validation import ConfigError


@functools.lru_cache(maxsize=1)
def _parser():
    from jsonargparse import ArgumentParser

    parser = ArgumentParser(exit_on_error=False, prog="config")
    parser.add_argument("--config", type=ThrowingConfig, default=ThrowingConfig())
    return parser


def config_from_dict(data: dict | None, where: str = "model.config") -> ThrowingConfig:
    """``data`` (None or {}: the defaults) -> the validated config; a bad key or value raises
    :class:`ConfigError` naming it under ``where``."""
    if data is None:
        return ThrowingConfig()
    if not isinstance(data, dict):
        raise ConfigError(f"{where} must be a mapping of config keys, got {type(data).__name__}")
    parser = _parser()
    try:
        return parser.instantiate(parser.parse_object({"config": data})).config
    except ConfigError as e:
        raise ConfigError(f"{where}: {e}") from None
    except Exception as e:  # jsonargparse's ArgumentError names the key; keep its message
        lines = [line.strip() for line in str(e).splitlines() if line.strip()]
        message = " ".join(lines).replace('Parser key "config.', 'key "')
        raise ConfigError(f"{where}: {message}") from None


def config_to_dict(config: ThrowingConfig) -> dict:
    """The nested dict of plain values that :func:`config_from_dict` reads back to an equal
    config (plug-ins as ``class_path`` + ``init_args``)."""
    return to_plain(config)
