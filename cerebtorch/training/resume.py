"""``--ckpt_path``: a checkpoint is read as data and checked against this run before Lightning
restores it.

:func:`check_checkpoint` refuses, with one line naming the file, a checkpoint that is missing, a
directory, truncated, foreign, code-carrying (:mod:`cerebtorch.runfiles.safe_load`), damaged
(its content digest, :mod:`cerebtorch.training.checkpoint_io`), of another shape, with a random
stream torch cannot restore, with a trial counter no checkpoint is saved at (< 1: resuming would
drop every row of trials.csv), written for another model config (the differing keys listed), or without a well-formed config
fingerprint (emptied, or not a mapping: it cannot be shown to be of this config);
``--run.allow_config_change true`` allows the last two on purpose.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import torch

from cerebtorch.runfiles.safe_load import safe_torch_load
from cerebtorch.runfiles.trials import RunFileError
from cerebtorch.runfiles.upgrades import upgrade_fingerprint
from cerebtorch.task.config_io import config_to_dict
from cerebtorch.training.checkpoint_io import META_KEY, verify_integrity

MAX_TRIAL_COUNT = 10_000_000
"""the largest ``model.n_trials``, so the largest trial counter a checkpoint can hold"""


def model_fingerprint(model) -> dict:
    """What a resumed run must share with its checkpoint: the resolved ``model.config`` and the
    learners' seed, as ``{dotted key: JSON text}`` (``n_trials`` may grow; ``n_learners`` is
    checked by the tensors' shapes)."""
    flat: dict[str, str] = {}

    def walk(node, prefix: str) -> None:
        if isinstance(node, dict) and node:
            for k, v in node.items():
                walk(v, f"{prefix}.{k}" if prefix else str(k))
        else:
            flat[prefix] = json.dumps(node, sort_keys=True, default=repr)

    walk({"config": config_to_dict(model.config), "seed": model.seed}, "")
    return flat


def config_differences(saved: dict, current: dict) -> list[str]:
    """``key: saved -> current`` for every key whose value differs (or exists on one side only)."""
    out = []
    for key in sorted(set(saved) | set(current)):
        a, b = saved.get(key, "(absent)"), current.get(key, "(absent)")
        if a != b:
            out.append(f"model.{key}: {a} -> {b}")
    return out


def check_checkpoint(path: str | Path, model, allow_config_change: bool = False) -> int:
    """Read ``path`` safely as a checkpoint of ``model``; return its trial counter (RunFileError
    naming the file otherwise)."""
    path = Path(path)
    ckpt = safe_torch_load(path, "checkpoint")
    if not isinstance(ckpt, dict) or not isinstance(ckpt.get("state_dict"), dict):
        raise RunFileError(f"{path}: not a Lightning checkpoint (no state_dict)")
    if not verify_integrity(ckpt, path):
        print(f"cerebtorch fit: note: {path} was written before checkpoints carried a content digest; "
              "its integrity is not verified", file=sys.stderr)
    _check_config(path, ckpt.get(META_KEY), model, allow_config_change)   # first: it names what differs
    state, expected = ckpt["state_dict"], model.state_dict()
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    if missing or unexpected:
        raise RunFileError(f"{path}: not a checkpoint of this model (missing {missing[:4]}, unexpected "
                           f"{unexpected[:4]}); learner {type(model.config.learner).__name__}")
    for key, value in expected.items():
        if isinstance(value, torch.Tensor) and (not isinstance(state[key], torch.Tensor)
                                                or state[key].shape != value.shape
                                                or state[key].dtype != value.dtype):
            got = state[key]
            got = (f"{tuple(got.shape)} {got.dtype}" if isinstance(got, torch.Tensor) else type(got).__name__)
            raise RunFileError(f"{path}: {key} is {got}, this run expects {tuple(value.shape)} {value.dtype} "
                               f"(n_learners={model.task.n_learners})")
    _check_streams(path, state.get("task._extra_state"), model.task.n_learners)
    trial = _trial_counter(path, state.get("task.trial_count"))
    return trial


def _check_config(path: Path, meta, model, allow_config_change: bool) -> None:
    """The checkpoint's stored model config against this run's: refused with the differing keys
    named (or a warning, with ``allow_config_change``)."""
    saved = meta.get("model") if isinstance(meta, dict) else None
    if not well_formed_fingerprint(saved):
        what = ("holds no config fingerprint" if saved is None or saved == {} else
                f"holds an ill-formed config fingerprint (a {type(saved).__name__}, not a mapping of keys to values)")
        if not allow_config_change:
            raise RunFileError(f"{path}: {what}, so it cannot be shown to be of this model config; resume from a "
                               "checkpoint cerebtorch wrote, or pass --run.allow_config_change true to resume anyway")
        print(f"cerebtorch fit: warning: resuming {path}, which {what}: its model config is not checked",
              file=sys.stderr)
        return
    try:
        upgraded = upgrade_fingerprint(saved)
    except ValueError:                      # a value that is not the JSON text the fingerprint holds
        raise RunFileError(f"{path}: holds an ill-formed config fingerprint (a value is not JSON text); resume "
                           "from a checkpoint cerebtorch wrote") from None
    diff = config_differences(upgraded, model_fingerprint(model))
    if diff and not allow_config_change:
        shown = "; ".join(diff[:6]) + (f"; and {len(diff) - 6} more" if len(diff) > 6 else "")
        raise RunFileError(f"{path}: written for another model config ({shown}); resume with the "
                           "checkpoint's config, or pass --run.allow_config_change true to resume anyway")
    if diff:
        print(f"cerebtorch fit: warning: resuming {path} with {len(diff)} model setting(s) changed: "
              f"{'; '.join(diff[:6])}", file=sys.stderr)


def well_formed_fingerprint(saved) -> bool:
    """A config fingerprint as :func:`model_fingerprint` makes it: a non-empty ``{key: JSON text}``
    holding the seed."""
    return (isinstance(saved, dict) and "seed" in saved
            and all(isinstance(k, str) and isinstance(v, str) for k, v in saved.items()))


def _check_streams(path: Path, extra, n_learners: int) -> None:
    """Every learner's random stream a ``torch.Generator`` state torch accepts."""
    if not isinstance(extra, dict) or not isinstance(extra.get("generators"), (list, tuple)) \
            or len(extra["generators"]) != n_learners:
        raise RunFileError(f"{path}: holds no random streams for n_learners={n_learners}")
    probe = torch.Generator()
    for b, state in enumerate(extra["generators"]):
        try:
            if not isinstance(state, torch.Tensor) or state.dtype != torch.uint8:
                raise TypeError("not a uint8 tensor")
            probe.set_state(state)
        except (TypeError, RuntimeError, ValueError) as e:
            raise RunFileError(f"{path}: learner {b}'s random stream is not a valid generator state "
                               f"({' '.join(str(e).split())[:120]})") from None


def _trial_counter(path: Path, value) -> int:
    """The checkpoint's trial counter: a checkpoint is only saved after a trial, so 1 or more."""
    if not isinstance(value, torch.Tensor) or value.numel() != 1 or value.dtype.is_floating_point \
            or value.dtype == torch.bool:
        raise RunFileError(f"{path}: task.trial_count is not an integer counter")
    trial = int(value)
    if not 1 <= trial <= MAX_TRIAL_COUNT:
        raise RunFileError(f"{path}: task.trial_count {trial} is not a trial a checkpoint is saved at "
                           f"(1..{MAX_TRIAL_COUNT}); resuming from it would drop rows of trials.csv")
    return trial
