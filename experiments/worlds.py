"""Seeded worlds of unknown clutter: open floors, corridors and rooms (pure; no I/O but ``write``).

``generate(seed)`` builds one scenario (the TOML shape :meth:`sim.scenario.Scenario.from_dict`
reads) and returns it as a :class:`GeneratedWorld` with its kind and ideal path length:

1. a layout of the seed's kind: ``open`` (a walled floor with 0-3 known furniture boxes),
   ``corridor`` (straight, or an L round a known block) or ``rooms`` (2-3 rooms side by
   side, divided by walls with one 1.2-1.6 m door gap each, plus furniture); a start in
   one end and a goal (the place ``goal``) in the other;
2. the route on the KNOWN map, planned exactly as the planner process plans it
   (:class:`components.planner.core.GridPlanner`, 0.1 m cells, inflation = robot radius +
   the planner's default clearance); its length must be 5-12 m;
3. 1-4 boxes (sides 0.2-0.6 m, any angle) marked ``known = false``, centred within 0.2 m of
   that route at staggered distances along it (alternating sides), clear of the walls, of
   each other and of the start and goal; with probability 1/4 a box shuttling across the
   route (``[[world.dynamic]]``, waypoints at its two extremes, looping);
4. checks on the FULL map (known and unknown obstacles): the goal is reachable (also with
   the shuttling box parked at either extreme), start and goal cells are free at the
   planner's inflation (so a 0.26 m robot stands clear); ``ideal_m`` is the A* path length
   on the full static map (the moving box left out).

A layout or placement that fails a check is drawn again from the sub-seed
``(seed, attempt)``, so a seed always gives the same world. Randomness is
``numpy.random.default_rng`` only; all lengths are metres, rounded to the millimetre.

Exceptions::

    ValueError
    └── WorldError     a bad seed, or no valid world within MAX_ATTEMPTS sub-seeds
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from components.planner.core import GridPlanner, PlanError, PlannerConfig
from sim.robot import RobotParams
from sim.scenario import Scenario, box_polygon, wall_polygon

Point = tuple[float, float]
Polygon = tuple[Point, ...]

KINDS = ("open", "corridor", "rooms")
"""The layouts; the seed picks one."""

ROBOT_RADIUS = RobotParams().radius
"""Body radius [m] of the scenario's default robot (0.26 m)."""

PLANNER_RESOLUTION = 0.1
"""Grid cell side [m]: ``python -m components.planner``'s default ``--resolution``."""

PLANNER_CLEARANCE = 0.1
"""Extra inflation [m] beyond the robot radius: the planner's default ``--clearance``."""

PLANNER_INFLATE = ROBOT_RADIUS + PLANNER_CLEARANCE
"""Obstacle inflation [m] of the planner process (robot radius + clearance)."""

ROUTE_MIN_M, ROUTE_MAX_M = 5.0, 12.0
"""Accepted length [m] of the route planned on the known map."""

BOX_SIDE = (0.2, 0.6)
"""Side range [m] of an unknown box."""

BOX_OFFSET_M = 0.2
"""Largest distance [m] of an unknown box's centre from the known-map route."""

END_CLEAR_M = 1.3
"""Unknown boxes sit at least this far along the route [m] from the start and the goal."""

SPEED = 0.2
"""Task speed [m/s]."""

EPSILON = 0.15
"""Task within(eps) radius [m] (as in the §5.3 scenarios)."""

DYNAMIC_P = 0.25
"""Probability of a shuttling box across the route."""

MAX_ATTEMPTS = 60
"""Sub-seeds tried per seed before giving up."""

THICKNESS = 0.1
"""Wall thickness [m]."""

DOOR_M = (1.2, 1.6)
"""Door gap range [m]: from the office scenario's 1.2 m up (the CARMEN-style baseline stalls
in 1.0 m doors even with no clutter, so narrower ones would measure doors, not clutter)."""

PASSAGE_M = 1.2
"""Least gap [m] between a furniture box and anything else known (as wide as a door)."""


