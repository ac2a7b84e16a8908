"""The deliberative layer's core: a grid planner over the scenario's map (pure, no I/O).

In the paper (§4.4) the deliberative layer is ThoughtTreasure, which represents objects
and places in a discrete grid map and "is able to produce a sequence of grid spaces as an
approximate trajectory from one object or place to another". This core does the same:

* the map is an :class:`components.grid.OccupancyGrid` of the scenario's *known*
  obstacles (``known=False`` ones are left out, as in the §5.3 unknown-obstacle runs) and
  its bounds, inflated by the robot radius;
* goals are named places of the map (``"kitchen"``, ``"door-1"``) or map-frame (x, y);
* 8-connected A* (:mod:`components.planner.astar`) gives the sequence of grid cells, sent
  as map-frame points (cell centres);
* fixed-points mode sends a given list of points instead (the paper's geometric
  trajectories, §5.1-5.2).

Plan shape: the start cell is left out (the robot is already there) and the last point is
the goal itself rather than its cell's centre. With ``thin`` and ``smooth`` on (the
default), the path is pulled straight (see "Smoothing" below) and sent as points at most
``max_spacing`` apart along its straight segments. With ``smooth`` off, cells inside
straight runs are dropped: a cell is kept where the path changes direction, and at least
every ``max_spacing / resolution`` cells along the path (``max_spacing`` metres on
straight runs, up to sqrt(2) times that on diagonal ones), so the plan is still a sequence
of grid cells, only sparser. With ``thin`` off, every cell is sent.

**Sensed obstacles (Fig. 3-C).** RADIC returns the obstacles its range sensors see
(``radic/obstacles``). :meth:`GridPlanner.add_sensed` adds them to a layer of their own,
inflated like the map, and every plan avoids them too; a cell not heard of again for
``sensed_ttl`` s of sim time leaves the layer (a box that moved away, or the trail of a
moving one). :meth:`GridPlanner.path_blocked` tells whether the rest of a plan now
crosses the layer, which is when the node plans again. A goal the layer blocks, or that
it cuts off, is planned on the known map alone (``PlanResult.sensed_ignored``): the
sensed layer can only help a plan, never make a goal fail.

**Clearance.** The shortest path on the inflated map grazes every obstacle it passes at the
inflation, where a reactive layer's avoid-obstacle schema already pushes hard (inside its
safety margin, for the default 0.10 m of clearance). Where there is room, plans keep off: a
move into a cell within ``clearance_band`` of the inflated obstacles (the plan's own
occupancy: the map, and the sensed layer when it is used) costs ``1 + clearance_weight * (1
- d / clearance_band)`` times its length, d [m] the cell's distance to them (cell centres,
Euclidean). A narrow passage is still taken when it is the only way or much the shortest.
``PlanResult.cost`` stays the length [m] of the grid path.

**Smoothing.** An 8-connected path runs at multiples of 45 degrees, up to 8 % longer than the
straight line, and a navigator that drives from point to point drives that zig-zag. With
``thin`` and ``smooth`` on, the cells are pulled straight first: the plan is the shortest
chain of straight segments between cells of the path (a DP over candidate bends: every
``SMOOTH_STRIDE``-th cell, the cells where the path turns, and the bends of a greedy pull
that walks to the farthest cell it sees, so the chain is never longer than that pull). A
segment may only run over free cells and never closer to an obstacle than the grid path
did between its ends (no segment cell has a higher clearance cost than the worst cell of
the part of the path it replaces; where the segment runs along a cell boundary, the
cheaper side counts). Then ``max_spacing`` adds points along each segment.

Failures are types::

    PlanError                  a goal that cannot be planned; ``.reason`` is a short code
    ├── UnknownPlace           the place name is not in the map ("unknown_place")
    ├── GoalOutsideMap         the goal lies outside the map's bounds ("outside_map")
    ├── GoalInObstacle         the goal's cell is blocked, inside an obstacle or within
    │                          the robot radius of one ("in_obstacle")
    ├── StartBlocked           no free cell near the start pose ("start_blocked")
    └── Unreachable            no path from start to goal ("unreachable")
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from components.grid import OccupancyGrid, dilate, polygons_of_world
from components.planner.astar import SQRT2, astar

Point = tuple[float, float]
GoalSpec = str | Point

__all__ = [
    "GoalInObstacle",
    "GoalOutsideMap",
    "GridPlanner",
    "PlanError",
    "PlanResult",
    "PlannerConfig",
    "PlannerConfigError",
    "StartBlocked",
    "Unreachable",
    "UnknownPlace",
    "goal_label",
    "path_length",
    "thin_cells",
]


class PlanError(Exception):
    """A goal that cannot be planned. ``reason`` is a short machine-readable code."""

    reason = "error"


class UnknownPlace(PlanError):
    """The named place is not one of the map's places."""

    reason = "unknown_place"


