"""The exact good release window against the paper, a brute-force grid, and its own edges."""

import math

import pytest
import torch

from cerebtorch.physics import (
    Outcome,
    TargetParams,
    classify,
    good_window,
    release_state,
    state_space_good_region,
    throw_from_release,
    window_sweep,
)

PEAK_ALPHA = 30 * 0.95**10  # 17.96 1/s


@pytest.fixture(scope="module")
def sweep():
    return window_sweep()


def test_release_state_convention():
    pos, vel, theta, theta_dot = release_state(torch.tensor(0.0, dtype=torch.float64), 30.0)
    # top of the swing: tip straight above the pivot, moving forward (+x) at L θ̇
    torch.testing.assert_close(pos, torch.tensor([0.0, 0.5], dtype=torch.float64), atol=1e-15, rtol=0)
    torch.testing.assert_close(vel, torch.tensor([0.5 * 15 * math.pi, 0.0], dtype=torch.float64), atol=1e-12, rtol=0)


def test_window_at_alpha_30_is_under_4_ms():
    w = good_window(30.0)
    assert 0.0 < w.width_ms < 4.0
    assert w.width_ms == pytest.approx(1e3 * sum(b - a for a, b in w.intervals_s))


def test_width_peaks_between_14_and_17_ms_for_alpha_17_to_19(sweep):
    widths = [w.width_ms for w in sweep]
    alphas = [w.alpha_per_s for w in sweep]
    assert len(sweep) == 15 and alphas[0] == 30.0
    k = max(range(len(widths)), key=widths.__getitem__)
    assert 17.0 <= alphas[k] <= 19.0 and 14.0 <= widths[k] <= 17.0
    assert all(a < b for a, b in zip(widths[:k], widths[1 : k + 1]))  # widens as the gain is lowered


def _brute_force(alpha, dt_s=1e-6):
    t = torch.arange(-0.25, 0.25, dt_s, dtype=torch.float64)
    target = TargetParams()
    hit = classify(throw_from_release(t, alpha), target.height_m, target.radius_m) == Outcome.HIT
    return t, hit


@pytest.mark.parametrize("alpha", [30.0, PEAK_ALPHA])
def test_exact_window_agrees_with_brute_force_grid(alpha):
    dt = 1e-6
    w = good_window(alpha)
    t, hit = _brute_force(alpha, dt)
    inside = torch.zeros_like(hit)
    near_edge = torch.zeros_like(hit)
    for a, b in w.intervals_s:
        inside |= (t >= a) & (t <= b)
        near_edge |= ((t - a).abs() <= dt) | ((t - b).abs() <= dt)
    assert torch.equal(inside[~near_edge], hit[~near_edge])
    assert abs(hit.sum().item() * dt - w.width_s) <= 2 * len(w.intervals_s) * dt


@pytest.mark.parametrize("alpha", [30.0, PEAK_ALPHA, 17.064])
def test_interval_ends_are_edge_crossings(alpha):
    target = TargetParams()
    w = good_window(alpha)
    assert w.intervals_s
    for a, b in w.intervals_s:
        for t_end in (a, b):
            f = throw_from_release(torch.tensor(t_end, dtype=torch.float64), alpha)
            h = f.parabola_height_at_wall_m.item()
            on_edge = min(abs(h - target.top_m), abs(h - target.bottom_m)) < 1e-6
            on_reach = abs(f.landing_x_m.item() - target.distance_m) < 1e-6
            assert on_edge or on_reach, (t_end, h)


def test_grazing_window_found_when_the_top_is_barely_reached():
    # target top placed 1 mm under the highest crossing: a narrow pair of roots around the apex
    from cerebtorch.physics.window import max_height_at_wall

    h_max = max_height_at_wall(PEAK_ALPHA)
    target = TargetParams(height_m=h_max - 0.25 + 1e-3)
    w = good_window(PEAK_ALPHA, target)
    h_top_edge = TargetParams(height_m=h_max - 0.25 - 1e-3)
    w2 = good_window(PEAK_ALPHA, h_top_edge)  # top 1 mm under the apex: too-high gap splits the window
    assert len(w.intervals_s) == 1 and len(w2.intervals_s) == 2
    assert w2.width_s < w.width_s


def test_state_space_region_contains_the_trajectory_hits():
    alpha = PEAK_ALPHA
    w = good_window(alpha)
    t_mid = torch.tensor([0.5 * (a + b) for a, b in w.intervals_s], dtype=torch.float64)
    _, _, theta, theta_dot = release_state(t_mid, alpha)
    region = state_space_good_region(theta, theta_dot)  # (n, n)
    assert region.diagonal().all()
    outside = release_state(torch.tensor([-0.2], dtype=torch.float64), alpha)
    assert not state_space_good_region(outside[2], outside[3]).any()
