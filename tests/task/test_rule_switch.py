"""A run from before the self-timed rule became the default resumes with the rule it was trained
with (fixtures/pre_switch_run/README.md), never silently with the new default: with a config that
names no rule (the checkpoint's rule is taken, and fit says so), with the run's stored config
(which names it), and a config that names another rule is refused by name."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from conftest import run_cli
from cerebtorch.learners.rules_self_timed import SelfTimedParams
from cerebtorch.task.config import ThrowingConfig
from cerebtorch.training.resume_rule import PAPER_RULE, checkpoint_rule, config_names_rule

FIXTURE = Path(__file__).parent / "fixtures" / "pre_switch_run"
ROOT = Path(__file__).resolve().parents[2]


def resume(tmp_path: Path, *config: str):
    run = tmp_path / "tiny" / "version_0"
    (run / "checkpoints").mkdir(parents=True)
    shutil.copy(FIXTURE / "last.ckpt", run / "checkpoints" / "last.ckpt")
    shutil.copy(FIXTURE / "trials_12.csv", run / "trials.csv")
    proc = run_cli("fit", *config, "--run.root", str(tmp_path), "--run.figures", "false", "--model.n_trials", "16",
                   "--ckpt_path", str(run / "checkpoints" / "last.ckpt"), cwd=tmp_path)
    return proc, run


def test_the_default_is_no_longer_the_papers_rule():
    assert isinstance(ThrowingConfig().learner.rule, SelfTimedParams)


@pytest.mark.parametrize("config", ["tiny", "stored"])
def test_a_pre_switch_run_resumes_with_its_own_rule(tmp_path, config):
    args = ("--config", str(ROOT / "configs" / "tiny.yaml")) if config == "tiny" else \
        ("--config", str(FIXTURE / "config.yaml"))
    proc, run = resume(tmp_path, *args)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (run / "trials.csv").read_bytes() == (FIXTURE / "trials_16.csv").read_bytes()
    took = "resuming with the checkpoint's rule AbPfLtpParams" in proc.stderr
    assert took == (config == "tiny"), proc.stderr[-2000:]


def test_a_config_naming_another_rule_is_refused_by_name(tmp_path):
    proc, run = resume(tmp_path, "--config", str(ROOT / "configs" / "tiny.yaml"), "--model.config.learner",
                       '{"class_path": "cerebtorch.learners.cerebellar.CerebellarParams", "init_args": {"rule": '
                       '{"class_path": "cerebtorch.learners.rules_self_timed.SelfTimedParams"}}}')
    assert proc.returncode == 2
    line = proc.stderr.strip().splitlines()[-1]
    assert "written for another model config" in line and "rule.class_path" in line, line
    assert (run / "trials.csv").read_bytes() == (FIXTURE / "trials_12.csv").read_bytes()


def test_which_arguments_name_a_rule(tmp_path):
    named = tmp_path / "named.yaml"
    named.write_text("model:\n  config:\n    learner:\n      init_args:\n        rule: {class_path: x.Y}\n")
    assert config_names_rule(["--config", str(named)])
    assert config_names_rule(["--model.config.learner.init_args.rule", "{class_path: x.Y}"])
    assert config_names_rule(["--model.config.learner.init_args.rule.init_args.rate=3"])
    assert not config_names_rule(["--config", str(ROOT / "configs" / "tiny.yaml"), "--model.n_trials", "16"])
    assert checkpoint_rule(None) == (PAPER_RULE, {})
    assert checkpoint_rule({"config.learner.class_path": '"cerebtorch.learners.gradient.GradientParams"'}) is None