class GoalOutsideMap(PlanError):
    """The goal lies outside the map's bounds."""

    reason = "outside_map"


class GoalInObstacle(PlanError):
    """The goal's cell is blocked (inside an obstacle or within the robot radius of one)."""

    reason = "in_obstacle"


class StartBlocked(PlanError):
    """No free cell within ``start_snap`` of the start position."""

    reason = "start_blocked"


class Unreachable(PlanError):
    """No path exists from the start to the goal on the inflated map."""

    reason = "unreachable"


class PlannerConfigError(ValueError):
    """A planner parameter is invalid; the message names the field."""


@dataclass(frozen=True, kw_only=True)
class PlannerConfig:
    """Planner parameters.

    Args:
        resolution: grid cell side [m].
        inflate: obstacle inflation, normally the robot radius [m].
        include_unknown: also map obstacles marked ``known=False`` (default False).
        thin: drop cells inside straight runs (see the module docstring).
        max_spacing: with ``thin``, keep a cell at least every ``max_spacing / resolution``
            path steps [m].
        start_snap: how far [m] to look for a free cell when the start cell is blocked.
        speed: speed limit [m/s] written into plans, or None for none.
        sensed_ttl: a sensed obstacle cell not reported again for this long leaves the
            map [s sim time].
        known_margin: sensed points this near a known obstacle or the map's edge are
            taken for it and left out [m].
        skip_near: leading plan points this near the start are left out (unless the
            start was snapped out of the inflated map) [m].
        clearance_band: width of the band beyond the inflated obstacles where a plan
            pays for passing close (see the module docstring) [m]; 0 turns it off.
        clearance_weight: extra cost of a step at the inflated boundary, falling linearly
            to 0 at ``clearance_band`` [1, times the step's length]; 0 turns it off.
        smooth: with ``thin``, pull the path straight between cells that see each other
            (see the module docstring).
    """

    resolution: float = 0.1
    inflate: float = 0.26
    include_unknown: bool = False
    thin: bool = True
    max_spacing: float = 1.0
    start_snap: float = 0.5
    speed: float | None = None
    sensed_ttl: float = 30.0
    known_margin: float = 0.15
    skip_near: float = 0.3
    clearance_band: float = 0.4
    clearance_weight: float = 2.0
    smooth: bool = True

    def __post_init__(self) -> None:
        for name in ("include_unknown", "thin", "smooth"):
            value = getattr(self, name)
            if not isinstance(value, bool):
                raise PlannerConfigError(f"{name}: expected true/false, got {value!r}")
        for name, positive in (
            ("resolution", True),
            ("inflate", False),
            ("max_spacing", True),
            ("start_snap", False),
            ("sensed_ttl", True),
            ("known_margin", False),
            ("skip_near", False),
            ("clearance_band", False),
            ("clearance_weight", False),
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise PlannerConfigError(f"{name}: expected a number, got {value!r}")
            unit = {"sensed_ttl": "s", "clearance_weight": "1"}.get(name, "m")
            if not math.isfinite(value) or value < 0 or (positive and value == 0):
                raise PlannerConfigError(
                    f"{name}: must be {'>' if positive else '>='} 0 [{unit}], got {value!r}"
                )
        if self.speed is not None and (
            isinstance(self.speed, bool)
            or not isinstance(self.speed, int | float)
            or not math.isfinite(self.speed)
            or self.speed <= 0
        ):
            raise PlannerConfigError(f"speed: must be > 0 [m/s] or unset, got {self.speed!r}")

    def to_dict(self) -> dict[str, Any]:
        """All fields as a plain dict (round-trips through ``from_dict``)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> PlannerConfig:
        """Build from a mapping; unknown keys are an error naming them."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise PlannerConfigError(
                f"unknown parameter(s) {', '.join(unknown)}; known: {', '.join(sorted(names))}"
            )
        return cls(**dict(data))


