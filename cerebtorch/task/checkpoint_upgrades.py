"""Checkpoints and configs written by earlier versions of the task, brought up to the current layout.

Every shim that rewrites an old checkpoint's task state or an old model config lives here:
:func:`upgrade_task_state_dict` is registered as a ``load_state_dict`` pre-hook of
:class:`~cerebtorch.task.throwing.ThrowingTask`; :func:`upgrade_config_dict` is applied to every
``model.config`` mapping before it is parsed (:func:`cerebtorch.task.config_io.config_from_dict`,
and through :mod:`cerebtorch.runfiles.upgrades` to the YAML files ``cerebtorch fit`` reads and to a
checkpoint's model fingerprint).
"""

from __future__ import annotations

from cerebtorch.validation import ConfigError

BACKEND_FLAGS = ("fast", "compiled_kernels")
"""the two booleans that chose the backend before the ``backend`` switch"""

MOVED_CLASSES = {
    "cerebtorch.network.neurons.AdaptiveThresholdParams": "cerebtorch.network.adaptive_threshold.AdaptiveThresholdParams",
}
"""plug-in classes that moved, by their earlier ``class_path``"""


def upgrade_task_state_dict(module, state_dict, prefix, local_metadata, strict, missing_keys, unexpected_keys,
                            error_msgs) -> None:
    """Checkpoints from before several targets held one window and one gain per learner (B,)."""
    import torch                     # here only: the YAML readers use this module's key maps

    for old, new in (("half_width_m", "half_widths_m"), ("gain_level", "gain_levels")):
        if prefix + old in state_dict and prefix + new not in state_dict:
            state_dict[prefix + new] = state_dict.pop(prefix + old)[:, None]
    if prefix + "target_height_m" not in state_dict and prefix + "half_widths_m" in state_dict:
        B = state_dict[prefix + "half_widths_m"].shape[0]
        state_dict[prefix + "target_height_m"] = torch.full((B,), module.config.target.height_m,
                                                            dtype=torch.float64)
        state_dict[prefix + "target_slot"] = torch.zeros(B, dtype=torch.int64)


def backend_from_flags(fast=True, compiled_kernels=True) -> str:
    """The ``backend`` that the two booleans of an earlier config chose: ``fast: false`` ->
    ``reference``; ``fast`` with ``compiled_kernels`` -> ``auto`` (compiled on the CPU, grouped on
    a GPU, as those two did); ``fast`` without -> ``grouped``."""
    for name, value in (("fast", fast), ("compiled_kernels", compiled_kernels)):
        if not isinstance(value, bool):
            raise ConfigError(f"{name} must be true or false, got {value!r}")
    if not fast:
        return "reference"
    return "auto" if compiled_kernels else "grouped"


def upgrade_config_dict(config, where: str = "model.config"):
    """A ``model.config`` mapping in today's keys: ``fast`` and ``compiled_kernels`` become the
    ``backend`` they chose (:func:`backend_from_flags`), and a ``class_path`` of a moved class
    (:data:`MOVED_CLASSES`) its new one. Returns ``config`` itself when it has nothing to upgrade
    (or is not a mapping), else a new dict; a mapping that gives both the old booleans and
    ``backend`` is refused, naming them."""
    if not isinstance(config, dict):
        return config
    out = _moved_class_paths(config)
    if not any(k in out for k in BACKEND_FLAGS):
        return out
    if "backend" in out:
        given = [k for k in BACKEND_FLAGS if k in out]
        raise ConfigError(f"{where}: backend replaces {' and '.join(BACKEND_FLAGS)}; give backend alone "
                          f"(also given: {', '.join(given)})")
    flags = {k: out[k] for k in BACKEND_FLAGS if k in out}
    out = {k: v for k, v in out.items() if k not in BACKEND_FLAGS}
    out["backend"] = backend_from_flags(**flags)
    return out


def moved_class_path(path):
    """The ``class_path`` a moved class has now (:data:`MOVED_CLASSES`), else ``path`` as it is."""
    return MOVED_CLASSES.get(path, path) if isinstance(path, str) else path


def _moved_class_paths(node):
    """``node`` with every ``class_path`` of a moved class replaced; ``node`` itself where none is."""
    if isinstance(node, dict):
        out = {k: moved_class_path(v) if k == "class_path" else _moved_class_paths(v) for k, v in node.items()}
        return node if all(out[k] is node[k] for k in node) else out
    if isinstance(node, list):
        out = [_moved_class_paths(v) for v in node]
        return node if all(a is b for a, b in zip(out, node)) else out
    return node