class WorldError(ValueError):
    """No world can be made for this seed (bad seed, or every sub-seed failed its checks)."""


@dataclass(frozen=True)
class GeneratedWorld:
    """One generated world: the TOML-shaped ``scenario`` dict, its ``kind``, ``ideal_m``
    (A* path length [m] on the full static map), the known-map ``route`` [m] it was
    cluttered along, the ``seed`` and the sub-seed ``attempt`` that passed the checks."""

    seed: int
    kind: str
    scenario: dict[str, Any]
    ideal_m: float
    route: tuple[Point, ...]
    attempt: int

    @property
    def name(self) -> str:
        """The scenario's name (``clutter-<seed>``)."""
        return str(self.scenario["name"])


# -- geometry (convex polygons, CCW) ------------------------------------------------------


def _r(x: float) -> float:
    """Millimetre rounding, so the TOML prints short and reads back exactly."""
    return round(float(x), 3) + 0.0  # + 0.0 turns -0.0 into 0.0


def _seg_dist(p: Point, a: Point, b: Point) -> float:
    dx, dy = b[0] - a[0], b[1] - a[1]
    d2 = dx * dx + dy * dy
    t = 0.0 if d2 == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / d2))
    return math.hypot(a[0] + t * dx - p[0], a[1] + t * dy - p[1])


def _inside(p: Point, poly: Polygon) -> bool:
    n = len(poly)
    return all(
        (poly[(i + 1) % n][0] - poly[i][0]) * (p[1] - poly[i][1])
        - (poly[(i + 1) % n][1] - poly[i][1]) * (p[0] - poly[i][0])
        >= 0
        for i in range(n)
    )


def _cross(o: Point, a: Point, b: Point) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _segments_cross(a: Point, b: Point, c: Point, d: Point) -> bool:
    d1, d2 = _cross(c, d, a), _cross(c, d, b)
    d3, d4 = _cross(a, b, c), _cross(a, b, d)
    return d1 * d2 < 0 and d3 * d4 < 0


def _edges(poly: Polygon) -> list[tuple[Point, Point]]:
    return [(poly[i], poly[(i + 1) % len(poly)]) for i in range(len(poly))]


def point_polygon_distance(p: Point, poly: Polygon) -> float:
    """Distance [m] from ``p`` to a convex CCW polygon (0 inside it)."""
    if _inside(p, poly):
        return 0.0
    return min(_seg_dist(p, a, b) for a, b in _edges(poly))


def polygon_distance(pa: Polygon, pb: Polygon) -> float:
    """Distance [m] between two convex CCW polygons (0 if they touch or overlap)."""
    if any(_inside(v, pb) for v in pa) or any(_inside(v, pa) for v in pb):
        return 0.0
    ea, eb = _edges(pa), _edges(pb)
    if any(_segments_cross(a, b, c, d) for a, b in ea for c, d in eb):
        return 0.0
    return min(
        min(_seg_dist(v, c, d) for v in pa for c, d in eb),
        min(_seg_dist(v, a, b) for v in pb for a, b in ea),
    )


def polyline_distance(p: Point, line: tuple[Point, ...] | list[Point]) -> float:
    """Distance [m] from ``p`` to a polyline."""
    if len(line) == 1:
        return math.dist(p, line[0])
    return min(_seg_dist(p, line[i], line[i + 1]) for i in range(len(line) - 1))


def polygon_polyline_distance(poly: Polygon, line: tuple[Point, ...] | list[Point]) -> float:
    """Distance [m] from a convex polygon to a polyline (0 if the line enters it)."""
    if any(_inside(p, poly) for p in line):
        return 0.0
    segs = list(zip(line, line[1:], strict=False))
    if any(_segments_cross(a, b, c, d) for a, b in segs for c, d in _edges(poly)):
        return 0.0
    return min(
        min(polyline_distance(v, line) for v in poly),
        min(_seg_dist(p, c, d) for p in line for c, d in _edges(poly)),
    )


