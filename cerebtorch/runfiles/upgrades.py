"""Reading run files written by older versions: each shim in one place, named by what changed.

The task's own shims (its checkpoint state, a ``model.config`` mapping) are in
:mod:`cerebtorch.task.checkpoint_upgrades`, a lower layer; here they are applied to the files a
run holds: a fit YAML (a run's ``config.yaml``, read by the strict YAML reader,
:mod:`cerebtorch.runfiles.strict_yaml`), a checkpoint's model fingerprint and ``trials.csv``.
"""

from __future__ import annotations

import json
from collections.abc import Callable

from cerebtorch.task.checkpoint_upgrades import BACKEND_FLAGS, backend_from_flags, moved_class_path, upgrade_config_dict


def upgrade_trials(df, config: Callable[[], object]):
    """A ``trials.csv`` DataFrame in today's columns.

    Runs written before several target heights had no ``target_height_m``: every trial aimed at
    the one configured target, ``config().target.height_m`` (``config`` reads the run's
    config.yaml, only when needed).
    """
    if "target_height_m" not in df.columns and "release_pc_spikes" in df.columns:
        df["target_height_m"] = config().target.height_m
    return df


def upgrade_fit_yaml(data):
    """A parsed fit YAML (``model.config`` inside) with its model config in today's keys
    (:func:`~cerebtorch.task.checkpoint_upgrades.upgrade_config_dict`); anything else as it is."""
    model = data.get("model") if isinstance(data, dict) else None
    config = model.get("config") if isinstance(model, dict) else None
    upgraded = upgrade_config_dict(config)
    if upgraded is config:
        return data
    return {**data, "model": {**model, "config": upgraded}}


def upgrade_fingerprint(flat: dict) -> dict:
    """A checkpoint's model fingerprint (``{dotted key: JSON text}``,
    :func:`cerebtorch.training.resume.model_fingerprint`) in today's keys: ``config.fast`` and
    ``config.compiled_kernels`` become the ``config.backend`` they chose, and a moved class's
    ``class_path`` its new one."""
    out = {k: _moved(v) if k.endswith(".class_path") else v for k, v in flat.items()}
    keys = [f"config.{name}" for name in BACKEND_FLAGS]
    if not any(k in out for k in keys):
        return out
    flags = {name: json.loads(out[k]) for name, k in zip(BACKEND_FLAGS, keys) if k in out}
    out = {k: v for k, v in out.items() if k not in keys}
    out["config.backend"] = json.dumps(backend_from_flags(**flags))
    return out


def _moved(text: str) -> str:
    """A JSON-encoded ``class_path`` with a moved class's new path."""
    try:
        path = json.loads(text)
    except (TypeError, ValueError):
        return text
    return json.dumps(moved_class_path(path)) if isinstance(path, str) else text