@dataclass(frozen=True)
class PlanResult:
    """A plan: map-frame ``points`` [m] for the wire, the grid ``cells`` behind them.

    ``cost`` is the path length [m] through the cells; ``start`` the cell centre the search
    began from (differs from the robot's cell when ``start_snapped``); ``goal`` the
    resolved goal (x, y) [m]; ``expanded`` the number of A* expansions; ``sensed_ignored``
    whether the sensed obstacles had to be left out (they blocked the goal or cut it off).
    """

    points: tuple[Point, ...]
    cells: tuple[tuple[int, int], ...]
    cost: float
    start: Point
    goal: Point
    start_snapped: bool
    expanded: int
    sensed_ignored: bool = False


SMOOTH_STRIDE = 3
"""Smoothing may bend a plan at every this many cells of the grid path (and where it turns)."""


def thin_cells(
    cells: Sequence[tuple[int, int]], *, max_gap: int | None = None
) -> list[tuple[int, int]]:
    """Keep the first and last cell and every cell where the direction changes.

    With ``max_gap`` (in cells along the path), a cell is also kept whenever the previous
    kept one is that many steps back, so no two kept cells are farther apart than that.
    """
    n = len(cells)
    if n <= 2:
        return list(cells)
    kept = [cells[0]]
    last_kept = 0
    for i in range(1, n - 1):
        d_in = (cells[i][0] - cells[i - 1][0], cells[i][1] - cells[i - 1][1])
        d_out = (cells[i + 1][0] - cells[i][0], cells[i + 1][1] - cells[i][1])
        if d_in != d_out or (max_gap is not None and i - last_kept >= max_gap):
            kept.append(cells[i])
            last_kept = i
    kept.append(cells[-1])
    return kept


LABEL_CHARS = 60
"""Longest part of a place name quoted in an error (a hostile goal may name 100 kB)."""


def path_length(cells: Sequence[tuple[int, int]]) -> float:
    """Length of a path of 8-connected cells [cells]: 1 per straight step, sqrt(2) per
    diagonal one."""
    n = 0.0
    for (ax, ay), (bx, by) in zip(cells, cells[1:], strict=False):
        n += SQRT2 if ax != bx and ay != by else 1.0
    return n


def goal_label(goal: GoalSpec | object) -> str:
    """A goal for messages and logs: a place name quoted and cut at ``LABEL_CHARS``
    characters, or (x, y) [m] to the millimetre."""
    if isinstance(goal, str):
        if len(goal) <= LABEL_CHARS:
            return repr(goal)
        return f"{goal[:LABEL_CHARS]!r}... ({len(goal)} characters)"
    try:
        return f"({float(goal[0]):.3f}, {float(goal[1]):.3f})"  # type: ignore[index]
    except (TypeError, ValueError, IndexError):
        return goal_label(repr(goal))


def _round(p: tuple[float, float]) -> Point:
    return (round(p[0], 6), round(p[1], 6))


