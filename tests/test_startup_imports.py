"""Commands that need no tensors load no tensor library: ``cerebtorch --version``, ``--help`` and
every sub-command's ``--help`` but fit's, run as a real process under ``python -X importtime``
(which lists every module the process imported), load none of torch, numba, Lightning or
matplotlib. A refused ``window`` option is answered before the physics loads, too."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from cerebtorch.studies import STUDIES

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("torch", "numba", "pytorch_lightning", "lightning_fabric", "lightning", "matplotlib", "scipy")

LIGHT = [["--version"], ["--help"], ["window", "--help"], ["figures", "--help"], ["bench", "--help"],
         ["compare", "--help"], ["study", "--help"], *(["study", name, "--help"] for name in STUDIES),
         ["window", "--alpha-per-s", "-1"]]


def imported_modules(argv: list[str]) -> tuple[subprocess.CompletedProcess, set[str]]:
    """``python -X importtime -m cerebtorch ARGV``: the process and the top-level packages it imported."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONWARNINGS"}
    proc = subprocess.run([sys.executable, "-X", "importtime", "-m", "cerebtorch", *argv], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=120)
    names = {line.rsplit("|", 1)[1].strip().split(".")[0] for line in proc.stderr.splitlines()
             if line.startswith("import time:") and "|" in line}
    return proc, names


def test_importtime_lists_what_a_process_loads():
    """The probe itself: a command that trains does show torch (the check can fail)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONWARNINGS"}
    proc = subprocess.run([sys.executable, "-X", "importtime", "-c", "import torch"], env=env,
                          capture_output=True, text=True, timeout=120)
    assert any(line.rstrip().endswith("| torch") for line in proc.stderr.splitlines()), proc.stderr[-2000:]


@pytest.mark.parametrize("argv", LIGHT, ids=" ".join)
def test_commands_that_need_no_tensors_import_no_heavy_library(argv):
    proc, names = imported_modules(argv)
    assert "cerebtorch" in names, proc.stderr[-2000:]
    expected_rc = 2 if argv[-1] == "-1" else 0
    assert proc.returncode == expected_rc, (proc.stdout[-2000:], proc.stderr[-2000:])
    assert proc.stdout.strip() or expected_rc, argv           # help or version text was printed
    assert not names & set(HEAVY), sorted(names & set(HEAVY))
