"""The robustness study's grid: conditions x mechanisms, each a complete model config.

A grid YAML (``configs/robustness/default.yaml``)::

    learners: 16            # per condition (>= 1); the study's --learners overrides
    trials: 1000
    mechanisms:             # name -> dotted-key overrides applied to every condition
      paper: {}
      matched: {learner.rule: {class_path: cerebtorch.learners.rules_matched.MatchedParams}}
    conditions:
      - name: defaults                               # the baseline (marked in the figure)
      - set: {dt_s: [0.00025, 0.0005, 0.002]}        # one condition per value
      - scale: {keys: [learner.purkinje.release_bias], factors: [0.5, 2.0]}   # x the mechanism's value
      - config: configs/heights.yaml                 # a whole fit config ...
        set: {learner.purkinje.release_ab_lead_s: 0.0}   # ... with keys changed
      - scale: {keys: [learner.rule.rate], factors: [0.5, 2.0]}
        mechanisms: [matched]                        # only for these (a key the others lack)

A dotted key walks the config's nested mapping (``model.config`` of a fit YAML); through a
plug-in (a mapping with ``class_path``) it goes on into the plug-in's ``init_args``, so
``learner.purkinje.release_bias`` reaches the cerebellar learner's field. Every condition is
parsed into a :class:`~cerebtorch.task.config.ThrowingConfig` before anything runs, so a typo in
a key is refused with the key and condition named.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass
from pathlib import Path

from cerebtorch.runfiles.configs import read_config_file
from cerebtorch.runfiles.named_configs import named_config_path
from cerebtorch.task.config_io import config_from_dict, config_to_dict
from cerebtorch.task.config import ThrowingConfig
from cerebtorch.validation import ConfigError, check_int

MAX_CONDITIONS = 10_000
"""most (condition, mechanism) runs one grid may ask for"""


@dataclass(frozen=True)
class Run:
    """One (condition, mechanism) run of the study."""

    condition: str
    mechanism: str
    config: dict            # model.config as a nested mapping (class_path + init_args for plug-ins)
    baseline: bool = False
    refused: str | None = None   # why the model refuses this config (a value out of its range), else None


def _node(data: dict, key: str, create: bool):
    """The mapping holding the last part of dotted ``key`` in ``data``, and that part."""
    parts = key.split(".")
    node = data
    for part in parts[:-1]:
        if isinstance(node, dict) and "class_path" in node and part not in ("class_path", "init_args"):
            node = node.setdefault("init_args", {})
        if not isinstance(node, dict) or (part not in node and not create):
            raise ConfigError(f"grid key {key!r}: {part!r} is not in the config")
        node = node.setdefault(part, {}) if create else node[part]
    if isinstance(node, dict) and "class_path" in node and parts[-1] not in ("class_path", "init_args"):
        node = node.setdefault("init_args", {})
    if not isinstance(node, dict):
        raise ConfigError(f"grid key {key!r}: its parent is not a mapping")
    return node, parts[-1]


def set_key(data: dict, key: str, value) -> None:
    node, last = _node(data, key, create=True)
    node[last] = copy.deepcopy(value)


def get_key(data: dict, key: str):
    node, last = _node(data, key, create=False)
    if last not in node:
        raise ConfigError(f"grid key {key!r}: {last!r} is not in the config")
    return node[last]


def _full(config: ThrowingConfig) -> dict:
    return config_to_dict(config)


def _base(entry: dict, root: Path) -> tuple[dict, str]:
    """The condition's base config: the named fit config (a file, or a packaged name such as
    ``heights``), else the defaults."""
    if "config" not in entry:
        return _full(ThrowingConfig()), ""
    name = str(entry["config"])
    path = Path(name) if Path(name).is_absolute() or not (root / name).is_file() else root / name
    return _full(read_config_file(named_config_path(str(path)))), Path(name).stem


def _label(key: str, value) -> str:
    return f"{key.rsplit('.', 1)[-1]}={value:g}" if isinstance(value, float) else f"{key.rsplit('.', 1)[-1]}={value}"


def expand(grid: dict, root: Path = Path(".")) -> list[Run]:
    """Every (condition, mechanism) run of ``grid``, each config parsed and validated."""
    if not isinstance(grid, dict):
        raise ConfigError("the grid must be a mapping with 'mechanisms' and 'conditions'")
    unknown = sorted(set(grid) - {"learners", "trials", "seed", "mechanisms", "conditions"})
    if unknown:
        raise ConfigError(f"grid: unknown key(s) {unknown}; allowed: conditions, learners, mechanisms, seed, trials")
    mechanisms = grid.get("mechanisms") or {"paper": {}}
    conditions = grid.get("conditions") or [{"name": "defaults"}]
    if not isinstance(mechanisms, dict) or not isinstance(conditions, list):
        raise ConfigError("grid: 'mechanisms' must be a mapping of name -> overrides, 'conditions' a list")
    runs: list[Run] = []
    for i, entry in enumerate(conditions):
        if not isinstance(entry, dict) or not set(entry) <= {"name", "config", "set", "scale", "mechanisms"}:
            raise ConfigError(f"grid condition {i}: a mapping of name, config, set, scale and mechanisms, got {entry!r}")
        only = entry.get("mechanisms")
        if only is not None and (not isinstance(only, list) or not set(only) <= set(mechanisms)):
            raise ConfigError(f"grid condition {i}: mechanisms must list some of {sorted(mechanisms)}, got {only!r}")
        base, stem = _base(entry, root)
        for mech, overrides in mechanisms.items():
            if only is not None and mech not in only:
                continue
            if not isinstance(overrides, dict):
                raise ConfigError(f"grid mechanism {mech!r}: a mapping of dotted keys, got {overrides!r}")
            for name, data in _variants(entry, base, overrides, stem, i):
                runs.append(Run(condition=name, mechanism=mech, config=data,
                                baseline=entry.get("name") == "defaults" and not entry.get("set") and not entry.get("scale")))
                if len(runs) > MAX_CONDITIONS:
                    raise ConfigError(f"grid: more than {MAX_CONDITIONS} runs")
    checked = []
    for run in runs:
        try:
            config_from_dict(run.config, f"grid condition {run.condition!r}, mechanism {run.mechanism!r}")
        except ConfigError as e:
            # a value the model refuses (its checks say "... must be ...", e.g. a time step that
            # does not resolve a neuron) is a result to report; a key it does not know is a typo
            if "must be" not in str(e):
                raise
            run = dataclasses.replace(run, refused=str(e).split(": ", 1)[-1])
        checked.append(run)
    return checked


def _variants(entry: dict, base: dict, overrides: dict, stem: str, index: int):
    """(name, config) of one grid entry for one mechanism: one per set value / scale factor."""
    data = copy.deepcopy(base)
    for key, value in overrides.items():
        set_key(data, key, value)
    # a plug-in the mechanism names gets all its fields, so a condition can read or scale them
    data = _full(config_from_dict(data, f"grid mechanism overrides on condition {index}"))
    fixed, varied = {}, []
    for key, value in (entry.get("set") or {}).items():
        if isinstance(value, list) and not key.endswith(("heights_m", "range_m", "links", "variables", "grids")):
            varied += [(key, v, _label(key, v)) for v in value]
        else:
            fixed[key] = value
    for key, value in fixed.items():
        set_key(data, key, value)
    scale = entry.get("scale") or {}
    if scale:
        keys, factors = scale.get("keys") or [], scale.get("factors") or []
        for key in keys:
            for f in factors:
                value = get_key(data, key)
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise ConfigError(f"grid scale key {key!r}: not a number ({value!r})")
                varied.append((key, float(value) * float(f), f"{key.rsplit('.', 1)[-1]} x{f:g}"))
    prefix = entry.get("name") or stem or ""
    fixed_label = ", ".join(_label(k, v) for k, v in fixed.items())
    head = ", ".join(p for p in (prefix, fixed_label) if p) or f"condition {index}"
    if not varied:
        yield head, data
        return
    for key, value, label in varied:
        out = copy.deepcopy(data)
        set_key(out, key, value)
        yield (f"{prefix}: {label}" if prefix else label) + (f" ({fixed_label})" if fixed_label and not prefix else ""), out


def sizes(grid: dict, learners: int | None, trials: int | None, seed: int | None) -> tuple[int, int, int]:
    """(learners, trials, seed) from the command line, else the grid, else 16, 1000, 0."""
    B = learners if learners is not None else grid.get("learners", 16)
    N = trials if trials is not None else grid.get("trials", 1000)
    S = seed if seed is not None else grid.get("seed", 0)
    check_int("--learners", B, 1, 4096)
    check_int("--trials", N, 20, 1_000_000)
    check_int("--seed", S, 0, 2**62 - 1)
    return B, N, S
