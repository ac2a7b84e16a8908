"""Free distance of a disc among obstacle points: straight ahead and along an arc.

The robot is a disc of radius ``half_width`` [m] at the origin of its ``base`` frame
(REP-103: x forward, y left), heading along +x. Obstacles are points (N, 2) [m] in that
frame. Used by the reactive layer's speed governor and by RADIC's range guard.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["arc_free_distance", "forward_free_distance"]


def forward_free_distance(points: np.ndarray, *, half_width: float) -> float:
    """Distance [m] the disc of radius ``half_width`` [m] can drive straight ahead.

    A point (x, y) [m] with ``|y| < half_width`` ahead of the robot is touched once the
    centre has advanced ``x - sqrt(half_width**2 - y**2)``. Returns ``inf`` if nothing
    is ahead (no points, or none in the corridor); 0 if a point is already inside the
    disc. ``points`` is anything of N x 2 numbers (reshaped to (N, 2)).
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if pts.shape[0] == 0:
        return math.inf
    x, y = pts[:, 0], pts[:, 1]
    sel = (np.abs(y) < half_width) & (x > -half_width)
    if not np.any(sel):
        return math.inf
    free = x[sel] - np.sqrt(half_width * half_width - y[sel] ** 2)
    return float(max(0.0, free.min()))


def arc_free_distance(
    points: np.ndarray, *, half_width: float, curvature: float, horizon: float,
    step: float = 0.02,
) -> float:
    """Distance [m] the disc of radius ``half_width`` [m] can travel on an arc, up to
    ``horizon`` [m].

    The arc starts at the robot heading straight ahead and has ``curvature`` [1/m]
    (w / v; positive turns left; below 1e-6 in magnitude it is a straight line). The
    centre's path is sampled every ``step`` [m]; the result is the last sample before
    the first one whose disc holds a point (so a multiple of ``step``, 0 when the first
    sample is blocked), or ``horizon`` if nothing is touched within it.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if pts.shape[0] == 0:
        return horizon
    # Only points that could be reached within the horizon matter.
    near = pts[np.hypot(pts[:, 0], pts[:, 1]) <= horizon + 2 * half_width]
    if near.shape[0] == 0:
        return horizon
    s = np.arange(step, horizon + step / 2, step)
    if abs(curvature) < 1e-6:
        cx, cy = s, np.zeros_like(s)
    else:
        cx = np.sin(curvature * s) / curvature
        cy = (1.0 - np.cos(curvature * s)) / curvature
    d2 = (near[None, :, 0] - cx[:, None]) ** 2 + (near[None, :, 1] - cy[:, None]) ** 2
    hit = np.flatnonzero((d2 < half_width * half_width).any(axis=1))
    if hit.size == 0:
        return horizon
    return float(s[hit[0]] - step)
