"""Run directories are data received from others: a link planted where the run writes is refused
(never written through), a checkpoint without a well-formed config fingerprint is refused like one
of another config, and a hostile run_info.json is refused in one line. Each refusal: exit 2, one
line naming the file, the file outside the run unchanged, no temporary file left."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
import torch

from cerebtorch.runfiles.rundir import RunLock, atomic_write, temp_name
from cerebtorch.runfiles.safe_load import content_digest
from cerebtorch.runfiles.safe_io import json_depth, read_json_bounded
from cerebtorch.runfiles.trials import RunFileError
from hostile import assert_one_line, cli, copy_run, load_raw, resave_with_digest, tiny_args

SECRET = "the user's own file\n"


def _outside(tmp_path: Path) -> Path:
    victim = tmp_path / "outside" / "precious.txt"
    victim.parent.mkdir()
    victim.write_text(SECRET)
    return victim


def _resume(capfd, tmp_path: Path, run: Path, *extra: str):
    return cli(capfd, *tiny_args(tmp_path / "new", "--model.n_trials", "14",
                                 "--ckpt_path", str(run / "checkpoints" / "last.ckpt"), *extra))


@pytest.mark.parametrize("where", ["run_info_tmp", "lock", "trials_csv", "checkpoints_folder"])
def test_a_link_where_the_run_writes_is_refused_on_resume(tiny_run, tmp_path, capfd, where):
    run = copy_run(tiny_run, tmp_path / "runs")
    victim = _outside(tmp_path)
    if where == "run_info_tmp":                 # the temporary name this process would use
        link = temp_name(run / "run_info.json")
    elif where == "lock":
        link = run / ".lock"
    elif where == "trials_csv":                 # appended to on resume
        (run / "trials.csv").replace(victim.parent / "trials.csv")
        victim = victim.parent / "trials.csv"
        link = run / "trials.csv"
    else:                                       # the checkpoint is renamed into this folder
        ckpt = run / "checkpoints"
        ckpt.replace(victim.parent / "checkpoints")
        victim = victim.parent / "checkpoints" / "last.ckpt"
        link = ckpt
    link.unlink(missing_ok=True)
    link.symlink_to(victim if where != "checkpoints_folder" else victim.parent)
    before = victim.read_bytes()
    rc, _, err = _resume(capfd, tmp_path, run)
    line = assert_one_line(rc, err, 2, "symbolic link")
    assert str(run) in line
    assert victim.read_bytes() == before


def test_the_lock_never_opens_a_link(tmp_path):
    victim = _outside(tmp_path)
    run = tmp_path / "run"
    run.mkdir()
    (run / ".lock").symlink_to(victim)
    with pytest.raises(RunFileError, match="symbolic link"):
        RunLock(run).acquire()
    assert victim.read_text() == SECRET


def test_an_atomic_write_removes_a_link_planted_at_its_temporary_name(tmp_path):
    victim = _outside(tmp_path)
    path = tmp_path / "run" / "run_info.json"
    path.parent.mkdir()
    temp_name(path).symlink_to(victim)
    atomic_write(path, lambda tmp: tmp.write_text("new\n"))
    assert path.read_text() == "new\n" and not path.is_symlink()
    assert victim.read_text() == SECRET and not temp_name(path).exists()


def test_figures_into_a_linked_folder_are_refused(tiny_run, tmp_path, capfd):
    run = copy_run(tiny_run, tmp_path / "runs")
    victim = _outside(tmp_path)
    (run / "figs").symlink_to(victim.parent, target_is_directory=True)
    rc, _, err = cli(capfd, "figures", str(run), "--out", str(run / "figs"))
    assert_one_line(rc, err, 2, str(run / "figs"), "symbolic link")
    assert sorted(p.name for p in victim.parent.iterdir()) == ["precious.txt"]


# ----------------------------------------------------------------------------- the config fingerprint
@pytest.mark.parametrize("fingerprint", [{}, ["config.seed"], None, {"config.dt_s": 1}],
                         ids=["emptied", "a_list", "absent", "not_json_text"])
def test_a_checkpoint_without_a_well_formed_fingerprint_is_refused(tiny_run, tmp_path, capfd, fingerprint):
    run = copy_run(tiny_run, tmp_path / "runs")
    path = run / "checkpoints" / "last.ckpt"
    ckpt = load_raw(path)
    state = ckpt["state_dict"]            # another seed's streams would resume too: the check is the guard
    state["task._extra_state"]["generators"] = [torch.Generator().manual_seed(99 + b).get_state() for b in range(2)]
    meta = {} if fingerprint is None else {"model": fingerprint}
    ckpt["cerebtorch"] = {**meta, "digest": content_digest({**ckpt, "cerebtorch": meta})}   # a deliberate edit
    torch.save(ckpt, path)
    rc, _, err = _resume(capfd, tmp_path, run)
    line = assert_one_line(rc, err, 2, str(path), "fingerprint", "--run.allow_config_change true")
    assert ("no config fingerprint" in line) == (fingerprint in ({}, None))
    assert len((run / "trials.csv").read_text().splitlines()) == 1 + 12 * 2


def test_allow_config_change_resumes_without_a_fingerprint_and_says_so(tiny_run, tmp_path, capfd):
    run = copy_run(tiny_run, tmp_path / "runs")
    path = run / "checkpoints" / "last.ckpt"
    ckpt = load_raw(path)
    ckpt["cerebtorch"]["model"] = {}
    resave_with_digest(ckpt, path)
    rc, _, err = _resume(capfd, tmp_path, run, "--run.allow_config_change", "true")
    assert rc == 0, err[-2000:]
    assert "holds no config fingerprint: its model config is not checked" in err
    assert len((run / "trials.csv").read_text().splitlines()) == 1 + 14 * 2


# ----------------------------------------------------------------------------- run_info.json
@pytest.mark.parametrize("content,says", [
    ('{"cerebtorch": "0.1.0", "resumed": 5}', '"resumed" must be a list of objects'),
    ("[1, 2, 3]", "a JSON list, not an object"),
    ("[" * 100_000 + "]" * 100_000, "nested 100000 deep"),
    ("{not json", "not a JSON file"),
    (None, "not a regular file"),
], ids=["resumed_wrong_type", "a_list", "deep", "not_json", "a_directory"])
def test_a_hostile_run_info_is_refused_in_one_line(tiny_run, tmp_path, capfd, content, says):
    run = copy_run(tiny_run, tmp_path / "runs")
    info = run / "run_info.json"
    info.unlink()
    if content is None:
        info.mkdir()
    else:
        info.write_text(content)
    rc, _, err = _resume(capfd, tmp_path, run)
    assert_one_line(rc, err, 2, str(info), says)
    assert [p.name for p in run.iterdir() if p.name.endswith(".tmp")] == []
    assert len((run / "trials.csv").read_text().splitlines()) == 1 + 12 * 2       # not trimmed, not appended


def test_json_depth_skips_brackets_inside_strings():
    assert json_depth(b'{"a": [1, {"b": "[[[[{"}]}') == 3
    assert json_depth(b'"\\"[["') == 0
    assert json_depth(json.dumps({"x": [[[]]]}).encode()) == 4


def test_a_large_json_file_is_refused_before_it_is_read(tmp_path):
    path = tmp_path / "run_info.json"
    path.write_text('{"pad": "' + "x" * 2000 + '"}')
    with pytest.raises(RunFileError, match="more than the 1000 such a file may hold"):
        read_json_bounded(path, max_bytes=1000)
    assert read_json_bounded(path)["pad"] == "x" * 2000
