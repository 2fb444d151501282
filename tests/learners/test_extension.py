"""A learner that lives only in a test folder (``extension/release_memory.py``) runs through the
real entry point, selected by ``class_path`` from a YAML beside it: a new comparator needs no edit
of the package. The contract tests then hold it like the package's own learners."""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd
import pytest

from cerebtorch.physics.window import good_window
from cerebtorch.task.config_io import config_from_dict
from cerebtorch.validation import ConfigError
from inprocess import fit

EXTENSION = Path(__file__).parent / "extension"
ROOT = Path(__file__).resolve().parents[2]
if str(EXTENSION) not in sys.path:        # so that class_path "release_memory.ReleaseMemoryParams" imports
    sys.path.insert(0, str(EXTENSION))


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("extension")
    proc = fit("--config", str(EXTENSION / "release_memory.yaml"), "--run.root", str(root), cwd=root)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return root / "release_memory" / "version_0"


def test_the_extension_learner_trains_through_cerebtorch_fit(run_dir):
    df = pd.read_csv(run_dir / "trials.csv")
    assert len(df) == 4 * 150 and sorted(df.learner.unique()) == [0, 1, 2, 3]
    assert "release_memory.ReleaseMemoryParams" in (run_dir / "config.yaml").read_text()
    # it learns: the last 50 trials hit far more often than uniform release would at the gains
    # the learners were at (chance = good window / swing length, exact from the physics)
    last = df[df.trial >= 100]
    chance = last.alpha_per_s.map(lambda a: good_window(float(a)).width_s / 0.5).mean()
    assert last.hit.mean() > 5 * chance, (last.hit.mean(), chance)


def test_the_extension_refuses_a_task_it_cannot_serve_when_the_config_is_built():
    two_links = {"links": [{"length_m": 0.25, "mass_kg": 0.5}, {"length_m": 0.25, "mass_kg": 0.5}]}
    with pytest.raises(ConfigError, match="ReleaseMemoryParams serves the paper's one-link swing"):
        config_from_dict({"arm": two_links, "swing": {"class_path": "cerebtorch.physics.swings.TwoLinkSwing"},
                          "learner": {"class_path": "release_memory.ReleaseMemoryParams"}})


def test_bad_extension_params_are_named():
    with pytest.raises(ConfigError, match="learner.spread_s"):
        config_from_dict({"learner": {"class_path": "release_memory.ReleaseMemoryParams",
                                      "init_args": {"spread_s": -1.0}}})
