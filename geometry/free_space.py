"""Free distance of a disc among obstacle points: straight ahead and along an arc.

The robot is a disc of radius ``half_width`` [m] at the origin of its ``base`` frame
(REP-103: x forward, y left), heading along +x. Obstacles are points (N, 2) [m] in that
frame. Used by the reactive layer's speed governor and by RADIC's range guard.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np

__all__ = ["FreeSpace", "arc_free_distance", "forward_free_distance"]


def _as_points(points: Any) -> np.ndarray:
    """``points`` as a float (N, 2) array (the array itself when it already is one)."""
    if (
        type(points) is np.ndarray
        and points.dtype == np.float64
        and points.ndim == 2
        and points.shape[1] == 2
    ):
        return points
    return np.asarray(points, dtype=float).reshape(-1, 2)


def forward_free_distance(points: np.ndarray, *, half_width: float) -> float:
    """Distance [m] the disc of radius ``half_width`` [m] can drive straight ahead.

    A point (x, y) [m] with ``|y| < half_width`` ahead of the robot is touched once the
    centre has advanced ``x - sqrt(half_width**2 - y**2)``. Returns ``inf`` if nothing
    is ahead (no points, or none in the corridor); 0 if a point is already inside the
    disc. ``points`` is anything of N x 2 numbers (reshaped to (N, 2)).
    """
    pts = _as_points(points)
    if pts.shape[0] == 0:
        return math.inf
    x, y = pts[:, 0], pts[:, 1]
    sel = (np.abs(y) < half_width) & (x > -half_width)
    ys = y[sel]
    if ys.shape[0] == 0:
        return math.inf
    free = x[sel] - np.sqrt(half_width * half_width - ys * ys)
    return float(max(0.0, free.min()))


def arc_free_distance(
    points: np.ndarray,
    *,
    half_width: float,
    curvature: float,
    horizon: float,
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
    pts = _as_points(points)
    if pts.shape[0] == 0:
        return horizon
    return _arc_among(_reachable(pts, half_width, horizon), half_width, curvature, horizon, step)


def _reachable(pts: np.ndarray, half_width: float, horizon: float) -> np.ndarray:
    """The points (N, 2) [m] that could be reached within ``horizon`` [m]."""
    return pts[np.hypot(pts[:, 0], pts[:, 1]) <= horizon + 2 * half_width]


@functools.lru_cache(maxsize=16)
def _samples(step: float, horizon: float) -> np.ndarray:
    """Arc lengths [m] of the centre's samples (read-only; shared between calls)."""
    s = np.arange(step, horizon + step / 2, step)
    s.flags.writeable = False
    return s


def _arc_among(
    near: np.ndarray, half_width: float, curvature: float, horizon: float, step: float
) -> float:
    """:func:`arc_free_distance` among ``near``, the points :func:`_reachable` keeps."""
    if near.shape[0] == 0:
        return horizon
    s = _samples(step, horizon)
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


class FreeSpace:
    """The free distances of the disc of radius ``half_width`` [m] among one fixed set of
    ``points`` (N, 2) [m], for a caller that asks about the same points several times
    (a range guard between two scans): what depends on the points alone (the forward
    free distance, the points within reach of an arc) is computed once, on first use.
    The results are those of :func:`forward_free_distance` and
    :func:`arc_free_distance`. ``points`` must not be changed afterwards.
    """

    __slots__ = ("_forward", "_nearest", "_reach", "half_width", "points")

    def __init__(self, points: np.ndarray, *, half_width: float) -> None:
        self.points = _as_points(points)
        self.half_width = half_width
        self._forward: float | None = None
        self._nearest: float | None = None
        self._reach: dict[float, np.ndarray] = {}

    def nearest(self) -> float:
        """The distance [m] of the point nearest the origin (inf without points)."""
        d = self._nearest
        if d is None:
            p = self.points
            d2 = np.einsum("ij,ij->i", p, p)
            d = self._nearest = math.sqrt(float(d2.min())) if d2.size else math.inf
        return d

    def forward(self) -> float:
        """:func:`forward_free_distance` of the points [m]."""
        f = self._forward
        if f is None:
            f = self._forward = forward_free_distance(self.points, half_width=self.half_width)
        return f

    def toward(self, c: float, s: float) -> float:
        """:func:`forward_free_distance` [m] of the disc driving straight along the unit
        direction (c, s) (cos, sin of its bearing in the base frame) instead of +x."""
        p = self.points
        if p.shape[0] == 0:
            return math.inf
        rot = np.empty_like(p)
        np.multiply(p[:, 0], c, out=rot[:, 0])
        rot[:, 0] += s * p[:, 1]
        np.multiply(p[:, 1], c, out=rot[:, 1])
        rot[:, 1] -= s * p[:, 0]
        return forward_free_distance(rot, half_width=self.half_width)

    def arc(
        self, *, curvature: float, horizon: float, step: float = 0.02, reach: float | None = None
    ) -> float:
        """:func:`arc_free_distance` of the points [m].

        ``reach`` [m] (at least ``horizon``; default ``horizon``): the horizon whose
        reachable points are kept between calls, for a caller whose horizons vary below
        one bound (the result is the same: a larger set of candidates holds every point
        ``horizon`` could reach)."""
        if self.points.shape[0] == 0:
            return horizon
        if self.nearest() >= horizon + self.half_width:
            return horizon  # no sample's disc (centre within horizon of the origin) holds one
        key = horizon if reach is None or reach < horizon else reach
        near = self._reach.get(key)
        if near is None:
            near = self._reach[key] = _reachable(self.points, self.half_width, key)
        return _arc_among(near, self.half_width, curvature, horizon, step)
