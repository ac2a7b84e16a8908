"""geometry.free_space.FreeSpace gives exactly the functions' results."""

from __future__ import annotations

import numpy as np
import pytest

from geometry.free_space import FreeSpace, arc_free_distance, forward_free_distance


@pytest.mark.parametrize("seed", range(20))
def test_free_space_matches_the_functions_exactly(seed):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-2.0, 2.0, size=(int(rng.integers(0, 60)), 2))
    space = FreeSpace(pts, half_width=0.34)
    for _ in range(2):  # the second round uses what the first cached
        assert space.forward() == forward_free_distance(pts, half_width=0.34)
        for k in (0.0, 1e-7, 0.5, -1.3, 4.0):
            for horizon in (0.7, 1.5):
                want = arc_free_distance(pts, half_width=0.34, curvature=k, horizon=horizon)
                assert space.arc(curvature=k, horizon=horizon) == want
                # candidates kept for a larger horizon give the same answer
                assert space.arc(curvature=k, horizon=horizon, reach=2.0) == want


def test_free_space_accepts_what_the_functions_accept():
    assert FreeSpace([1.0, 0.0], half_width=0.3).forward() == pytest.approx(0.7)
    assert FreeSpace(np.zeros((0, 2)), half_width=0.3).arc(curvature=1.0, horizon=1.0) == 1.0


def test_nearest_is_the_smallest_distance_from_the_origin():
    rng = np.random.default_rng(3)
    pts = rng.uniform(-2.0, 2.0, size=(50, 2))
    space = FreeSpace(pts, half_width=0.34)
    assert space.nearest() == pytest.approx(float(np.hypot(pts[:, 0], pts[:, 1]).min()))
    assert space.nearest() == space.nearest()  # cached, same answer
    assert FreeSpace([[3.0, -4.0]], half_width=0.3).nearest() == pytest.approx(5.0)
    assert FreeSpace(np.zeros((0, 2)), half_width=0.3).nearest() == float("inf")


@pytest.mark.parametrize("seed", range(10))
def test_toward_is_the_forward_distance_along_a_bearing(seed):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-2.0, 2.0, size=(int(rng.integers(0, 60)), 2))
    space = FreeSpace(pts, half_width=0.34)
    assert space.toward(1.0, 0.0) == forward_free_distance(pts, half_width=0.34)
    b = float(rng.uniform(-np.pi, np.pi))
    c, s = np.cos(b), np.sin(b)
    rot = np.column_stack([c * pts[:, 0] + s * pts[:, 1], -s * pts[:, 0] + c * pts[:, 1]])
    assert space.toward(c, s) == pytest.approx(forward_free_distance(rot, half_width=0.34))