def _bounds_clearance(poly: Polygon, bounds: tuple[float, float, float, float]) -> float:
    """Smallest distance [m] from the polygon to the world's bounds (negative: outside)."""
    return min(min(x - bounds[0], bounds[2] - x, y - bounds[1], bounds[3] - y) for x, y in poly)


# -- the planner, configured as the planner process is ------------------------------------


def planner_config(*, include_unknown: bool) -> PlannerConfig:
    """The planner process's grid and inflation, with no clearance cost: the shortest
    route, which places the boxes and is the ideal (the worlds of a seed stay as they were
    generated before the planner kept clear of obstacles); ``include_unknown`` plans on
    the full map."""
    return PlannerConfig(
        resolution=PLANNER_RESOLUTION,
        inflate=PLANNER_INFLATE,
        include_unknown=include_unknown,
        clearance_weight=0.0,
    )


def _plan(world: Any, start: Point, goal: Point, *, full: bool) -> tuple[list[Point], float] | None:
    """The A* route (start, cell centres, goal) and its length [m], or None if the start
    or goal cell is blocked or no path exists."""
    planner = GridPlanner(world=world, places={}, config=planner_config(include_unknown=full))
    try:
        res = planner.plan(start, goal)
    except PlanError:
        return None
    if res.start_snapped:
        return None  # the start stands within the inflation of something
    cells = [planner.grid.cell_to_world(ix, iy) for ix, iy in res.cells]
    route = [start, *[(float(x), float(y)) for x, y in cells[1:-1]], goal]
    return route, float(res.cost)


def _polys_world(bounds: tuple[float, ...], polys: list[Polygon]) -> dict[str, Any]:
    return {"bounds": list(bounds), "polygons": polys}


# -- route parametrisation ---------------------------------------------------------------


class _Route:
    def __init__(self, pts: list[Point]) -> None:
        self.pts = pts
        seg = [math.dist(a, b) for a, b in zip(pts, pts[1:], strict=False)]
        self.cum = np.concatenate([[0.0], np.cumsum(seg)])
        self.length = float(self.cum[-1])

    def at(self, s: float) -> Point:
        s = min(max(s, 0.0), self.length)
        i = int(min(np.searchsorted(self.cum, s, side="right") - 1, len(self.pts) - 2))
        a, b = self.pts[i], self.pts[i + 1]
        span = self.cum[i + 1] - self.cum[i]
        t = 0.0 if span == 0 else (s - self.cum[i]) / span
        return (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))

    def tangent(self, s: float, half: float = 0.4) -> Point:
        """Unit direction at ``s`` over +-``half`` m (smooths the grid's 45-degree steps)."""
        a, b = self.at(s - half), self.at(s + half)
        d = math.dist(a, b)
        if d == 0:
            return (1.0, 0.0)
        return ((b[0] - a[0]) / d, (b[1] - a[1]) / d)


# -- layouts -------------------------------------------------------------------------------


@dataclass
class _Layout:
    bounds: tuple[float, float, float, float]
    known: list[dict[str, Any]]  # obstacle tables (TOML shape)
    polys: list[Polygon]  # their polygons, in the same order
    start: Point
    goal: Point


def _box_entry(name: str, c: Point, size: Point, angle: float, known: bool) -> dict[str, Any]:
    box: dict[str, Any] = {"center": [_r(c[0]), _r(c[1])], "size": [_r(size[0]), _r(size[1])]}
    if angle:
        box["angle"] = _r(angle)
    return {"name": name, "box": box, "known": known}


def _entry_polygon(entry: dict[str, Any]) -> Polygon:
    if "box" in entry:
        b = entry["box"]
        return box_polygon(tuple(b["center"]), tuple(b["size"]), b.get("angle", 0.0))
    w = entry["wall"]
    return wall_polygon(tuple(w["a"]), tuple(w["b"]), w["thickness"])


