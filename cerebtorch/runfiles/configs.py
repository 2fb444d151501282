"""Config YAML files read back: a ``cerebtorch fit`` config or a run's resolved ``config.yaml``.

The YAML's ``model.config`` goes through the parser ``cerebtorch fit`` itself uses
(:func:`cerebtorch.task.config_io.config_from_dict`), so a file that trains is a file that reads
back, and a file that does not is refused with the key named.
"""

from __future__ import annotations

from pathlib import Path

from cerebtorch.task.config import ThrowingConfig
from cerebtorch.task.config_io import config_from_dict
from cerebtorch.validation import ConfigError


def model_config(data, where: str = "model.config") -> ThrowingConfig:
    """``data["model"]["config"]`` of a parsed fit YAML (absent: the defaults)."""
    if data is not None and not isinstance(data, dict):
        raise ConfigError(f"{where}: the file must hold a mapping with a 'model' section")
    model = (data or {}).get("model") or {}
    if not isinstance(model, dict):
        raise ConfigError(f"{where}: 'model' must be a mapping")
    return config_from_dict(model.get("config"), where)


def read_config_file(path: str | Path) -> ThrowingConfig:
    """The :class:`ThrowingConfig` of a fit YAML file; :class:`RunFileError` names the file when it
    cannot be read or parsed, :class:`ConfigError` when a key or value is wrong."""
    from cerebtorch.runfiles.strict_yaml import load_yaml_file

    data = load_yaml_file(path, "config")
    return model_config(data, f"{Path(path)}: model.config")
