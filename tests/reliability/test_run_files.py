"""Corrupt, truncated or foreign run-directory files give one clear line naming the file."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import torch

from cerebtorch.runfiles.run import load_config, load_snapshots, load_trials
from cerebtorch.training.cli import check_checkpoint
from cerebtorch.training.lit_module import ThrowingModule
from cerebtorch.runfiles.trials import COLUMNS, RunFileError, TrialCsv
from inprocess import TINY, fit


def _copy(tiny_run: Path, tmp_path: Path, name: str) -> Path:
    run = tmp_path / name / "version_0"
    shutil.copytree(tiny_run, run)
    return run


@pytest.fixture(scope="module")
def module_b2():
    return ThrowingModule(n_learners=2, seed=0, n_trials=12)


@pytest.mark.parametrize("damage", ["truncated", "empty", "garbage", "foreign", "other_model"])
def test_check_checkpoint_names_the_file(tiny_run: Path, tmp_path: Path, module_b2, damage):
    good = tiny_run / "checkpoints" / "last.ckpt"
    assert check_checkpoint(good, module_b2) == 12
    bad = tmp_path / "last.ckpt"
    data = good.read_bytes()
    if damage == "truncated":
        bad.write_bytes(data[: len(data) // 2])
    elif damage == "empty":
        bad.write_bytes(b"")
    elif damage == "garbage":
        bad.write_bytes(b"PK\x03\x04 definitely not a zip" * 10)
    elif damage == "foreign":
        torch.save({"weights": torch.zeros(3)}, bad)
    else:
        ckpt = torch.load(good, weights_only=False)
        ckpt["state_dict"]["task.learner.w_exc"] = ckpt["state_dict"]["task.learner.w_exc"][:1]
        torch.save(ckpt, bad)
    with pytest.raises(RunFileError, match=str(bad).replace(".", r"\.")) as info:
        check_checkpoint(bad, module_b2)
    assert "\n" not in str(info.value)


def test_loaders_name_a_foreign_or_corrupt_file(tiny_run: Path, tmp_path: Path):
    run = _copy(tiny_run, tmp_path, "r")
    (run / "config.yaml").write_text("model: [1, 2\n")
    with pytest.raises(RunFileError, match="config.yaml"):
        load_config(run)
    (run / "config.yaml").write_text("model:\n  config:\n    dt_s: -1\n")
    with pytest.raises(RunFileError, match="config.yaml.*dt_s"):
        load_config(run)
    (run / "trials.csv").write_text("a,b\n1,2\n")
    with pytest.raises(RunFileError, match="trials.csv"):
        load_trials(run)
    (run / "snapshots.pt").write_bytes((tiny_run / "snapshots.pt").read_bytes()[:100])
    with pytest.raises(RunFileError, match="snapshots.pt"):
        load_snapshots(run)


def test_trials_csv_partial_last_row_is_dropped_on_resume_and_a_foreign_one_refused(tmp_path: Path):
    path = tmp_path / "trials.csv"
    rows = [[b, t] + ["0"] * (len(COLUMNS) - 2) for t in range(3) for b in range(2)]
    path.write_text(",".join(COLUMNS) + "\n" + "".join(",".join(map(str, r)) + "\n" for r in rows)
                    + "0,3,0.1,0")                        # killed mid-write
    csv = TrialCsv(path)
    csv.open(resume_from_trial=2, expected_rows=4)
    csv.close()
    assert path.read_text().count("\n") == 5
    with pytest.raises(RunFileError, match="trials.csv.*holds 4 rows.*expects 6"):
        TrialCsv(path).open(resume_from_trial=3, expected_rows=6)
    assert path.read_text().count("\n") == 5              # a refused file is left as it was


@pytest.mark.timeout(400)
def test_resume_from_damaged_run_files_is_one_line_exit_2(tiny_run: Path, tmp_path: Path):
    cases = {}
    run = _copy(tiny_run, tmp_path, "trunc")
    ckpt = run / "checkpoints" / "last.ckpt"
    ckpt.write_bytes(ckpt.read_bytes()[:1000])
    cases["trunc"] = (ckpt, [], "last.ckpt")
    run = _copy(tiny_run, tmp_path, "csv")
    (run / "trials.csv").write_text("not,a,cerebtorch,file\n")
    cases["csv"] = (run / "checkpoints" / "last.ckpt", [], "trials.csv")
    run = _copy(tiny_run, tmp_path, "snap")
    (run / "snapshots.pt").write_bytes(b"\x80\x02garbage")
    cases["snap"] = (run / "checkpoints" / "last.ckpt", [], "snapshots.pt")
    run = _copy(tiny_run, tmp_path, "other")
    cases["other"] = (run / "checkpoints" / "last.ckpt", ["--model.n_learners", "3"], "n_learners=3")
    for name, (path, extra, _) in cases.items():
        ran = fit("--config", TINY, "--run.root", str(tmp_path / "new"), "--model.n_trials", "14",
                  "--ckpt_path", str(path), *extra)
        rc, out = ran.returncode, ran.stdout + ran.stderr
        assert rc == 2, (name, out[-3000:])
        assert cases[name][2] in out and "Traceback" not in out, (name, out[-3000:])
        assert sum(line.startswith("cerebtorch fit:") for line in out.splitlines()) == 1, out[-3000:]
    assert not (tmp_path / "new").exists()
