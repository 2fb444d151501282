"""Helpers of the hostile-input suite (test_security_*.py): run the console command in this
process with fd-level capture, and check what every refusal must look like."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import torch

from inprocess import TINY, cerebtorch

MARKER_NAME = "PAYLOAD_RAN"


class Payload:
    """A pickle that, when unpickled by a full unpickler, creates ``marker`` (the attack)."""

    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        return (os.system, (f"touch '{self.marker}'",))


def listing(root: Path) -> set[str]:
    """Every path under ``root`` (relative), to prove nothing was written outside a run dir."""
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def cli(capfd, *args: str) -> tuple[int, str, str]:
    """``cerebtorch ARGS`` in this process (:func:`inprocess.cerebtorch`); (exit status, out, err),
    with whatever reached the file descriptors directly (``capfd``) added."""
    ran = cerebtorch(*args)
    out, err = capfd.readouterr()
    return ran.returncode, ran.stdout + out, ran.stderr + err


def assert_one_line(rc: int, err: str, want_rc: int, *needles: str) -> str:
    """Exit ``want_rc``; stderr exactly one ``cerebtorch ...`` line holding every needle, no traceback."""
    lines = [line for line in err.splitlines() if line.strip()]
    assert rc == want_rc, (rc, err[-3000:])
    assert "Traceback" not in err, err[-3000:]
    assert len(lines) == 1 and lines[0].startswith("cerebtorch"), err[-3000:]
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


def copy_run(tiny_run: Path, parent: Path, name: str = "r") -> Path:
    """A copy of the tiny run as ``parent/name/version_0`` (its run dir)."""
    run = parent / name / "version_0"
    shutil.copytree(tiny_run, run)
    return run


def tiny_args(root: Path, *extra: str) -> list[str]:
    return ["fit", "--config", TINY, "--run.root", str(root), "--run.figures", "false", *extra]


def load_raw(path: Path):
    """The test's own full load of a file it wrote itself."""
    return torch.load(path, map_location="cpu", weights_only=False)


def resave_with_digest(ckpt: dict, path: Path) -> None:
    """Save ``ckpt`` with a freshly computed digest (a deliberate edit, not damage)."""
    from cerebtorch.training.checkpoint_io import META_KEY, add_integrity

    model = ckpt.get(META_KEY, {}).get("model", {})
    ckpt.pop(META_KEY, None)
    torch.save(add_integrity(ckpt, model), path)