def _add(layout: _Layout, entry: dict[str, Any]) -> None:
    layout.known.append(entry)
    layout.polys.append(_entry_polygon(entry))


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _furniture(
    rng: np.random.Generator, layout: _Layout, count: int, region: tuple[float, ...]
) -> None:
    """Up to ``count`` known boxes in ``region`` (xmin, ymin, xmax, ymax), 1 m clear of the
    start and goal and :data:`PASSAGE_M` from the bounds and everything else known."""
    placed = 0
    for _ in range(12 * count):
        if placed == count:
            break
        size = (_u(rng, 0.5, 1.5), _u(rng, 0.4, 1.2))
        c = (_u(rng, region[0], region[2]), _u(rng, region[1], region[3]))
        angle = _u(rng, 0.0, math.pi) if rng.random() < 0.3 else 0.0
        entry = _box_entry(f"furniture-{placed + 1}", c, size, angle, True)
        poly = _entry_polygon(entry)
        if _bounds_clearance(poly, layout.bounds) < PASSAGE_M:
            continue
        if min(point_polygon_distance(p, poly) for p in (layout.start, layout.goal)) < 1.0:
            continue
        if any(polygon_distance(poly, q) < PASSAGE_M for q in layout.polys):
            continue
        _add(layout, entry)
        placed += 1


def _open(rng: np.random.Generator) -> _Layout:
    w, h = _u(rng, 7.0, 12.0), _u(rng, 5.0, 9.0)
    start = (_u(rng, 0.8, 1.6), _u(rng, 0.8, h - 0.8))
    goal = (w - _u(rng, 0.8, 1.6), _u(rng, 0.8, h - 0.8))
    if rng.random() < 0.5:
        start, goal = goal, start
    layout = _Layout((0.0, 0.0, _r(w), _r(h)), [], [], _rp(start), _rp(goal))
    _furniture(rng, layout, int(rng.integers(0, 4)), (1.5, 1.0, w - 1.5, h - 1.0))
    return layout


def _rp(p: Point) -> Point:
    return (_r(p[0]), _r(p[1]))


def _corridor(rng: np.random.Generator) -> _Layout:
    width = _u(rng, 1.8, 2.6)
    if rng.random() < 0.5:  # straight: the bounds are its walls
        length = _u(rng, 6.5, 12.5)
        start = (0.8, _u(rng, 0.6, width - 0.6))
        goal = (length - 0.8, _u(rng, 0.6, width - 0.6))
        if rng.random() < 0.5:
            start, goal = goal, start
        return _Layout((0.0, 0.0, _r(length), _r(width)), [], [], _rp(start), _rp(goal))
    # an L: a leg along the bottom, one up the right (or left, mirrored), round a known block
    a, b = _u(rng, 5.0, 8.0), _u(rng, 4.5, 7.0)
    mirror = rng.random() < 0.5

    def m(p: Point) -> Point:
        return (a - p[0], p[1]) if mirror else p

    block_c = m(((a - width) / 2.0, (b + width) / 2.0))
    start = m((0.8, width / 2.0 + _u(rng, -0.3, 0.3)))
    goal = m((a - width / 2.0 + _u(rng, -0.3, 0.3), b - 0.8))
    if rng.random() < 0.5:
        start, goal = goal, start
    layout = _Layout((0.0, 0.0, _r(a), _r(b)), [], [], _rp(start), _rp(goal))
    _add(layout, _box_entry("block", block_c, (a - width, b - width), 0.0, True))
    return layout


