"""Ballistics and target judgement against closed-form projectile motion and edge cases."""

import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from cerebtorch.physics import FlightToWall, Outcome, TargetParams, classify, flight_to_wall, outcome_names

G = 9.81


def _launch(speed, angle_rad, x0=0.0, y0=0.0):
    pos = torch.tensor([x0, y0], dtype=torch.float64)
    vel = torch.tensor([speed * math.cos(angle_rad), speed * math.sin(angle_rad)], dtype=torch.float64)
    return pos, vel


@pytest.mark.parametrize("angle_deg", [15.0, 45.0, 60.0, 80.0])
def test_flat_ground_range_and_time_of_flight(angle_deg):
    v, phi = 9.0, math.radians(angle_deg)
    pos, vel = _launch(v, phi)
    flight = flight_to_wall(pos, vel, wall_distance_m=100.0)
    assert not flight.reaches_wall
    assert flight.landing_x_m.item() == pytest.approx(v**2 * math.sin(2 * phi) / G, rel=1e-12)
    assert flight.time_to_wall_s.item() == pytest.approx(2 * v * math.sin(phi) / G, rel=1e-12)  # time to ground


def test_apex_height_at_wall_placed_under_the_apex():
    v, phi = 12.0, math.radians(50.0)
    pos, vel = _launch(v, phi)
    apex_x = v**2 * math.sin(2 * phi) / (2 * G)
    flight = flight_to_wall(pos, vel, wall_distance_m=apex_x)
    assert flight.reaches_wall
    assert flight.height_at_wall_m.item() == pytest.approx((v * math.sin(phi)) ** 2 / (2 * G), rel=1e-12)
    assert flight.time_to_wall_s.item() == pytest.approx(v * math.sin(phi) / G, rel=1e-12)


def test_horizontal_release_from_height():
    y0, vx = 2.0, 10.0
    flight = flight_to_wall(torch.tensor([0.0, y0], dtype=torch.float64), torch.tensor([vx, 0.0], dtype=torch.float64))
    t_fall = math.sqrt(2 * y0 / G)
    assert flight.landing_x_m.item() == pytest.approx(vx * t_fall)
    assert flight.reaches_wall  # 10 m/s * 0.64 s > 5 m
    assert flight.height_at_wall_m.item() == pytest.approx(y0 - 0.5 * G * (5.0 / vx) ** 2)


def test_release_behind_the_pivot_flies_the_extra_distance():
    pos, vel = _launch(10.0, math.radians(45.0), x0=-0.5, y0=0.3)
    flight = flight_to_wall(pos, vel)
    t = 5.5 / vel[0].item()
    assert flight.time_to_wall_s.item() == pytest.approx(t)
    assert flight.height_at_wall_m.item() == pytest.approx(0.3 + vel[1].item() * t - 0.5 * G * t * t)


EDGE_CASES = {
    "vertical": ([0.0, 0.5], [0.0, 5.0]),
    "zero_speed": ([0.0, 0.5], [0.0, 0.0]),
    "zero_speed_on_ground": ([0.0, 0.0], [0.0, 0.0]),
    "away": ([-0.3, 0.4], [-3.0, 2.0]),
    "short": ([-0.5, 0.0], [1.0, 1.0]),
    "horizontal_on_ground": ([0.0, 0.0], [10.0, 0.0]),
    "tiny_vx": ([0.0, 0.5], [1e-30, 1.0]),
}


@pytest.mark.parametrize("name", list(EDGE_CASES))
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_edge_cases_finite_values_and_gradients(name, dtype):
    p, v = EDGE_CASES[name]
    pos = torch.tensor(p, dtype=dtype, requires_grad=True)
    vel = torch.tensor(v, dtype=dtype, requires_grad=True)
    flight = flight_to_wall(pos, vel)
    for field in ("time_to_wall_s", "height_at_wall_m", "parabola_height_at_wall_m", "landing_x_m"):
        value = getattr(flight, field)
        assert torch.isfinite(value).all(), field
        (g_pos, g_vel) = torch.autograd.grad(value, (pos, vel), allow_unused=True, materialize_grads=True,
                                              retain_graph=True)
        assert torch.isfinite(g_pos).all() and torch.isfinite(g_vel).all(), field
    expected = {"vertical": Outcome.AWAY, "zero_speed": Outcome.AWAY, "zero_speed_on_ground": Outcome.AWAY,
                "away": Outcome.AWAY, "short": Outcome.SHORT, "horizontal_on_ground": Outcome.SHORT,
                "tiny_vx": Outcome.SHORT}[name]
    assert classify(flight, 3.0, 0.25).item() == expected
    assert not flight.reaches_wall and flight.height_at_wall_m.item() == 0.0


def test_vertical_release_time_is_time_to_ground():
    flight = flight_to_wall(torch.tensor([0.0, 0.5], dtype=torch.float64), torch.tensor([0.0, 5.0], dtype=torch.float64))
    assert flight.time_to_wall_s.item() == pytest.approx((5.0 + math.sqrt(25.0 + 2 * G * 0.5)) / G)


def test_classify_hit_high_low_and_edges_inclusive():
    target = TargetParams()
    heights = torch.tensor([2.5, target.bottom_m, 3.0, target.top_m, 3.5], dtype=torch.float64)
    n = heights.numel()
    flight = FlightToWall(
        reaches_wall=torch.ones(n, dtype=torch.bool), time_to_wall_s=torch.ones(n, dtype=torch.float64),
        height_at_wall_m=heights, parabola_height_at_wall_m=heights, landing_x_m=torch.full((n,), 9.0),
        heading_to_wall=torch.ones(n, dtype=torch.bool),
    )
    codes = classify(flight, target.height_m, target.radius_m)
    assert codes.dtype == torch.int64
    assert codes.tolist() == [Outcome.TOO_LOW, Outcome.HIT, Outcome.HIT, Outcome.HIT, Outcome.TOO_HIGH]
    # per-learner windows broadcast: (2, 1) half-widths against (n,) throws
    wide = classify(flight, 3.0, torch.tensor([[0.25], [1.0]], dtype=torch.float64))
    assert wide.shape == (2, n) and (wide[1] == Outcome.HIT).all()
    assert outcome_names() == ["hit", "too_high", "too_low", "short", "away"]


