"""Replication measures against hand-made inputs with known answers."""

from __future__ import annotations

import numpy as np
import pandas as pd
import torch

from cerebtorch.analysis import metrics
from cerebtorch.analysis.figures import r_squared
from cerebtorch.runfiles.plots import smoothed_rate_hz
from cerebtorch.physics.target import TargetParams
from cerebtorch.physics.window import good_window


def test_r_squared_of_a_line_and_of_noise():
    x = np.linspace(0, 1, 200)
    assert r_squared(3 * x + 2, x) == 1.0
    rng = np.random.default_rng(0)
    assert r_squared(rng.normal(size=20000), rng.normal(size=20000)) < 1e-3


def test_smoothed_rate_of_a_regular_train_is_its_frequency():
    spikes = torch.zeros(1000)
    spikes[::10] = 1.0                                          # 100 Hz at dt = 1 ms
    rate = smoothed_rate_hz(spikes, 0.001, sigma_s=0.01)
    assert abs(rate[200:800].mean() - 100.0) < 0.5


def test_gain_reductions_and_per_learner_rates():
    df = pd.DataFrame({
        "learner": [0, 0, 0, 1, 1, 1], "trial": [0, 1, 2, 0, 1, 2],
        "gain_level": [0, 1, 1, 0, 0, 0], "too_high": [1, 0, 1, 0, 0, 0],
        "hit": [0, 1, 1, 0, 0, 1], "release_time_ms": [1.0, 2.0, 3.0, 5.0, 5.0, 5.0],
    })
    assert metrics.gain_reductions(df).tolist() == [2, 0]
    assert metrics.per_learner(df, 1, 2, "hit").tolist() == [1.0, 0.5]
    assert metrics.per_learner(df, 0, 2, "release_time_ms", "std").tolist() == [1.0, 0.0]
    np.testing.assert_allclose(metrics.final_alpha(df, 30.0, 0.95).to_numpy(), [30 * 0.95 ** 2, 30.0])


def test_spikes_near_window_counts_only_spikes_within_the_margin():
    target = TargetParams()
    t = torch.arange(-0.25, 0.25, 0.001, dtype=torch.float64)
    t0, t1 = good_window(30.0, target).intervals_s[-1]
    spikes = torch.zeros(1, t.shape[0], 2)
    inside = int(torch.argmin((t - 0.5 * (t0 + t1)).abs()))
    far = int(torch.argmin((t - 0.2).abs()))
    spikes[0, [inside, inside + 1, far], 0] = 1.0
    snap = {"t_s": t, "spikes": spikes, "alpha_per_s": torch.tensor([30.0])}
    np.testing.assert_allclose(metrics.release_spikes_near_window(snap, target), [2 / 3])
