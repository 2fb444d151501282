"""The learner protocol, held by every learner and every plasticity rule the package defines.

The learners are found, not listed: every concrete :class:`LearnerParams` subclass of the
package and of the modules in ``extension/`` beside this file (a learner written outside the
package), so a new learner is tested here without editing this file. The checks are the ones a
user runs on a plug-in of their own, :mod:`cerebtorch.testing` (one copy): a release
distribution over the swing, feedback limited to what it observes, learners independent of their
batch, a checkpoint that resumes exactly, finite-state reporting and the loggers' views.
"""

from __future__ import annotations

import importlib
import subprocess
import sys
from pathlib import Path

import pytest

from cerebtorch.learners.base import LearnerParams
from cerebtorch.learners.rules import RuleParams
from cerebtorch.plugins import import_package, subclasses
from cerebtorch.testing import LEARNER_CHECKS, RULE_CHECKS, NotApplicable, check_plugin

EXTENSION = Path(__file__).parent / "extension"
if str(EXTENSION) not in sys.path:
    sys.path.insert(0, str(EXTENSION))
import_package("cerebtorch.learners")
for _module in sorted(EXTENSION.glob("*.py")):
    importlib.import_module(_module.stem)
LEARNERS = [cls for cls in subclasses(LearnerParams) if "learner_class" in vars(cls)]
RULES = [cls for cls in subclasses(RuleParams) if "rule_class" in vars(cls)]

pytestmark = pytest.mark.usefixtures("one_thread")


def test_the_package_learners_and_rules_are_found():
    names = {cls.__name__ for cls in LEARNERS}
    assert {"CerebellarParams", "GradientParams", "ReinforceParams", "ReleaseMemoryParams"} <= names
    assert {"AbPfLtpParams", "CfLtdParams"} <= {cls.__name__ for cls in RULES}


@pytest.mark.parametrize("name,check", LEARNER_CHECKS, ids=[n for n, _ in LEARNER_CHECKS])
@pytest.mark.parametrize("cls", LEARNERS, ids=lambda cls: cls.__name__)
def test_every_learner_keeps_the_protocol(cls, name, check):
    try:
        check(cls)
    except NotApplicable as e:
        pytest.skip(str(e))


@pytest.mark.parametrize("name,check", RULE_CHECKS, ids=[n for n, _ in RULE_CHECKS])
@pytest.mark.parametrize("rule", RULES, ids=lambda cls: cls.__name__)
def test_every_rule_keeps_the_contract(rule, name, check):
    check(rule)


def test_a_learner_that_breaks_the_protocol_fails_its_check():
    """The checks can fail: a learner whose rows sum to 3 is caught, by name."""
    sys.path.insert(0, str(Path(__file__).parents[1] / "task" / "faulty"))
    try:
        from faulty_learner import Sum3Params
    finally:
        sys.path.pop(0)
    with pytest.raises(AssertionError, match="release_distribution_covers_the_swing: LearnerOutputError: .*sums to 3"):
        check_plugin(Sum3Params)


def test_the_checks_run_on_an_outside_module_from_the_command_line(tmp_path):
    """``python -m cerebtorch.testing module:Class`` on the extension learner, from its folder."""
    proc = subprocess.run([sys.executable, "-m", "cerebtorch.testing", "release_memory:ReleaseMemoryParams"],
                          cwd=EXTENSION, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.count("  ok    ") == len(LEARNER_CHECKS) and "all checks hold" in proc.stdout
    bad = subprocess.run([sys.executable, "-m", "cerebtorch.testing", "release_memory:NoSuchParams"],
                         cwd=EXTENSION, capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "release_memory has no NoSuchParams" in bad.stderr


def test_importing_the_checks_is_light():
    """``import cerebtorch.testing`` loads no torch: a user's conftest may import it freely."""
    probe = "import sys, cerebtorch.testing; print('torch' in sys.modules)"
    proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.strip() == "False", proc.stdout + proc.stderr
