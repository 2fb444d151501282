"""Same config and seed => identical trials.csv; B learners with seeds s..s+B-1 in one batch =>
the same per-learner rows as B = 1 runs with seeds s, s+1 (the real entry point, tiny config)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from inprocess import TINY, fit


@pytest.mark.timeout(400)
def test_repeat_run_is_identical_and_batch_equals_single_learner_runs(tiny_run: Path, tmp_path: Path):
    runs = {"repeat": fit("--config", TINY, "--run.root", str(tmp_path), "--run.name", "repeat",
                          "--run.figures", "false")}
    for seed in (0, 1):
        runs[f"b1_seed{seed}"] = fit("--config", TINY, "--run.root", str(tmp_path), "--run.name", f"b1_seed{seed}",
                                     "--model.n_learners", "1", "--model.seed", str(seed), "--run.figures", "false")
    for name, ran in runs.items():
        assert ran.returncode == 0, (name, ran.stderr[-3000:])
    batch = (tiny_run / "trials.csv").read_bytes()
    assert (tmp_path / "repeat" / "version_0" / "trials.csv").read_bytes() == batch
    together = pd.read_csv(tiny_run / "trials.csv", dtype=str)
    for seed in (0, 1):
        alone = pd.read_csv(tmp_path / f"b1_seed{seed}" / "version_0" / "trials.csv", dtype=str)
        mine = together[together.learner == str(seed)].drop(columns="learner").reset_index(drop=True)
        pd.testing.assert_frame_equal(mine, alone.drop(columns="learner").reset_index(drop=True))
