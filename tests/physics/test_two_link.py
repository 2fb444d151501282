"""The two-link arm's swing and window, against the single link and a brute-force grid."""

from __future__ import annotations

import torch

from cerebtorch.physics.arm import SerialArm
from cerebtorch.physics.ballistics import flight_to_wall
from cerebtorch.physics.target import Outcome, TargetParams, classify
from cerebtorch.physics.two_link import TwoLinkSwing, two_link_arm, two_link_window
from cerebtorch.physics.window import good_window


def test_straight_elbow_throws_like_the_paper_link():
    """Elbow locked straight: the tip moves as the single 0.5 m link's, so the windows agree."""
    swing = TwoLinkSwing(alpha_per_s=30.0, elbow_start_rad=0.0, elbow_end_rad=0.0)
    two = two_link_window(swing)
    one = good_window(30.0)
    assert len(two.intervals_s) == len(one.intervals_s)
    for (a0, a1), (b0, b1) in zip(two.intervals_s, one.intervals_s):
        assert abs(a0 - b0) < 1e-9 and abs(a1 - b1) < 1e-9


def test_two_link_window_matches_a_brute_force_grid():
    swing = TwoLinkSwing()
    w = two_link_window(swing)
    assert w.width_ms > 0
    arm = SerialArm(two_link_arm())
    lo = min(t0 for t0, _ in w.intervals_s) - 0.002
    hi = max(t1 for _, t1 in w.intervals_s) + 0.002
    step = 1e-6
    t = torch.arange(lo, hi, step, dtype=torch.float64)
    pos, vel = swing.release_state(t, arm)
    hit = classify(flight_to_wall(pos, vel), 3.0, 0.25) == int(Outcome.HIT)
    assert abs(hit.double().sum().item() * step - w.width_s) < 4 * step * len(w.intervals_s)


def test_forward_dynamics_of_the_swing_torques_reproduces_the_swing():
    swing = TwoLinkSwing()
    arm = SerialArm(two_link_arm())
    t0, dt, n = -0.25, 0.001, 500
    q0, qd0, _ = swing.joints(torch.tensor([t0], dtype=torch.float64))
    tau = lambda t, q, qd: swing.torques(torch.as_tensor(t, dtype=torch.float64).expand(q.shape[:-1]), arm)
    q, _ = arm.rollout(q0, qd0, tau, dt, t0_s=t0, n_steps=n)
    expect, _, _ = swing.joints(t0 + dt * torch.arange(n + 1, dtype=torch.float64))
    assert (q[0] - expect).abs().max() < 1e-4


def test_window_depends_on_the_target_height():
    swing = TwoLinkSwing()
    assert two_link_window(swing, TargetParams(height_m=3.0)).intervals_s != \
        two_link_window(swing, TargetParams(height_m=2.0)).intervals_s
