"""``cerebtorch study tune``: a 3-evaluation search on SQLite resumes to 5, its first evaluation is
the mechanism's own values, its objectives are the stored conditions' numbers, a pruned evaluation
is recorded as pruned, a bad spec is one line, and without Optuna the command says how to get it."""

from __future__ import annotations

import json
import re
import sys

import numpy as np
import pytest

from cerebtorch.learners.rules_matched import MatchedParams
from cerebtorch.studies import tune
from cerebtorch.studies.tune_spec import check_spec
from cerebtorch.validation import ConfigError

SPEC = """learners: 2
trials: 30
seed: 5
evaluations: 3
startup: 2
mechanism:
  learner.rule: {class_path: cerebtorch.learners.rules_matched.MatchedParams}
parameters:
  learner.rule.rate: {low: 1.0, high: 8.0, log: true}
  learner.rule.teacher_mix: {choices: [0.1, 0.3, 0.6]}
conditions:
  - name: defaults
  - set: {target.height_m: [3.5]}
objectives:
  final_hit: worst
  trials_to_50: median
"""


def test_a_three_evaluation_tune_on_sqlite_resumes_to_five(tmp_path, capfd):
    pytest.importorskip("optuna")
    spec = tmp_path / "tiny.yaml"
    spec.write_text(SPEC)
    out = tmp_path / "out"
    assert tune.main(["--spec", str(spec), "--out", str(out)]) == 0
    assert (out / "tune.db").is_file()
    first = json.loads((out / "tune.json").read_text())["evaluations"]
    assert [e["state"] for e in first] == ["COMPLETE"] * 3
    capfd.readouterr()
    assert tune.main(["--spec", str(spec), "--out", str(out), "--evaluations", "5"]) == 0
    assert "3 finished evaluation(s) in the storage, 2 to run" in capfd.readouterr().err
    data = json.loads((out / "tune.json").read_text())
    evaluations = data["evaluations"]
    assert [e["number"] for e in evaluations] == [0, 1, 2, 3, 4] and evaluations[:3] == first
    params = [tuple(sorted(e["params"].items())) for e in evaluations]
    assert len(set(params)) == 5, "the resumed sampler proposed an evaluation already made"
    # evaluation 0 is the rule's own values
    assert evaluations[0]["start"] and evaluations[0]["params"] == {
        "learner.rule.rate": MatchedParams().rate, "learner.rule.teacher_mix": MatchedParams().teacher_mix}
    # each objective is the worst / median over the stored conditions, from their per-learner numbers
    stored = [json.loads(p.read_text()) for p in (out / "conditions").glob("*.json")]
    for e in evaluations:
        mine = [s for s in stored if s["args"]["config"]["learner"]["init_args"]["rule"]["init_args"]["rate"]
                == e["params"]["learner.rule.rate"]
                and s["args"]["config"]["learner"]["init_args"]["rule"]["init_args"]["teacher_mix"]
                == e["params"]["learner.rule.teacher_mix"]]
        assert len(mine) == 2
        finals = [np.median(s["result"]["metrics"]["final_hit_per_learner"]) for s in mine]
        to_50 = [np.median(np.nan_to_num(s["result"]["metrics"]["trials_to_50_per_learner"], nan=30.0))
                 for s in mine]
        assert e["values"] == pytest.approx([min(finals), np.median(to_50)])
    assert set(data["pareto"]) <= {e["number"] for e in evaluations} and data["best"] in data["pareto"]
    text = (out / "tune.md").read_text()
    assert "## Best point" in text and "## Parameter importances" in text and "best_grid.yaml" in text
    assert (out / "tune.png").stat().st_size > 10_000
    # the best point's grid is a robustness grid of the same conditions and sizes
    from cerebtorch.studies.robustness import load_grid
    from cerebtorch.studies.robustness_grid import expand

    grid = load_grid(str(out / "best_grid.yaml"), None)
    assert {r.condition for r in expand(grid)} == {"defaults", "height_m=3.5"}
    assert (grid["learners"], grid["trials"], grid["seed"]) == (2, 30, 5)


def test_a_pruned_evaluation_is_recorded_as_pruned(tmp_path):
    pytest.importorskip("optuna")
    spec = tmp_path / "pruned.yaml"
    spec.write_text(SPEC.replace("trials: 30", "trials: 60").replace("- set: {target.height_m: [3.5]}", "")
                    + "pruning: {after_trials: 50, below: 1.0}\n")
    assert tune.main(["--spec", str(spec), "--out", str(tmp_path), "--evaluations", "1"]) == 0
    (evaluation,) = json.loads((tmp_path / "tune.json").read_text())["evaluations"]
    assert evaluation["state"] == "PRUNED" and evaluation["values"] is None
    assert evaluation["conditions"]["defaults"]["pruned"]["after_trials"] == 50


@pytest.mark.parametrize("change, message", [
    ({"parameters": {"learner.rule.rate": {"low": 3, "high": 1}}}, "needs low < high"),
    ({"parameters": {"learner.rule.rate": {"low": 0, "high": 1, "log": True}}}, "low > 0 with log"),
    ({"parameters": {"learner.rule.rate": {"choices": []}}}, "choices must be a non-empty list"),
    ({"objectives": {"final_hit": "best"}}, "tune objectives"),
    ({"pruning": {"after_trials": 10, "below": 0.5}}, "pruning.after_trials"),
    ({"sampler": "tpe"}, "unknown key"),
])
def test_a_bad_spec_is_refused_naming_the_field(change, message):
    import yaml

    spec = {**yaml.safe_load(SPEC), **change}
    with pytest.raises(ConfigError, match=re.escape(message)):
        check_spec(spec, "tiny.yaml")


def test_a_misspelt_parameter_key_is_refused_before_any_evaluation(tmp_path):
    pytest.importorskip("optuna")
    spec = tmp_path / "typo.yaml"
    spec.write_text(SPEC.replace("learner.rule.rate:", "learner.rule.rat:"))
    with pytest.raises(ConfigError, match="rat"):
        tune.main(["--spec", str(spec), "--out", str(tmp_path / "out")])
    assert not (tmp_path / "out").exists()


def test_without_optuna_tune_is_one_line(tmp_path, monkeypatch, capsys):
    from cerebtorch.commands import main

    monkeypatch.setitem(sys.modules, "optuna", None)
    assert main(["study", "tune", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "pip install 'cerebtorch[scale]'" in err
