"""Hostile values through the real CLI parser: one line naming the field, exit 2, nothing on disk."""

from __future__ import annotations

from pathlib import Path

import pytest

from inprocess import TINY, fit

CASES = {
    "unknown": (["--model.config.typo", "1"], "typo"),
    "type": (["--model.n_learners", "abc"], "n_learners"),
    "policy": (["--model.on_nonfinite", "ignore"], "on_nonfinite"),
    "tiny_dt": (["--model.config.dt_s", "1e-5"], "dt_s"),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_hostile_cli_values_are_rejected_by_name(tmp_path: Path, name):
    ran = fit("--config", TINY, "--run.root", str(tmp_path / "runs"), *CASES[name][0])
    rc, out = ran.returncode, ran.stdout + ran.stderr
    assert rc == 2, (name, out[-2000:])
    assert CASES[name][1] in out and "Traceback" not in out, (name, out[-2000:])
    assert not (tmp_path / "runs").exists()