class GridPlanner:
    """Plans on the inflated occupancy grid of a world.

    Args (keyword-only):
        world: a scenario ``WorldSpec``, a ``World`` message or plain (bounds, polygons)
            (see :func:`components.grid.polygons_of_world`).
        places: named places, name -> map-frame (x, y) [m]. Defaults to ``world.places``
            when the world has them.
        config: :class:`PlannerConfig`.
    """

    def __init__(
        self,
        *,
        world: Any,
        places: Mapping[str, Sequence[float]] | None = None,
        config: PlannerConfig | None = None,
    ) -> None:
        self.config = config or PlannerConfig()
        c = self.config
        bounds, polys = polygons_of_world(world, include_unknown=c.include_unknown)
        self.raw = OccupancyGrid.from_polygons(bounds, polys, resolution=c.resolution)
        self.grid = self.raw.inflated(c.inflate)
        self.map_bounds = bounds
        if places is None:
            places = getattr(world, "places", None) or (
                world.get("places", {}) if isinstance(world, Mapping) else {}
            )
        self.places: dict[str, Point] = {
            str(k): (float(v[0]), float(v[1])) for k, v in dict(places).items()
        }
        # The sensed layer: cell -> when last reported [s]; how many inflated discs of
        # sensed cells cover each cell (so a cell's expiry removes exactly its disc).
        self._sensed: dict[tuple[int, int], float] = {}
        self._cover = np.zeros(self.grid.occupied.shape, dtype=np.int32)
        r = c.inflate / c.resolution
        k = int(math.floor(r + 1e-9))
        dy, dx = np.mgrid[-k : k + 1, -k : k + 1]
        inside = dx * dx + dy * dy <= r * r + 1e-9
        self._disc = (dx[inside], dy[inside])
        # Sensed points this near a known obstacle or the map's edge are that obstacle
        # (seen through range noise and the pose's error): not new, and were they added
        # they would thicken every wall by a cell and block the plans along it.
        known = np.pad(self.raw.occupied, 1, constant_values=True)
        self._known_near = dilate(known, c.known_margin / c.resolution)[1:-1, 1:-1]

    # -- the sensed layer
    @property
    def sensed_cells(self) -> int:
        """Cells in the sensed layer."""
        return len(self._sensed)

    def _stamp(self, cell: tuple[int, int], sign: int) -> None:
        ix = self._disc[0] + cell[0]
        iy = self._disc[1] + cell[1]
        ok = (ix >= 0) & (ix < self.grid.nx) & (iy >= 0) & (iy < self.grid.ny)
        np.add.at(self._cover, (iy[ok], ix[ok]), sign)

    def add_sensed(self, points: Sequence[Sequence[float]], t: float) -> int:
        """Sensed obstacle points [m, map frame] reported at sim time t [s]; returns how
        many cells are new to the layer. Points outside the map, not finite, or within
        ``known_margin`` of a known obstacle or the map's edge are left out."""
        new = 0
        raw = self._known_near
        for p in points:
            x, y = float(p[0]), float(p[1])
            if not (math.isfinite(x) and math.isfinite(y) and self._inside(x, y)):
                continue
            cell = self._clamped_cell(x, y)
            if raw[cell[1], cell[0]]:
                continue
            if cell not in self._sensed:
                self._stamp(cell, 1)
                new += 1
            self._sensed[cell] = t
        return new

    def expire(self, t: float) -> int:
        """Drop sensed cells not reported within ``sensed_ttl`` s before sim time t [s]
        (or stamped after t: a restarted clock); returns how many left."""
        ttl = self.config.sensed_ttl
        old = [c for c, at in self._sensed.items() if not 0.0 <= t - at <= ttl]
        for cell in old:
            del self._sensed[cell]
            self._stamp(cell, -1)
        return len(old)

    def blocked(self, *, sensed: bool = True) -> np.ndarray:
        """The occupancy [iy, ix] plans avoid: the inflated map, and with ``sensed`` the
        inflated sensed layer."""
        if not sensed or not self._sensed:
            return self.grid.occupied
        return self.grid.occupied | (self._cover > 0)

    def path_blocked(
        self, start: Sequence[float], points: Sequence[Sequence[float]], *, skip: float = 0.4
    ) -> bool:
        """Whether the polyline from ``start`` (x, y) [m] through ``points`` [m] crosses
        the inflated sensed layer, leaving out its first ``skip`` [m] (the robot may be
        passing close by an obstacle) and the goal's own neighbourhood (a goal next to a
        sensed obstacle is still the goal)."""
        if not self._sensed or not points:
            return False
        cover = self._cover
        step = self.config.resolution / 2.0
        gx, gy = float(points[-1][0]), float(points[-1][1])
        near_goal = self.config.inflate + self.config.resolution
        px, py = float(start[0]), float(start[1])
        walked = 0.0
        for q in points:
            qx, qy = float(q[0]), float(q[1])
            n = max(1, int(math.ceil(math.hypot(qx - px, qy - py) / step)))
            seg = math.hypot(qx - px, qy - py) / n
            for i in range(1, n + 1):
                walked += seg
                x = px + (qx - px) * i / n
                y = py + (qy - py) * i / n
                if walked < skip or math.hypot(x - gx, y - gy) < near_goal:
                    continue
                if not self._inside(x, y):
                    continue
                ix, iy = self._clamped_cell(x, y)
                if cover[iy, ix] > 0:
                    return True
            px, py = qx, qy
        return False

    def resolve(self, goal: GoalSpec) -> Point:
        """Map-frame (x, y) [m] of a place name or a coordinate pair; UnknownPlace if unnamed."""
        if isinstance(goal, str):
            if goal not in self.places:
                known = ", ".join(sorted(self.places)) or "none"
                if len(known) > 4 * LABEL_CHARS:
                    known = known[: 4 * LABEL_CHARS] + ", ..."
                raise UnknownPlace(f"unknown place {goal_label(goal)} (known places: {known})")
            return self.places[goal]
        x, y = float(goal[0]), float(goal[1])
        if not (math.isfinite(x) and math.isfinite(y)):
            raise GoalOutsideMap(f"goal ({x}, {y}) is not finite")
        return (x, y)

    def _inside(self, x: float, y: float) -> bool:
        xmin, ymin, xmax, ymax = self.map_bounds
        return xmin <= x <= xmax and ymin <= y <= ymax

    def check_goal(self, goal: GoalSpec, occupied: np.ndarray | None = None) -> Point:
        """Resolve a goal and check it can be stood on (in ``occupied``, default the
        inflated map); raises a PlanError subclass."""
        x, y = self.resolve(goal)
        label = goal_label(goal)
        if not self._inside(x, y):
            raise GoalOutsideMap(f"goal {label} is outside the map {self.map_bounds}")
        cell = self._clamped_cell(x, y)
        occ = self.grid.occupied if occupied is None else occupied
        if occ[cell[1], cell[0]]:
            where = (
                "inside an obstacle"
                if self.raw.occupied[cell[1], cell[0]]
                else f"within the robot radius ({self.config.inflate} m) of an obstacle or wall"
            )
            raise GoalInObstacle(f"goal {label} at ({x:.3f}, {y:.3f}) is {where}")
        return (x, y)

    def _clamped_cell(self, x: float, y: float) -> tuple[int, int]:
        ix, iy = self.grid.world_to_cell(x, y)
        # A point exactly on the max bound belongs to the last cell.
        return (min(max(ix, 0), self.grid.nx - 1), min(max(iy, 0), self.grid.ny - 1))

    def _snap_start(
        self, cell: tuple[int, int], occ: np.ndarray | None = None
    ) -> tuple[int, int] | None:
        """Nearest free cell of ``occ`` (default the inflated map; breadth-first, within
        ``start_snap``) to a blocked start."""
        occ = self.grid.occupied if occ is None else occ
        if not occ[cell[1], cell[0]]:
            return cell
        reach = self.config.start_snap / self.config.resolution
        best: tuple[float, tuple[int, int]] | None = None
        seen = {cell}
        queue = deque([cell])
        while queue:
            cx, cy = queue.popleft()
            for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                nx_, ny_ = cx + dx, cy + dy
                if (nx_, ny_) in seen or not self.grid.in_bounds(nx_, ny_):
                    continue
                d = math.hypot(nx_ - cell[0], ny_ - cell[1])
                if d > reach or self.raw.occupied[ny_, nx_]:
                    continue  # never snap through a real obstacle
                seen.add((nx_, ny_))
                if not occ[ny_, nx_]:
                    if best is None or d < best[0]:
                        best = (d, (nx_, ny_))
                    continue
                queue.append((nx_, ny_))
        return None if best is None else best[1]

    def plan(self, start: Sequence[float], goal: GoalSpec) -> PlanResult:
        """Plan from map-frame ``start`` (x, y[, theta]) [m] to a place or (x, y), round
        the sensed obstacles too when that is possible (else on the known map alone).

        Raises UnknownPlace, GoalOutsideMap, GoalInObstacle, StartBlocked or Unreachable.
        """
        if self._sensed:
            try:
                return self._plan(start, goal, self.blocked())
            except (GoalInObstacle, StartBlocked, Unreachable):
                self.check_goal(goal)  # a goal the known map refuses fails as before
                return dataclasses.replace(
                    self._plan(start, goal, self.grid.occupied), sensed_ignored=True
                )
        return self._plan(start, goal, self.grid.occupied)

    def _plan(self, start: Sequence[float], goal: GoalSpec, occ: np.ndarray) -> PlanResult:
        """:meth:`plan` on the occupancy ``occ`` [iy, ix]."""
        gx, gy = self.check_goal(goal, occ)
        sx, sy = float(start[0]), float(start[1])
        if not (math.isfinite(sx) and math.isfinite(sy) and self._inside(sx, sy)):
            raise StartBlocked(f"start ({sx}, {sy}) is outside the map {self.map_bounds}")
        s_cell = self._clamped_cell(sx, sy)
        snapped = self._snap_start(s_cell, occ)
        if snapped is None:
            raise StartBlocked(
                f"start ({sx:.3f}, {sy:.3f}) is blocked and no free cell lies within "
                f"{self.config.start_snap} m"
            )
        g_cell = self._clamped_cell(gx, gy)
        extra = self.clearance_cost(occ)
        result = astar(occ, snapped, g_cell, extra)
        label = goal_label(goal)
        if not result.found:
            raise Unreachable(f"no path from ({sx:.3f}, {sy:.3f}) to {label} on the map")
        cells = list(result.cells)
        if snapped != s_cell:
            cells = [s_cell, *cells]  # the robot's own cell, so the plan leads out of it
        cfg = self.config
        if cfg.thin and cfg.smooth:
            body = self._smoothed(cells, occ, extra)[1:-1]
        else:
            sent = (
                thin_cells(cells, max_gap=max(1, int(cfg.max_spacing / cfg.resolution)))
                if cfg.thin
                else cells
            )
            # Leave out the cell the robot stands in; end on the exact goal.
            body = [self.grid.cell_to_world(ix, iy) for ix, iy in sent[1:-1]]
        # Rounded to 1 um so that cell centres print as 1.65, not 1.6500000000000001.
        points = [_round(p) for p in body]
        if snapped == s_cell:
            # Cells next to the robot say nothing a navigator needs (it is already there)
            # and, replanning on the move, may lie just behind it.
            near = self.config.skip_near
            while points and math.hypot(points[0][0] - sx, points[0][1] - sy) < near:
                points.pop(0)
        points.append((gx, gy))
        return PlanResult(
            points=tuple(points),
            cells=tuple(cells),
            cost=path_length(result.cells) * self.config.resolution,
            start=_round(self.grid.cell_to_world(*snapped)),
            goal=(gx, gy),
            start_snapped=snapped != s_cell,
            expanded=result.expanded,
        )

    def _smoothed(
        self, cells: Sequence[tuple[int, int]], occ: np.ndarray, extra: np.ndarray | None
    ) -> list[Point]:
        """The path through ``cells`` pulled straight (see the module docstring), as map
        points [m] from the first cell's centre to the last's, at most ``max_spacing``
        apart."""
        n = len(cells)
        cost = None if extra is None else np.array([extra[iy, ix] for ix, iy in cells])
        # Shortest chain of segments between path cells (a DP; each start scanned forward
        # to its first blocked end): a greedy "farthest visible cell" keeps a corner
        # wherever its first segment happens to end, which can leave an L where one
        # straight segment from a later cell would do. The chain may bend at every
        # SMOOTH_STRIDE-th cell, where the path turns, and where the greedy pull bends
        # (so it is never longer than that), which keeps the DP's line-of-sight tests to
        # a few hundred. Between two neighbouring candidates the path runs straight.
        greedy = [0]
        i = 0
        while i < n - 1:
            j = best_j = i + 1
            worst = 0.0 if cost is None else float(cost[j])
            while j + 1 < n:
                j += 1
                if cost is not None:
                    worst = max(worst, float(cost[j]))
                if not self._sees(cells[i], cells[j], occ, extra, worst):
                    break
                best_j = j
            greedy.append(best_j)
            i = best_j
        cand = sorted(
            {n - 1, *greedy, *range(0, n, SMOOTH_STRIDE)}
            | {
                k
                for k in range(1, n - 1)
                if (cells[k][0] - cells[k - 1][0], cells[k][1] - cells[k - 1][1])
                != (cells[k + 1][0] - cells[k][0], cells[k + 1][1] - cells[k][1])
            }
        )
        best = {0: 0.0}
        prev: dict[int, int] = {}
        for a, i in enumerate(cand[:-1]):
            if i not in best:
                continue
            for b, j in enumerate(cand[a + 1 :]):
                worst = 0.0 if cost is None else float(cost[i + 1 : j + 1].max())
                if b > 0 and not self._sees(cells[i], cells[j], occ, extra, worst):
                    break
                d = best[i] + math.hypot(cells[j][0] - cells[i][0], cells[j][1] - cells[i][1])
                if d < best.get(j, math.inf) - 1e-9:
                    best[j], prev[j] = d, i
        kept = [n - 1]
        while kept[-1] != 0:
            kept.append(prev[kept[-1]])
        kept.reverse()
        spacing = self.config.max_spacing
        out: list[Point] = [self.grid.cell_to_world(*cells[0])]
        for a, b in zip(kept, kept[1:], strict=False):
            ax, ay = self.grid.cell_to_world(*cells[a])
            bx, by = self.grid.cell_to_world(*cells[b])
            k = max(1, int(math.ceil(math.hypot(bx - ax, by - ay) / spacing - 1e-9)))
            out += [(ax + (bx - ax) * m / k, ay + (by - ay) * m / k) for m in range(1, k + 1)]
        return out

    def _sees(
        self,
        a: tuple[int, int],
        b: tuple[int, int],
        occ: np.ndarray,
        extra: np.ndarray | None,
        worst: float,
    ) -> bool:
        """Whether the segment between the centres of cells ``a`` and ``b`` crosses only
        free cells of ``occ`` whose clearance cost is at most ``worst`` (sampled at a
        quarter cell)."""
        steps = max(1, int(math.ceil(4.0 * max(abs(b[0] - a[0]), abs(b[1] - a[1])))))
        if steps <= 1:
            return True
        m = np.arange(1, steps) / steps
        fx = a[0] + (b[0] - a[0]) * m
        fy = a[1] + (b[1] - a[1]) * m
        # A sample on a cell boundary touches every cell there: all must be free, but the
        # segment runs between them, no closer to an obstacle than the nearer, so its
        # cost is the least of theirs. Else a path along the band's staircase edge
        # (diagonal moves through cells of cost 0 whose corners touch the band) could
        # never be pulled straight.
        xs = (np.floor(fx + 0.5 - 1e-9).astype(int), np.ceil(fx - 0.5 + 1e-9).astype(int))
        ys = (np.floor(fy + 0.5 - 1e-9).astype(int), np.ceil(fy - 0.5 + 1e-9).astype(int))
        least = None
        for ix in xs:
            for iy in ys:
                if occ[iy, ix].any():
                    return False
                if extra is not None:
                    c = extra[iy, ix]
                    least = c if least is None else np.minimum(least, c)
        return least is None or float(least.max()) <= worst + 1e-12

    def clearance_cost(self, occ: np.ndarray) -> np.ndarray | None:
        """The extra cost [1] of a move into each cell of ``occ`` [iy, ix] (see the module
        docstring), or None when the clearance cost is off."""
        c = self.config
        k = int(math.ceil(c.clearance_band / c.resolution - 1e-9))
        if k <= 0 or c.clearance_weight <= 0.0:
            return None
        extra = np.zeros(occ.shape)
        reached = occ
        for ring in range(1, k + 1):
            grown = dilate(occ, ring)
            d = (ring - 1) * c.resolution  # free space between the cell and the inflation
            extra[grown & ~reached] = c.clearance_weight * max(0.0, 1.0 - d / c.clearance_band)
            reached = grown
        return extra

    def fixed_plan(self, points: Sequence[Sequence[float]]) -> tuple[Point, ...]:
        """Validate a given list of map-frame points (fixed-points mode); GoalOutsideMap if not."""
        out = []
        for i, p in enumerate(points):
            try:
                x, y = float(p[0]), float(p[1])
            except (TypeError, ValueError, IndexError) as exc:
                raise GoalOutsideMap(f"point {i}: expected (x, y) [m], got {p!r}") from exc
            if not (math.isfinite(x) and math.isfinite(y) and self._inside(x, y)):
                raise GoalOutsideMap(f"point {i} ({x}, {y}) is outside the map {self.map_bounds}")
            out.append((x, y))
        if not out:
            raise GoalOutsideMap("fixed-points plan has no points")
        return tuple(out)
