"""geometry.odometry: one differential-drive step, both heading rules."""

from __future__ import annotations

import math

import pytest

from geometry.odometry import HeadingRule, OdometryStep, diff_drive_step, metres_per_count


def test_metres_per_count_of_the_p2dx():
    # 0.195 m wheel, 19.7:1 gearbox, 500-count encoder: 9850 counts per wheel turn
    got = metres_per_count(wheel_diameter=0.195, gear_ratio=19.7, counts_per_rev=500)
    assert got == pytest.approx(math.pi * 0.195 / 9850.0)


@pytest.mark.parametrize("rule", list(HeadingRule))
def test_straight(rule):
    step = diff_drive_step(1.0, 2.0, math.pi / 2, 0.1, 0.1, wheel_base=0.4, rule=rule)
    assert isinstance(step, OdometryStep)
    assert step.x == pytest.approx(1.0)
    assert step.y == pytest.approx(2.1)
    assert step.theta == pytest.approx(math.pi / 2)
    assert step.travel == pytest.approx(0.1)


@pytest.mark.parametrize("rule", list(HeadingRule))
def test_turn_in_place_moves_nothing(rule):
    step = diff_drive_step(0.5, -0.5, 0.0, -0.1, 0.1, wheel_base=0.4, rule=rule)
    assert (step.x, step.y) == (0.5, -0.5)
    assert step.theta == pytest.approx(0.5)
    assert step.travel == 0.0


def test_arc_after_and_midpoint():
    # dU = (0.3 + 0.1) / 2 = 0.2 m, dtheta = (0.3 - 0.1) / 0.4 = 0.5 rad
    after = diff_drive_step(0.0, 0.0, 0.0, 0.1, 0.3, wheel_base=0.4)
    assert after == pytest.approx((0.2 * math.cos(0.5), 0.2 * math.sin(0.5), 0.5, 0.2))
    mid = diff_drive_step(0.0, 0.0, 0.0, 0.1, 0.3, wheel_base=0.4, rule=HeadingRule.MIDPOINT)
    assert mid == pytest.approx((0.2 * math.cos(0.25), 0.2 * math.sin(0.25), 0.5, 0.2))


def test_reversing_travel_is_negative():
    step = diff_drive_step(0.0, 0.0, 0.0, -0.2, -0.2, wheel_base=0.4)
    assert step.travel == pytest.approx(-0.2)
    assert step.x == pytest.approx(-0.2)


def test_heading_is_not_wrapped():
    step = diff_drive_step(0.0, 0.0, 3.0, -0.1, 0.1, wheel_base=0.4)
    assert step.theta == pytest.approx(3.5)


def test_midpoint_is_exact_on_a_circle_in_the_limit():
    # a quarter circle of radius 1 driven in many small steps ends near (1, 1)
    n, base = 2000, 0.4
    ds = (math.pi / 2) / n
    d_l, d_r = ds * (1 - base / 2), ds * (1 + base / 2)
    for rule in HeadingRule:
        x = y = th = 0.0
        for _ in range(n):
            x, y, th, _ = diff_drive_step(x, y, th, d_l, d_r, wheel_base=base, rule=rule)
        assert th == pytest.approx(math.pi / 2)
        assert (x, y) == pytest.approx((1.0, 1.0), abs=1e-3)