def test_target_params_validation_and_edges():
    t = TargetParams()
    assert (t.radius_m, t.top_m, t.bottom_m) == (0.25, 3.25, 2.75)
    for field in ("distance_m", "height_m", "diameter_m"):
        with pytest.raises(ValueError, match=field):
            TargetParams(**{field: -1.0})


def test_batched_flight_equals_loop_and_float32_agrees():
    gen = torch.Generator().manual_seed(0)
    pos = torch.rand(50, 2, generator=gen, dtype=torch.float64) * torch.tensor([1.0, 0.5], dtype=torch.float64) - 0.5
    vel = torch.randn(50, 2, generator=gen, dtype=torch.float64) * 8
    batched = flight_to_wall(pos, vel)
    for b in range(50):
        single = flight_to_wall(pos[b], vel[b])
        for got, want in zip(batched, single):
            assert torch.equal(got[b], want)
    f32 = flight_to_wall(pos.float(), vel.float())
    assert torch.equal(f32.reaches_wall, batched.reaches_wall)
    torch.testing.assert_close(f32.landing_x_m.double(), batched.landing_x_m, rtol=1e-5, atol=1e-5)


@settings(max_examples=60, deadline=None)
@given(
    x0=st.floats(-0.5, 0.5), y0=st.floats(0.0, 0.5),
    speed=st.floats(0.0, 30.0), angle=st.floats(-math.pi, math.pi),
)
def test_height_at_wall_lies_on_the_trajectory(x0, y0, speed, angle):
    pos = torch.tensor([x0, y0], dtype=torch.float64)
    vel = torch.tensor([speed * math.cos(angle), speed * math.sin(angle)], dtype=torch.float64)
    f = flight_to_wall(pos, vel)
    t = f.time_to_wall_s.item()
    x_t = x0 + vel[0].item() * t
    y_t = y0 + vel[1].item() * t - 0.5 * G * t * t
    if f.reaches_wall:
        assert x_t == pytest.approx(5.0, abs=1e-9) and y_t == pytest.approx(f.height_at_wall_m.item(), abs=1e-9)
        assert y_t >= -1e-9
    else:  # time to the ground: the ball is on the ground there, in front of the wall or going away
        assert y_t == pytest.approx(0.0, abs=1e-7) and f.height_at_wall_m.item() == 0.0


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_hits_is_classify_equal_to_hit(dtype):
    """``hits`` answers ``classify(...) == HIT`` from the same comparisons: on the window's edges
    (one ulp inside and outside), NaN and infinite heights, throws that did not reach the wall,
    Python-float and per-learner tensor windows, both dtypes."""
    from cerebtorch.physics import hits
    g = torch.Generator().manual_seed(11)
    n = 4000
    centre, half = 3.0, 0.25
    top, bottom = torch.tensor(centre + half, dtype=dtype), torch.tensor(centre - half, dtype=dtype)
    edges = torch.stack([top, bottom, torch.nextafter(top, top + 1), torch.nextafter(top, top - 1),
                         torch.nextafter(bottom, bottom + 1), torch.nextafter(bottom, bottom - 1)])
    h = torch.cat([2.0 + 2.0 * torch.rand(n, generator=g, dtype=dtype), edges,
                   torch.tensor([float("nan"), float("inf"), -float("inf")], dtype=dtype)])
    m = h.numel()
    reaches = torch.rand(m, generator=g) < 0.8
    reaches[-9:] = True
    flight = FlightToWall(reaches_wall=reaches, time_to_wall_s=torch.ones(m, dtype=dtype), height_at_wall_m=h,
                          parabola_height_at_wall_m=h, landing_x_m=torch.full((m,), 9.0, dtype=dtype),
                          heading_to_wall=torch.rand(m, generator=g) < 0.5)
    windows = (0.5 * torch.rand(m, generator=g, dtype=torch.float64)).to(dtype)
    for c, w in ((centre, half), (torch.full((m,), centre, dtype=dtype), windows), (centre, windows[:, None])):
        expected = classify(flight, c, w) == int(Outcome.HIT)
        got = hits(flight, c, w)
        assert got.dtype == torch.bool and got.shape == expected.shape and torch.equal(got, expected)
    assert hits(flight, centre, half)[-3].item()     # NaN height that reached the wall: a hit in classify too


def test_without_gravity_the_ball_flies_a_straight_line():
    """g = 0: up or level reaches the wall on the line y0 + vy (D - x0) / vx; thrown down, it lands
    where the line meets the ground, at t = y0 / -vy, and does not reach a wall beyond that."""
    position = torch.tensor([[0.0, 1.0], [0.0, 1.0], [0.0, 1.0]], dtype=torch.float64)
    velocity = torch.tensor([[2.0, 1.0], [2.0, 0.0], [2.0, -1.0]], dtype=torch.float64)
    flight = flight_to_wall(position, velocity, 5.0, gravity_m_s2=0.0)
    assert flight.reaches_wall.tolist() == [True, True, False]
    torch.testing.assert_close(flight.height_at_wall_m, torch.tensor([3.5, 1.0, 0.0], dtype=torch.float64))
    torch.testing.assert_close(flight.time_to_wall_s, torch.tensor([2.5, 2.5, 1.0], dtype=torch.float64))
