"""Dead reckoning (§4.3.1) on constructed tick sequences."""

from __future__ import annotations

import math

import pytest

from radic.dead_reckoning import DeadReckoning, WheelGeometry

GEOM = WheelGeometry(
    wheel_diameter_left=0.2,
    wheel_diameter_right=0.2,
    gear_ratio_left=2.0,
    gear_ratio_right=2.0,
    counts_per_rev=500,
    wheel_base=0.4,
)
C = math.pi * 0.2 / (2.0 * 500)  # c_m [m per count]


def test_conversion_factor_is_pi_d_over_n_ce():
    assert GEOM.c_m_left == pytest.approx(C)
    g = WheelGeometry(
        wheel_diameter_left=0.1,
        wheel_diameter_right=0.3,
        counts_per_rev=100,
        gear_ratio_left=1.0,
        gear_ratio_right=4.0,
    )
    assert g.c_m_left == pytest.approx(math.pi * 0.1 / 100)
    assert g.c_m_right == pytest.approx(math.pi * 0.3 / (4.0 * 100))


def test_defaults_match_the_simulated_pioneer():
    from sim.robot import RobotParams

    p = RobotParams()
    expected = math.pi * p.wheel_diameter / (p.gear_ratio * p.counts_per_rev)
    assert WheelGeometry().c_m_left == pytest.approx(expected)


def test_first_reading_is_the_reference():
    dr = DeadReckoning(geometry=GEOM)
    p = dr.update(3.0, 123456, -987)
    assert (p.t, p.x, p.y, p.theta) == (3.0, 0.0, 0.0, 0.0)
    p = dr.update(3.1, 123456, -987)
    assert (p.x, p.y, p.theta) == (0.0, 0.0, 0.0)


def test_straight_line():
    dr = DeadReckoning(geometry=GEOM)
    dr.update(0.0, 0, 0)
    n = round(1.0 / C)
    for k in range(1, 11):
        p = dr.update(0.1 * k, k * n // 10, k * n // 10)
    assert p.x == pytest.approx(n * C)
    assert p.y == pytest.approx(0.0)
    assert p.theta == pytest.approx(0.0)


def test_in_place_turn():
    dr = DeadReckoning(geometry=GEOM)
    dr.update(0.0, 0, 0)
    # a quarter turn CCW: each wheel travels d * (pi/2) / 2
    ticks = round(0.4 * (math.pi / 2) / 2 / C)
    for k in range(1, 21):
        p = dr.update(0.1 * k, -k * ticks // 20, k * ticks // 20)
    assert p.theta == pytest.approx(2 * ticks * C / 0.4)
    assert p.theta == pytest.approx(math.pi / 2, abs=1e-3)
    assert math.hypot(p.x, p.y) == pytest.approx(0.0, abs=1e-12)


def test_arc_follows_the_paper_sums():
    dr = DeadReckoning(geometry=GEOM)
    dr.update(0.0, 0, 0)
    x = y = th = 0.0
    left = right = 0
    for k in range(1, 200):
        left += 40
        right += 60
        p = dr.update(0.05 * k, left, right)
        du = (60 * C + 40 * C) / 2
        th += (60 * C - 40 * C) / 0.4
        x += du * math.cos(th)
        y += du * math.sin(th)
    assert (p.x, p.y, p.theta) == pytest.approx((x, y, th))
    # and close to the exact circle of radius R = d/2 * (r+l)/(r-l)
    radius = 0.4 / 2 * (100 / 20)
    assert math.hypot(p.x - 0.0, p.y - radius) == pytest.approx(radius, rel=2e-3)


def test_geometry_from_params_and_round_trip():
    g = WheelGeometry.from_params(
        {
            "wheel_diameter": 0.195,
            "wheel_base": 0.33,
            "counts_per_rev": 500,
            "gear_ratio": 19.7,
            "max_speed": 1.2,
        }
    )
    assert g.gear_ratio_left == g.gear_ratio_right == 19.7
    assert WheelGeometry.from_dict(g.to_dict()) == g
    with pytest.raises(ValueError, match="wheel_base"):
        WheelGeometry(wheel_base=0.0)


def test_implausible_readings_are_refused_and_counted():
    dr = DeadReckoning(geometry=GEOM)
    dr.update(0.0, 0, 0)
    good = dr.update(0.1, 100, 100)
    assert dr.update(0.2, 2**62, 2**62) == good  # a counter glitch
    assert dr.update(-5.0, 200, 200) == good  # time going back (more than max_rewind)
    assert dr.rejected == 2 and "time went back" in dr.last_rejection
    after = dr.update(0.3, 300, 300)  # the next sane reading continues from the last good one
    assert after.x == pytest.approx(good.x * 3)


def test_a_simulator_rewind_rolls_the_pose_back():
    # A restarted simulator resumes 0.25 s back: clock and counts step back together.
    dr = DeadReckoning(geometry=GEOM)
    dr.update(0.0, 0, 0)
    for k in range(1, 11):
        dr.update(0.1 * k, 100 * k, 120 * k)  # an arc
    at_075 = DeadReckoning(geometry=GEOM)
    at_075.update(0.0, 0, 0)
    for k in range(1, 8):
        at_075.update(0.1 * k, 100 * k, 120 * k)
    before = dr.pose
    p = dr.update(0.7, 700, 840)  # the simulator is back at t = 0.7
    truth = at_075.pose
    assert dr.rejected == 0 and p.t == 0.7
    assert p.theta == pytest.approx(truth.theta)  # the heading is exact
    # the position to within a tenth of the rewound travel (one chord for three arcs)
    rewound = math.hypot(before.x - truth.x, before.y - truth.y)
    assert math.hypot(p.x - truth.x, p.y - truth.y) < 0.1 * rewound
