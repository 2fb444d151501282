"""A learner's output is checked every trial: each broken promise of the protocol stops the run
with one line naming the learner class, the check, the trial and a learner, exit 2, before any
row of the bad trial is written; a non-finite output keeps ``on_nonfinite`` and names it.

The broken learners are one class, ``faulty/faulty_learner.py`` (outside the package), selected
by ``class_path`` through the real entry point, in this process."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pandas as pd
import pytest

from inprocess import cerebtorch, error_lines

FAULTY = Path(__file__).parent / "faulty"
ROOT = Path(__file__).resolve().parents[2]
if str(FAULTY) not in sys.path:
    sys.path.insert(0, str(FAULTY))

pytestmark = pytest.mark.usefixtures("one_thread")

# (fault, what the one line must say): each expectation is the protocol's rule, not the code's text
CASES = [
    ("sum3", "learner 0's distribution sums to 3, not 1"),
    ("zeros", "learner 0's distribution sums to 0, not 1"),
    ("negative", "learner 0's distribution has a negative entry (-0.098"),
    ("float32", "dtype torch.float32, expected torch.float64"),
    ("shape", "shape (2, 495), expected (B, T) = (2, 500)"),
    ("no_context", "returned a Tensor, not the pair (probabilities, context)"),
]


def fit(tmp_path: Path, fault: str, *extra: str, from_trial: int = 2):
    learner = {"class_path": "faulty_learner.FaultyParams", "init_args": {"fault": fault, "from_trial": from_trial}}
    return cerebtorch("fit", "--config", str(ROOT / "configs" / "tiny.yaml"), "--model.n_trials", "6",
                      "--model.config.learner", json.dumps(learner), "--run.root", str(tmp_path), *extra)


@pytest.mark.parametrize("fault,says", CASES, ids=[c[0] for c in CASES])
def test_a_malformed_release_distribution_stops_the_run_in_one_line(tmp_path, fault, says):
    ran = fit(tmp_path, fault)
    lines = error_lines(ran)
    assert ran.returncode == 2, ran.stderr[-2000:]
    assert len(lines) == 1, lines
    line = lines[0]
    assert line.startswith("cerebtorch fit: learner FaultyLearner (faulty_learner.FaultyLearner): "
                           "release_probability at trial 2"), line
    assert says in line, line
    assert "Traceback" not in ran.stderr
    # nothing half-written: trials 0 and 1 whole (2 learners each), no row of the bad trial
    df = pd.read_csv(tmp_path / "tiny" / "version_0" / "trials.csv")
    assert sorted(df.trial.unique()) == [0, 1] and len(df) == 4


def test_a_learner_without_context_is_refused_before_the_first_trial(tmp_path):
    """The snapshot before training reads the distribution first: refused there, as that."""
    ran = fit(tmp_path, "no_context", from_trial=0)
    assert ran.returncode == 2
    assert not (tmp_path / "tiny" / "version_0" / "trials.csv").read_text().strip().count("\n")   # header only
    assert error_lines(ran) == ["cerebtorch fit: learner FaultyLearner (faulty_learner.FaultyLearner): "
                                "release_probability for a snapshot returned a Tensor, not the pair "
                                "(probabilities, context) the protocol asks for (return (p, None) when there "
                                "is no context)"]


def test_a_correct_learner_passes_every_check(tmp_path):
    ran = fit(tmp_path, "none")
    assert ran.returncode == 0, ran.stderr[-2000:]
    assert len(pd.read_csv(tmp_path / "tiny" / "version_0" / "trials.csv")) == 2 * 6


@pytest.mark.parametrize("policy", ["stop", "drop_learner"])
def test_a_non_finite_output_keeps_on_nonfinite_and_names_it(tmp_path, policy):
    ran = fit(tmp_path, "nan", "--model.on_nonfinite", policy, "--model.n_learners", "1")
    lines = error_lines(ran)
    assert ran.returncode == 3, ran.stderr[-2000:]
    assert len(lines) == 1, lines
    assert "release probability became non-finite (NaN or inf) at trial 2" in lines[0]
    assert lines[0].count("on_nonfinite=") == 1 and f"(on_nonfinite={policy})" in lines[0], lines[0]


def test_drop_learner_drops_the_non_finite_one_and_goes_on(tmp_path):
    """Learner 1 of 2 turns NaN (the fault's last row): it is dropped, learner 0 finishes."""
    ran = fit(tmp_path, "nan")
    assert ran.returncode == 0, ran.stderr[-2000:]
    df = pd.read_csv(tmp_path / "tiny" / "version_0" / "trials.csv")
    assert set(df[df.trial >= 2].learner) == {0} and set(df[df.trial < 2].learner) == {0, 1}
