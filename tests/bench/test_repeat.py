"""Medians over repeated runs (``cerebtorch bench --repeat``), the thread sweep and the noise cases."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from cerebtorch.bench.cases import bench_config
from cerebtorch.bench.repeat import median_peers, median_rows, relative_to_best
from cerebtorch.task.config_io import config_from_dict
from inprocess import cerebtorch

ROOT = Path(__file__).resolve().parents[2]
FAST, BINDSNET = "cerebtorch (event-driven, numba)", "BindsNET (shared weights)"


def _peer_run(fast_ms: dict, bindsnet_ms: dict) -> dict:
    return {"batch_sizes": [1, 256], "ms_per_learner_trial": {FAST: fast_ms, BINDSNET: bindsnet_ms},
            "ratio_to_cerebtorch": {BINDSNET: {B: bindsnet_ms[B] / fast_ms[B] for B in (1, 256)}},
            "errors": {}, "versions": {}}


def test_median_peers_takes_the_median_of_each_runs_ratio():
    runs = [_peer_run({1: 1.0, 256: 1.0}, {1: 300.0, 256: 40.0}),      # ratios 300, 40
            _peer_run({1: 2.0, 256: 0.5}, {1: 300.0, 256: 30.0}),      # ratios 150, 60
            _peer_run({1: 1.0, 256: 2.0}, {1: 100.0, 256: 100.0})]     # ratios 100, 50
    out = median_peers(runs)
    assert out["ratio_to_cerebtorch"][BINDSNET] == {1: 150.0, 256: 50.0}
    assert out["ms_per_learner_trial"][FAST] == {1: 1.0, 256: 1.0}
    assert out["repeats"] == 3 and len(out["runs_ratio_to_cerebtorch"]) == 3


def test_median_peers_skips_a_missing_value_and_keeps_the_errors():
    a = _peer_run({1: 1.0, 256: 1.0}, {1: 10.0, 256: 20.0})
    b = _peer_run({1: 1.0, 256: 1.0}, {1: 30.0, 256: 40.0})
    b["ratio_to_cerebtorch"][BINDSNET][256] = None
    b["errors"] = {BINDSNET: "B=256: RuntimeError"}
    out = median_peers([a, b])
    assert out["ratio_to_cerebtorch"][BINDSNET] == {1: 20.0, 256: 20.0}
    assert out["errors"] == {BINDSNET: "B=256: RuntimeError"}


def test_median_rows_and_the_ratio_to_the_best_setting():
    rows = [{"B": 4, "threads_requested": "1", "ms_per_trial": v, "learner_trials_per_s": 4000 / v}
            for v in (3.0, 9.0, 4.0)]
    one = median_rows(rows)
    assert one["ms_per_trial"] == 4.0 and one["learner_trials_per_s"] == 1000.0
    assert one["runs_ms_per_trial"] == [3.0, 9.0, 4.0]
    two = median_rows([{"B": 4, "threads_requested": "2", "ms_per_trial": 2.0}, {"B": 4, "error": "x"}])
    assert two["ms_per_trial"] == 2.0 and two["repeats"] == 1
    assert relative_to_best([one, two]) == {4: {"1": 2.0, "2": 1.0}}
    failed = median_rows([{"B": 4, "error": "worker exited 1"}])
    assert failed["error"] == "worker exited 1"


def test_the_two_link_case_is_the_two_link_config_with_motor_noise():
    config = config_from_dict(yaml.safe_load((ROOT / "configs" / "two_link.yaml").read_text())["model"]["config"])
    case = bench_config("two-link")
    assert case.noise.motor_sd_nm == 1.0
    assert case.arm == config.arm and case.swing == config.swing and case.encoding == config.encoding
    assert case.learner == config.learner
    assert bench_config("sensory").noise.sensory_sd == 0.01 and bench_config("motor").noise.motor_sd_nm == 1.0


@pytest.mark.slow
def test_bench_sweeps_threads_with_noise_in_one_invocation():
    """Slow (four worker processes): the default suite runs the command end to end in
    test_bench.py and the medians and ratios here in-process."""
    proc = cerebtorch("bench", "--json", "--noise", "sensory", "--batch-sizes", "2", "--trials", "1", "--warmup", "0",
                      "--threads", "auto,1", "--repeat", "2")
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["noise"] == "sensory" and report["repeat"] == 2
    assert [(r["B"], r["threads_requested"]) for r in report["results"]] == [(2, "auto"), (2, "1")]
    for r in report["results"]:
        assert "error" not in r, r
        assert r["case"] == "sensory" and r["threads"] == 1 and len(r["runs_ms_per_trial"]) == 2
    assert set(report["relative_to_best"]["2"]) == {"auto", "1"}


def test_bench_rejects_a_bad_thread_list():
    proc = cerebtorch("bench", "--threads", "1,x")
    assert proc.returncode == 2 and "--threads" in proc.stderr
