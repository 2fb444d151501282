"""Contract checks for plug-ins, shipped with the package (as ``torch.testing`` ships its asserts).

A learner (a :class:`~cerebtorch.learners.base.LearnerParams` subclass), a plasticity rule (a
:class:`~cerebtorch.learners.rules.RuleParams` subclass) or a neuron model (a
:class:`~cerebtorch.network.neuron_model.NeuronParams` subclass) of your own is held to what the
task relies on by the same checks the project's own tests run::

    python -m cerebtorch.testing mypkg.module:MyParams        # every check; exit 0 when all hold

or from a test of your own::

    from cerebtorch.testing import check_plugin
    check_plugin(MyParams)                                   # AssertionError naming the check

:func:`checks_for` gives the checks (``(name, function)``, each taking the params class) for a
class; ``LEARNER_CHECKS``, ``RULE_CHECKS`` and ``NEURON_MODEL_CHECKS`` list them by kind
(:mod:`cerebtorch.testing.learners`, :mod:`cerebtorch.testing.rules`,
:mod:`cerebtorch.testing.neuron_models`). A check that does not apply to a class (no closed-form interval, say) raises
:class:`NotApplicable`. Importing this package imports only the standard library; each kind's
checks load torch and the model when first asked for.
"""

from __future__ import annotations

import importlib

__all__ = ["LEARNER_CHECKS", "NEURON_MODEL_CHECKS", "NotApplicable", "RULE_CHECKS", "check_plugin", "checks_for",
           "kind_of"]

_MODULES = {"learner": "cerebtorch.testing.learners", "rule": "cerebtorch.testing.rules",
            "neuron model": "cerebtorch.testing.neuron_models"}


class NotApplicable(Exception):
    """A check that does not apply to this class (the message says why); not a failure."""


def kind_of(cls: type) -> str:
    """``"learner"``, ``"rule"`` or ``"neuron model"``: the extension point ``cls`` plugs into
    (TypeError for a class that is none of them)."""
    from cerebtorch.learners.base import LearnerParams
    from cerebtorch.learners.rules import RuleParams
    from cerebtorch.network.neuron_model import NeuronParams

    if not isinstance(cls, type):
        raise TypeError(f"{cls!r} is not a class")
    for kind, base in (("learner", LearnerParams), ("rule", RuleParams), ("neuron model", NeuronParams)):
        if issubclass(cls, base):
            return kind
    raise TypeError(f"{cls.__module__}.{cls.__qualname__} is not a LearnerParams, RuleParams or NeuronParams "
                    "subclass (give the plug-in's params class)")


def checks_for(cls: type) -> list[tuple[str, object]]:
    """The contract checks of ``cls``'s kind, ``[(name, check)]``; ``check(cls)`` raises
    AssertionError when the contract does not hold."""
    return list(importlib.import_module(_MODULES[kind_of(cls)]).CHECKS)


def check_plugin(cls: type) -> list[str]:
    """Run every check on ``cls``; the names of those that did not apply (AssertionError, naming
    the check and the error, at the first that fails, whatever it raised)."""
    skipped = []
    for name, check in checks_for(cls):
        try:
            check(cls)
        except NotApplicable:
            skipped.append(name)
        except Exception as e:            # a broken plug-in may raise anything: that is the finding
            why = e if isinstance(e, AssertionError) else f"{type(e).__name__}: {e}"
            raise AssertionError(f"{cls.__name__}: {name}: {why}") from e
    return skipped


def __getattr__(name: str):
    kinds = {"LEARNER_CHECKS": "learner", "RULE_CHECKS": "rule", "NEURON_MODEL_CHECKS": "neuron model"}
    if name in kinds:
        return list(importlib.import_module(_MODULES[kinds[name]]).CHECKS)
    raise AttributeError(f"module 'cerebtorch.testing' has no attribute {name!r}")
