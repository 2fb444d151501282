"""The two-link arm's window, against the single link and a brute-force grid."""

from __future__ import annotations

import torch

from cerebtorch.physics.arm import SerialArm
from cerebtorch.physics.ballistics import flight_to_wall
from cerebtorch.physics.swings import TwoLinkSwing
from cerebtorch.physics.target import Outcome, TargetParams, classify
from cerebtorch.physics.two_link import two_link_arm
from cerebtorch.physics.window import good_window, release_window, tip_release_state


def test_straight_elbow_throws_like_the_paper_link():
    """Elbow locked straight: the tip moves as the single 0.5 m link's, so the windows agree."""
    two = release_window(TwoLinkSwing(start_rad=0.0, end_rad=0.0), two_link_arm(), 30.0)
    one = good_window(30.0)
    assert len(two.intervals_s) == len(one.intervals_s) > 0
    for (a0, a1), (b0, b1) in zip(two.intervals_s, one.intervals_s):
        assert abs(a0 - b0) < 1e-9 and abs(a1 - b1) < 1e-9


def test_two_link_window_matches_a_brute_force_grid():
    swing, arm = TwoLinkSwing(start_rad=-1.2), two_link_arm()
    w = release_window(swing, arm, 25.0)
    assert w.width_ms > 0
    lo = min(t0 for t0, _ in w.intervals_s) - 0.002
    hi = max(t1 for _, t1 in w.intervals_s) + 0.002
    step = 1e-6
    t = torch.arange(lo, hi, step, dtype=torch.float64)
    pos, vel = tip_release_state(swing, SerialArm(arm), t, 25.0)
    hit = classify(flight_to_wall(pos, vel), 3.0, 0.25) == int(Outcome.HIT)
    assert abs(hit.double().sum().item() * step - w.width_s) < 4 * step * len(w.intervals_s)


def test_window_depends_on_the_target_height():
    swing, arm = TwoLinkSwing(), two_link_arm()
    assert release_window(swing, arm, 30.0, TargetParams(height_m=3.0)).intervals_s != \
        release_window(swing, arm, 30.0, TargetParams(height_m=2.0)).intervals_s
