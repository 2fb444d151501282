"""A misspelt or unknown key inside a plug-in's init_args names the class, its fields, the closest
one and how to list them; an unknown key beside class_path is named as that; ``fit --help`` says
how to list a plug-in's fields. Through the real parser, in this process."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from inprocess import cerebtorch, error_lines

from cerebtorch.learners.gradient import GradientParams

ROOT = Path(__file__).resolve().parents[2]
TINY = str(ROOT / "configs" / "tiny.yaml")
GRADIENT = "cerebtorch.learners.gradient.GradientParams"

pytestmark = pytest.mark.usefixtures("one_thread")


def _fit_line(tmp_path, *args: str) -> str:
    ran = cerebtorch("fit", "--config", TINY, "--run.root", str(tmp_path / "runs"), *args)
    lines = error_lines(ran)
    assert ran.returncode == 2 and len(lines) == 1 and "Traceback" not in ran.stderr, ran.stderr[-3000:]
    assert not (tmp_path / "runs").exists()
    return lines[0]


def test_a_misspelt_init_args_key_names_the_class_its_fields_and_the_closest(tmp_path):
    line = _fit_line(tmp_path, "--model.config.learner",
                     json.dumps({"class_path": GRADIENT, "init_args": {"learnin_rate": 0.1}}))
    fields = [f.name for f in dataclasses.fields(GradientParams)]       # the class's own fields
    assert "model.config.learner: GradientParams has no field 'learnin_rate' (did you mean 'learning_rate'?)" in line
    assert f"its fields: {', '.join(fields)}" in line
    assert f"cerebtorch fit --model.config.learner.help {GRADIENT}" in line


def test_a_misspelt_key_in_a_yaml_plug_in_is_named_the_same_way(tmp_path):
    config = tmp_path / "learner.yaml"
    config.write_text(f"model:\n  config:\n    learner:\n      class_path: {GRADIENT}\n"
                      "      init_args: {hiden: 8}\n")
    line = _fit_line(tmp_path, "--config", str(config))
    assert "GradientParams has no field 'hiden' (did you mean 'hidden'?)" in line


def test_an_unknown_key_beside_class_path_is_named_as_that(tmp_path):
    line = _fit_line(tmp_path, "--model.config.learner", json.dumps({"class_path": GRADIENT, "bogus": 1}))
    assert "unknown key(s) 'bogus' beside class_path" in line and "'class_path' is not accepted" not in line


def test_fit_help_says_how_to_list_a_plug_ins_fields():
    ran = cerebtorch("fit", "--help")
    assert ran.returncode == 0
    assert "--model.config.learner.help CLASS_PATH" in " ".join(ran.stdout.split())
