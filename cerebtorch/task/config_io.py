"""A :class:`~cerebtorch.task.config.ThrowingConfig` from a nested dict (a YAML's ``model.config``)
and back, with the parser ``cerebtorch fit`` uses (jsonargparse), so a config file, a run's
``config.yaml`` and a study's YAML are read by one set of rules: unknown keys and wrong types are
refused with the key named, plug-ins are chosen by ``class_path`` + ``init_args``. A mapping
written by an earlier version is brought up to date first
(:func:`~cerebtorch.task.checkpoint_upgrades.upgrade_config_dict`).
"""

from __future__ import annotations

import dataclasses
import functools
import typing

from cerebtorch.plugins import to_plain
from cerebtorch.task.checkpoint_upgrades import upgrade_config_dict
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
    data = upgrade_config_dict(data, where)
    _check_shape(ThrowingConfig, data, where)
    parser = _parser()
    try:
        return parser.instantiate(parser.parse_object({"config": _discard_prior_init_args(data)})).config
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


def _discard_prior_init_args(node):
    """A copy of ``node`` in which every ``class_path`` mapping discards the init_args of the class
    it replaces: a plug-in named in the file gets exactly its own defaults plus what the file gives
    (jsonargparse 4 would otherwise carry over same-named fields of the default plug-in)."""
    if isinstance(node, dict):
        out = {k: _discard_prior_init_args(v) for k, v in node.items()}
        if "class_path" in out:
            out.setdefault("prior_init_args", "discard")
        return out
    if isinstance(node, list):
        return [_discard_prior_init_args(v) for v in node]
    return node


def _check_shape(cls, data: dict, path: str) -> None:
    """Refuse, naming the key, a value that cannot be a field's dataclass (a number where a mapping
    of fields belongs, a mapping where a list of them belongs), before the parser sees it."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if f.name not in data:
            continue
        value, where, tp = data[f.name], f"{path}.{f.name}", hints[f.name]
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        item = args[0] if typing.get_origin(tp) is list and args else None
        if dataclasses.is_dataclass(tp):
            if not isinstance(value, dict):
                raise ConfigError(f"{where} must be a mapping of {tp.__name__} fields, got {value!r}")
            if "class_path" not in value:
                _check_shape(tp, value, where)
        elif item is not None and dataclasses.is_dataclass(item):
            if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
                raise ConfigError(f"{where} must be a list of mappings of {item.__name__} fields, got {value!r}")
