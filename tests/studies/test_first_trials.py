"""The first-trials study runs each rule through the executor and reports what the rules do at
the first kept throw: the paper's one-shot rule and the self-timed rule concentrate the next
distribution on it, the matched rule does not; its figure has a curve per rule and panel."""

from __future__ import annotations

import json

import numpy as np

from cerebtorch.studies import first_trials


def test_a_short_study_reports_each_rule_and_draws_its_figure(tmp_path):
    assert first_trials.main(["--out", str(tmp_path), "--learners", "4", "--trials", "30"]) == 0
    report = json.loads((tmp_path / "first_trials.json").read_text())
    rules = report["rules"]
    assert set(rules) == set(first_trials.RULES)
    assert all(r["trial0_max_over_min"] == 1.0 for r in rules.values())       # uniform before any learning
    mass = {name: r["mass_near_first_kept_next_trial"] for name, r in rules.items()}
    uniform = 11 / 500
    assert mass["paper"] > 0.5 and mass["self_timed"] > 0.5 and mass["matched"] < 2 * uniform, mass
    assert rules["paper"]["excitability_trial0"] == 0.0                     # the paper's rule has none
    assert (tmp_path / "first_trials.png").stat().st_size > 10_000


def test_quartiles_of_a_known_matrix():
    curves = {key: np.arange(12, dtype=float).reshape(3, 4) for key, _ in first_trials.PANELS}
    q = first_trials.quartiles(curves)
    np.testing.assert_allclose(q["window_m"][1], [1.5, 5.5, 9.5])            # median over the 4 learners per trial
    np.testing.assert_allclose(q["hit"][1], [1.5, 3.5, 5.5])                 # trailing means of 1, 2, 3 trials
