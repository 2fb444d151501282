"""The robustness study tool: the grid expands into validated configs, dotted keys reach plug-in
fields, the metrics match hand-computed values, and a tiny grid writes every output."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from cerebtorch.studies import robustness
from cerebtorch.studies.robustness_grid import expand, get_key
from cerebtorch.analysis.comparison import trials_to_criterion
from cerebtorch.studies.robustness_metrics import condition_metrics
from cerebtorch.task.config import ThrowingConfig
from cerebtorch.task.config_io import config_from_dict
from cerebtorch.validation import ConfigError

ROOT = Path(__file__).resolve().parents[2]


def test_the_grid_expands_sets_scales_and_whole_configs_per_mechanism():
    grid = {"mechanisms": {"paper": {}, "no_forgetting": {"learner.rule": {
                "class_path": "cerebtorch.learners.rules.AbPfLtpParams", "init_args": {"cf_forgets": False}}}},
            "conditions": [{"name": "defaults"},
                           {"scale": {"keys": ["learner.purkinje.release_bias"], "factors": [0.5, 2.0]}},
                           {"set": {"dt_s": [0.0005, 0.002]}},
                           {"config": "configs/two_link.yaml", "set": {"learner.purkinje.release_ab_lead_s": 0.0}}]}
    runs = expand(grid, ROOT)
    assert len(runs) == 2 * (1 + 2 + 2 + 1)
    assert [r.baseline for r in runs].count(True) == 2
    bias = {(r.condition, r.mechanism): config_from_dict(r.config).learner.purkinje.release_bias for r in runs
            if r.refused is None}
    default = ThrowingConfig().learner.purkinje.release_bias
    assert bias[("release_bias x0.5", "paper")] == pytest.approx(0.5 * default)
    assert bias[("release_bias x2", "no_forgetting")] == pytest.approx(2.0 * default)
    two_link = [config_from_dict(r.config) for r in runs if r.condition.startswith("two_link")]
    assert all(c.n_joints == 2 and c.learner.purkinje.release_ab_lead_s == 0.0 for c in two_link)
    rules = {r.mechanism: config_from_dict(r.config).learner.rule.cf_forgets for r in runs if r.refused is None}
    assert rules == {"paper": True, "no_forgetting": False}
    dts = {r.condition: r.refused for r in runs if r.condition.startswith("dt_s")}
    assert dts["dt_s=0.0005"] is None
    # 2 ms steps do not resolve the state Purkinje cells' 2 ms membrane: a result, not a crash
    assert "dt_s (state Purkinje cells) must be" in dts["dt_s=0.002"]


def test_a_misspelt_key_is_refused_before_anything_runs():
    with pytest.raises(ConfigError, match="release_bais"):
        expand({"conditions": [{"set": {"learner.purkinje.release_bais": [0.1]}}]})
    with pytest.raises(ConfigError, match="conditions"):
        expand({"conditons": []})
    assert get_key({"a": {"class_path": "x", "init_args": {"b": 3}}}, "a.b") == 3


def test_trials_to_criterion_and_the_summaries():
    hits = np.zeros((3, 200))
    hits[0, 100:] = 1                 # trailing-50 rate reaches 0.5 at trial 125
    hits[1, ::2] = 1                  # 0.5 from the first full window: trial 50
    t = trials_to_criterion(hits)
    assert t[0] == 125 and t[1] == 50 and math.isnan(t[2])
    drift = np.full((200, 3), np.nan)
    drift[150:, 0] = 0.001            # +1 ms per kept trial, learner 0, second half
    m = condition_metrics(hits.T.astype(bool), np.array([30.0, 20.0, 25.0]), drift, None)
    assert m["final_hit"]["median"] == 0.5 and m["final_hit"]["min"] == 0.0 and m["never_reached_50"] == 1
    assert m["drift_ms"]["median"] == pytest.approx(1.0) and m["drift_ms"]["n"] == 1
    assert m["final_alpha_per_s"]["median"] == 25.0


def test_a_tiny_grid_writes_every_output(tmp_path):
    grid = tmp_path / "grid.yaml"
    grid.write_text("learners: 2\ntrials: 30\nconditions:\n  - name: defaults\n  - set: {target.height_m: [3.5]}\n")
    assert robustness.main(["--grid", str(grid), "--out", str(tmp_path / "out"), "--jobs", "1"]) == 0
    data = json.loads((tmp_path / "out" / "robustness.json").read_text())
    assert [r["condition"] for r in data["runs"]] == ["defaults", "height_m=3.5"]
    assert all(len(r["metrics"]["final_hit_per_learner"]) == 2 for r in data["runs"])
    csv = (tmp_path / "out" / "robustness.csv").read_text().splitlines()
    assert len(csv) == 3 and csv[0].startswith("grid,condition,mechanism")
    assert "height_m=3.5" in (tmp_path / "out" / "robustness.md").read_text()
    assert (tmp_path / "out" / "robustness.png").stat().st_size > 10_000


def test_a_condition_can_be_limited_to_the_mechanisms_that_have_its_key():
    grid = {"mechanisms": {"paper": {"learner.rule": {"class_path": "cerebtorch.learners.rules.AbPfLtpParams"}},
                           "self_timed": {"learner.rule": {
                               "class_path": "cerebtorch.learners.rules_self_timed.SelfTimedParams"}}},
            "conditions": [{"name": "defaults"},
                           {"scale": {"keys": ["learner.rule.teacher_sigma_s"], "factors": [2.0]},
                            "mechanisms": ["self_timed"]}]}
    runs = expand(grid, ROOT)
    assert [(r.condition, r.mechanism) for r in runs] == [("defaults", "paper"), ("defaults", "self_timed"),
                                                          ("teacher_sigma_s x2", "self_timed")]
    assert config_from_dict(runs[-1].config).learner.rule.teacher_sigma_s == pytest.approx(0.002)
    with pytest.raises(ConfigError, match="mechanisms must list some of"):
        expand({**grid, "conditions": [{"name": "x", "mechanisms": ["nope"]}]}, ROOT)
    with pytest.raises(ConfigError, match="teacher_sigma_s"):       # without the limit the paper's rule lacks it
        expand({**grid, "conditions": [{"scale": {"keys": ["learner.rule.teacher_sigma_s"], "factors": [2.0]}}]},
               ROOT)
