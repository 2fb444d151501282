"""What ``cerebtorch fit`` refuses before it builds anything, each as one line naming the option.

- :func:`parse_error_line`: jsonargparse's parse errors (a bad key, a wrong type) as one line,
  with a "did you mean" for a misspelt key; option abbreviations are off in the parser.
- :func:`check_trainer_options`: Lightning Trainer options that break the contract of a run
  (one training step is one trial, ``model.n_trials`` of them, checkpoints by ``RunCheckpoint``)
  are refused by name instead of running something other than asked.

The memory the learners need is checked by :class:`~cerebtorch.training.lit_module.ThrowingModule`
itself, before it allocates them, from the config the CLI has already built (no second parse).
"""

from __future__ import annotations

import difflib
import re

from cerebtorch.training.plugin_hints import plugin_hint
from cerebtorch.validation import ConfigError

_UNKNOWN = re.compile(r"unrecognized arguments: (--[^\s=]+)")
_GOT_VALUE = re.compile(r"Got value: (\S+)")
_KEY = re.compile(r'(?:Key|key) "([^"]+)"|Parser key "([^"]+)"')

REFUSED_TRAINER_OPTIONS = {
    # option: (value that keeps the contract, why another value breaks it)
    "max_epochs": ((1, None, -1), "a run is one pass over model.n_trials trials (set model.n_trials instead)"),
    "min_epochs": ((None, 0, 1), "a run is one pass over model.n_trials trials"),
    "max_steps": ((-1, None), "one step is one trial (set model.n_trials instead)"),
    "min_steps": ((None, 0), "one step is one trial (set model.n_trials instead)"),
    "limit_train_batches": ((None, 1.0, 1), "every trial of model.n_trials runs (set model.n_trials instead)"),
    "fast_dev_run": ((False, 0, None), "it runs one batch and no checkpoint (use a small model.n_trials)"),
    "overfit_batches": ((0, 0.0, None), "there is no data set to overfit"),
    "max_time": ((None,), "a run stops at model.n_trials (stop it with Ctrl-C, which saves a checkpoint)"),
    "accumulate_grad_batches": ((1, None), "learning is local, one trial per step; there is no gradient"),
    "gradient_clip_val": ((None,), "learning is local; there is no gradient to clip"),
    "enable_checkpointing": ((False, None), "the RunCheckpoint callback writes checkpoints/last.ckpt "
                                            "(Lightning's ModelCheckpoint would write outside the run)"),
}


def known_options(parser) -> list[str]:
    """Every ``--dotted.key`` the parser knows (nested groups included)."""
    out = set()
    stack = [parser]
    while stack:
        p = stack.pop()
        out.update(s for s in getattr(p, "_option_string_actions", {}) if s.startswith("--"))
        for action in getattr(p, "_actions", ()):
            sub = getattr(action, "_parsers", None) or {}
            stack.extend(sub.values() if isinstance(sub, dict) else ())
    return sorted(out)


def did_you_mean(key: str, options: list[str]) -> str:
    """`` (did you mean --x?)`` for the closest known option, or ""."""
    flag = key if key.startswith("--") else f"--{key}"
    close = difflib.get_close_matches(flag, options, n=1, cutoff=0.75)
    return f" (did you mean {close[0]}?)" if close else ""


def parse_error_line(error: BaseException, parser) -> str:
    """One line for a jsonargparse/argparse parse error, a misspelt key's closest match added."""
    text = " ".join(line.strip() for line in str(error).splitlines() if line.strip())
    text = _GOT_VALUE.sub(lambda m: f"Got value: {m.group(1)[:60]}... ({len(m.group(1))} characters)"
                          if len(m.group(1)) > 80 else m.group(0), text)
    hint = plugin_hint(text)            # a key inside a plug-in's init_args: the class's fields named
    if hint is not None:
        return hint
    m = _UNKNOWN.search(text)
    if m:
        return f"unknown option {m.group(1)}{did_you_mean(m.group(1), known_options(parser))}"
    m = _KEY.search(text)
    if m and ("not expected" in text or "nrecognized" in text):
        key = m.group(1) or m.group(2)
        return f"{text}{did_you_mean(key, known_options(parser))}"
    return text or type(error).__name__


def check_trainer_options(trainer_cfg) -> None:
    """Refuse (ConfigError naming ``trainer.<option>``) a Trainer option that breaks a run."""
    for name, (allowed, why) in REFUSED_TRAINER_OPTIONS.items():
        value = trainer_cfg.get(name) if hasattr(trainer_cfg, "get") else getattr(trainer_cfg, name, None)
        if any(value is a or (type(value) is type(a) and value == a) for a in allowed):
            continue
        if name == "limit_train_batches" and isinstance(value, float) and value == 1.0:
            continue
        raise ConfigError(f"trainer.{name}={value!r} is not supported: {why}")
