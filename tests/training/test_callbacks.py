"""The logging callbacks through the real entry point: each callback's TensorBoard tags appear at
its own configured interval (read back from the event file), the checkpoint callback writes a
last.ckpt that a fresh module loads, and a callback that lives only in a test fixture directory
(selected by class_path from a YAML there) adds a scalar without any edit to cerebtorch."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from cerebtorch.training.cli import check_checkpoint
from cerebtorch.training.lit_module import ThrowingModule
from inprocess import ROOT, fit

EXTENSION = Path(__file__).parent / "extension"
if str(EXTENSION) not in sys.path:        # so that the YAML's class_path "extra_scalar...." imports
    sys.path.insert(0, str(EXTENSION))
N_TRIALS = 12


def every(n: int) -> list[int]:
    """Steps of a callback with interval ``n`` over the run: multiples of n, and the last trial."""
    return sorted({*range(n, N_TRIALS + 1, n), N_TRIALS})


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("extension")
    proc = fit("--config", str(EXTENSION / "tiny_extra_scalar.yaml"), "--run.root", str(root))
    assert proc.returncode == 0, proc.stderr[-3000:]
    return root / "extra_scalar" / "version_0"


@pytest.fixture(scope="module")
def events(run: Path) -> EventAccumulator:
    acc = EventAccumulator(str(run), size_guidance={"scalars": 0, "histograms": 0, "images": 0, "tensors": 0})
    acc.Reload()
    return acc


def steps(events: EventAccumulator, kind: str, tag: str) -> list[int]:
    return [e.step for e in getattr(events, kind)(tag)]


@pytest.mark.parametrize("kind, tags, interval", [
    ("Scalars", ("accuracy/hit_rate", "accuracy/window_hit_rate", "accuracy/too_high_rate", "accuracy/too_low_rate",
                 "accuracy/short_rate", "accuracy/away_rate", "window/half_width_m", "arm/gain_alpha_per_s", "arm/gain_level",
                 "release/time_mean_ms", "release/time_sd_ms", "pc/rate_hz/0_release"), 3),     # ThrowScalars
    ("Scalars", ("health/active_learners", "health/weight_min", "health/weight_max", "health/rss_mb",
                 "health/peak_rss_mb"), 4),                                                     # Health
    ("Histograms", ("weights/release_excitatory", "weights/release_inhibitory"), 5),            # WeightHistograms
    ("Images", ("figures/release_pc_rate", "figures/height_at_wall"), 8),                       # FigureImages
    # HParams: once, after the last trial (no placeholder at the start)
    ("Scalars", ("final/hit_rate_last100", "final/gain_alpha_per_s", "final/window_half_width_m"), None),
    ("Scalars", ("release/time_median_ms",), 4),                                                # the fixture's
])
def test_each_callback_logs_its_tags_at_its_own_interval(events, kind, tags, interval):
    for tag in tags:
        assert steps(events, kind, tag) == (every(interval) if interval else [N_TRIALS]), tag


def test_the_hyper_parameter_table_is_written(events):
    assert "_hparams_/session_start_info" in events.PluginTagToContent("hparams")


def test_scalars_agree_with_trials_csv(run: Path, events):
    """Independent expectation: the same aggregate computed from the rows the module wrote."""
    df = pd.read_csv(run / "trials.csv")
    for tag, column, how in (("accuracy/hit_rate", "hit", np.mean), ("release/time_mean_ms", "release_time_ms", np.mean),
                             ("release/time_median_ms", "release_time_ms", np.median)):
        last = 0
        for e in events.Scalars(tag):
            part = df[(df.trial >= last) & (df.trial < e.step)][column].to_numpy(dtype=float)
            assert e.value == pytest.approx(how(part), rel=1e-5, abs=1e-6), (tag, e.step)
            last = e.step
    assert [e.value for e in events.Scalars("health/active_learners")] == [2.0] * len(every(4))


def test_checkpoint_callback_writes_a_last_ckpt_a_fresh_module_loads(run: Path):
    path = run / "checkpoints" / "last.ckpt"
    module = ThrowingModule(n_learners=2, seed=0, n_trials=N_TRIALS)
    assert check_checkpoint(path, module) == N_TRIALS
    module.load_state_dict(torch.load(path, map_location="cpu", weights_only=False)["state_dict"])
    assert int(module.task.trial_count) == N_TRIALS
    assert not list(run.glob("checkpoints/*.tmp"))
    snaps = torch.load(run / "snapshots.pt", weights_only=False)
    assert list(snaps) == ["before", "during", "after"]
    assert [snaps[k]["trial"] for k in snaps] == [0, N_TRIALS // 2, N_TRIALS]


def test_no_callbacks_leave_only_the_trial_loop(tmp_path: Path):
    """The module alone writes trials.csv; everything else is a callback."""
    proc = fit("--config", str(ROOT / "configs" / "tiny.yaml"), "--run.root", str(tmp_path), "--model.n_trials", "3",
               "--trainer.callbacks", "[]")
    assert proc.returncode == 0, proc.stderr[-3000:]
    run = tmp_path / "tiny" / "version_0"
    assert len(pd.read_csv(run / "trials.csv")) == 2 * 3
    assert not (run / "checkpoints").exists() and not (run / "snapshots.pt").exists()
