"""SIGINT / SIGTERM mid-run leave a run directory that resumes to exactly the uninterrupted run:
a whole last.ckpt at the trial boundary, trials.csv without partial or extra rows, and the same
trial sequence after --ckpt_path (compared byte for byte)."""

from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest
import torch

from inprocess import TINY, callbacks_arg, finish, start_fit

N_TRIALS = "40"
EXTRA = ["--model.n_trials", N_TRIALS, *callbacks_arg(RunCheckpoint={"every_n_trials": 7},
                                                      ThrowScalars={"every_n_trials": 5}), "--run.figures", "false"]


def _rows(path: Path) -> int:
    try:
        return max(0, path.read_text().count("\n") - 1)
    except FileNotFoundError:
        return 0


@pytest.mark.timeout(400)
def test_sigint_and_sigterm_leave_a_run_that_resumes_to_the_uninterrupted_trials(tmp_path: Path):
    root = str(tmp_path)
    full = start_fit("--config", TINY, "--run.root", root, "--run.name", "full", *EXTRA, log=tmp_path / "full.log")
    runs = {sig: start_fit("--config", TINY, "--run.root", root, "--run.name", sig.name, *EXTRA,
                           log=tmp_path / f"{sig.name}.log") for sig in (signal.SIGINT, signal.SIGTERM)}
    pending = dict(runs)
    deadline = time.time() + 240
    while pending and time.time() < deadline:       # signal each once it has written 2 trials (2 learners)
        for sig, proc in list(pending.items()):
            if _rows(tmp_path / sig.name / "version_0" / "trials.csv") >= 4:
                proc.send_signal(sig)
                del pending[sig]
        time.sleep(0.05)
    assert not pending, "runs never started writing trials.csv"
    for sig, proc in runs.items():
        rc, out = finish(proc, tmp_path / f"{sig.name}.log")
        assert rc == 128 + int(sig), out[-3000:]
        assert f"stopped by {sig.name}" in out and "Traceback" not in out, out[-3000:]
        run = tmp_path / sig.name / "version_0"
        ckpt = torch.load(run / "checkpoints" / "last.ckpt", weights_only=False)
        at = int(ckpt["state_dict"]["task.trial_count"])
        assert 2 <= at < int(N_TRIALS), f"{sig.name} reached trial {at}: signal came too late to test"
        text = (run / "trials.csv").read_text()
        assert text.endswith("\n") and _rows(run / "trials.csv") == 2 * at     # no partial, no extra row
        assert not list(run.glob("checkpoints/*.tmp"))
    rc, out = finish(full, tmp_path / "full.log")
    assert rc == 0, out[-3000:]
    resumed = {sig: start_fit("--config", TINY, "--run.root", root, *EXTRA, "--ckpt_path",
                              str(tmp_path / sig.name / "version_0" / "checkpoints" / "last.ckpt"),
                              log=tmp_path / f"{sig.name}.resume.log") for sig in runs}
    expected = (tmp_path / "full" / "version_0" / "trials.csv").read_bytes()
    for sig, proc in resumed.items():
        rc, out = finish(proc, tmp_path / f"{sig.name}.resume.log")
        assert rc == 0, out[-3000:]
        assert (tmp_path / sig.name / "version_0" / "trials.csv").read_bytes() == expected, sig.name
        assert not (tmp_path / sig.name / "version_1").exists()
