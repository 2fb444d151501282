"""Runs across processes: `cerebtorch fit --trainer.devices 2` (two CPU processes, gloo) against
the single-process run with the same seeds. The single-process run is the independent
expectation: learner b's results depend only on its own seed (seed + b), so sharding the learners
must change nothing in the run directory but the per-process memory readings."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pandas as pd
import pytest
import pytorch_lightning as pl
import torch

from cerebtorch.runfiles.run import load_scalars
from cerebtorch.training.distributed import learner_slices
from cerebtorch.validation import ConfigError
from conftest import ROOT

TINY = str(ROOT / "configs" / "tiny.yaml")
PER_PROCESS = {"health/rss_mb", "health/peak_rss_mb"}
"""scalars that describe rank 0's process, not the learners"""
DDP = ("--trainer.devices", "2")


class PoisonLearner(pl.Callback):
    """Test harness (loaded by the CLI from ``--trainer.callbacks``): before trial ``at``, set one
    inhibitory weight of learner ``learner`` (a global learner number) to NaN, in whichever
    process owns it (not inf: the default rule clips its weights to their bounds, which would
    turn an inf into a bound before the check)."""

    def __init__(self, learner: int = 2, at: int = 5):
        self.learner, self.at = learner, at

    def on_train_batch_start(self, trainer, module, batch, batch_idx) -> None:
        b = self.learner - module.learner_offset
        if int(module.task.trial_count) == self.at and 0 <= b < module.task.n_learners:
            module.task.learner.w_inh[b, 0, 0] = float("nan")


POISON = ("--trainer.callbacks+=" + json.dumps({"class_path": "test_ddp.PoisonLearner",
                                                "init_args": {"learner": 2, "at": 5}}),)
"""appended to the config's callbacks"""


