"""geometry.free_space: free distance of a disc straight ahead and along an arc."""

from __future__ import annotations

import math

import numpy as np
import pytest

from geometry.free_space import arc_free_distance, forward_free_distance


def test_forward_point_dead_ahead():
    assert forward_free_distance(np.array([[1.0, 0.0]]), half_width=0.3) == pytest.approx(0.7)


def test_forward_point_off_centre_touches_the_disc_edge():
    # 1 - sqrt(0.3^2 - 0.2^2)
    got = forward_free_distance(np.array([[1.0, 0.2]]), half_width=0.3)
    assert got == pytest.approx(1.0 - math.sqrt(0.05))


def test_forward_nearest_of_several():
    pts = np.array([[2.0, 0.0], [1.5, 0.1], [0.8, 0.5], [-0.5, 0.0]])
    # (0.8, 0.5) is outside the corridor, (-0.5, 0) behind: (1.5, 0.1) is the nearest
    expect = 1.5 - math.sqrt(0.09 - 0.01)
    assert forward_free_distance(pts, half_width=0.3) == pytest.approx(expect)


@pytest.mark.parametrize("pts", [np.zeros((0, 2)), [[1.0, 0.3]], [[1.0, -0.5]], [[-0.4, 0.0]]])
def test_forward_nothing_ahead_is_inf(pts):
    assert forward_free_distance(np.asarray(pts, dtype=float), half_width=0.3) == math.inf


def test_forward_point_inside_the_disc_is_zero():
    assert forward_free_distance(np.array([[0.1, 0.0]]), half_width=0.3) == 0.0
    assert forward_free_distance(np.array([[-0.2, 0.1]]), half_width=0.3) == 0.0


def test_forward_accepts_flat_lists():
    assert forward_free_distance([1.0, 0.0], half_width=0.3) == pytest.approx(0.7)


def test_arc_straight_is_the_forward_distance_in_steps():
    # forward: 1 - sqrt(0.1^2 - 0.05^2) = 0.9134; the first sample past it is 0.92,
    # so the arc returns the one before, 0.90
    pts = np.array([[1.0, 0.05]])
    assert forward_free_distance(pts, half_width=0.1) == pytest.approx(1.0 - math.sqrt(0.0075))
    got = arc_free_distance(pts, half_width=0.1, curvature=0.0, horizon=2.0)
    assert got == pytest.approx(0.90)


def test_arc_point_on_the_circle():
    # curvature 1: the centre runs on the unit circle through the origin, centre (0, 1).
    # A point on it at arc length 1 is within 0.1 of the sample at s once the chord
    # 2 sin(|s - 1| / 2) < 0.1, i.e. |s - 1| < 0.10004: first at s = 0.90, so 0.88.
    p = np.array([[math.sin(1.0), 1.0 - math.cos(1.0)]])
    assert arc_free_distance(p, half_width=0.1, curvature=1.0, horizon=2.0) == pytest.approx(0.88)
    # turning the other way never comes near it
    assert arc_free_distance(p, half_width=0.1, curvature=-1.0, horizon=2.0) == 2.0
    # straight ahead misses it too (y = 0.46 > 0.1)
    assert forward_free_distance(p, half_width=0.1) == math.inf


def test_arc_nothing_or_far_is_the_horizon():
    assert arc_free_distance(np.zeros((0, 2)), half_width=0.2, curvature=0.5, horizon=1.0) == 1.0
    far = np.array([[5.0, 0.0]])
    assert arc_free_distance(far, half_width=0.2, curvature=0.0, horizon=1.0) == 1.0


def test_arc_blocked_at_the_first_sample_is_zero():
    pts = np.array([[0.05, 0.0]])
    assert arc_free_distance(pts, half_width=0.2, curvature=1.0, horizon=1.0) == 0.0


def test_arc_step_sets_the_quantum():
    # samples 0.1, 0.2, ...; the first within 0.1 of x = 1.05 is 1.0, so 0.9
    pts = np.array([[1.05, 0.0]])
    got = arc_free_distance(pts, half_width=0.1, curvature=0.0, horizon=2.0, step=0.1)
    assert got == pytest.approx(0.9)
