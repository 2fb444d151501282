"""Every bad value a user can write reaches them as one line, exit 2, with nothing on disk: each
built-in callback's fields, Trainer options Lightning itself refuses, model values that used to
fail deep inside a trial, and each command's options. Run in this process (the parser and the
checks are under test, not the process)."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from inprocess import cerebtorch, error_lines

from cerebtorch.training.callbacks import DEFAULT_CALLBACKS

ROOT = Path(__file__).resolve().parents[2]
TINY = str(ROOT / "configs" / "tiny.yaml")

pytestmark = pytest.mark.usefixtures("one_thread")

# every integer field of the built-in callbacks, and the one float: (callback, field, bad value)
CALLBACK_FIELDS = [("ThrowScalars", "every_n_trials", 0), ("ReleaseDrift", "every_n_trials", -1),
                   ("Health", "every_n_trials", 0), ("WeightHistograms", "every_n_trials", 0),
                   ("FigureImages", "every_n_trials", 0), ("FigureImages", "learners", 0),
                   ("FigureImages", "history_trials", -1), ("Snapshots", "learners", 0),
                   ("RunCheckpoint", "every_n_trials", -1), ("TrialProgress", "hit_trials", 0),
                   ("TrialProgress", "refresh_s", float("nan"))]


def one_line(ran, *needles: str) -> str:
    lines = error_lines(ran)
    assert ran.returncode == 2, (ran.returncode, ran.stderr[-2000:])
    assert "Traceback" not in ran.stderr, ran.stderr[-3000:]
    assert len(lines) == 1 and lines[0].startswith("cerebtorch "), lines
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


@pytest.mark.parametrize("callback,field,value", CALLBACK_FIELDS, ids=[f"{c}.{f}" for c, f, _ in CALLBACK_FIELDS])
def test_a_bad_callback_field_is_one_line_when_the_config_is_built(tmp_path, callback, field, value):
    listed = copy.deepcopy(DEFAULT_CALLBACKS)
    for c in listed:
        if c["class_path"].endswith("." + callback):
            c["init_args"][field] = value
    config = tmp_path / "callbacks.yaml"        # YAML, so that .nan is a float
    config.write_text("trainer:\n  callbacks: " + json.dumps(listed).replace("NaN", ".nan") + "\n")
    ran = cerebtorch("fit", "--config", TINY, "--config", str(config), "--run.root", str(tmp_path / "runs"))
    one_line(ran, f"trainer.callbacks[{callback}].{field}", "invalid configuration")
    assert not (tmp_path / "runs").exists()


def test_a_bad_callback_field_on_the_command_line_is_one_line(tmp_path):
    ran = cerebtorch("fit", "--config", TINY, "--run.root", str(tmp_path / "runs"),
                     "--trainer.callbacks+=cerebtorch.training.callbacks.ThrowScalars",
                     "--trainer.callbacks.every_n_trials", "0")
    one_line(ran, "trainer.callbacks[ThrowScalars].every_n_trials must be an integer in [1, 10000000], got 0")
    assert not (tmp_path / "runs").exists()


TRAINER_CASES = {
    "num_nodes": (["--trainer.num_nodes", "0"], "trainer.num_nodes must be an integer in [1, 1000000], got 0"),
    "strategy": (["--trainer.strategy", "abc"], "trainer: You selected an invalid strategy name"),
    "accelerator": (["--trainer.accelerator", "tpu"], "trainer.accelerator must be one of auto, cpu"),
    "strategy_class": (["--trainer.strategy", '{"class_path": "os.system", "init_args": {"command": "true"}}'],
                       "trainer: You selected an invalid strategy name"),
    "state_cells": (["--model.config.learner.init_args.purkinje.state_cells", "[]"],
                    "purkinje.state_cells must hold at least one"),
    "target_height": (["--model.config.target.height_m", "1e308"], "TargetParams.height_m must be a finite number in"),
    "gravity": (["--model.config.arm.gravity_m_s2", "1e308"], "ArmParams.gravity_m_s2 must be in [0, 1000]"),
}


@pytest.mark.parametrize("case", sorted(TRAINER_CASES))
def test_a_value_lightning_or_the_model_refuses_is_one_line(tmp_path, case):
    args, says = TRAINER_CASES[case]
    ran = cerebtorch("fit", "--config", TINY, "--run.root", str(tmp_path / "runs"), *args)
    line = one_line(ran, says)
    assert "pip install" not in line and "Find a complete list" not in line
    assert not (tmp_path / "runs").exists()


COMMAND_CASES = {
    "window": (["window", "--alpha-per-s", "-1"], "--alpha-per-s"),
    "figures": (["figures", "RUN", "--format", "gif"], "--format"),
    "bench": (["bench", "--json", "--repeat", "0"], "--repeat"),
    "compare": (["compare", "--n-trials", "0", "--out", "OUT"], "--n-trials"),
    "study": (["study", "nosuch"], "NAME must be one of"),
}


@pytest.mark.parametrize("case", sorted(COMMAND_CASES))
def test_each_command_answers_a_bad_value_in_one_line(tmp_path, case):
    args, says = COMMAND_CASES[case]
    args = [a.replace("RUN", str(tmp_path)).replace("OUT", str(tmp_path / "nothing")) for a in args]
    one_line(cerebtorch(*args, cwd=ROOT), says)


def test_no_gravity_trains_instead_of_failing_in_the_release_window(tmp_path):
    """No gravity is a straight flight (no NaN in the release window): the run trains."""
    ran = cerebtorch("fit", "--config", TINY, "--run.root", str(tmp_path / "runs"), "--model.n_trials", "2",
                     "--model.config.arm.gravity_m_s2", "0")
    assert ran.returncode == 0, ran.stderr[-2000:]


def test_a_strategy_class_path_that_is_no_strategy_is_one_line_and_nothing_runs(tmp_path):
    marker = tmp_path / "RAN"
    config = tmp_path / "strategy.yaml"
    config.write_text("trainer:\n  strategy: {class_path: os.system, init_args: {command: 'touch " + str(marker) + "'}}\n")
    ran = cerebtorch("fit", "--config", TINY, "--config", str(config), "--run.root", str(tmp_path / "runs"))
    one_line(ran, "trainer.strategy: class_path 'os.system' is not a Strategy class")
    assert not marker.exists() and not (tmp_path / "runs").exists()
