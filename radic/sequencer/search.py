"""The seek step's search (§5.4, §6): find where the field detector reads the strongest
transmission, from its readings alone.

:class:`FieldSearch` is pure and works in the map frame. It is fed, once per update,
the sim time, the robot's pose and the field detector's reading there, and it answers
with the point the robot should drive to next (:attr:`FieldSearch.target`). It never
sees where the field points are: only (position, reading) samples along the robot's own
path. Two modes:

* **explore**: a boustrophedon sweep of the world's bounds (inset by ``margin``; lanes
  ``sweep`` apart along the longer side, starting with the lane nearest to the robot).
  A waypoint counts as visited within ``reach``, or is given up when the robot has come
  no nearer by 0.2 m for ``stall`` s (it lies in a rock). When the sweep is over the
  search is :attr:`~FieldSearch.exhausted`.
* **climb**: as soon as the reading is above zero and not explained by a peak already
  climbed (below), a pattern search along lines from the best point found so far. A
  leg drives along one direction and ends once the reading has fallen ``drop`` below
  the leg's best with the robot ``past`` metres beyond that best point (the line's
  maximum is behind), or when it runs into the bounds (inset by ``leg_margin``), leaves
  the field (reading 0) or makes no progress for ``leg_stall`` s. The robot then drives
  back through the climb's best point (aiming beyond it: a navigator stops short of its
  targets) and the next leg starts there. The first legs go ahead, back, left and
  right of the heading at which the basin was entered; a leg that raised the best by
  more than ``gain`` is followed by the two directions across it; one that did not by
  the next untried direction. When every direction from the best point has failed,
  that point is a peak: the search records it and goes back to exploring.

The field detector's reading is ``max(0, strength - falloff·distance)`` to the nearest
field point (interference grows in proportion to the distance, §5.4), so a basin is a
cone and its only maximum is its field point. A climbed peak is remembered with its
value m and the slope k estimated from the climb's own samples (the median of
(m - r)/d over samples farther than 0.3 m from it); a later reading r at distance d from
it is *explained* by it when |r - max(0, m - k·d)| <= ``explain``, so the sweep does not
climb the same basin twice. The step's condition (field strength >= s, in
:mod:`radic.sequencer.core`) ends the search the moment it holds; the search itself only
says where to go.

Parameters, units in brackets, are :class:`SeekConfig`'s.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass, field, fields
from typing import Any

__all__ = ["FieldSearch", "Peak", "SeekConfig", "sweep_waypoints"]

Point = tuple[float, float]
Bounds = tuple[float, float, float, float]

PROGRESS_M = 0.2
"""[m] how much nearer a waypoint must come for the explore stall timer to restart."""
LEG_PROGRESS_M = 0.05
"""[m] how much further along its direction a leg must get for its stall timer to restart."""
SLOPE_MIN_D = 0.3
"""[m] samples at least this far from a peak estimate its slope."""
MAX_LEGS = 24
"""Legs one climb may take before its best point is taken as the peak."""


@dataclass(frozen=True)
class SeekConfig:
    """The seek step's parameters.

    strength [1]: the default s of the condition field strength >= s (a step may give
    its own). sweep [m]: lane spacing of the exploration sweep. margin [m]: the sweep
    keeps this far inside the world's bounds; leg_margin [m]: the climb's legs this far
    (about the robot's radius, so a field point near a wall is still reached). reach [m]:
    a waypoint this near counts as visited. stall [s of sim time]: a waypoint the robot
    has come no nearer to by 0.2 m for this long is given up. leg [m]: the longest
    line-search leg. drop [1] and past [m]: a leg ends once the reading is ``drop`` below
    the leg's best and the robot ``past`` beyond that best point. gain [1]: the least
    improvement of the climb's best that counts. explain [1]: tolerance of the
    known-basin test. leg_stall [s of sim time]: a leg (or a return to the best point)
    that got no further by 0.05 m for this long ends. max_peaks: peaks climbed at most
    (then the sweep only explores).
    """

    strength: float = 0.9
    sweep: float = 1.5
    margin: float = 0.5
    leg_margin: float = 0.3
    reach: float = 0.4
    stall: float = 15.0
    leg: float = 3.0
    drop: float = 0.005
    past: float = 0.15
    gain: float = 0.01
    explain: float = 0.1
    leg_stall: float = 6.0
    max_peaks: int = 8

    def __post_init__(self) -> None:
        """Every parameter a positive finite number (max_peaks an integer >= 1), and
        past < leg; ValueError names the parameter."""
        for f in fields(self):
            v: Any = getattr(self, f.name)
            if isinstance(v, bool):
                ok = False
            elif f.name == "max_peaks":
                ok = isinstance(v, int) and v >= 1
            else:
                ok = isinstance(v, int | float) and math.isfinite(v) and v > 0
            if not ok:
                raise ValueError(f"SeekConfig.{f.name} must be a positive number, got {v!r}")
        if self.past >= self.leg:
            raise ValueError(f"SeekConfig.past ({self.past} m) must be below leg ({self.leg} m)")


@dataclass(frozen=True, slots=True)
class Peak:
    """A climbed basin's top: x, y [m, map frame], value m [1], slope [1/m] (None when
    the climb had no sample far enough from it to estimate one)."""

    x: float
    y: float
    value: float
    slope: float | None


def sweep_waypoints(bounds: Bounds, margin: float, sweep: float, start: Point) -> list[Point]:
    """The exploration sweep [m, map frame]: lanes ``sweep`` [m] apart along the longer
    side of ``bounds`` (xmin, ymin, xmax, ymax) [m] inset by ``margin`` [m], the lane
    nearest to ``start`` (x, y) [m] first, entered at its nearer end, then alternating."""
    x0, y0, x1, y1 = bounds[0] + margin, bounds[1] + margin, bounds[2] - margin, bounds[3] - margin
    if x1 < x0:
        x0 = x1 = 0.5 * (bounds[0] + bounds[2])
    if y1 < y0:
        y0 = y1 = 0.5 * (bounds[1] + bounds[3])
    along_y = (y1 - y0) >= (x1 - x0)
    across = (x0, x1) if along_y else (y0, y1)
    ends = (y0, y1) if along_y else (x0, x1)
    n = max(1, math.ceil((across[1] - across[0]) / sweep - 1e-9) + 1)
    lanes = [across[0] + (across[1] - across[0]) * i / max(1, n - 1) for i in range(n)]
    sa, se = (start[0], start[1]) if along_y else (start[1], start[0])
    if abs(lanes[-1] - sa) < abs(lanes[0] - sa):
        lanes.reverse()
    near = 0 if abs(ends[0] - se) <= abs(ends[1] - se) else 1
    out: list[Point] = []
    for i, c in enumerate(lanes):
        first, second = (ends[near], ends[1 - near]) if i % 2 == 0 else (ends[1 - near], ends[near])
        for e in (first, second):
            out.append((c, e) if along_y else (e, c))
    return out


@dataclass(slots=True)
class _Leg:
    """One line-search leg out of the climb's best point: its direction (ux, uy) [1],
    origin (ox, oy) and target [m], the climb's best value when it began [1], its own
    best sample (x, y, r), its furthest progress along the direction [m] and when that
    was reached [s]."""

    ux: float
    uy: float
    ox: float
    oy: float
    target: Point
    before: float
    best: tuple[float, float, float]
    progress: float = 0.0
    progress_t: float = 0.0


@dataclass(slots=True)
class _Climb:
    """A climb: its best sample, the directions still to try from it (``k`` the one under
    way), the samples taken (for the peak's slope), the legs run, the leg out, and while
    driving back to the best point (``back``) where that return began and when it last
    got nearer (``back_d`` [m], ``back_t`` [s])."""

    best: tuple[float, float, float]
    tries: list[Point]
    k: int = 0
    samples: list[tuple[float, float, float]] = field(default_factory=list)
    legs: int = 0
    leg: _Leg | None = None
    back: Point | None = None
    back_d: float = math.inf
    back_t: float = 0.0


class FieldSearch:
    """The seek step's search (see the module docstring); pure, map frame."""

    def __init__(self, *, config: SeekConfig, bounds: Bounds, start: Point, t: float = 0.0) -> None:
        """``config``; the world's ``bounds`` (xmin, ymin, xmax, ymax) [m]; the robot's
        position ``start`` (x, y) [m] when the search begins, at sim time ``t`` [s]."""
        self.config = config
        self.bounds = bounds
        m = config.leg_margin
        self.inner = (bounds[0] + m, bounds[1] + m, bounds[2] - m, bounds[3] - m)
        """The area legs stay in [m, map frame]: ``bounds`` inset by ``leg_margin``."""
        self.waypoints = sweep_waypoints(bounds, config.margin, config.sweep, start)
        self.peaks: list[Peak] = []
        self.best: tuple[float, float, float] = (start[0], start[1], -math.inf)
        """The best sample seen: x, y [m] and the reading [1]."""
        self.target: Point | None = None
        """Where to drive next [m, map frame], or None (nothing left to do)."""
        self.exhausted = False
        """True once the sweep is over (the step's condition never held)."""
        self.climb: _Climb | None = None
        self._wp = 0
        self._wp_best = math.inf
        self._wp_t = t

    @property
    def mode(self) -> str:
        """``explore`` or ``climb``."""
        return "climb" if self.climb is not None else "explore"

    def update(self, t: float, x: float, y: float, theta: float, reading: float) -> None:
        """Take the sample ``reading`` [1] at (x, y) [m, map frame] with heading ``theta``
        [rad] at sim time ``t`` [s], and set :attr:`target`."""
        if reading > self.best[2]:
            self.best = (x, y, reading)
        if self.climb is None:
            if (
                reading >= self.config.gain
                and len(self.peaks) < self.config.max_peaks
                and not self.explained(x, y, reading)
            ):
                d = (math.cos(theta), math.sin(theta))
                self.climb = _Climb(
                    best=(x, y, reading), tries=[d, (-d[0], -d[1]), _left(d), _right(d)]
                )
                self._next_leg(t, x, y, reading)
                return
            self._explore(t, x, y)
            return
        self._climb(t, x, y, reading)

    def explained(self, x: float, y: float, reading: float) -> bool:
        """Whether ``reading`` [1] at (x, y) [m] lies on the cone of a peak climbed
        already (within ``explain``), i.e. in a basin the search has been to the top of."""
        tol = self.config.explain
        for p in self.peaks:
            d = math.hypot(x - p.x, y - p.y)
            if reading > p.value + tol:
                continue
            if p.slope is None:
                if d < 0.5:
                    return True
                continue
            if abs(reading - max(0.0, p.value - p.slope * d)) <= tol:
                return True
        return False

    # explore --------------------------------------------------------------------------

    def _explore(self, t: float, x: float, y: float) -> None:
        cfg = self.config
        while self._wp < len(self.waypoints):
            wx, wy = self.waypoints[self._wp]
            d = math.hypot(wx - x, wy - y)
            if d < cfg.reach:
                self._advance(t)
                continue
            if d <= self._wp_best - PROGRESS_M:  # the first look, or progress
                self._wp_best, self._wp_t = d, t
            elif t - self._wp_t > cfg.stall:
                self._advance(t)
                continue
            self.target = (wx, wy)
            return
        self.target = None
        self.exhausted = True

    def _advance(self, t: float) -> None:
        self._wp += 1
        self._wp_best = math.inf
        self._wp_t = t

    # climb ----------------------------------------------------------------------------

    def _climb(self, t: float, x: float, y: float, r: float) -> None:
        cfg = self.config
        c = self.climb
        assert c is not None
        c.samples.append((x, y, r))
        if c.back is not None:
            self._return(t, x, y, r)
            return
        leg = c.leg
        assert leg is not None
        if r > leg.best[2]:
            leg.best = (x, y, r)
        along = (x - leg.ox) * leg.ux + (y - leg.oy) * leg.uy
        if along >= leg.progress + LEG_PROGRESS_M:
            leg.progress, leg.progress_t = along, t
        bx, by, br = leg.best
        passed = r < br - cfg.drop and math.hypot(x - bx, y - by) >= cfg.past
        arrived = math.hypot(leg.target[0] - x, leg.target[1] - y) < cfg.past
        stuck = t - leg.progress_t > cfg.leg_stall
        if not (passed or arrived or stuck or r <= 0.0):
            return
        if br > leg.before + cfg.gain:
            # the line's maximum: search across the leg from there; then on along it and
            # back, which fail at once where the leg found the line's maximum and catch a
            # leg that the reactive layer bent
            c.best = leg.best
            d = (leg.ux, leg.uy)
            c.tries, c.k = [_left(d), _right(d), d, (-d[0], -d[1])], 0
        elif math.hypot(leg.ox - c.best[0], leg.oy - c.best[1]) <= cfg.past:
            c.k += 1  # this direction fails from the best point
        # else the leg began off the best point (a return cut short): try it again
        c.leg = None
        self._go_back(t, x, y, r)

    def _go_back(self, t: float, x: float, y: float, r: float) -> None:
        """Drive back to the climb's best point before the next leg: aim beyond it on the
        line from here, so the robot passes through it (a navigator stops short of its
        own targets), and start the next leg once it has."""
        c = self.climb
        assert c is not None
        bx, by, _ = c.best
        d = math.hypot(bx - x, by - y)
        if d < self.config.past or c.k >= len(c.tries):
            self._next_leg(t, x, y, r)
            return
        c.back = (x, y)
        c.back_d, c.back_t = d, t
        ux, uy = (bx - x) / d, (by - y) / d
        reach = _room(self.inner, bx, by, ux, uy, 0.5)
        self.target = (bx + reach * ux, by + reach * uy)

    def _return(self, t: float, x: float, y: float, r: float) -> None:
        c = self.climb
        assert c is not None and c.back is not None
        bx, by, _ = c.best
        sx, sy = c.back
        n = math.hypot(bx - sx, by - sy)
        past = self.config.past
        d = math.hypot(bx - x, by - y)
        beyond = n <= 1e-9 or ((x - bx) * (bx - sx) + (y - by) * (by - sy)) / n >= 0.0
        if d <= c.back_d - LEG_PROGRESS_M:
            c.back_d, c.back_t = d, t
        if d < past or (beyond and d < 2.0 * past) or t - c.back_t > self.config.leg_stall:
            c.back = None
            self._next_leg(t, x, y, r)

    def _next_leg(self, t: float, x: float, y: float, r: float) -> None:
        """Start the next untried direction from (x, y), or end the climb at its peak."""
        cfg = self.config
        c = self.climb
        assert c is not None
        while c.k < len(c.tries) and c.legs < MAX_LEGS:
            ux, uy = c.tries[c.k]
            length = _room(self.inner, x, y, ux, uy, cfg.leg)
            if length < 2.0 * cfg.past:
                c.k += 1  # the wall is too near in this direction to search along it
                continue
            c.legs += 1
            target = (x + length * ux, y + length * uy)
            c.leg = _Leg(ux, uy, x, y, target, c.best[2], (x, y, r), 0.0, t)
            self.target = target
            return
        self._peak(t, x, y)

    def _peak(self, t: float, x: float, y: float) -> None:
        c = self.climb
        assert c is not None
        # the climb's best sample: legs count only gains above ``gain``, the peak is the top
        px, py, m = max([c.best, *c.samples], key=lambda s: s[2])
        slopes = [
            (m - r) / d
            for sx, sy, r in c.samples
            if r > 0.0 and (d := math.hypot(sx - px, sy - py)) >= SLOPE_MIN_D
        ]
        slope = statistics.median(slopes) if slopes else None
        self.peaks.append(Peak(px, py, m, slope if slope is None or slope > 0 else None))
        self.climb = None
        self._wp_best, self._wp_t = math.inf, t
        self._explore(t, x, y)


def _left(d: Point) -> Point:
    return (-d[1], d[0])


def _right(d: Point) -> Point:
    return (d[1], -d[0])


def _room(inner: Bounds, x: float, y: float, ux: float, uy: float, most: float) -> float:
    """How far [m] from (x, y) along the unit direction (ux, uy) stays inside ``inner``
    (at most ``most`` [m]; 0 when (x, y) is outside it in that direction)."""
    length = most
    for p, u, lo, hi in ((x, ux, inner[0], inner[2]), (y, uy, inner[1], inner[3])):
        if u > 1e-12:
            length = min(length, (hi - p) / u)
        elif u < -1e-12:
            length = min(length, (lo - p) / u)
    return max(0.0, length)
