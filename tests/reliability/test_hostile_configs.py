"""Property: any config, however hostile, is either accepted and runs a trial without NaN, or
rejected with a ConfigError/ValueError that names the field. Never a traceback from deep inside
torch, never a hang (pytest-timeout)."""

from __future__ import annotations

import copy
import math

import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cerebtorch.task.throwing import ThrowingConfig, ThrowingTask
from cerebtorch.task.config_io import config_from_dict, config_to_dict


def small_base() -> dict:
    """The default config with shrunken encoder grids, so an accepted config runs in ~0.1 s."""
    base = config_to_dict(ThrowingConfig())
    for grid in base["encoding"]["granule_grids"]:
        grid["shape"] = [4, 5]
    for grid in base["encoding"]["stellate_grids"]:
        grid["shape"] = [3, 3]
    return base


BASE = small_base()


def leaf_paths(node, prefix=()):
    """Every (path, value) of the nested dict/list, containers included."""
    out = []
    if isinstance(node, dict):
        for k, v in node.items():
            out.append((prefix + (k,), v))
            out += leaf_paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out.append((prefix + (i,), v))
            out += leaf_paths(v, prefix + (i,))
    return out


PATHS = [p for p, _ in leaf_paths(BASE)]
DICT_PATHS = [()] + [p for p, v in leaf_paths(BASE) if isinstance(v, dict)]

HOSTILE = st.one_of(
    st.sampled_from([-1, 0, -1e-9, 1e-300, math.nan, math.inf, -math.inf, 1e308, 10**18, -10**18, 2**63,
                     "abc", "", "nan", None, True, False, [], {}, [1, 2], {"x": 1}, [[]], "float128",
                     "float64", "rate", "cf_ltd", "torque"]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-10**6, 10**6),
    st.floats(min_value=-10, max_value=10),
)


@st.composite
def hostile_configs(draw):
    data = copy.deepcopy(BASE)
    touched = []
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["set", "set", "set", "scale", "scale", "unknown", "delete"]))
        if kind == "unknown":
            path = draw(st.sampled_from(DICT_PATHS))
            node = _get(data, path)
            if isinstance(node, dict):
                key = draw(st.sampled_from(["typo", "dt", "n_learner", "learning_rate_", "seed"]))
                node[key] = draw(HOSTILE)
                touched.append(path + (key,))
            continue
        path = draw(st.sampled_from(PATHS))
        parent = _get(data, path[:-1])
        if parent is None or not isinstance(parent, (dict, list)):
            continue
        if isinstance(parent, list) and not path[-1] < len(parent):
            continue
        if isinstance(parent, dict) and path[-1] not in parent:
            continue
        if kind == "scale":             # a plausible value: the default times 0.01 .. 100
            value = parent[path[-1]]
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                continue
            factor = draw(st.sampled_from([0.01, 0.1, 0.5, 2.0, 10.0, 100.0, -1.0]))
            parent[path[-1]] = type(value)(value * factor) if isinstance(value, float) else int(value * factor)
        elif kind == "delete" and isinstance(parent, dict):
            del parent[path[-1]]
        else:
            parent[path[-1]] = draw(HOSTILE)
        touched.append(path)
    return data, touched


def _get(node, path):
    for k in path:
        if isinstance(node, dict) and k in node:
            node = node[k]
        elif isinstance(node, list) and isinstance(k, int) and k < len(node):
            node = node[k]
        else:
            return None
    return node


def _names(path) -> set[str]:
    return {str(k) for k in path if isinstance(k, str)}


@pytest.mark.timeout(240)
@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(hostile_configs())
def test_hostile_config_is_accepted_and_runs_or_rejected_by_name(case):
    data, touched = case
    try:
        config = config_from_dict(data)
        task = ThrowingTask(config, n_learners=1, seed=0)
        result = task.trial()
    except ValueError as e:                     # ConfigError is a ValueError
        message = str(e)
        named = set().union(*(_names(p) for p in touched)) if touched else set()
        assert any(n in message for n in named), f"{message!r} names none of {sorted(named)} (touched {touched})"
        return
    for name in ("release_time_s", "height_at_wall_m", "release_theta_rad", "alpha_per_s",
                 "window_half_width_m"):
        value = getattr(result, name)
        assert torch.isfinite(value).all(), f"{name} = {value} for an accepted config (touched {touched})"
    assert bool(task.learner_finite().all()), f"learner not finite for an accepted config (touched {touched})"
    assert result.active is None
