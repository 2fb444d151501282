"""Where a study's conditions run and how a study resumes: Ray gives the local executor's numbers,
a study killed with SIGKILL and rerun ends with the uninterrupted study's report, a rerun computes
only what is missing, one study per --out, and without Ray --executor ray says in one line how to
install it."""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cerebtorch.studies import robustness
from cerebtorch.studies.conditions import Condition, select
from cerebtorch.studies.executors import make_executor
from cerebtorch.studies.result_store import ResultStore, fingerprint
from cerebtorch.validation import ConfigError
from studies.conftest import TINY_GRID, results

ROOT = Path(__file__).resolve().parents[2]


def test_ray_with_two_cpus_gives_the_local_executors_numbers(tiny_grid, reference_study, tmp_path, capfd):
    pytest.importorskip("ray")
    out = tmp_path / "ray"
    argv = ["--grid", str(tiny_grid), "--out", str(out), "--executor", "ray", "--jobs", "2",
            "--conditions", "* · paper"]
    assert robustness.main(argv) == 0
    err = capfd.readouterr().err
    assert "2 to run on a local Ray of 2 CPU(s)" in err
    assert len(re.findall(r"^\[\d/2\] ", err, re.M)) == 2            # a progress line per condition
    expected = [r for r in results(reference_study) if r[1] == "paper"]
    assert results(out) == expected


def test_a_killed_study_rerun_ends_with_the_uninterrupted_report(tiny_grid, reference_study, tmp_path, capfd):
    out = tmp_path / "killed"
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore"}
    proc = subprocess.Popen([sys.executable, "-m", "cerebtorch", "study", "robustness", "--grid", str(tiny_grid),
                             "--out", str(out)], cwd=ROOT, env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 240
        while not list((out / "conditions").glob("[0-9a-f]*.json")):
            assert proc.poll() is None and time.monotonic() < deadline, "the study ended before a condition was stored"
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    stored = len(list((out / "conditions").glob("[0-9a-f]*.json")))
    assert 1 <= stored < 4 and not (out / "robustness.json").exists()
    assert robustness.main(["--grid", str(tiny_grid), "--out", str(out)]) == 0
    err = capfd.readouterr().err
    assert f"4 condition(s): {stored} stored" in err and len(re.findall(r"^\[\d/\d\] ", err, re.M)) == 4 - stored
    assert results(out) == results(reference_study)
    csv = lambda p: [line.split(",")[:17] for line in (p / "robustness.csv").read_text().splitlines()]
    assert csv(out) == csv(reference_study)                           # the report's columns but the timings


def test_a_rerun_computes_only_the_new_condition(tiny_grid, reference_study, tmp_path, capfd):
    grid = tmp_path / "grown.yaml"
    grid.write_text(TINY_GRID.replace("[3.5]", "[3.5, 2.5]"))
    out = tmp_path / "grown"
    shutil.copytree(reference_study / "conditions", out / "conditions")
    assert robustness.main(["--grid", str(grid), "--out", str(out), "--conditions", "* · paper"]) == 0
    assert "3 condition(s): 2 stored" in capfd.readouterr().err
    assert [r[0] for r in results(out)] == ["defaults", "height_m=3.5", "height_m=2.5"]
    assert results(out)[:2] == [r for r in results(reference_study) if r[1] == "paper"]


def test_two_studies_on_one_out_are_refused(tiny_grid, tmp_path):
    from cerebtorch.runfiles.rundir import RunLock
    from cerebtorch.runfiles.trials import RunFileError

    tmp_path.joinpath("conditions").mkdir()
    lock = RunLock(tmp_path).acquire()
    try:
        with pytest.raises(RunFileError, match="another live process"):
            robustness.main(["--grid", str(tiny_grid), "--out", str(tmp_path)])
    finally:
        lock.release()
    assert list(tmp_path.joinpath("conditions").iterdir()) == []


def test_without_ray_the_ray_executor_is_one_line(tiny_grid, tmp_path, monkeypatch, capsys):
    from cerebtorch.commands import main

    monkeypatch.setitem(sys.modules, "ray", None)                    # import ray raises ImportError
    code = main(["study", "robustness", "--grid", str(tiny_grid), "--out", str(tmp_path), "--executor", "ray"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "pip install 'cerebtorch[scale]'" in err


@pytest.mark.parametrize("options, message", [
    (["--executor", "local", "--ray-address", "auto"], "needs --executor ray"),
    (["--executor", "ray", "--ray-address", "my host"], "--ray-address must be"),
    (["--jobs", "0"], "--jobs must be an integer in"),
    (["--conditions", "no_such*"], "matches no condition"),
])
def test_bad_executor_options_are_refused_in_one_line(tiny_grid, tmp_path, options, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        robustness.main(["--grid", str(tiny_grid), "--out", str(tmp_path), *options])


def test_conditions_select_by_name_pattern_or_label():
    conds = [Condition(n, "m:f", {}, label=f"{n} · {m}") for n in ("defaults", "dt 2 ms, tau x2", "height=2")
             for m in ("paper", "matched")]
    assert [c.shown for c in select(conds, "defaults,height*")] == [
        "defaults · paper", "defaults · matched", "height=2 · paper", "height=2 · matched"]
    assert [c.name for c in select(conds, "dt 2 ms, tau x2")] == ["dt 2 ms, tau x2"] * 2   # a name's ", " kept
    assert [c.shown for c in select(conds, "* · matched")][0] == "defaults · matched"
    assert select(conds, None) == conds


def test_the_fingerprint_is_the_conditions_input_and_the_code():
    base = Condition("a", "m:f", {"config": {"dt_s": 0.001}, "learners": 2, "trials": 30, "seed": 0})
    same = Condition("renamed", "m:f", {"seed": 0, "trials": 30, "learners": 2, "config": {"dt_s": 0.001}})
    assert fingerprint(base, "v1") == fingerprint(same, "v1")        # names and key order do not count
    changed = [Condition("a", "m:f", {**base.args, k: v}) for k, v in
               (("config", {"dt_s": 0.0005}), ("learners", 3), ("trials", 31), ("seed", 1))]
    prints = {fingerprint(c, "v1") for c in changed} | {fingerprint(base, "v2"), fingerprint(base, "v1")}
    assert len(prints) == 6


def test_a_damaged_or_foreign_stored_result_is_computed_again(tmp_path):
    cond = Condition("a", "cerebtorch.studies.robustness_metrics:spread", {"values": [1.0, 3.0]})
    with ResultStore(tmp_path) as store, make_executor("local", "none", 1) as executor:
        from cerebtorch.studies.conditions import run_conditions

        first = run_conditions([cond], executor, store)[0]
        assert first["result"]["median"] == 2.0
        path = store.path(first["fingerprint"])
        path.write_text(path.read_text()[:-20])                      # torn: not JSON
        assert store.load(first["fingerprint"]) is None
        path.write_text(path.read_text().replace(first["fingerprint"], "0" * 64))
        assert run_conditions([cond], executor, store)[0]["result"]["median"] == 2.0
        assert store.load(first["fingerprint"])["result"]["median"] == 2.0
