"""Hostile timing and limits, through real `cerebtorch fit` processes: Ctrl-C during start-up, a
file-size limit at the first checkpoint, two runs started at once into the same run name."""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from inprocess import TINY, finish, start_fit


def _fit_proc(*args: str, log: Path, preexec=None) -> subprocess.Popen:
    return start_fit(*args, log=log, preexec=preexec)


def _one_error_line(out: str) -> list[str]:
    return [line for line in out.splitlines() if line.startswith("cerebtorch fit:")]


@pytest.mark.timeout(300)
@pytest.mark.parametrize("delay_s", [0.3, 1.5])
def test_ctrl_c_during_start_up_exits_130_in_one_line(tmp_path: Path, delay_s):
    proc = _fit_proc("--config", TINY, "--run.root", str(tmp_path / "runs"), log=tmp_path / "log")
    time.sleep(delay_s)
    proc.send_signal(signal.SIGINT)
    rc, out = finish(proc, tmp_path / "log")
    assert rc == 130, out[-3000:]
    assert "Traceback" not in out and "KeyboardInterrupt" not in out, out[-3000:]
    lines = [line for line in out.splitlines() if line.startswith("cerebtorch")]
    assert len(lines) == 1 and ("interrupted" in lines[0] or "stopped by SIGINT" in lines[0]), out[-3000:]


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_file_size_limit_at_the_first_checkpoint_is_one_line_and_leaves_no_partial_file(tmp_path: Path):
    limit = 200_000                          # trials.csv fits, snapshots.pt (~480 kB) does not

    def cap():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    proc = _fit_proc("--config", TINY, "--run.root", str(tmp_path / "runs"), "--run.figures", "false",
                     log=tmp_path / "log", preexec=cap)
    rc, out = finish(proc, tmp_path / "log")
    assert rc == 2, out[-3000:]
    assert "Traceback" not in out, out[-3000:]
    lines = _one_error_line(out)
    assert len(lines) == 1 and "snapshots.pt" in lines[0] and "limit" in lines[0], out[-3000:]
    run = tmp_path / "runs" / "tiny" / "version_0"
    assert not list(run.rglob("*.tmp")) and not (run / "snapshots.pt").exists()
    assert not (run / "checkpoints" / "last.ckpt").exists()


@pytest.mark.slow
@pytest.mark.timeout(400)
def test_two_runs_started_at_once_take_different_version_dirs(tmp_path: Path):
    procs = [start_fit("--config", TINY, "--run.root", str(tmp_path / "runs"), "--run.figures", "false",
                       "--model.n_trials", "4", log=tmp_path / f"{k}.log") for k in range(2)]
    for k, proc in enumerate(procs):
        rc, out = finish(proc, tmp_path / f"{k}.log")
        assert rc == 0, out[-3000:]
    runs = sorted(p.name for p in (tmp_path / "runs" / "tiny").iterdir())
    assert runs == ["version_0", "version_1"]
    for name in runs:
        text = (tmp_path / "runs" / "tiny" / name / "trials.csv").read_text()
        assert text.count("learner,trial") == 1 and text.count("\n") == 1 + 2 * 4
