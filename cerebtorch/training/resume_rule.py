"""Resuming keeps the plasticity rule a run was trained with.

The cerebellar learner's default rule has changed once (the paper's AB–PF rule, then the
self-timed release rule). A config that names no rule means the default of the code reading it,
so resuming with such a config would switch a run's rule under it. ``cerebtorch fit --ckpt_path``
therefore takes the rule from the checkpoint when the config names none: the checkpoint's config
fingerprint names it (every checkpoint written since checkpoints carry one), and a checkpoint
without a fingerprint predates the switch, when the paper's rule was the default (such a
checkpoint resumes only with ``--run.allow_config_change true``; an emptied or ill-formed
fingerprint changes nothing here, and is refused by the check). A config that
names a rule keeps it, and a rule that differs from the checkpoint's is then refused by the
fingerprint check (:func:`cerebtorch.training.resume.check_checkpoint`).
"""

from __future__ import annotations

import json
from pathlib import Path

from cerebtorch.runfiles.strict_yaml import load_yaml_file
from cerebtorch.runfiles.trials import RunFileError

CEREBELLAR = "cerebtorch.learners.cerebellar.CerebellarParams"
PAPER_RULE = "cerebtorch.learners.rules.AbPfLtpParams"
"""the cerebellar learner's default rule before the switch: that of every checkpoint without a fingerprint"""
RULE_KEY = "config.learner.init_args.rule."
"""where a checkpoint's config fingerprint holds the rule (dotted keys, JSON values)"""


def _learner_names_rule(tree) -> bool:
    """True if a mapping of ``model.config`` keys names the learner's rule."""
    learner = tree.get("learner") if isinstance(tree, dict) else None
    if not isinstance(learner, dict):
        return False
    init = learner.get("init_args")
    return "rule" in learner or (isinstance(init, dict) and "rule" in init)


def config_names_rule(argv: list[str]) -> bool:
    """True if the fit arguments ``argv`` (config files and dotted options) name the learner's rule."""
    k = 0
    while k < len(argv):
        token = argv[k]
        k += 1
        if not token.startswith("--"):
            continue
        key, has_value, value = token[2:].partition("=")
        if not has_value and k < len(argv) and not argv[k].startswith("--"):
            value, k = argv[k], k + 1
        if key == "config":
            try:
                tree = load_yaml_file(Path(value))
            except (OSError, RunFileError):
                continue                                   # the config reader reports it
            model = tree.get("model") if isinstance(tree, dict) else None
            if isinstance(model, dict) and _learner_names_rule(model.get("config")):
                return True
        elif key.startswith("model.config.learner") and ".rule" in key:
            return True
        elif key in ("model", "model.config", "model.config.learner") and "rule" in value:
            return True
    return False


def checkpoint_rule(meta: dict | None) -> tuple[str, dict] | None:
    """(class_path, init_args) of the rule in a checkpoint's config fingerprint ``meta`` (its
    ``{dotted key: JSON}``); the paper's rule with its defaults when the checkpoint has no
    fingerprint; None when the fingerprint's learner has no rule (another learner)."""
    if not meta:
        return PAPER_RULE, {}
    if not isinstance(meta, dict) or RULE_KEY + "class_path" not in meta:
        return None
    try:
        class_path = json.loads(meta[RULE_KEY + "class_path"])
        init = {key[len(RULE_KEY + "init_args."):]: json.loads(value) for key, value in meta.items()
                if key.startswith(RULE_KEY + "init_args.")}
    except (TypeError, ValueError):
        return None                                        # malformed: the fingerprint check refuses it
    if not isinstance(class_path, str) or any("." in k for k in init):
        return None
    return class_path, init


def checkpoint_fingerprint(path: str | Path) -> dict | None:
    """The config fingerprint a checkpoint file carries (None if it has none); RunFileError for a
    file that is not a safe checkpoint."""
    from cerebtorch.runfiles.safe_load import safe_torch_load
    from cerebtorch.training.checkpoint_io import META_KEY

    ckpt = safe_torch_load(path, "checkpoint")
    meta = ckpt.get(META_KEY) if isinstance(ckpt, dict) else None
    return meta.get("model") if isinstance(meta, dict) else None


def adopt_checkpoint_rule(config, argv: list[str], ckpt_path: str | Path) -> str | None:
    """With ``--ckpt_path``: give the parsed fit config ``config`` (a jsonargparse namespace) the
    checkpoint's rule when the arguments ``argv`` name none and the learner is the cerebellar one;
    returns the note to print, or None if nothing changed (an unreadable checkpoint changes
    nothing here: the checkpoint check reports it)."""
    from jsonargparse import Namespace

    learner = config.model.config.learner
    if getattr(learner, "class_path", None) != CEREBELLAR or config_names_rule(argv):
        return None
    from cerebtorch.training.resume import well_formed_fingerprint

    try:
        fingerprint = checkpoint_fingerprint(ckpt_path)
    except RunFileError:
        return None
    if fingerprint is not None and not well_formed_fingerprint(fingerprint):
        return None                     # emptied or ill-formed: the fingerprint check refuses it
    if fingerprint is None and not config.run.allow_config_change:
        return None                     # refused by the fingerprint check unless allowed
    saved = checkpoint_rule(fingerprint)
    current = learner.init_args.rule
    if saved is None or saved[0] == current.class_path:
        return None
    learner.init_args.rule = Namespace(class_path=saved[0], init_args=Namespace(**saved[1]))
    return (f"resuming with the checkpoint's rule {saved[0].rsplit('.', 1)[-1]} (the config names no rule; "
            f"the default is {current.class_path.rsplit('.', 1)[-1]})")
