"""The benchmark command runs and reports (the reference network's fast path == its eager path is
tested in test_reference.py).

No timing is asserted: speed is measured by ``cerebtorch bench``, never tested.
"""

from __future__ import annotations

import json

import torch

from cerebtorch.bench import reference as ref
from inprocess import cerebtorch


def test_bench_json_runs_and_has_the_keys():
    proc = cerebtorch("bench", "--json", "--batch-sizes", "1,2", "--trials", "2", "--warmup", "0")
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)              # exactly one JSON object on stdout
    assert {"device", "torch", "threads", "results"} <= set(report)
    assert [r["B"] for r in report["results"]] == [1, 2]
    for r in report["results"]:
        assert "error" not in r, r
        for key in ("ms_per_trial", "learner_trials_per_s", "peak_mem_mb"):
            assert isinstance(r[key], float) and r[key] > 0, (key, r)


def test_bench_rejects_bad_batch_sizes():
    proc = cerebtorch("bench", "--batch-sizes", "0,x")
    assert proc.returncode == 2 and "--batch-sizes" in proc.stderr


def test_poisson_events_have_the_rate():
    params = ref.ReferenceParams()
    ptr, index = ref.poisson_events(params, ref.trial_seeds(2, torch.Generator().manual_seed(0)))
    n = params.n_inputs * params.n_steps * 2
    assert ptr.shape == (2 * params.n_steps + 1,) and ptr[-1] == index.shape[0]
    assert abs(index.shape[0] / n - params.p_spike) < 5 * (params.p_spike / n) ** 0.5
    assert index.min() >= 0 and index.max() < params.n_inputs


def test_peers_report_missing_peers_and_carry_on():
    from cerebtorch.bench.peers import format_peers, run_peers

    peers = run_peers([1], trials=1, eager_max_b=0)
    assert peers["ms_per_learner_trial"]["cerebtorch (event-driven, numba)"][1] > 0
    text = format_peers(peers)
    for name, err in peers["errors"].items():    # e.g. Brian2 absent from the default venv
        assert name in text and err in text
