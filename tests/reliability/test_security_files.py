"""Hostile run files: payloads that must never run, damaged or foreign checkpoints, trial counters
that would drop rows, trials.csv oddities. Each case: exit 2, one line naming the file and the
problem, no traceback, no payload executed (a marker file), nothing written outside the run."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from cerebtorch.runfiles.trials import RunFileError
from hostile import Payload, assert_one_line, cli, copy_run, listing, load_raw, resave_with_digest, tiny_args

# ----------------------------------------------------------------------------- payloads
PAYLOAD_CASES = ["ckpt_resume", "snapshots_resume", "snapshots_figures", "ckpt_in_state_dict"]


@pytest.mark.parametrize("case", PAYLOAD_CASES)
def test_payload_is_refused_and_never_runs(tiny_run: Path, tmp_path: Path, capfd, case):
    run = copy_run(tiny_run, tmp_path / "runs")
    marker = tmp_path / "PAYLOAD_RAN"
    ckpt_path, snaps_path = run / "checkpoints" / "last.ckpt", run / "snapshots.pt"
    if case.startswith("ckpt"):
        ckpt = load_raw(ckpt_path)
        if case == "ckpt_resume":
            ckpt["evil"] = Payload(marker)
        else:
            ckpt["state_dict"]["task.learner.w_exc"] = Payload(marker)
        torch.save(ckpt, ckpt_path)
        bad = ckpt_path
    else:
        snaps = load_raw(snaps_path)
        snaps["before"]["evil"] = Payload(marker)
        torch.save(snaps, snaps_path)
        bad = snaps_path
    before = listing(tmp_path)
    if case == "snapshots_figures":
        rc, _, err = cli(capfd, "figures", str(run), "--out", str(run / "figs"))
    else:
        rc, _, err = cli(capfd, *tiny_args(tmp_path / "new", "--model.n_trials", "14", "--ckpt_path", str(ckpt_path)))
    line = assert_one_line(rc, err, 2, str(bad), "refused")
    assert "code" in line
    assert not marker.exists(), "the payload ran"
    assert not (tmp_path / "new").exists()
    assert {p for p in listing(tmp_path) - before if not p.startswith("runs/r/version_0")} == set()


# ----------------------------------------------------------------------------- damaged checkpoints
def _damage(ckpt_path: Path, how: str) -> str:
    """Damage ``ckpt_path`` in place; the text the refusal must name."""
    if how == "byte_flip_in_tensor":
        ckpt = load_raw(ckpt_path)
        w = ckpt["state_dict"]["task.learner.w_exc"]
        target = w.flatten()[:64].numpy().tobytes()
        data = bytearray(ckpt_path.read_bytes())
        at = data.find(target)
        assert at > 0
        data[at + 5] ^= 0x10                 # one bit of one weight, in place: the zip still reads
        ckpt_path.write_bytes(bytes(data))
        return "damaged"
    ckpt = load_raw(ckpt_path)
    sd = ckpt["state_dict"]
    if how == "value_changed":               # saved again without a new digest
        sd["task.learner.w_exc"][0, 0] += 0.25
        torch.save(ckpt, ckpt_path)
        return "damaged"
    if how == "digest_removed_then_counter_zero":
        sd["task.trial_count"].fill_(0)
        resave_with_digest(ckpt, ckpt_path)
        return "task.trial_count 0"
    if how == "counter_negative":
        sd["task.trial_count"].fill_(-3)
        resave_with_digest(ckpt, ckpt_path)
        return "task.trial_count -3"
    if how == "garbage_generator":
        sd["task._extra_state"]["generators"][0] = torch.zeros(7, dtype=torch.uint8)
        resave_with_digest(ckpt, ckpt_path)
        return "random stream"
    if how == "dtype_changed":
        sd["task.learner.w_exc"] = sd["task.learner.w_exc"].double()
        resave_with_digest(ckpt, ckpt_path)
        return "task.learner.w_exc"
    raise AssertionError(how)


DAMAGE_CASES = ["byte_flip_in_tensor", "value_changed", "digest_removed_then_counter_zero", "counter_negative",
                "garbage_generator", "dtype_changed"]


@pytest.mark.parametrize("how", DAMAGE_CASES)
def test_damaged_checkpoint_is_refused_by_name(tiny_run: Path, tmp_path: Path, capfd, how):
    run = copy_run(tiny_run, tmp_path / "runs")
    ckpt_path = run / "checkpoints" / "last.ckpt"
    needle = _damage(ckpt_path, how)
    rows_before = (run / "trials.csv").read_bytes()
    rc, _, err = cli(capfd, *tiny_args(tmp_path / "new", "--model.n_trials", "14", "--ckpt_path", str(ckpt_path)))
    assert_one_line(rc, err, 2, str(ckpt_path), needle)
    assert (run / "trials.csv").read_bytes() == rows_before, "a refused resume touched trials.csv"


@pytest.mark.parametrize("override, key", [(["--model.seed", "5"], "model.seed: 0 -> 5"),
                                           (["--model.config.noise.release_jitter_s", "0.001"],
                                            "model.config.noise.release_jitter_s")])
def test_checkpoint_of_another_config_lists_the_differing_keys(tiny_run, tmp_path, capfd, override, key):
    run = copy_run(tiny_run, tmp_path / "runs")
    ckpt_path = run / "checkpoints" / "last.ckpt"
    rc, _, err = cli(capfd, *tiny_args(tmp_path / "new", "--model.n_trials", "14", "--ckpt_path", str(ckpt_path),
                                       *override))
    assert_one_line(rc, err, 2, str(ckpt_path), "another model config", key, "--run.allow_config_change")


@pytest.mark.slow
def test_allow_config_change_resumes_anyway(tiny_run, tmp_path, capfd):
    run = copy_run(tiny_run, tmp_path / "runs")
    ckpt_path = run / "checkpoints" / "last.ckpt"
    rc, _, err = cli(capfd, *tiny_args(tmp_path / "new", "--model.n_trials", "14", "--ckpt_path", str(ckpt_path),
                                       "--model.config.noise.release_jitter_s", "0.001",
                                       "--run.allow_config_change", "true"))
    assert rc == 0, err[-3000:]
    assert "1 model setting(s) changed" in err
    assert (run / "trials.csv").read_text().count("\n") == 1 + 2 * 14


# ----------------------------------------------------------------------------- trials.csv and figures
TRIALS_CASES = {
    "non_utf8": (lambda p: p.write_bytes(p.read_bytes()[:200] + b"\xff\xfe\x00bad\n"), "not UTF-8"),
    "directory": (lambda p: (p.unlink(), p.mkdir()), "is a directory"),
    "header_only": (lambda p: p.write_text(p.read_text().splitlines()[0] + "\n"), "holds"),
}


@pytest.mark.parametrize("case", sorted(TRIALS_CASES))
def test_resume_with_a_broken_trials_csv_is_one_line(tiny_run, tmp_path, capfd, case):
    run = copy_run(tiny_run, tmp_path / "runs")
    damage, needle = TRIALS_CASES[case]
    damage(run / "trials.csv")
    rc, _, err = cli(capfd, *tiny_args(tmp_path / "new", "--model.n_trials", "14",
                                       "--ckpt_path", str(run / "checkpoints" / "last.ckpt")))
    assert_one_line(rc, err, 2, "trials.csv", needle)


@pytest.mark.parametrize("case", sorted(TRIALS_CASES))
def test_figures_of_a_broken_trials_csv_is_one_line(tiny_run, tmp_path, capfd, case):
    run = copy_run(tiny_run, tmp_path / "runs")
    damage, needle = TRIALS_CASES[case]
    damage(run / "trials.csv")
    rc, _, err = cli(capfd, "figures", str(run), "--out", str(tmp_path / "figs"))
    assert_one_line(rc, err, 2, "trials.csv")
    assert not list((tmp_path / "figs").glob("*.png")) if (tmp_path / "figs").exists() else True


def test_safe_load_names_the_file_and_refuses_a_payload(tmp_path: Path):
    from cerebtorch.runfiles.safe_load import safe_torch_load

    marker = tmp_path / "PAYLOAD_RAN"
    torch.save({"x": torch.ones(2), "y": Payload(marker)}, tmp_path / "evil.pt")
    with pytest.raises(RunFileError, match=r"evil\.pt: refused"):
        safe_torch_load(tmp_path / "evil.pt", "snapshot")
    assert not marker.exists()
    torch.save({"x": torch.ones(2), "g": torch.Generator().get_state(), "n": [1, 2.5, "a"]}, tmp_path / "ok.pt")
    loaded = safe_torch_load(tmp_path / "ok.pt", "snapshot")
    assert torch.equal(loaded["x"], torch.ones(2)) and loaded["n"] == [1, 2.5, "a"]
    with pytest.raises(RunFileError, match="is a directory"):
        safe_torch_load(tmp_path, "snapshot")


def test_content_digest_sees_every_value():
    from cerebtorch.runfiles.safe_load import content_digest

    base = {"a": torch.arange(6, dtype=torch.float32).reshape(2, 3), "b": {"c": 1, "d": [0.5, "x"]}}
    d0 = content_digest(base)
    assert content_digest({"b": {"d": [0.5, "x"], "c": 1}, "a": base["a"].clone()}) == d0   # key order is not content
    changes = [{"a": base["a"].reshape(3, 2)}, {"a": base["a"].double()}, {"b": {"c": 2, "d": [0.5, "x"]}},
               {"b": {"c": 1, "d": [0.5000001, "x"]}}, {"b": {"c": True, "d": [0.5, "x"]}}]
    flipped = base["a"].clone()
    flipped.view(torch.int32)[1, 2] ^= 1                    # the lowest bit of one float
    changes.append({"a": flipped})
    for change in changes:
        assert content_digest({**base, **change}) != d0, change
