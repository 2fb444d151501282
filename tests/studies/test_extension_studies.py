"""The target-height and two-link studies: their configs match the shipped YAML files, and their
smoke runs write finite results and a figure."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import yaml

from cerebtorch.studies import heights, two_link
from cerebtorch.task.throwing import ThrowingConfig
from cerebtorch.task.config_io import config_from_dict
from cerebtorch.validation import ConfigError

pytestmark = pytest.mark.usefixtures("one_thread")
ROOT = Path(__file__).resolve().parents[2]


def test_the_heights_yaml_is_the_studys_config():
    data = yaml.safe_load((ROOT / "configs" / "heights.yaml").read_text())["model"]["config"]
    assert config_from_dict(data) == heights.heights_config(lead_s=0.002)


def test_the_unsensed_ablation_only_drops_the_height_fibres():
    sensed, unsensed = heights.heights_config(), heights.heights_config(sense_height=False)
    assert "target_height" in [v.name for v in sensed.encoding.variables]
    assert "target_height" not in [v.name for v in unsensed.encoding.variables]
    assert unsensed.encoding == ThrowingConfig().encoding and unsensed.targets == sensed.targets


def test_heights_study_quick_run_writes_finite_results(tmp_path):
    assert heights.main(["--out", str(tmp_path), "--quick"]) == 0
    summary = json.loads((tmp_path / "heights.json").read_text())
    assert set(summary["conditions"]) == {"together", "together_unsensed", "alone"}
    for per_height in summary["conditions"].values():
        assert set(per_height) == {"2", "3", "4"}
        for data in per_height.values():
            assert all(0.0 <= r <= 1.0 for r in data["hit_rate"]) and data["hit_rate"]
            assert math.isfinite(data["final_hit_rate_mean"])
    assert (tmp_path / "heights.png").stat().st_size > 10_000


def test_two_link_study_quick_run_writes_finite_results(tmp_path):
    assert two_link.main(["--config", str(ROOT / "configs" / "two_link.yaml"), "--out", str(tmp_path),
                          "--quick"]) == 0
    summary = json.loads((tmp_path / "two_link.json").read_text())
    assert summary["configured"]["lead_s"] == pytest.approx(0.003)
    assert summary["no_lead"]["lead_s"] == 0.0
    for name in ("configured", "no_lead"):
        assert 0.0 <= summary[name]["final_hit_rate_median"] <= 1.0
        assert 0.0 < summary[name]["chance_median"] < 1.0
    assert (tmp_path / "two_link.png").stat().st_size > 10_000


def test_two_link_study_refuses_a_one_link_config(tmp_path):
    with pytest.raises(ConfigError, match="needs two"):
        two_link.main(["--config", str(ROOT / "configs" / "quick.yaml"), "--out", str(tmp_path)])
    assert not any(tmp_path.iterdir())