def fit(root: Path, name: str, *args: str, timeout: float = 240, expect: int = 0) -> subprocess.CompletedProcess:
    """``python -m cerebtorch fit`` on the tiny config, in its own process group so that a hang
    (a rank waiting in a collective) fails the test and leaves no process behind."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("MASTER_ADDR", "MASTER_PORT", "WORLD_SIZE", "LOCAL_RANK", "NODE_RANK", "RANK")}
    env["PYTHONWARNINGS"] = "ignore"
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(ROOT / "tests"), str(Path(__file__).parent),
                                         env.get("PYTHONPATH", "")])
    cmd = [sys.executable, "-m", "cerebtorch", "fit", "--config", TINY, "--run.root", str(root),
           "--run.name", name, *args]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(f"cerebtorch fit {' '.join(args)} did not finish in {timeout} s (a rank hung?)")
    done = subprocess.CompletedProcess(cmd, proc.returncode, out, err)
    assert done.returncode == expect, (out[-2000:], err[-3000:])
    return done


def load_ckpt(run: Path) -> dict:
    return torch.load(run / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=False)


def assert_same(a, b, where: str = "", rtol: float = 0.0) -> None:
    """Equal nested dicts / lists / tensors (tensors: same dtype and shape, values equal, NaN
    where the other has NaN, or floats within ``rtol``)."""
    if isinstance(a, torch.Tensor):
        assert isinstance(b, torch.Tensor) and a.dtype == b.dtype and a.shape == b.shape, where
        if rtol and a.is_floating_point():
            torch.testing.assert_close(b, a, rtol=rtol, atol=rtol * float(a.abs().max()), msg=where)
        else:
            assert torch.equal(a, b) or (a.is_floating_point() and bool(torch.isnan(a).any())
                                         and torch.equal(a.nan_to_num(0.5), b.nan_to_num(0.5))
                                         and torch.equal(a.isnan(), b.isnan())), where
    elif isinstance(a, dict):
        assert list(a) == list(b), f"{where}: keys {list(a)} != {list(b)}"
        for k in a:
            assert_same(a[k], b[k], f"{where}.{k}", rtol)
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{where}[{i}]", rtol)
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


def assert_same_run(single: Path, ddp: Path) -> None:
    """trials.csv, TensorBoard scalars, checkpoint and snapshots of two run directories agree."""
    text_single, text_ddp = (single / "trials.csv").read_text(), (ddp / "trials.csv").read_text()
    a = pd.read_csv(single / "trials.csv").sort_values(["learner", "trial"], kind="stable", ignore_index=True)
    b = pd.read_csv(ddp / "trials.csv").sort_values(["learner", "trial"], kind="stable", ignore_index=True)
    pd.testing.assert_frame_equal(a, b)                     # the same per learner ...
    assert text_single == text_ddp                          # ... and in the same order
    sa, sb = load_scalars(single), load_scalars(ddp)
    assert sorted(sa) == sorted(sb)
    for tag in sorted(set(sa) - PER_PROCESS):
        assert sa[tag][0] == sb[tag][0], tag
        assert sb[tag][1] == pytest.approx(sa[tag][1], rel=1e-6, abs=1e-9), tag
    ca, cb = load_ckpt(single), load_ckpt(ddp)
    assert_same(ca["state_dict"], cb["state_dict"], "state_dict")
    assert ca["loops"]["fit_loop"] == cb["loops"]["fit_loop"]
    # the snapshots' currents are products over however many learners a process holds, so float32
    # rounding differs with the split (the learned state above is exact)
    assert_same(torch.load(single / "snapshots.pt", weights_only=False),
                torch.load(ddp / "snapshots.pt", weights_only=False), "snapshots", rtol=1e-5)


def test_learner_slices_partition_the_learners():
    for n in range(1, 25):
        for world in range(1, n + 1):
            slices = learner_slices(n, world)
            assert len(slices) == world and slices[0][0] == 0 and slices[-1][1] == n
            assert all(hi == lo for (_, hi), (lo, _) in zip(slices, slices[1:]))      # contiguous
            sizes = [hi - lo for lo, hi in slices]
            assert min(sizes) >= 1 and max(sizes) - min(sizes) <= 1 and sizes == sorted(sizes, reverse=True)
    with pytest.raises(ConfigError, match="model.n_learners=2 is fewer than the 3 processes"):
        learner_slices(2, 3)


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> SimpleNamespace:
    """One single-process and one two-process run of 3 learners (an uneven split: 2 + 1):
    their root folder and the two finished processes."""
    root = tmp_path_factory.mktemp("ddp")
    single = fit(root, "single", "--model.n_learners", "3")
    ddp = fit(root, "ddp", "--model.n_learners", "3", *DDP)
    return SimpleNamespace(root=root, single=single, ddp=ddp)


@pytest.mark.timeout(600)
def test_two_processes_write_the_single_process_run_directory(runs):
    run_single, run_ddp = runs.root / "single" / "version_0", runs.root / "ddp" / "version_0"
    assert sorted(p.name for p in (runs.root / "ddp").iterdir()) == ["version_0"]   # ranks agreed on one
    assert sorted(p.name for p in run_ddp.iterdir() if not p.name.startswith("events")) == \
        sorted(p.name for p in run_single.iterdir() if not p.name.startswith("events"))
    df = pd.read_csv(run_ddp / "trials.csv")
    assert sorted(df.learner.unique()) == [0, 1, 2] and len(df) == 3 * 12
    assert_same_run(run_single, run_ddp)
    assert "ddp_learners" in (run_ddp / "config.yaml").read_text()
    assert "run directory:" in runs.single.stdout and "run directory:" in runs.ddp.stdout


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_resume_across_processes(runs, tmp_path):
    """A two-process run stopped at trial 8 and resumed from its checkpoint by two processes
    ends where the uninterrupted single-process run ends."""
    fit(tmp_path, "ddp", "--model.n_learners", "3", "--model.n_trials", "8", *DDP)
    run = tmp_path / "ddp" / "version_0"
    saved = load_ckpt(run)["state_dict"]
    assert int(saved["task.trial_count"]) == 8 and saved["task.learner.w_exc"].shape[0] == 3   # the whole run
    fit(tmp_path, "ignored", "--model.n_learners", "3", "--ckpt_path", str(run / "checkpoints" / "last.ckpt"), *DDP)
    assert sorted(p.name for p in (tmp_path / "ddp").iterdir()) == ["version_0"]     # resumed in place
    assert not (tmp_path / "ignored").exists()
    single = runs.root / "single" / "version_0"
    assert (single / "trials.csv").read_text() == (run / "trials.csv").read_text()
    assert_same(load_ckpt(single)["state_dict"], load_ckpt(run)["state_dict"], "state_dict")


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_a_dropped_learner_is_reported_by_its_global_number(tmp_path):
    """4 learners (an even split): learner 2 lives in process 1 (as its learner 0); it is
    reported, dropped and checkpointed as learner 2, exactly as in one process."""
    fit(tmp_path, "single", "--model.n_learners", "4", *POISON)
    ddp = fit(tmp_path, "ddp", "--model.n_learners", "4", *POISON, *DDP)
    assert "learner 2 (seed 2): state became non-finite (NaN or inf) at trial 5; dropped, 3 of 4 learners go on" \
        in ddp.stderr
    run = tmp_path / "ddp" / "version_0"
    df = pd.read_csv(run / "trials.csv")
    assert sorted(df[df.learner == 2].trial) == list(range(5))
    assert all(sorted(df[df.learner == b].trial) == list(range(12)) for b in (0, 1, 3))
    extra = load_ckpt(run)["state_dict"]["task._extra_state"]
    assert extra["nonfinite_events"] == [(2, 5, "state")] and extra["active"].tolist() == [True, True, False, True]
    assert_same_run(tmp_path / "single" / "version_0", run)


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_nonfinite_stop_ends_every_process_with_exit_3(tmp_path):
    """on_nonfinite=stop: the process that owns learner 2 raises, the other must not wait for it."""
    done = fit(tmp_path, "ddp", "--model.n_learners", "4", "--model.on_nonfinite", "stop", *POISON, *DDP,
               timeout=180, expect=3)
    assert done.stderr.count("stopped: learner 2 (seed 2): state became non-finite (NaN or inf) at trial 5") == 1
    ckpt = load_ckpt(tmp_path / "ddp" / "version_0")
    assert int(ckpt["state_dict"]["task.trial_count"]) == 4 and ckpt["state_dict"]["task.gain_levels"].shape == (4, 1)


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_gradient_comparator_learners_stay_separate(tmp_path):
    """Per-learner parameters (leading dim B) and their Adam moments: no gradient is averaged
    between processes, so the checkpoint (optimiser state included) equals one process's."""
    args = ("--model.n_learners", "4", "--model.config.learner", "cerebtorch.learners.gradient.GradientParams")
    fit(tmp_path, "single", *args)
    fit(tmp_path, "ddp", *args, *DDP)
    assert_same_run(tmp_path / "single" / "version_0", tmp_path / "ddp" / "version_0")


@pytest.mark.parametrize("args, message", [
    (("--trainer.strategy", "ddp"), "trainer.strategy: 'ddp' with 2 device(s)"),
    (("--model.n_learners", "1"), "model.n_learners=1 is fewer than the 2 processes"),
])
def test_refused_before_anything_is_written(tmp_path, args, message):
    done = fit(tmp_path / "runs", "bad", *DDP, *args, timeout=120, expect=2)
    assert message in done.stderr
    assert not (tmp_path / "runs").exists()
