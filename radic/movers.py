"""Moving obstacles in the laser's view, tracked and kept out of the robot's way.

The reactive layer and the range guard see where obstacles are, not where they go, and the
laser covers only the half-plane ahead: a box crossing the route that reaches the robot
from the side or from behind is not seen when it hits (measured on the generated clutter
worlds: every contact with a shuttling box came from 104-130 degrees off the heading).
:class:`MoverWatch` notices such a box while it is in view, and keeps predicting it for a
while after it leaves the view.

**Detection: space seen free is now taken.** A point of the current scan is a mover's if,
seen from where the robot was ``baseline`` s earlier, it lies more than ``margin`` [m]
nearer than what that older scan saw along the same bearing (the least of three
neighbouring beams). Static obstacles never do this, whatever the robot's own motion, and
a surface that comes out from behind a nearer one lies beyond what was seen, not before
it. Only points within ``watch_range`` [m] count (far points carry dead reckoning's
heading error the most).

**Tracking.** The mover points of a scan are linked into clusters (``link`` [m]); each
cluster of at least ``min_points`` points moves the nearest track whose prediction is
within ``gate`` [m], else starts one. A track's velocity is the least-squares fit of its
sightings over the last ``fit_window`` s. A track not seen is predicted at constant
velocity: it is dropped when a scan shows its predicted place free (the mover stopped or
turned back) or after ``keep`` s.

**Avoidance.** :meth:`MoverWatch.repulsion` is a vector (base frame, the potential field's
units) pushing the robot away from the nearest point of each confirmed mover's sweep over
the next ``horizon`` s, with length ``gain``·(1 - d/``radius``) within ``radius`` [m]. Its
side is the robot's own side of the sweep, so the robot leaves the lane the way it is
nearer to.

Pure: no bus, no wall clock; times are sim-time stamps.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

__all__ = ["MoverConfig", "MoverTrack", "MoverWatch"]


@dataclass(frozen=True)
class MoverConfig:
    """Parameters: ``baseline`` [s] between the scans compared; ``margin`` [m] how much
    nearer than seen free a point must be; ``watch_range`` [m] farthest point used;
    ``link`` [m] cluster linking distance; ``min_points`` [1] per cluster; ``gate`` [m]
    largest prediction error a track is moved by; ``fit_window`` [s] of sightings the
    velocity is fitted to; ``edge`` [rad] at either edge of the scan not used for
    detection; ``keep`` [s] a track lives unseen; ``min_speed`` [m/s] and
    ``min_hits`` [1] for a track to count as a mover; ``horizon`` [s] of the predicted
    sweep; ``radius`` [m] and ``gain`` [1] of the repulsion; ``body`` [m] how far behind
    its leading face a mover's sweep starts (about a box's size)."""

    baseline: float = 1.0
    margin: float = 0.06
    watch_range: float = 3.0
    link: float = 0.35
    min_points: int = 2
    gate: float = 0.5
    fit_window: float = 1.0
    edge: float = 0.25
    keep: float = 6.0
    min_speed: float = 0.04
    min_hits: int = 3
    horizon: float = 3.0
    radius: float = 0.9
    gain: float = 8.0
    body: float = 0.4

    def __post_init__(self) -> None:
        """Refuse values that make no sense (ValueError naming the field)."""
        for name in (
            "baseline",
            "margin",
            "watch_range",
            "link",
            "gate",
            "keep",
            "radius",
            "fit_window",
        ):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"MoverConfig.{name} must be a positive number, got {v!r}")
        for name in ("min_speed", "horizon", "gain", "body", "edge"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ValueError(f"MoverConfig.{name} must be >= 0, got {v!r}")
        for name in ("min_points", "min_hits"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"MoverConfig.{name} must be an integer >= 1, got {v!r}")


@dataclass
class MoverTrack:
    """One moving obstacle: centroid (x, y) [m, odom frame] of its newly taken points at
    sim time ``t`` [s], velocity (vx, vy) [m/s], ``hits`` [1] scans it was seen in."""

    x: float
    y: float
    t: float
    vx: float = 0.0
    vy: float = 0.0
    hits: int = 1
    past: deque[tuple[float, float, float]] = field(default_factory=deque)
    """(t [s], x, y [m]) of the recent sightings, for the velocity fit."""

    def at(self, t: float) -> tuple[float, float]:
        """Predicted centroid [m, odom frame] at sim time t [s] (constant velocity)."""
        dt = t - self.t
        return self.x + self.vx * dt, self.y + self.vy * dt


@dataclass
class _Scan:
    t: float
    x: float
    y: float
    theta: float
    ranges: np.ndarray  # [m], beyond range_max (or not finite) -> range_max


class MoverWatch:
    """Detects and tracks moving obstacles from laser scans (see the module docstring)."""

    def __init__(self, config: MoverConfig | None = None) -> None:
        """``config``: the parameters (defaults when None)."""
        self.config = config or MoverConfig()
        self.tracks: list[MoverTrack] = []
        self._history: deque[_Scan] = deque()
        self.detections = 0
        """Scans in which mover points were found (a counter for status and tests)."""

    def observe(
        self,
        t: float,
        pose: tuple[float, float, float],
        ranges: np.ndarray,
        angle_min: float,
        angle_increment: float,
        range_max: float,
    ) -> None:
        """One laser scan at sim time t [s], taken at ``pose`` (x [m], y [m], theta [rad],
        odom frame): ``ranges`` [m] per beam from ``angle_min`` [rad] by
        ``angle_increment`` [rad] (base frame), ``range_max`` [m]."""
        cfg = self.config
        r = np.asarray(ranges, dtype=float)
        r = np.where(np.isfinite(r) & (r < range_max), r, range_max)
        x, y, th = pose
        hist = self._history
        if hist and hist[-1].t > t:
            hist.clear()  # the clock went back: older scans are of another run
        while len(hist) >= 2 and t - hist[1].t >= cfg.baseline:
            hist.popleft()
        ref = None
        # the newest scan at least baseline old, unless a gap made it much older
        if hist and cfg.baseline <= t - hist[0].t <= 2.0 * cfg.baseline + 0.5:
            ref = hist[0]
        scan = _Scan(t, x, y, th, r)
        hist.append(scan)
        self._expire(t)
        if angle_increment <= 0.0:
            return
        seen: set[int] = set()
        if ref is not None and r.size == ref.ranges.size:
            seen = self._track(t, self._taken(ref, scan, angle_min, angle_increment, range_max))
        self._see_through(scan, angle_min, angle_increment, seen)

    def _see_through(self, scan: _Scan, angle_min: float, inc: float, seen: set[int]) -> None:
        """Drop the tracks not seen in this scan whose predicted place it shows free (the
        beams there reach twice ``margin`` beyond it): the mover stopped, turned back or was
        never one. A track predicted out of view is kept (until ``keep``)."""
        cfg = self.config
        t, x, y, th, r = scan.t, scan.x, scan.y, scan.theta, scan.ranges
        n = r.size
        keep = []
        for tr in self.tracks:
            if id(tr) not in seen:
                px, py = tr.at(t)
                d = math.hypot(px - x, py - y)
                b = (math.atan2(py - y, px - x) - th - angle_min + math.pi) % (2.0 * math.pi)
                j = round((b - math.pi) / inc)
                if (
                    d < cfg.watch_range
                    and 0 <= j < n
                    and r[max(0, j - 1) : j + 2].min() > d + 2.0 * cfg.margin
                ):
                    continue
            keep.append(tr)
        self.tracks = keep

    def _taken(
        self, ref: _Scan, scan: _Scan, angle_min: float, inc: float, range_max: float
    ) -> np.ndarray:
        """Points (M, 2) [m, odom frame] of ``scan`` in space ``ref`` saw free."""
        cfg = self.config
        x, y, th, r = scan.x, scan.y, scan.theta, scan.ranges
        n = r.size
        rel = angle_min + inc * np.arange(n)
        a = rel + th
        # Beams near the edges of the view see a mover only in part as it enters or leaves,
        # which would drag its centroid (and velocity) along the edge.
        near = (
            (r < min(range_max, cfg.watch_range))
            & (rel >= rel[0] + cfg.edge)
            & (rel <= rel[-1] - cfg.edge)
        )
        if not near.any():
            return np.zeros((0, 2))
        px = x + r[near] * np.cos(a[near])
        py = y + r[near] * np.sin(a[near])
        dx, dy = px - ref.x, py - ref.y
        d = np.hypot(dx, dy)
        b = np.arctan2(dy, dx) - ref.theta - angle_min
        b = (b + math.pi) % (2.0 * math.pi) - math.pi  # angle_min + b in [-pi, pi)
        j = np.rint(b / inc).astype(int)
        ok = (j >= 0) & (j < n)
        jl, jr = np.clip(j - 1, 0, n - 1), np.clip(j + 1, 0, n - 1)
        jc = np.clip(j, 0, n - 1)
        seen = np.minimum(np.minimum(ref.ranges[jl], ref.ranges[jc]), ref.ranges[jr])
        taken = ok & (d < seen - cfg.margin)
        return np.column_stack([px[taken], py[taken]])

    def _track(self, t: float, pts: np.ndarray) -> set[int]:
        """Move or start tracks with the clusters of ``pts``; the ids of those moved."""
        cfg = self.config
        seen: set[int] = set()
        if pts.shape[0] < cfg.min_points:
            return seen
        self.detections += 1
        for c in _clusters(pts, cfg.link, cfg.min_points):
            best, best_d = None, cfg.gate
            for tr in self.tracks:
                px, py = tr.at(t)
                dd = math.hypot(c[0] - px, c[1] - py)
                if dd < best_d:
                    best, best_d = tr, dd
            if best is None:
                tr = MoverTrack(c[0], c[1], t)
                tr.past.append((t, c[0], c[1]))
                self.tracks.append(tr)
                seen.add(id(tr))
                continue
            best.x, best.y, best.t = c[0], c[1], t
            best.hits += 1
            past = best.past
            past.append((t, c[0], c[1]))
            while past and t - past[0][0] > cfg.fit_window:
                past.popleft()
            best.vx, best.vy = _velocity(past)
            seen.add(id(best))
        return seen

    def _expire(self, t: float) -> None:
        keep = self.config.keep
        self.tracks = [tr for tr in self.tracks if 0.0 <= t - tr.t <= keep]

    def movers(self) -> list[MoverTrack]:
        """The confirmed tracks: seen in ``min_hits`` scans, faster than ``min_speed``."""
        cfg = self.config
        return [
            tr
            for tr in self.tracks
            if tr.hits >= cfg.min_hits and math.hypot(tr.vx, tr.vy) >= cfg.min_speed
        ]

    def repulsion(
        self, t: float, pose: tuple[float, float, float], side: float = 1.0
    ) -> tuple[float, float]:
        """The push (x, y) [base frame, the field's units] away from every confirmed
        mover's sweep from now (sim time t [s]) to ``horizon`` s ahead, the robot at
        ``pose`` (x [m], y [m], theta [rad], odom frame). ``side`` (+1 left, -1 right of
        the mover's motion) breaks the tie when the robot is on the sweep's line."""
        cfg = self.config
        x, y, th = pose
        fx = fy = 0.0
        for tr in self.movers():
            ax, ay = tr.at(t)
            speed = math.hypot(tr.vx, tr.vy)
            # from a body length behind the taken points (they are its leading face)
            ax -= tr.vx / speed * cfg.body
            ay -= tr.vy / speed * cfg.body
            ux = tr.vx * cfg.horizon + tr.vx / speed * cfg.body
            uy = tr.vy * cfg.horizon + tr.vy / speed * cfg.body
            seg2 = ux * ux + uy * uy
            s = 0.0 if seg2 <= 1e-12 else max(0.0, min(1.0, ((x - ax) * ux + (y - ay) * uy) / seg2))
            cx, cy = ax + s * ux, ay + s * uy
            ex, ey = x - cx, y - cy
            d = math.hypot(ex, ey)
            if d >= cfg.radius:
                continue
            cross = ux * (y - ay) - uy * (x - ax)
            if d <= 1e-3 or abs(cross) <= 1e-9:
                # on the sweep's line: square to it, on the robot's side (else ``side``)
                n = math.sqrt(seg2) or 1.0
                sgn = side if abs(cross) <= 1e-9 else math.copysign(1.0, cross)
                ex, ey = -uy / n * sgn, ux / n * sgn
            else:
                ex, ey = ex / d, ey / d
            m = cfg.gain * (1.0 - d / cfg.radius)
            fx += m * ex
            fy += m * ey
        c, s_ = math.cos(th), math.sin(th)
        return c * fx + s_ * fy, -s_ * fx + c * fy


def _velocity(past: deque[tuple[float, float, float]]) -> tuple[float, float]:
    """Least-squares velocity [m/s] of sightings (t [s], x, y [m]); 0 with fewer than two
    distinct times."""
    if len(past) < 2:
        return 0.0, 0.0
    a = np.asarray(past, dtype=float)
    tt = a[:, 0] - a[:, 0].mean()
    den = float(tt @ tt)
    if den <= 1e-12:
        return 0.0, 0.0
    return float(tt @ a[:, 1]) / den, float(tt @ a[:, 2]) / den


def _clusters(pts: np.ndarray, link: float, min_points: int) -> list[tuple[float, float]]:
    """Centroids of the groups of ``pts`` (M, 2) linked by steps of at most ``link`` [m]
    (single linkage), of at least ``min_points`` points each."""
    m = pts.shape[0]
    label = np.full(m, -1)
    out = []
    for i in range(m):
        if label[i] >= 0:
            continue
        label[i] = i
        stack, members = [i], [i]
        while stack:
            k = stack.pop()
            d = np.hypot(pts[:, 0] - pts[k, 0], pts[:, 1] - pts[k, 1])
            new = np.flatnonzero((d <= link) & (label < 0))
            label[new] = i
            stack.extend(new.tolist())
            members.extend(new.tolist())
        if len(members) >= min_points:
            c = pts[members].mean(axis=0)
            out.append((float(c[0]), float(c[1])))
    return out