def _rooms(rng: np.random.Generator) -> _Layout:
    w, h = _u(rng, 8.0, 12.0), _u(rng, 5.0, 8.0)
    n = int(rng.integers(2, 4))
    xs = [w * (i + 1) / n + _u(rng, -0.4, 0.4) for i in range(n - 1)]
    start = (_u(rng, 0.8, xs[0] - 0.8), _u(rng, 0.8, h - 0.8))
    goal = (_u(rng, xs[-1] + 0.8, w - 0.8), _u(rng, 0.8, h - 0.8))
    if rng.random() < 0.5:
        start, goal = goal, start
    layout = _Layout((0.0, 0.0, _r(w), _r(h)), [], [], _rp(start), _rp(goal))
    for i, x in enumerate(xs):
        door = _u(rng, *DOOR_M)
        yc = _u(rng, 0.4 + door / 2.0, h - 0.4 - door / 2.0)
        x = _r(x)
        for j, (y0, y1) in enumerate(((0.0, yc - door / 2.0), (yc + door / 2.0, h))):
            if y1 - y0 > 0.1:
                wall = {"a": [x, _r(y0)], "b": [x, _r(y1)], "thickness": THICKNESS}
                _add(layout, {"name": f"wall-{i + 1}{'ab'[j]}", "wall": wall, "known": True})
    _furniture(rng, layout, int(rng.integers(0, 3)), (1.0, 1.0, w - 1.0, h - 1.0))
    return layout


_LAYOUTS = {"open": _open, "corridor": _corridor, "rooms": _rooms}


# -- clutter ------------------------------------------------------------------------------


def _clear_box(
    poly: Polygon, layout: _Layout, others: list[Polygon], *, gap: float, end_clear: float
) -> bool:
    if _bounds_clearance(poly, layout.bounds) < gap:
        return False
    if any(polygon_distance(poly, q) < gap for q in layout.polys):
        return False
    if any(polygon_distance(poly, q) < max(gap, 0.1) for q in others):
        return False
    return min(point_polygon_distance(p, poly) for p in (layout.start, layout.goal)) >= end_clear


def _unknown_boxes(rng: np.random.Generator, layout: _Layout, route: _Route) -> list[dict]:
    """1-4 unknown boxes along the route, one per equal stretch of it, alternating sides."""
    n = int(rng.integers(1, 5))
    lo, hi = END_CLEAR_M, route.length - END_CLEAR_M
    stretch = (hi - lo) / n
    side = 1.0 if rng.random() < 0.5 else -1.0
    entries: list[dict] = []
    polys: list[Polygon] = []
    for i in range(n):
        for _ in range(15):
            s = lo + stretch * (i + _u(rng, 0.15, 0.85))
            p, t = route.at(s), route.tangent(s)
            off = side * _u(rng, 0.0, BOX_OFFSET_M)
            c = (p[0] - t[1] * off, p[1] + t[0] * off)
            size = (_u(rng, *BOX_SIDE), _u(rng, *BOX_SIDE))
            entry = _box_entry(f"clutter-{len(entries) + 1}", c, size, _u(rng, 0, math.pi), False)
            poly = _entry_polygon(entry)
            if _clear_box(poly, layout, polys, gap=0.05, end_clear=ROBOT_RADIUS + 0.45):
                entries.append(entry)
                polys.append(poly)
                break
        side = -side
    return entries


def _shuttle(
    rng: np.random.Generator, layout: _Layout, route: _Route, unknown: list[Polygon]
) -> dict[str, Any] | None:
    """A box crossing the route: its waypoints are as far either side (up to 2 m) as it
    goes clear of everything static, and at both it is out of the robot's lane."""
    q = _u(rng, 0.3, 0.5)
    static = layout.polys + unknown
    for _ in range(15):
        s = _u(rng, END_CLEAR_M, route.length - END_CLEAR_M)
        c, t = route.at(s), route.tangent(s)
        if any(point_polygon_distance(c, u) < 0.9 for u in unknown):
            continue
        nrm = (-t[1], t[0])

        def clear(d: float, c: Point = c, nrm: Point = nrm) -> bool:
            poly = box_polygon((c[0] + d * nrm[0], c[1] + d * nrm[1]), (q, q))
            return _bounds_clearance(poly, layout.bounds) >= 0.05 and all(
                polygon_distance(poly, o) >= 0.05 for o in static
            )

        if not clear(0.0):
            continue
        ext = []
        for sgn in (1.0, -1.0):
            d = 0.0
            while d < 2.0 and clear(sgn * (d + 0.05)):
                d += 0.05
            ext.append(d)
        if min(ext) < q / 2.0 + 0.45:
            continue  # it could not get out of the way
        ends = [_rp((c[0] + e * nrm[0], c[1] + e * nrm[1])) for e in (ext[0], -ext[1])]
        sweep = (ends[0], ends[1])
        reach = ROBOT_RADIUS + q * math.sqrt(0.5) + 0.3
        if min(polyline_distance(p, sweep) for p in (layout.start, layout.goal)) < reach:
            continue
        if rng.random() < 0.5:
            ends.reverse()
        return {
            "name": "shuttle",
            "size": [_r(q), _r(q)],
            "waypoints": [list(e) for e in ends],
            "speed": round(_u(rng, 0.1, 0.25), 2),
            "loop": True,
        }
    return None


