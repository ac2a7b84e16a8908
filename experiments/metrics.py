"""Run metrics from ground truth and process accounting (pure; no I/O, no wall clock).

All positions are map-frame metres, times sim-time seconds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

Point = tuple[float, float]


def path_length(xy: Sequence[Point] | np.ndarray) -> float:
    """Length [m] of the polyline through ``xy``."""
    arr = np.asarray(xy, dtype=float).reshape(-1, 2)
    if len(arr) < 2:
        return 0.0
    return float(np.hypot(*np.diff(arr, axis=0).T).sum())


def distance_to_polyline(
    xy: Sequence[Point] | np.ndarray, polyline: Sequence[Point] | np.ndarray
) -> np.ndarray:
    """Distance [m] from each point of ``xy`` to the nearest point of ``polyline``."""
    pts = np.asarray(xy, dtype=float).reshape(-1, 2)
    line = np.asarray(polyline, dtype=float).reshape(-1, 2)
    if len(line) == 0:
        raise ValueError("polyline needs at least one point")
    if len(line) == 1:
        return np.hypot(*(pts - line[0]).T)
    a, b = line[:-1], line[1:]
    ab = b - a
    denom = (ab**2).sum(axis=1)
    denom[denom == 0] = 1.0
    # (points, segments) projections clamped onto each segment
    ap = pts[:, None, :] - a[None, :, :]
    s = np.clip((ap * ab[None]).sum(axis=2) / denom[None], 0.0, 1.0)
    nearest = a[None] + s[..., None] * ab[None]
    return np.hypot(*(pts[:, None, :] - nearest).transpose(2, 0, 1)).min(axis=1)


def cross_track_error(
    xy: Sequence[Point] | np.ndarray, polyline: Sequence[Point] | np.ndarray
) -> tuple[float, float]:
    """RMS and maximum distance [m] of a trajectory from the ideal polyline."""
    d = distance_to_polyline(xy, polyline)
    if d.size == 0:
        return 0.0, 0.0
    return float(np.sqrt((d**2).mean())), float(d.max())


def points_reached_in_order(
    xy: Sequence[Point] | np.ndarray, points: Sequence[Point], epsilon: float
) -> int:
    """How many plan points the trajectory passed within ``epsilon`` [m] of, in order.

    This is the ground-truth referee: point i counts only after points 0..i-1 have. The
    robot moves between the samples (10 Hz: 2 cm apart at 0.2 m/s), so a point's
    distance is taken to the segment between two successive samples, not only to the
    samples: a robot passing 0.149 m from a point between two samples 0.151 m from it
    passed within 0.15 m.
    """
    pts = np.asarray(xy, dtype=float).reshape(-1, 2)
    k, n = 0, len(points)
    if pts.shape[0] == 0:
        return 0
    segments = zip(pts, pts[1:], strict=False) if pts.shape[0] > 1 else [(pts[0], pts[0])]
    for a, b in segments:
        while k < n and _segment_distance(points[k], a, b) < epsilon:
            k += 1
    return k


def _segment_distance(p: Point, a: np.ndarray, b: np.ndarray) -> float:
    """Distance [m] from point p to the segment a-b."""
    ax, ay, bx, by = float(a[0]), float(a[1]), float(b[0]), float(b[1])
    dx, dy = bx - ax, by - ay
    n2 = dx * dx + dy * dy
    u = 0.0 if n2 <= 0.0 else max(0.0, min(1.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / n2))
    return math.hypot(p[0] - ax - u * dx, p[1] - ay - u * dy)


def cpu_percent(cpu_seconds: float, sim_seconds: float) -> float:
    """CPU load [%] as the paper's tables report it: CPU seconds per sim second, times 100.

    Because both numerator and denominator are counted in sim time, the figure does not depend
    on how fast the simulator runs relative to the wall clock (as long as no process is
    starved).
    """
    if sim_seconds <= 0:
        raise ValueError(f"sim_seconds must be positive, got {sim_seconds}")
    if cpu_seconds < 0:
        raise ValueError(f"cpu_seconds must be >= 0, got {cpu_seconds}")
    return 100.0 * cpu_seconds / sim_seconds


def cpu_series(samples: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
    """Per-interval CPU load [%] from cumulative (sim time [s], CPU seconds) samples."""
    out = []
    for (t0, c0), (t1, c1) in zip(samples, samples[1:], strict=False):
        if t1 > t0:
            out.append((t1, 100.0 * max(0.0, c1 - c0) / (t1 - t0)))
    return out


COMMON_GOAL_M = 0.5
"""Radius [m] of the goal region both navigators' times are also measured to: they stop at
different tolerances (RADIC at the task's epsilon, 0.15 m; the CARMEN-style baseline at its
goal_size, 0.4 m), so their times to stop compare different distances; this one does not."""


def time_to_region(
    trajectory: Sequence[Sequence[float]], t_motion: float, goal: Point, radius: float
) -> float:
    """Sim time [s] from ``t_motion`` until the first ``trajectory`` row (t [s], x, y [m],
    ...) within ``radius`` [m] of ``goal``; NaN if none is."""
    gx, gy = float(goal[0]), float(goal[1])
    for row in trajectory:
        if math.hypot(float(row[1]) - gx, float(row[2]) - gy) <= radius:
            return max(0.0, float(row[0]) - float(t_motion))
    return math.nan


def end_point_error(xy: Sequence[Point] | np.ndarray, goal: Point) -> float:
    """Distance [m] from the trajectory's last point to ``goal``."""
    pts = np.asarray(xy, dtype=float).reshape(-1, 2)
    if len(pts) == 0:
        raise ValueError("empty trajectory")
    return float(math.dist(pts[-1], goal))


def localization_error(
    estimates: Sequence[tuple[float, float, float]] | np.ndarray,
    truth: Sequence[tuple[float, float, float]] | np.ndarray,
) -> float:
    """Mean distance [m] between pose estimates and the ground truth at their times.

    Both are (t, x, y) rows, ``truth`` sorted by time. Each estimate at time t is compared
    with the first truth sample at or after t (the last sample if none is that late).
    """
    est = np.asarray(estimates, dtype=float).reshape(-1, 3)
    tru = np.asarray(truth, dtype=float).reshape(-1, 3)
    if len(est) == 0 or len(tru) == 0:
        raise ValueError("localization_error needs estimates and truth")
    i = np.clip(np.searchsorted(tru[:, 0], est[:, 0]), 0, len(tru) - 1)
    return float(np.hypot(*(est[:, 1:] - tru[i, 1:]).T).mean())


def median_and_range(values: Sequence[float]) -> tuple[float, float, float]:
    """Median, minimum and maximum of ``values`` (NaNs ignored; all NaN gives NaNs)."""
    arr = np.asarray([v for v in values if v is not None], dtype=float)
    arr = arr[np.isfinite(arr)]
    if arr.size == 0:
        return math.nan, math.nan, math.nan
    return float(np.median(arr)), float(arr.min()), float(arr.max())
