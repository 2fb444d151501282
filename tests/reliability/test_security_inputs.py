"""Hostile command lines and config files: run names that would escape run.root, file-system
failures, config files that are huge, empty or ambiguous, Trainer options that break one trial per
step, and the other commands' arguments. Each: the exit code, one line naming the problem, no
traceback, nothing written outside the run directory."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from cerebtorch.runfiles.strict_yaml import MAX_LIST_ITEMS, MAX_YAML_BYTES
from hostile import assert_one_line, cli, listing, tiny_args

# ----------------------------------------------------------------------------- paths
NAME_CASES = {"parent": "../escape", "deep_parent": "../../../x", "dotdot": "..", "dot": ".",
              "absolute": "/cerebtorch-escape", "slash": "a/b", "hidden": ".hidden", "dash": "-x",
              "too_long": "n" * 300, "space": "my run", "empty": ""}


@pytest.mark.parametrize("case", sorted(NAME_CASES))
def test_run_name_that_is_not_one_safe_folder_name_is_refused(tmp_path: Path, capfd, case):
    before = listing(tmp_path)
    rc, _, err = cli(capfd, *tiny_args(tmp_path / "root", "--run.name", NAME_CASES[case]))
    assert_one_line(rc, err, 2, "run.name")
    assert listing(tmp_path) == before and not Path("/cerebtorch-escape").exists()


def test_run_root_or_run_name_that_is_a_file(tmp_path: Path, capfd):
    (tmp_path / "afile").write_text("x")
    rc, _, err = cli(capfd, *tiny_args(tmp_path / "afile"))
    assert_one_line(rc, err, 2, "run.root", "afile", "not a folder")
    (tmp_path / "root").mkdir()
    (tmp_path / "root" / "taken").write_text("x")
    rc, _, err = cli(capfd, *tiny_args(tmp_path / "root", "--run.name", "taken"))
    assert_one_line(rc, err, 2, "taken", "not a folder")
    assert (tmp_path / "root" / "taken").read_text() == "x"


def test_logger_off_still_writes_under_run_root(tmp_path: Path, capfd, monkeypatch):
    """``--trainer.logger false`` once put trials.csv and checkpoints in the working directory."""
    work = tmp_path / "cwd"
    work.mkdir()
    (work / "trials.csv").write_text("someone else's file\n")
    monkeypatch.chdir(work)
    from cerebtorch.commands import main

    rc = main(tiny_args(tmp_path / "root", "--trainer.logger", "false", "--model.n_trials", "4"))
    err = capfd.readouterr().err
    assert rc == 0, err[-3000:]
    run = tmp_path / "root" / "tiny" / "version_0"
    assert (run / "trials.csv").read_text().count("\n") == 1 + 2 * 4
    assert (run / "checkpoints" / "last.ckpt").is_file() and (run / "snapshots.pt").is_file()
    assert listing(work) == {"trials.csv"} and (work / "trials.csv").read_text() == "someone else's file\n"


def test_version_dirs_are_taken_exclusively_and_a_live_writer_is_refused(tmp_path: Path, capfd, tiny_run):
    from cerebtorch.runfiles.rundir import RunLock, create_version_dir
    from cerebtorch.runfiles.trials import RunFileError

    parent = tmp_path / "root" / "tiny"
    (parent / "version_0").mkdir(parents=True)
    assert create_version_dir(parent).name == "version_1"
    assert create_version_dir(parent).name == "version_2"          # never one already made
    run = tmp_path / "runs" / "r" / "version_0"
    import shutil

    shutil.copytree(tiny_run, run)
    held = RunLock(run).acquire()
    try:
        with pytest.raises(RunFileError, match="another live process"):
            RunLock(run).acquire()
        rows = (run / "trials.csv").read_bytes()
        rc, _, err = cli(capfd, *tiny_args(tmp_path / "new", "--model.n_trials", "14",
                                           "--ckpt_path", str(run / "checkpoints" / "last.ckpt")))
        assert_one_line(rc, err, 2, str(run), "another live process", str(os.getpid()))
        assert (run / "trials.csv").read_bytes() == rows
    finally:
        held.release()
    RunLock(run).acquire().release()                                 # free again once released


# ----------------------------------------------------------------------------- config files
def _write(path: Path, text: str | bytes) -> str:
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return str(path)


CONFIG_CASES = {
    "duplicate_key": ("model:\n  n_learners: 2\n  seed: 1\n  n_learners: 3\n", "duplicate key 'n_learners'"),
    "duplicate_section": ("model:\n  seed: 1\nmodel:\n  seed: 2\n", "duplicate key 'model'"),
    "empty": ("", "empty config"),
    "document_marker_only": ("---\n", "empty config"),
    "not_a_mapping": ("- 1\n- 2\n", "mapping"),
    "non_utf8": (b"model:\n  seed: \xff\xfe\n", "not UTF-8"),
    "too_big": ("# " + "x" * (MAX_YAML_BYTES + 10) + "\nmodel: {}\n", "bytes"),
    "long_list": ("model:\n  config:\n    targets:\n      heights_m: [" + ", ".join(["3.0"] * (MAX_LIST_ITEMS + 1))
                  + "]\n", f"at most {MAX_LIST_ITEMS}"),
    "unknown_key": ("model:\n  n_learner: 4\n", "n_learner"),
}


@pytest.mark.parametrize("case", sorted(CONFIG_CASES))
def test_config_file_is_refused_naming_the_file_or_key(tmp_path: Path, capfd, case):
    text, needle = CONFIG_CASES[case]
    path = _write(tmp_path / "c.yaml", text)
    rc, _, err = cli(capfd, "fit", "--config", path, "--run.root", str(tmp_path / "root"))
    assert_one_line(rc, err, 2, needle)
    assert not (tmp_path / "root").exists()


def test_config_that_is_a_directory_or_missing(tmp_path: Path, capfd):
    rc, _, err = cli(capfd, "fit", "--config", str(tmp_path), "--run.root", str(tmp_path / "root"))
    assert_one_line(rc, err, 2, str(tmp_path), "directory")
    rc, _, err = cli(capfd, "fit", "--config", str(tmp_path / "nope.yaml"), "--run.root", str(tmp_path / "root"))
    assert_one_line(rc, err, 2, "nope.yaml", "no such")


@pytest.mark.parametrize("n", [100_000, 2**20])
def test_more_learners_than_memory_names_the_estimate(tmp_path: Path, capfd, n):
    from cerebtorch.task.config import ThrowingConfig
    from cerebtorch.validation import available_memory_bytes, minimum_bytes

    if minimum_bytes(ThrowingConfig(), n) < (available_memory_bytes() or 0):
        pytest.skip(f"{n} learners fit in this machine's memory")
    rc, _, err = cli(capfd, *tiny_args(tmp_path / "root", "--model.n_learners", str(n)))
    assert_one_line(rc, err, 2, f"model.n_learners={n}", "GiB", "available")


# ----------------------------------------------------------------------------- Trainer options
TRAINER_CASES = {"max_epochs_0": (["--trainer.max_epochs", "0"], "trainer.max_epochs"),
                 "max_epochs_neg": (["--trainer.max_epochs", "-5"], "trainer.max_epochs"),
                 "limit_half": (["--trainer.limit_train_batches", "0.5"], "trainer.limit_train_batches"),
                 "fast_dev_run": (["--trainer.fast_dev_run", "true"], "trainer.fast_dev_run"),
                 "max_time": (["--trainer.max_time", "00:00:00:01"], "trainer.max_time"),
                 "max_time_abc": (["--trainer.max_time", "abc"], "trainer.max_time"),
                 "accumulate_0": (["--trainer.accumulate_grad_batches", "0"], "trainer.accumulate_grad_batches"),
                 "max_steps": (["--trainer.max_steps", "3"], "trainer.max_steps"),
                 "checkpointing": (["--trainer.enable_checkpointing", "true"], "trainer.enable_checkpointing"),
                 "tpu": (["--trainer.accelerator", "tpu"], "trainer"),
                 "abbreviation": (["--trainer.max_epoch", "1"], "did you mean --trainer.max_epochs"),
                 "model_abbreviation": (["--model.n_learner", "4"], "did you mean --model.n_learners")}


@pytest.mark.parametrize("case", sorted(TRAINER_CASES))
def test_trainer_option_that_breaks_one_trial_per_step_is_refused(tmp_path: Path, capfd, case):
    args, needle = TRAINER_CASES[case]
    rc, _, err = cli(capfd, *tiny_args(tmp_path / "root", *args))
    assert_one_line(rc, err, 2, needle)
    assert not (tmp_path / "root").exists()


# ----------------------------------------------------------------------------- other commands
def _cases(tmp: Path) -> dict:
    (tmp / "afile").write_text("x")
    return {
        "figures_on_file": (["figures", str(tmp / "afile")], "not a run directory"),
        "figures_missing": (["figures", str(tmp / "nope")], "not a run directory"),
        "window_plot_ext": (["window", "--plot", str(tmp / "x.xyz")], ".png"),
        "window_plot_folder": (["window", "--plot", str(tmp / "no" / "x.png")], "does not exist"),
        "window_save_folder": (["window", "--sweep", "--save", str(tmp / "no" / "a.csv")], "does not exist"),
        "window_nan": (["window", "--alpha-per-s", "nan"], "--alpha-per-s"),
        "bench_nan": (["bench", "--max-seconds", "nan"], "--max-seconds"),
        "bench_device": (["bench", "--device", "nonsense"], "--device"),
        "bench_type": (["bench", "--trials", "x"], "--trials"),
        "bench_threads": (["bench", "--threads", "-1"], "--threads"),
        "study_unknown": (["study", "nope"], "heights, noise, robustness, two_link"),
        "command_unknown": (["frobnicate"], "frobnicate"),
    }


CASE_NAMES = ["figures_on_file", "figures_missing", "window_plot_ext", "window_plot_folder", "window_save_folder",
              "window_nan", "bench_nan", "bench_device", "bench_type", "bench_threads", "study_unknown",
              "command_unknown"]


@pytest.mark.parametrize("case", CASE_NAMES)
def test_other_commands_refuse_in_one_line(tmp_path: Path, capfd, case):
    args, needle = _cases(tmp_path)[case]
    before = listing(tmp_path)
    rc, _, err = cli(capfd, *args)
    assert_one_line(rc, err, 2, needle)
    assert listing(tmp_path) == before


def test_figures_out_that_is_a_file(tiny_run: Path, tmp_path: Path, capfd):
    (tmp_path / "out").write_text("x")
    rc, _, err = cli(capfd, "figures", str(tiny_run), "--out", str(tmp_path / "out"))
    assert_one_line(rc, err, 2, "out", "not a folder")
    assert (tmp_path / "out").read_text() == "x"


def test_debug_shows_the_traceback(tmp_path: Path, capfd):
    rc, _, err = cli(capfd, "--debug", "figures", str(tmp_path / "nope"))
    assert rc == 2 and "Traceback" in err and "not a run directory" in err


def test_an_overlong_list_on_the_command_line_is_refused_before_parsing(tmp_path: Path, capfd):
    import time

    heights = "[" + ",".join(["3.0"] * 10_000) + "]"
    start = time.perf_counter()
    rc, _, err = cli(capfd, *tiny_args(tmp_path / "root", "--model.config.targets.heights_m", heights))
    line = assert_one_line(rc, err, 2, "heights_m", "(40001 characters)")
    assert len(line) < 400                             # the value is not echoed whole
    assert time.perf_counter() - start < 60           # 10,000 items once took 31 s to parse