# -- generation ---------------------------------------------------------------------------


def _check_seed(seed: Any) -> int:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise WorldError(f"seed: expected a non-negative integer, got {seed!r}")
    return int(seed)


def kind_of(seed: int) -> str:
    """The layout kind of ``seed``: the kinds in turn, so any run of seeds mixes them."""
    return KINDS[_check_seed(seed) % len(KINDS)]


def has_shuttle(seed: int) -> bool:
    """Whether the world of ``seed`` gets a shuttling box (a draw of the seed's own, with
    probability :data:`DYNAMIC_P`, so sub-seeds and failed placements do not change it)."""
    return bool(np.random.default_rng(_check_seed(seed)).random() < DYNAMIC_P)


def _heading(route: _Route) -> float:
    p0, p1 = route.at(0.0), route.at(min(0.8, route.length))
    return math.atan2(p1[1] - p0[1], p1[0] - p0[0])


def _scenario(
    seed: int,
    kind: str,
    layout: _Layout,
    theta: float,
    unknown: list[dict],
    dynamic: list[dict],
    time_limit: float,
    ideal: float,
) -> dict[str, Any]:
    extra = ", a box shuttling across it" if dynamic else ""
    world: dict[str, Any] = {"bounds": list(layout.bounds), "obstacles": [*layout.known, *unknown]}
    if dynamic:
        world["dynamic"] = dynamic
    world["places"] = {"start": list(layout.start), "goal": list(layout.goal)}
    return {
        "name": f"clutter-{seed}",
        "description": (
            f"Unknown clutter, seed {seed} ({kind}): {len(unknown)} box(es) left out of the "
            f"map on the planned route{extra}. Generated by experiments/worlds.py; ideal "
            f"path {ideal:.3f} m (A* on the full static map, {PLANNER_INFLATE:g} m inflation)."
        ),
        "seed": seed,
        "world": world,
        "robots": [
            {
                "id": "r1",
                "start": [layout.start[0], layout.start[1], _r(theta)],
                "sensors": {"sonar": True, "laser": True},
            }
        ],
        "task": {"goal": "goal", "speed": SPEED, "epsilon": EPSILON, "time_limit": time_limit},
    }


