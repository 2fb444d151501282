"""Hostile values through the real CLI parser: one line naming the field, exit 2, nothing on disk."""

from __future__ import annotations

from pathlib import Path

import pytest

from fitproc import TINY, finish, start_fit

CASES = {
    "unknown": (["--model.config.typo", "1"], "typo"),
    "type": (["--model.n_learners", "abc"], "n_learners"),
    "policy": (["--model.on_nonfinite", "ignore"], "on_nonfinite"),
    "tiny_dt": (["--model.config.dt_s", "1e-5"], "dt_s"),
}


@pytest.mark.timeout(400)
def test_hostile_cli_values_are_rejected_by_name(tmp_path: Path):
    procs = {name: start_fit("--config", TINY, "--run.root", str(tmp_path / "runs"), *args,
                             log=tmp_path / f"{name}.log") for name, (args, _) in CASES.items()}
    for name, proc in procs.items():
        rc, out = finish(proc, tmp_path / f"{name}.log")
        assert rc == 2, (name, out[-2000:])
        assert CASES[name][1] in out and "Traceback" not in out, (name, out[-2000:])
    assert not (tmp_path / "runs").exists()
