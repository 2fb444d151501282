"""The comparison's set (configs -> labels and observes), its paths, and its measures of what a
learner learned, on hand-made inputs with known answers."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import torch

from cerebtorch.analysis.comparison import release_cell, release_vs_window, trials_to_criterion
from cerebtorch.physics.target import TargetParams
from cerebtorch.physics.window import good_window
from cerebtorch.studies.compare import find_checkout, main, read_model, read_models
from cerebtorch.validation import ConfigError
from conftest import ROOT

CONFIG = """{header}model:
  config:
    learner:
      class_path: {learner}
"""


def write(folder, name, learner, header=""):
    path = folder / f"{name}.yaml"
    path.write_text(CONFIG.format(header=header, learner=learner))
    return path


def test_a_config_gives_its_label_and_its_learners_observes(tmp_path):
    m = read_model(write(tmp_path, "mine", "cerebtorch.learners.surrogate_cf.SurrogateCfParams",
                         "# label: my spiking learner\n# more prose\n"))
    assert (m.name, m.label, m.observes) == ("mine", "my spiking learner", ("cf_error", "too_high"))
    plain = read_model(write(tmp_path, "grad", "cerebtorch.learners.gradient.GradientParams"))
    assert plain.label == "grad"
    assert plain.observes == ("cf_error", "too_high", "height_at_wall_m", "window_centre_m")


def test_the_set_is_the_folders_configs_and_names_are_checked(tmp_path):
    write(tmp_path, "b", "cerebtorch.learners.reinforce.ReinforceParams")
    write(tmp_path, "a", "cerebtorch.learners.cerebellar.CerebellarParams")
    assert [m.name for m in read_models(tmp_path)] == ["a", "b"]
    with pytest.raises(ConfigError, match="--models.*'c'"):
        read_models(tmp_path, ["c"])
    with pytest.raises(ConfigError, match="--configs"):
        read_models(tmp_path / "empty")
    names = {m.name for m in read_models(ROOT / "configs" / "compare")}
    assert {"surrogate", "surrogate_cf", "cerebellum", "gradient", "reinforce"} <= names


def test_each_comparison_config_writes_its_run_under_its_own_name():
    """The study finds a model's run at runs/compare/<file stem>: two configs with one run.name
    would overwrite each other's runs."""
    import yaml

    for path in sorted((ROOT / "configs" / "compare").glob("*.yaml")):
        assert yaml.safe_load(path.read_text())["run"]["name"] == path.stem, path.name


def test_paths_default_to_the_checkout_only_inside_one(tmp_path, monkeypatch, capsys):
    assert find_checkout(ROOT / "cerebtorch" / "studies") == ROOT
    assert find_checkout(tmp_path) is None
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError, match="--configs is required outside a cerebtorch checkout"):
        main(["--report-only"])
    from cerebtorch.commands import main as console                # the console's one line, exit 2

    assert console(["compare", "--report-only"]) == 2
    assert capsys.readouterr().err.startswith("cerebtorch compare: --configs is required outside a cerebtorch checkout")


def test_trials_to_criterion_counts_the_trailing_window():
    hits = np.zeros((1, 200))
    hits[0, 29:] = 1.0                       # hits from trial 30 (1-based) on
    # the trailing 50 trials ending at trial n hold n - 29 hits: 25 first at n = 54
    assert trials_to_criterion(hits)[0] == 54


def frame(release_ms, alpha):
    n = len(release_ms)
    return pd.DataFrame({"learner": 0, "trial": np.arange(n), "release_time_ms": release_ms, "alpha_per_s": alpha})


def test_release_vs_window_places_releases_against_the_exact_window():
    two = good_window(20.95, TargetParams()).intervals_ms
    assert len(two) == 2                     # at this gain the window is two intervals
    (gap_lo, _), (_, gap_hi) = two
    between = release_vs_window(frame(np.full(100, 0.5 * (two[0][1] + two[1][0])), 20.95))
    assert between["inside"][0] == 0.0 and between["window_ms"][0] < gap_hi - gap_lo
    alpha = 18.0
    (lo, hi), = good_window(alpha, TargetParams()).intervals_ms
    centre = 0.5 * (lo + hi)
    inside = release_vs_window(frame(np.full(100, centre), alpha))
    assert inside["inside"][0] == 1.0 and inside["offset_ms"][0] == pytest.approx(0.0, abs=1e-9)
    late = release_vs_window(frame(np.r_[np.full(60, centre + 100.0), np.full(40, centre)], alpha))
    assert late["inside"][0] == pytest.approx(0.4)
    assert late["offset_ms"][0] == pytest.approx(100.0)
    assert late["window_ms"][0] == pytest.approx(hi - lo)


def test_release_cell_rates_in_and_out_of_the_window():
    t_ms = np.arange(-250.0, 250.0, 1.0)
    spikes = torch.zeros(2, 500, 1)
    spikes[0, 270:280:2, 0] = 1.0            # 5 spikes in 10 ms around +25 ms
    spikes[1, 100, 0] = 1.0                  # one spike at -150 ms
    snap = {"spikes": spikes, "dt_s": 1e-3, "w_exc_release": torch.tensor([[0.0, 1.0], [0.5, 0.25]])}
    cell = release_cell(snap, t_ms, [((20.0, 30.0),), ((20.0, 22.0), (28.0, 30.0))])
    assert cell["rate_inside_hz"][0] > 200 and cell["rate_outside_hz"][0] < 30
    assert cell["peak_offset_ms"][0] == pytest.approx(-1.0, abs=2.0)     # the burst's middle, 24 ms
    assert cell["peak_offset_ms"][1] == pytest.approx(-175.0)
    # a window of two intervals: the rate between them is outside
    gap = release_cell({**snap, "spikes": spikes[[0]]}, t_ms, [((20.0, 22.0), (28.0, 30.0))])
    assert gap["rate_inside_hz"][0] < cell["rate_inside_hz"][0]
    silent = release_cell({**snap, "spikes": torch.zeros(2, 500, 1)}, t_ms, [((20.0, 30.0),)] * 2)
    assert silent["silent"] == 2 and np.isnan(silent["peak_offset_ms"]).all()
    assert sorted(cell["w_exc"].tolist()) == [0.0, 0.25, 0.5, 1.0]