def _attempt(seed: int, kind: str, shuttle_on: bool, attempt: int) -> GeneratedWorld | str:
    """One sub-seed: the world, or why it was rejected."""
    rng = np.random.default_rng([seed, attempt])
    layout = _LAYOUTS[kind](rng)
    known = _plan(_polys_world(layout.bounds, layout.polys), layout.start, layout.goal, full=False)
    if known is None:
        return "no route on the known map"
    pts, cost = known
    if not ROUTE_MIN_M <= cost <= ROUTE_MAX_M:
        return f"known route {cost:.2f} m outside [{ROUTE_MIN_M}, {ROUTE_MAX_M}]"
    route = _Route(pts)
    for _ in range(8):
        unknown = _unknown_boxes(rng, layout, route)
        if not unknown:
            continue
        upolys = [_entry_polygon(e) for e in unknown]
        full = _plan(
            _polys_world(layout.bounds, layout.polys + upolys), layout.start, layout.goal, full=True
        )
        if full is None:
            continue
        dynamic: list[dict] = []
        if shuttle_on:
            shuttle = _shuttle(rng, layout, route, upolys)
            if shuttle is None:
                continue
            sq = tuple(shuttle["size"])
            parked = [box_polygon(tuple(w), sq) for w in shuttle["waypoints"]]
            if any(
                _plan(
                    _polys_world(layout.bounds, layout.polys + upolys + [p]),
                    layout.start,
                    layout.goal,
                    full=True,
                )
                is None
                for p in parked
            ):
                continue
            dynamic = [shuttle]
        ideal = _r(full[1])
        time_limit = float(10 * math.ceil((60.0 + 4.0 * ideal / SPEED) / 10.0))
        data = _scenario(seed, kind, layout, _heading(route), unknown, dynamic, time_limit, ideal)
        # the final word is the parser's and the planner's on exactly what is written
        spec = Scenario.from_dict(data, f"<clutter seed {seed}>")
        check = _plan(spec.world, layout.start, layout.goal, full=True)
        if check is None or _r(check[1]) != ideal:
            return "full-map check of the parsed scenario failed"
        route_t = tuple(_rp(p) for p in pts)
        return GeneratedWorld(seed, kind, data, ideal, route_t, attempt)
    return "no clutter placement left the goal reachable"


def generate(seed: int) -> GeneratedWorld:
    """The world of ``seed`` (deterministic). Raises :class:`WorldError` for a bad seed or
    when no sub-seed within :data:`MAX_ATTEMPTS` passes the checks."""
    seed = _check_seed(seed)
    kind, shuttle_on = kind_of(seed), has_shuttle(seed)
    reasons: list[str] = []
    for attempt in range(MAX_ATTEMPTS):
        out = _attempt(seed, kind, shuttle_on, attempt)
        if isinstance(out, GeneratedWorld):
            return out
        reasons.append(out)
    raise WorldError(
        f"seed {seed} ({kind}): no valid world in {MAX_ATTEMPTS} attempts (last: {reasons[-1]})"
    )


# -- TOML ---------------------------------------------------------------------------------

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    return k if _BARE.match(k) else json.dumps(k)


def _value(v: Any, where: str) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise WorldError(f"{where}: TOML has no {v!r}")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)  # a JSON string is a TOML basic string
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x, f"{where}[{i}]") for i, x in enumerate(v)) + "]"
    if isinstance(v, dict):
        inner = ", ".join(f"{_key(k)} = {_value(x, f'{where}.{k}')}" for k, x in v.items())
        return "{ " + inner + " }" if inner else "{}"
    raise WorldError(f"{where}: cannot write a {type(v).__name__} as TOML")


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def to_toml(data: dict[str, Any]) -> str:
    """A TOML document of a scenario-shaped dict: top-level tables get ``[headers]``,
    arrays of tables ``[[headers]]``, deeper tables are written inline."""
    lines: list[str] = []

    def table(tbl: dict[str, Any], path: str, depth: int) -> None:
        subs = []
        for k, v in tbl.items():
            child = f"{path}.{_key(k)}" if path else _key(k)
            if (isinstance(v, dict) and depth == 0) or _is_table_array(v):
                subs.append((child, v))
            else:
                lines.append(f"{_key(k)} = {_value(v, child)}")
        for child, v in subs:
            if isinstance(v, dict):
                lines.extend(["", f"[{child}]"])
                table(v, child, depth + 1)
            else:
                for item in v:
                    lines.extend(["", f"[[{child}]]"])
                    table(item, child, depth + 1)

    table(data, "", 0)
    return "\n".join(lines).lstrip("\n") + "\n"


def write(world: GeneratedWorld, path: str | Path) -> Path:
    """Write the world's scenario as TOML to ``path`` (parents created); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    header = (
        f"# Generated by experiments/worlds.py: seed {world.seed}, kind {world.kind}, "
        f"ideal path {world.ideal_m:.3f} m.\n"
    )
    path.write_text(header + to_toml(world.scenario))
    return path
