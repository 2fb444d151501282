"""Helpers for the reliability tests: `cerebtorch fit` subprocesses started side by side (not a
conftest.py: tests/conftest.py is imported as `conftest` by tests/training)."""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
TINY = str(ROOT / "configs" / "tiny.yaml")


def callbacks_arg(**init_args: dict) -> list[str]:
    """``--trainer.callbacks JSON``: the default set with some callbacks' init_args replaced,
    e.g. ``callbacks_arg(RunCheckpoint={"every_n_trials": 7})``."""
    from cerebtorch.training.callbacks import DEFAULT_CALLBACKS

    listed = copy.deepcopy(DEFAULT_CALLBACKS)
    for c in listed:
        c["init_args"].update(init_args.get(c["class_path"].rsplit(".", 1)[1], {}))
    return ["--trainer.callbacks", json.dumps(listed)]


def start_fit(*args: str, log: Path) -> subprocess.Popen:
    """``python -m cerebtorch fit ARGS`` in the background, stdout and stderr to ``log``."""
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    out = open(log, "w")
    return subprocess.Popen([sys.executable, "-m", "cerebtorch", "fit", *args], cwd=ROOT, env=env,
                            stdout=out, stderr=subprocess.STDOUT, text=True)


def finish(proc: subprocess.Popen, log: Path, timeout: float = 300) -> tuple[int, str]:
    """Wait for ``proc`` (killing it past ``timeout``); its exit status and output."""
    try:
        rc = proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        raise
    return rc, log.read_text()
