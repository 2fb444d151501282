"""Fixtures of the study tests: a tiny robustness grid and its study run once, uninterrupted, on the
local executor in this process (the reference the other executors and a resumed run must equal)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

TINY_GRID = """learners: 2
trials: 25
seed: 3
mechanisms:
  paper: {}
  matched: {learner.rule: {class_path: cerebtorch.learners.rules_matched.MatchedParams}}
conditions:
  - name: defaults
  - set: {target.height_m: [3.5]}
"""
"""2 conditions x 2 mechanisms, 2 learners x 25 trials each: seconds per condition"""


@pytest.fixture(scope="module")
def tiny_grid(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("grid") / "tiny.yaml"
    path.write_text(TINY_GRID)
    return path


@pytest.fixture(scope="module")
def reference_study(tiny_grid, tmp_path_factory) -> Path:
    """``--out`` of the tiny grid's study, run uninterrupted with ``--executor local --jobs 1``."""
    from cerebtorch.studies import robustness

    out = tmp_path_factory.mktemp("reference")
    assert robustness.main(["--grid", str(tiny_grid), "--out", str(out)]) == 0
    return out


def results(out: Path) -> list[tuple]:
    """(condition, mechanism, metrics as JSON text) of every run of a robustness study's ``out``:
    its numbers, without the timings, which are measurements of the run."""
    data = json.loads((out / "robustness.json").read_text())
    return [(r["condition"], r["mechanism"], json.dumps(r["metrics"], sort_keys=True)) for r in data["runs"]]
