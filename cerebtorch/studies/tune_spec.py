"""What ``cerebtorch study tune`` searches: the tune YAML, checked, and the conditions of one
evaluation.

A tune YAML (``configs/tune/matched.yaml``)::

    learners: 8                 # per condition; trials per learner; seed of learner 0
    trials: 300
    seed: 100
    evaluations: 24             # finished evaluations the study should hold (--evaluations overrides)
    mechanism:                  # dotted overrides every evaluation starts from (as a grid's mechanism)
      learner.rule: {class_path: cerebtorch.learners.rules_matched.MatchedParams}
    parameters:                 # dotted keys searched: a range (log or linear; int: true for integers)
      learner.rule.rate: {low: 1.0, high: 8.0, log: true}
      learner.rule.teacher_mix: {low: 0.1, high: 0.9}
      learner.purkinje.release_ab_sigma_s: {choices: [0.001, 0.002, 0.004]}
    conditions:                 # the objective's conditions: a grid's, all or some (names or patterns)
      grid: robustness/default
      select: "defaults,release_ab_lead_s=*,height_m=4"
    objectives:                 # over the conditions: worst or median
      final_hit: worst          # each condition's median final hit rate (maximised)
      trials_to_50: median      # each condition's median trials to 50 % (minimised)
    pruning: {after_trials: 150, below: 0.05}   # optional: stop an evaluation whose condition has a
                                                # median hit rate below 0.05 over trials 101-150

``conditions`` may instead be a list of grid conditions (the robustness grid's syntax). Keys of the
conditions that scale a tuned parameter scale the tuned value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from cerebtorch.validation import ConfigError, check_int

KEYS = {"learners", "trials", "seed", "evaluations", "mechanism", "parameters", "conditions", "objectives",
        "pruning", "startup"}
AGGREGATES = ("worst", "median")
OBJECTIVES = {"final_hit": "maximize", "trials_to_50": "minimize"}
"""objective -> Optuna direction"""


@dataclass(frozen=True)
class Parameter:
    """One searched dotted key: a float or int range (``log``: sampled in log space) or choices."""

    key: str
    low: float | None = None
    high: float | None = None
    log: bool = False
    integer: bool = False
    choices: tuple = ()

    def suggest(self, trial):
        if self.choices:
            return trial.suggest_categorical(self.key, list(self.choices))
        if self.integer:
            return trial.suggest_int(self.key, int(self.low), int(self.high), log=self.log)
        return trial.suggest_float(self.key, float(self.low), float(self.high), log=self.log)

    def holds(self, value) -> bool:
        if self.choices:
            return value in self.choices
        return isinstance(value, (int, float)) and not isinstance(value, bool) and self.low <= value <= self.high


def parameter(key: str, entry) -> Parameter:
    where = f"tune parameter {key!r}"
    if not isinstance(entry, dict):
        raise ConfigError(f"{where}: a mapping of low/high (log, int) or of choices, got {entry!r}")
    if "choices" in entry:
        if set(entry) != {"choices"} or not isinstance(entry["choices"], list) or not entry["choices"]:
            raise ConfigError(f"{where}: choices must be a non-empty list, alone, got {entry!r}")
        return Parameter(key, choices=tuple(entry["choices"]))
    unknown = set(entry) - {"low", "high", "log", "int"}
    if unknown or not {"low", "high"} <= set(entry):
        raise ConfigError(f"{where}: needs low and high (and optionally log, int); got keys {sorted(entry)}")
    low, high = entry["low"], entry["high"]
    for name, v in (("low", low), ("high", high)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ConfigError(f"{where}: {name} must be a finite number, got {v!r}")
    log, integer = entry.get("log", False), entry.get("int", False)
    if not isinstance(log, bool) or not isinstance(integer, bool):
        raise ConfigError(f"{where}: log and int must be true or false")
    if not low < high or (log and low <= 0):
        raise ConfigError(f"{where}: needs low < high (and low > 0 with log: true), got {low!r}, {high!r}")
    return Parameter(key, float(low), float(high), log, integer)


def check_spec(spec, name: str) -> dict:
    """``spec`` with its defaults, every field checked (one line naming the field)."""
    if not isinstance(spec, dict):
        raise ConfigError(f"tune spec {name}: a mapping of {sorted(KEYS)}")
    unknown = sorted(set(spec) - KEYS)
    if unknown:
        raise ConfigError(f"tune spec {name}: unknown key(s) {unknown}; allowed: {sorted(KEYS)}")
    out = {"learners": 8, "trials": 300, "seed": 0, "evaluations": 20, "mechanism": {}, "startup": 8,
           "objectives": {"final_hit": "worst", "trials_to_50": "median"}, "pruning": None, **spec}
    check_int("tune learners", out["learners"], 1, 4096)
    check_int("tune trials", out["trials"], 20, 1_000_000)
    check_int("tune seed", out["seed"], 0, 2**62 - 1)
    check_int("tune evaluations", out["evaluations"], 1, 100_000)
    check_int("tune startup", out["startup"], 1, 10_000)
    if not isinstance(out["mechanism"], dict):
        raise ConfigError("tune mechanism: a mapping of dotted keys to values")
    if not isinstance(out.get("parameters"), dict) or not out["parameters"]:
        raise ConfigError("tune parameters: a non-empty mapping of dotted keys to ranges or choices")
    out["parameters"] = [parameter(k, v) for k, v in out["parameters"].items()]
    objectives = out["objectives"]
    if not isinstance(objectives, dict) or not objectives or set(objectives) - set(OBJECTIVES) \
            or any(v not in AGGREGATES for v in objectives.values()):
        raise ConfigError(f"tune objectives: a mapping of {sorted(OBJECTIVES)} to one of {list(AGGREGATES)}, "
                          f"got {objectives!r}")
    out["objectives"] = {k: objectives[k] for k in OBJECTIVES if k in objectives}
    pruning = out["pruning"]
    if pruning is not None:
        if not isinstance(pruning, dict) or set(pruning) != {"after_trials", "below"}:
            raise ConfigError(f"tune pruning: a mapping of after_trials and below, got {pruning!r}")
        check_int("tune pruning.after_trials", pruning["after_trials"], 50, out["trials"] - 1)
        if isinstance(pruning["below"], bool) or not isinstance(pruning["below"], (int, float)) \
                or not 0 < pruning["below"] <= 1:
            raise ConfigError(f"tune pruning.below must be a hit rate in (0, 1], got {pruning['below']!r}")
    conditions = out.get("conditions")
    if isinstance(conditions, dict):
        if set(conditions) - {"grid", "select"} or "grid" not in conditions:
            raise ConfigError(f"tune conditions: a grid's name and an optional select, got {conditions!r}")
    elif not isinstance(conditions, list) or not conditions:
        raise ConfigError("tune conditions: a grid (grid:, select:) or a list of grid conditions")
    return out


def grid_of(spec: dict, overrides: dict) -> tuple[dict, str | None]:
    """The robustness grid of one evaluation (its one mechanism: the spec's plus ``overrides``)
    and the ``--conditions`` selection of its conditions."""
    from cerebtorch.studies.robustness import load_grid

    conditions, select = spec["conditions"], None
    if isinstance(conditions, dict):
        conditions, select = load_grid(str(conditions["grid"]), None).get("conditions"), conditions.get("select")
    return {"mechanisms": {"tuned": {**spec["mechanism"], **overrides}}, "conditions": conditions}, select


def _needed_entries(conditions: list, mechanism: dict, chosen: str | None) -> list:
    """The grid entries that give a selected condition (each entry expanded alone, once: a whole
    grid takes seconds to expand and check, an evaluation needs only its own entries)."""
    from cerebtorch.studies.conditions import Condition, select
    from cerebtorch.studies.robustness_grid import expand

    if chosen is None:
        return conditions
    runs = [expand({"mechanisms": {"tuned": mechanism}, "conditions": [entry]}) for entry in conditions]
    names = {c.name for c in select([Condition(r.condition, "", {}) for rs in runs for r in rs], chosen,
                                    "tune conditions.select")}
    return [entry for entry, rs in zip(conditions, runs) if any(r.condition in names for r in rs)]


def evaluation_conditions(spec: dict, overrides: dict) -> list:
    """The :class:`~cerebtorch.studies.conditions.Condition` list of one evaluation (refused
    configs refused here: an evaluation must run all its conditions)."""
    from cerebtorch.studies.conditions import Condition, select
    from cerebtorch.studies.robustness import RUN
    from cerebtorch.studies.robustness_grid import expand

    grid, chosen = grid_of(spec, overrides)
    key = "_objective_entries"
    if key not in spec:
        spec[key] = _needed_entries(grid["conditions"], grid["mechanisms"]["tuned"], chosen)
    runs = expand({**grid, "conditions": spec[key]}, Path.cwd())
    conditions = [Condition(r.condition, RUN, {"config": r.config, "learners": spec["learners"],
                                               "trials": spec["trials"], "seed": spec["seed"], "device": "cpu",
                                               "prune": spec["pruning"]}) for r in runs]
    conditions = select(conditions, chosen, "tune conditions.select")
    refused = [r for r in runs if r.refused and r.condition in {c.name for c in conditions}]
    if refused:
        raise ConfigError(f"tune: the model refuses condition {refused[0].condition!r} with {overrides}: "
                          f"{refused[0].refused}")
    return conditions
