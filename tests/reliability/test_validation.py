"""Config validation at the entry points: consistency, reachability warning, checkpointable learners."""

from __future__ import annotations

import pytest
import torch

from cerebtorch.physics.target import TargetParams
from cerebtorch.task.throwing import ThrowingConfig, ThrowingTask, reachability_warning
from cerebtorch.task.config_io import config_from_dict
from cerebtorch.validation import ConfigError


def test_unreachable_target_warns_and_the_paper_target_does_not():
    assert reachability_warning(ThrowingConfig()) is None
    message = reachability_warning(ThrowingConfig(target=TargetParams(height_m=40.0)))
    assert "curriculum.alpha0_per_s=30" in message and "target.height_m=40" in message


@pytest.mark.parametrize("dt_s", [1e-5, 0.02, 0.0, -1e-3, float("nan")])
def test_dt_outside_its_range_is_named(dt_s):
    with pytest.raises(ConfigError, match=r"dt_s must be .*\[0\.0001, 0\.01\]"):
        ThrowingConfig(dt_s=dt_s)


def test_missing_required_key_is_a_config_error_naming_it():
    data = {"encoding": {"variables": [{"low": 0.0, "high": 1.0}]}}
    with pytest.raises(ConfigError, match=r"encoding\.variables.*required: name"):
        config_from_dict(data)


class _OptimisingLearner(torch.nn.Module):
    observes = ()

    def __init__(self):
        super().__init__()
        self.w = torch.nn.Parameter(torch.zeros(1, 3))
        self.optimiser = torch.optim.Adam([self.w])


class _CheckpointedLearner(_OptimisingLearner):
    def get_extra_state(self):
        return {"optimiser": self.optimiser.state_dict()}

    def set_extra_state(self, state):
        self.optimiser.load_state_dict(state["optimiser"])


def test_a_learner_with_an_optimiser_must_checkpoint_it():
    with pytest.raises(ConfigError, match="optimiser.*get_extra_state"):
        ThrowingTask(ThrowingConfig(), n_learners=1, learner=_OptimisingLearner())
    task = ThrowingTask(ThrowingConfig(), n_learners=1, learner=_CheckpointedLearner())
    assert "learner._extra_state" in task.state_dict()


def test_counts_beyond_the_layout_bounds_are_named():
    from cerebtorch.task.config_io import config_to_dict

    data = config_to_dict(ThrowingConfig())
    data["encoding"]["granule_grids"][0]["shape"] = [1000, 1000]
    with pytest.raises(ConfigError, match=r"encoding\.granule_grids.*at most 100000"):
        config_from_dict(data)
    data = config_to_dict(ThrowingConfig())
    data["dt_s"], data["encoding"]["granule_grids"][0]["shape"] = 1e-4, [100, 100]
    with pytest.raises(ConfigError, match=r"dt_s=0\.0001 .*trace values"):
        config_from_dict(data)
    data = config_to_dict(ThrowingConfig())
    data["learner"]["init_args"]["purkinje"]["state_cells"] = [{"variable": "theta"}] * 65
    with pytest.raises(ConfigError, match=r"purkinje\.state_cells: 65"):
        config_from_dict(data)
