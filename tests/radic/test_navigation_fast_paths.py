"""The navigator's shortcuts (cached beam directions, clear_of's early exit, the cached
free space of the fresh range points) give exactly the plain computations' results."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radic.dead_reckoning import WheelGeometry
from radic.navigation import (
    NavConfig,
    NavigationRadic,
    clear_of,
    free_ratio,
    guarded_cmd,
    scan_points,
)


def plain_scan_points(ranges, angle_min, angle_increment, range_max):
    r = np.asarray(ranges, dtype=float)
    a = angle_min + angle_increment * np.arange(r.size)
    keep = np.isfinite(r) & (r < range_max)
    return np.column_stack((r[keep] * np.cos(a[keep]), r[keep] * np.sin(a[keep])))


@pytest.mark.parametrize("seed", range(10))
def test_scan_points_equal_the_plain_conversion(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(0, 400))
    r = rng.uniform(0.0, 10.0, n)
    r[rng.random(n) < 0.1] = np.nan
    r[rng.random(n) < 0.1] = np.inf
    args = (float(rng.uniform(-3.0, 0.0)), float(rng.uniform(0.001, 0.05)), 8.0)
    for _ in range(2):
        got, want = scan_points(list(r), *args), plain_scan_points(list(r), *args)
        assert got.shape == want.shape and np.array_equal(got, want)


def test_clear_of_early_exit_only_when_no_point_is_near():
    # a point just inside the trigger distance still moves the goal; one just outside
    # does not
    for d, moved in ((0.3 - 1e-12, True), (0.3, False), (0.3 + 1e-12, False)):
        pts = np.array([[1.0 + d, 0.0]])
        got = clear_of(1.0, 0.0, pts, 0.3, 0.45, 0.6)
        assert (got != (1.0, 0.0)) == moved
    assert clear_of(1.0, 0.0, np.zeros((0, 2)), 0.3, 0.45, 0.6) == (1.0, 0.0)
    assert clear_of(1.0, 0.0, np.array([[np.nan, 0.0]]), 0.3, 0.45, 0.6) == (1.0, 0.0)


def test_cached_fresh_points_follow_new_readings_and_age():
    cfg = NavConfig()
    nav = NavigationRadic(config=cfg, geometry=WheelGeometry(), start_pose=(0.0, 0.0, 0.0))
    assert nav._fresh_points(0.0) == (None, None, (-math.pi, math.pi))
    a = np.array([[0.5, 0.0]])
    nav.on_ranges(0.0, "laser", a, (-1.0, 1.0))
    a[0, 0] = 5.0  # the navigator keeps its own copy
    pts, goal_pts, fov = nav._fresh_points(0.1)
    assert pts[0, 0] == 0.5 and goal_pts is pts and fov == (-1.0, 1.0)
    assert nav._fresh_points(0.2)[0] is pts
    q = free_ratio(pts, cfg, space=nav._fresh_cache[2])
    assert q == free_ratio(pts, cfg)
    assert guarded_cmd(0.2, 0.5, -0.5, pts, cfg, space=nav._fresh_cache[2]) == guarded_cmd(
        0.2, 0.5, -0.5, pts, cfg
    )
    nav.on_ranges(0.2, "sonar", np.array([[2.0, 0.0]]))
    pts, goal_pts, _ = nav._fresh_points(0.3)
    assert pts.shape == (2, 2) and goal_pts[0, 0] == 0.5
    pts, goal_pts, fov = nav._fresh_points(0.5)  # the laser is stale now
    assert pts[0, 0] == 2.0 and goal_pts is pts and fov == (-math.pi, math.pi)
    nav.forget_ranges("sonar")
    assert nav._fresh_points(0.5)[0] is None
