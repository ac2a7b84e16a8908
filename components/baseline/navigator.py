"""CARMEN-style navigator: the "conventional" grid planner and a trajectory follower.

This reimplements, in numpy, the algorithm of CARMEN's ``navigator`` module with
``navigator_planner conventional`` and of the trajectory following and collision
avoidance in its ``robot`` module (CARMEN itself, C with an IPC central server, cannot
be installed here). Nothing is simplified to make it weaker: it replans continuously and
goes around obstacles it was not told about.

Planner (``conventional.c`` / ``planner.c`` / ``map_modify.c``)
----------------------------------------------------------------
* **Costs.** Every cell gets a cost from its distance ``d`` [m] to the nearest occupied
  cell: ``max(MIN_COST, 0.5 * (1 - d / obstacle_cost_range))`` with ``MIN_COST`` 0.1, so
  costs fall linearly from 0.5 at an obstacle to 0.1 at ``obstacle_cost_range`` (CARMEN's
  utility drops by ``MAX_UTILITY`` per metre, then is rescaled by ``2 * MAX_UTILITY``).
  Cells closer than half the robot's width (plus one cell, for the discretisation) are
  impassable. CARMEN propagates the distance with a two-pass 8-neighbour chamfer; here
  the distance is the exact Euclidean transform (:mod:`components.baseline.edt`).
* **Dynamic programming.** The cost-to-goal of every cell of the whole grid, from the
  goal, 8-connected, a move out of a cell costing its cost times 1 or sqrt(2): Dijkstra,
  as CARMEN runs it, but with buckets (Dial's algorithm with bucket width = the least
  move cost), so that each bucket of the wavefront is settled in one vectorised numpy
  step instead of one heap pop per cell. ``tests/components/baseline`` checks the field
  against an independent heap Dijkstra.
* **Path extraction** by hill-climbing: from the robot's cell, steepest descent of the
  cost-to-goal to the goal.
* **Smoothing** (``navigator_smooth_path``): leading points within ``goal_size`` of the
  robot are dropped, then an interior point is deleted when the straight segment
  joining its neighbours costs no more than the two segments through it and crosses no
  impassable cell.
* **Map updates** (``navigator_map_update_obstacles``): laser hits nearer than
  ``map_update_radius`` (and not max-range) mark their cell occupied; the last
  ``laser_history_length`` scans' hits are kept (``map_modify.c``'s
  ``LASER_HISTORY_LENGTH`` 5), older ones revert to the known map. Costs are rebuilt
  only in the window those hits can influence.
* **Unreachable goal** (``navigator_plan_to_nearest_free_point``): plan to the reachable
  cell nearest the goal.
* **Replanning** at every laser scan, limited to ``replan_frequency`` [Hz].

Follower (CARMEN's ``robot`` module)
------------------------------------
Heads for the next waypoint (the first path point farther than ``waypoint_tolerance``)
with a P-D heading controller (``robot_theta_gain``, ``robot_theta_d_gain``), forward
speed ``min(max_t_vel, displacement_gain * distance) * cos(heading error)``, turning in
place when the heading error exceeds ``robot_turn_before_driving_if_heading_bigger_than``,
acceleration-limited; and its own laser collision stop: the forward speed is capped so
the robot can stop, after ``reaction_time``, ``min_approach_dist`` short of any laser point
in its swept corridor (half-width ``robot_width/2 + robot_min_side_dist``). Ticks at
``robot_collision_avoidance_frequency`` [Hz] (10).

Units: metres, seconds, radians, map frame (REP-103). No clock, no network: time comes
from arguments (sim-time stamps).
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

import geometry.grid
from components.baseline.edt import distance_transform
from components.baseline.mcl import config_from_dict
from geometry.angles import wrap_angle

__all__ = [
    "MAX_UTILITY",
    "MIN_COST",
    "NavigatorConfig",
    "RobotConfig",
    "ConventionalPlanner",
    "Navigator",
    "NavEvent",
    "NavEventKind",
    "TrajectoryFollower",
    "cost_to_goal",
    "extract_path",
]

MAX_UTILITY = 1000.0
"""conventional.c's utility of the goal; costs are rescaled by ``2 * MAX_UTILITY``."""

MIN_COST = 0.1
"""conventional.c's cost of a cell far from every obstacle (per cell step)."""

SQRT2 = math.sqrt(2.0)

# 8-connected moves (dx, dy) and their length factors.
_MOVES = ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1))
_FACTORS = (1.0, 1.0, 1.0, 1.0, SQRT2, SQRT2, SQRT2, SQRT2)


@dataclass(frozen=True)
class NavigatorConfig:
    """Planner parameters; defaults are carmen.ini's ``navigator_*`` values unless noted.

    Attributes:
        goal_size: ``navigator_goal_size`` 0.4 [m]: a goal is reached within this distance.
        waypoint_tolerance: ``navigator_waypoint_tolerance`` 0.3 [m]: path points nearer
            than this are passed over when choosing the waypoint to head for.
        replan_frequency: ``navigator_replan_frequency`` 5 [Hz]: most replans per second.
        map_update_radius: ``navigator_map_update_radius`` 3.0 [m]: laser hits nearer than
            this are added to the planning map.
        map_update_obstacles: ``navigator_map_update_obstacles`` on.
        map_update_num_laser_beams: ``navigator_map_update_num_laser_beams`` 361: beams used.
        smooth_path: ``navigator_smooth_path`` on.
        plan_to_nearest_free_point: ``navigator_plan_to_nearest_free_point`` on.
        laser_history_length: ``LASER_HISTORY_LENGTH`` 5 (map_modify.c): scans remembered.
        robot_width: ``robot_width`` [m]: 0.52, the simulated P2-DX's diameter (carmen.ini's
            p2d8+ entry gives 0.393 for its own footprint).
        min_cost: ``MIN_COST`` 0.1 (conventional.c): cost of a cell far from obstacles.
        obstacle_cost_range: 1.0 [m] (conventional.c: the utility falls ``MAX_UTILITY`` per
            metre from an obstacle): distance over which the obstacle cost falls from 0.5
            to 0; it is floored at ``min_cost`` (reached at 0.8 m with the defaults).
    """

    goal_size: float = 0.4
    waypoint_tolerance: float = 0.3
    replan_frequency: float = 5.0
    map_update_radius: float = 3.0
    map_update_obstacles: bool = True
    map_update_num_laser_beams: int = 361
    smooth_path: bool = True
    plan_to_nearest_free_point: bool = True
    laser_history_length: int = 5
    robot_width: float = 0.52
    min_cost: float = MIN_COST
    obstacle_cost_range: float = 1.0

    def __post_init__(self) -> None:
        for name in (
            "goal_size",
            "waypoint_tolerance",
            "replan_frequency",
            "robot_width",
            "min_cost",
            "obstacle_cost_range",
        ):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"NavigatorConfig.{name} must be > 0, got {v!r}")
        if self.map_update_radius < 0:
            raise ValueError("NavigatorConfig.map_update_radius must be >= 0 [m]")
        if self.laser_history_length < 1:
            raise ValueError("NavigatorConfig.laser_history_length must be >= 1")
        if self.map_update_num_laser_beams < 1:
            raise ValueError("NavigatorConfig.map_update_num_laser_beams must be >= 1")

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the fields (round-trips through from_dict)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> NavigatorConfig:
        """Build from a dict; unknown keys are an error naming them."""
        return config_from_dict(cls, data)


@dataclass(frozen=True)
class RobotConfig:
    """Follower parameters; defaults are carmen.ini's ``robot_*`` values (p2d8+ entry).

    Attributes:
        max_t_vel: ``robot_max_t_vel`` 0.5 [m/s] (a task's speed caps it further).
        max_r_vel: ``robot_max_r_vel`` 0.6 [rad/s].
        theta_gain: ``robot_theta_gain`` 1.0 [1/s]: P gain on heading error.
        theta_d_gain: ``robot_theta_d_gain`` 0.3 [s·1/s]: D gain on heading error rate.
        displacement_gain: ``robot_displacement_gain`` 0.75 [1/s]: speed per m to goal.
        acceleration: ``robot_acceleration`` 1.0 [m/s²].
        deceleration: ``robot_deceleration`` 1.0 [m/s²].
        reaction_time: ``robot_reaction_time`` 0.1 [s].
        min_approach_dist: ``robot_min_approach_dist`` 0.20 [m].
        min_side_dist: ``robot_min_side_dist`` 0.20 [m].
        length: ``robot_length`` [m]: 0.52, the simulated robot's diameter.
        width: ``robot_width`` [m]: 0.52, the simulated robot's diameter.
        collision_avoidance: ``robot_collision_avoidance``: the laser stop (on here; the
            shipped carmen.ini has it off for the simulator).
        collision_avoidance_frequency: ``robot_collision_avoidance_frequency`` 10.0 [Hz].
        turn_before_driving_if_heading_bigger_than:
            ``robot_turn_before_driving_if_heading_bigger_than`` 1.5708 [rad].
    """

    max_t_vel: float = 0.5
    max_r_vel: float = 0.6
    theta_gain: float = 1.0
    theta_d_gain: float = 0.3
    displacement_gain: float = 0.75
    acceleration: float = 1.0
    deceleration: float = 1.0
    reaction_time: float = 0.1
    min_approach_dist: float = 0.20
    min_side_dist: float = 0.20
    length: float = 0.52
    width: float = 0.52
    collision_avoidance: bool = True
    collision_avoidance_frequency: float = 10.0
    turn_before_driving_if_heading_bigger_than: float = 1.5708

    def __post_init__(self) -> None:
        for name in (
            "max_t_vel",
            "max_r_vel",
            "acceleration",
            "deceleration",
            "collision_avoidance_frequency",
        ):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"RobotConfig.{name} must be > 0, got {v!r}")

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the fields (round-trips through from_dict)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RobotConfig:
        """Build from a dict; unknown keys are an error naming them."""
        return config_from_dict(cls, data)


# ---------------------------------------------------------------------------- DP core
_DX = np.array([m[0] for m in _MOVES], dtype=np.int64)
_DY = np.array([m[1] for m in _MOVES], dtype=np.int64)
_DF = np.array(_FACTORS)


def cost_to_goal(cost: np.ndarray, goal: tuple[int, int]) -> np.ndarray:
    """Exact 8-connected cost-to-goal of every cell (CARMEN's dynamic program).

    Like CARMEN's planner, a diagonal move needs only its two end cells passable, not the
    two cells at the corner it passes; the planner's A* refuses such corner cuts, so on
    the same grid this cost is at most A*'s and equal where an optimal path cuts no corner
    (``tests/components/baseline/test_baseline_navigator.py`` checks both). The impassable
    margin (half the robot width plus a cell) keeps a cut corner clear of the obstacle.

    Dijkstra from the goal, run as a bucketed wavefront (Dial / delta-stepping with the
    bucket width equal to the smallest move cost): every tentative cost below
    ``min + width`` is already final, because any move adds at least ``width``; so
    each bucket is settled and its 8 neighbours relaxed in one vectorised step.

    Args:
        cost: float array ``[iy, ix]``: cost of a move out of each cell (times 1 or
            sqrt(2) for a diagonal move), > 0; ``inf`` = impassable.
        goal: goal cell ``(ix, iy)``; it is a source even if its own cell is impassable.

    Returns:
        float array ``[iy, ix]``: the least total cost of a path from each cell to the
        goal; 0 at the goal, ``inf`` where the goal cannot be reached.
    """
    ny, nx = cost.shape
    gx, gy = goal
    dist = np.full(ny * nx, np.inf)
    if not (0 <= gx < nx and 0 <= gy < ny):
        return dist.reshape(ny, nx)
    c = np.asarray(cost, dtype=float).ravel()
    passable = np.isfinite(c)
    if np.any(c[passable] <= 0):
        raise ValueError("cost_to_goal: cell costs must be > 0 (or inf for impassable)")
    gi = gy * nx + gx
    dist[gi] = 0.0
    if not passable.any():
        return dist.reshape(ny, nx)
    width = float(c[passable].min())
    settled = np.zeros(ny * nx, dtype=bool)
    frontier = np.array([gi], dtype=np.int64)
    while frontier.size:
        d = dist[frontier]
        in_bucket = d < d.min() + width
        cur = frontier[in_bucket]
        rest = frontier[~in_bucket]
        settled[cur] = True
        cx = cur % nx
        cy = cur // nx
        qx = cx[:, None] + _DX
        qy = cy[:, None] + _DY
        ok = (qx >= 0) & (qx < nx) & (qy >= 0) & (qy < ny)
        nb = (qy * nx + qx)[ok]
        src = np.broadcast_to(cur[:, None], ok.shape)[ok]
        f = np.broadcast_to(_DF, ok.shape)[ok]
        keep = passable[nb] & ~settled[nb]
        nb, src, f = nb[keep], src[keep], f[keep]
        nd = dist[src] + c[nb] * f
        better = nd < dist[nb]
        nb, nd = nb[better], nd[better]
        np.minimum.at(dist, nb, nd)
        frontier = np.unique(np.concatenate([rest, nb])) if nb.size else rest
    return dist.reshape(ny, nx)


def extract_path(
    field: np.ndarray, cost: np.ndarray, start: tuple[int, int]
) -> list[tuple[int, int]]:
    """Hill-climb the cost-to-goal from ``start`` (ix, iy) down to the goal.

    Each step takes the neighbour minimising ``move cost + cost-to-goal`` (steepest
    descent of the DP field). Returns the cells ``[(ix, iy), ...]`` from start to goal, or
    ``[]`` if the start cannot reach the goal.
    """
    ny, nx = field.shape
    x, y = start
    if not (0 <= x < nx and 0 <= y < ny) or not math.isfinite(field[y, x]):
        return []
    path = [(x, y)]
    limit = nx * ny
    while field[y, x] > 0.0 and len(path) <= limit:
        here = cost[y, x] if math.isfinite(cost[y, x]) else 0.0
        best, bx, by = math.inf, x, y
        for (dx, dy), f in zip(_MOVES, _FACTORS, strict=True):
            qx, qy = x + dx, y + dy
            if 0 <= qx < nx and 0 <= qy < ny:
                v = field[qy, qx]
                total = here * f + v
                if v < field[y, x] and total < best:
                    best, bx, by = total, qx, qy
        if (bx, by) == (x, y):
            break
        x, y = bx, by
        path.append((x, y))
    return path if field[y, x] == 0.0 else []


def _segment_cost(cost: np.ndarray, a: tuple[int, int], b: tuple[int, int]) -> float:
    """Sum of the cell costs along a-b (first cell excluded, as planner.c); inf if blocked."""
    n = max(abs(b[0] - a[0]), abs(b[1] - a[1]))
    if n == 0:
        return 0.0
    t = np.arange(1, n + 1) / n
    xs = np.rint(a[0] + t * (b[0] - a[0])).astype(np.int64)
    ys = np.rint(a[1] + t * (b[1] - a[1])).astype(np.int64)
    return float(cost[ys, xs].sum())


def smooth_cells(cost: np.ndarray, cells: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """Delete interior path cells whose neighbours can be joined at no extra cost.

    planner.c's smoothing: point i goes when the straight segment from i-1 to i+1 costs
    no more than the segments through i (and, here, crosses no impassable cell).
    """
    path = list(cells)
    if len(path) < 3:
        return path
    i = 1
    prev_c = _segment_cost(cost, path[0], path[1])
    while i < len(path) - 1:
        next_c = _segment_cost(cost, path[i], path[i + 1])
        new_c = _segment_cost(cost, path[i - 1], path[i + 1])
        if math.isfinite(new_c) and new_c <= prev_c + next_c + 1e-9:
            del path[i]
            prev_c = new_c
        else:
            i += 1
            prev_c = next_c
    return path


# ---------------------------------------------------------------------------- planner
class ConventionalPlanner:
    """The planning map (known map + recent laser obstacles), its costs and the DP.

    Args (keyword-only):
        occupied: bool array ``[iy, ix]`` of the known map (True = occupied).
        resolution: cell side [m].
        origin: map-frame (x, y) [m] of the lower-left corner of cell (0, 0).
        config: :class:`NavigatorConfig`.
    """

    def __init__(
        self,
        *,
        occupied: np.ndarray,
        resolution: float,
        origin: tuple[float, float] = (0.0, 0.0),
        config: NavigatorConfig | None = None,
    ) -> None:
        self.config = config or NavigatorConfig()
        self.resolution = float(resolution)
        self.origin = (float(origin[0]), float(origin[1]))
        self.static = np.asarray(occupied, dtype=bool).copy()
        self.ny, self.nx = self.static.shape
        c = self.config
        self._block_dist = c.robot_width / 2.0 + self.resolution
        self._cap = max(c.obstacle_cost_range, self._block_dist) + self.resolution
        self._static_dist = distance_transform(self.static, self.resolution, max_distance=self._cap)
        self._static_cost = self.cost_from_distance(self._static_dist)
        self.cost = self._static_cost.copy()
        self._history: deque[np.ndarray] = deque(maxlen=c.laser_history_length)
        self._window: tuple[slice, slice] | None = None
        self.field: np.ndarray | None = None
        self.goal_cell: tuple[int, int] | None = None
        self.goal_accessible = False

    # -- geometry
    def world_to_cell(self, x: float, y: float) -> tuple[int, int]:
        """Cell (ix, iy) containing map point (x, y) [m] (may be outside the grid)."""
        return geometry.grid.world_to_cell(x, y, origin=self.origin, resolution=self.resolution)

    def cell_to_world(self, ix: int, iy: int) -> tuple[float, float]:
        """Map-frame centre (x, y) [m] of cell (ix, iy)."""
        return geometry.grid.cell_to_world(ix, iy, origin=self.origin, resolution=self.resolution)

    def in_grid(self, ix: int, iy: int) -> bool:
        """True if the cell is inside the grid."""
        return 0 <= ix < self.nx and 0 <= iy < self.ny

    def cost_from_distance(self, dist: np.ndarray) -> np.ndarray:
        """Cell costs from obstacle distances [m] (``inf`` = impassable)."""
        c = self.config
        cost = np.maximum(c.min_cost, 0.5 * (1.0 - dist / c.obstacle_cost_range))
        cost[dist < self._block_dist] = np.inf
        return cost

    # -- map updates
    def dynamic_cells(self) -> np.ndarray:
        """Flat indices of the cells marked by the remembered laser scans."""
        if not self._history:
            return np.zeros(0, dtype=np.int64)
        return np.unique(np.concatenate(list(self._history)))

    def update_map(
        self,
        pose: tuple[float, float, float],
        ranges: Sequence[float],
        angles: Sequence[float],
        range_max: float,
    ) -> int:
        """Add one scan's hits (laser at ``pose`` [m, m, rad], map frame); rebuild costs.

        Returns the number of new occupied cells from this scan.
        """
        c = self.config
        if not c.map_update_obstacles:
            return 0
        r = np.asarray(ranges, dtype=float)
        a = np.asarray(angles, dtype=float)
        if r.size > c.map_update_num_laser_beams:
            step = r.size // c.map_update_num_laser_beams
            r, a = r[::step], a[::step]
        ok = (
            np.isfinite(r)
            & (r < range_max - 1e-6)
            & (r < c.map_update_radius)
            & (r < range_max - 2.0 * self.resolution)
        )
        r, a = r[ok], a[ok]
        x, y, th = pose
        ex = x + r * np.cos(th + a)
        ey = y + r * np.sin(th + a)
        ix = np.floor((ex - self.origin[0]) / self.resolution).astype(np.int64)
        iy = np.floor((ey - self.origin[1]) / self.resolution).astype(np.int64)
        inside = (ix >= 0) & (ix < self.nx) & (iy >= 0) & (iy < self.ny)
        flat = iy[inside] * self.nx + ix[inside]
        flat = flat[~self.static.ravel()[flat]]  # add_filled_point skips known walls
        self._history.append(np.unique(flat))
        self._rebuild_costs()
        return int(self._history[-1].size)

    def clear_map(self) -> None:
        """Forget every laser obstacle (CARMEN's map reset)."""
        self._history.clear()
        self._rebuild_costs()

    def _rebuild_costs(self) -> None:
        if self._window is not None:
            ys, xs = self._window
            self.cost[ys, xs] = self._static_cost[ys, xs]
            self._window = None
        cells = self.dynamic_cells()
        if cells.size == 0:
            return
        cy, cx = np.divmod(cells, self.nx)
        m = int(math.ceil(self._cap / self.resolution)) + 1
        y0, y1 = max(0, int(cy.min()) - m), min(self.ny, int(cy.max()) + m + 1)
        x0, x1 = max(0, int(cx.min()) - m), min(self.nx, int(cx.max()) + m + 1)
        dyn = np.zeros((y1 - y0, x1 - x0), dtype=bool)
        dyn[cy - y0, cx - x0] = True
        d = distance_transform(dyn, self.resolution, max_distance=self._cap)
        np.minimum(d, self._static_dist[y0:y1, x0:x1], out=d)
        self.cost[y0:y1, x0:x1] = self.cost_from_distance(d)
        self._window = (slice(y0, y1), slice(x0, x1))

    # -- planning
    def _cost_for_robot(self, rx: int, ry: int) -> np.ndarray:
        """Costs with the robot's own footprint passable (as CARMEN frees the robot cell).

        A robot standing in an impassable cell (a laser obstacle appeared near it, or
        localisation put it close to a wall) could otherwise never leave it.
        """
        if not self.in_grid(rx, ry) or math.isfinite(self.cost[ry, rx]):
            return self.cost
        cost = self.cost.copy()
        k = int(math.ceil(self._block_dist / self.resolution))
        y0, y1 = max(0, ry - k), min(self.ny, ry + k + 1)
        x0, x1 = max(0, rx - k), min(self.nx, rx + k + 1)
        occ = self.static[y0:y1, x0:x1].copy()
        dyn = self.dynamic_cells()
        if dyn.size:
            dy, dx = np.divmod(dyn, self.nx)
            sel = (dy >= y0) & (dy < y1) & (dx >= x0) & (dx < x1)
            occ[dy[sel] - y0, dx[sel] - x0] = True
        win = cost[y0:y1, x0:x1]
        win[~np.isfinite(win) & ~occ] = 0.5
        return cost

    def plan(
        self, pose: tuple[float, float, float], goal: tuple[float, float]
    ) -> list[tuple[float, float]]:
        """Plan from ``pose`` to ``goal`` (map frame); a smoothed list of points [m].

        The first point is the robot's position, the last the goal (or, if the goal cannot
        be reached and plan_to_nearest_free_point is on, the reachable cell nearest it).
        Returns ``[]`` when there is no path.
        """
        c = self.config
        rx, ry = self.world_to_cell(pose[0], pose[1])
        if not self.in_grid(rx, ry):
            self.field = None
            return []
        cost = self._cost_for_robot(rx, ry)
        gx, gy = self.world_to_cell(goal[0], goal[1])
        gx = min(max(gx, 0), self.nx - 1)
        gy = min(max(gy, 0), self.ny - 1)
        field = cost_to_goal(cost, (gx, gy))
        self.goal_accessible = math.isfinite(field[ry, rx])
        target = (float(goal[0]), float(goal[1]))
        if not self.goal_accessible:
            if not c.plan_to_nearest_free_point:
                self.field = field
                return []
            # DP from the robot; the reachable cell nearest the goal becomes the goal.
            reach = cost_to_goal(cost, (rx, ry))
            ys, xs = np.nonzero(np.isfinite(reach))
            k = int(np.argmin((xs - gx) ** 2 + (ys - gy) ** 2))
            gx, gy = int(xs[k]), int(ys[k])
            field = cost_to_goal(cost, (gx, gy))
            target = self.cell_to_world(gx, gy)
        self.field = field
        self.goal_cell = (gx, gy)
        cells = extract_path(field, cost, (rx, ry))
        if not cells:
            return []
        if c.smooth_path:
            cells = smooth_cells(cost, cells)
        points = [(float(pose[0]), float(pose[1]))]
        points += [self.cell_to_world(ix, iy) for ix, iy in cells[1:-1]]
        points.append(target)
        if c.smooth_path:
            # planner.c: drop leading points within goal_size of the robot.
            while len(points) > 2 and math.dist(points[0], points[1]) < c.goal_size:
                del points[1]
        return points


# ---------------------------------------------------------------------------- navigator
class NavEventKind(enum.Enum):
    """Progress events, named as RADIC's so the launcher can summarise both alike."""

    REACHED = "reached"  # the goal at `index` was reached within goal_size
    SKIPPED = "skipped"  # the goal at `index` was given up (goal timeout)
    DONE = "done"  # every goal of the plan is reached or skipped


@dataclass(frozen=True)
class NavEvent:
    """One progress event: kind, the goal's index in the plan, a reason, sim time [s]."""

    t: float
    kind: NavEventKind
    index: int | None
    reason: str = ""


class Navigator:
    """Successive goals, continuous replanning and the choice of the next waypoint.

    Args (keyword-only):
        planner: the :class:`ConventionalPlanner` (map and DP).
        goal_timeout: sim seconds [s] after which a goal not reached is skipped
            (``None`` = never; CARMEN itself has none, the scenario may ask for one).
    """

    def __init__(self, *, planner: ConventionalPlanner, goal_timeout: float | None = None) -> None:
        self.planner = planner
        self.config = planner.config
        self.goal_timeout = goal_timeout
        self.goals: list[tuple[float, float]] = []
        self.index = 0
        self.path: list[tuple[float, float]] = []
        self.replans = 0
        self._last_plan_t: float | None = None
        self._goal_t: float | None = None
        self._need_plan = False
        self.done = True

    def set_goals(self, goals: Sequence[tuple[float, float]], t: float) -> None:
        """Start a new list of goals (map frame [m]) at sim time ``t`` [s]."""
        self.goals = [(float(x), float(y)) for x, y in goals]
        self.index = 0
        self.path = []
        self._goal_t = t
        self._need_plan = True
        self.done = not self.goals

    def resume(
        self,
        goals: Sequence[tuple[float, float]],
        index: int,
        t: float,
        goal_since: float | None = None,
    ) -> None:
        """Continue a list of goals at ``index`` (the first not reached or skipped) at sim
        time ``t`` [s]: a navigator restarted from its checkpoint. ``goal_since`` [s] is
        when that goal became current (its timeout runs from then), else ``t``."""
        self.set_goals(goals, t)
        self.index = max(0, min(int(index), len(self.goals)))
        self._goal_t = t if goal_since is None else goal_since
        self.done = self.index >= len(self.goals)

    @property
    def goal_since(self) -> float | None:
        """Sim time [s] at which the current goal became current (None before any)."""
        return self._goal_t

    @property
    def goal(self) -> tuple[float, float] | None:
        """The goal being pursued, or None."""
        return None if self.done else self.goals[self.index]

    def on_scan(
        self,
        t: float,
        pose: tuple[float, float, float],
        ranges: Sequence[float],
        angles: Sequence[float],
        range_max: float,
    ) -> bool:
        """Map update from a laser scan, then a replan if one is due. True if replanned."""
        self.planner.update_map(pose, ranges, angles, range_max)
        due = (
            self._last_plan_t is None
            or t - self._last_plan_t >= 1.0 / self.config.replan_frequency - 1e-9
        )
        if self.done or not (due or self._need_plan):
            return False
        self.replan(t, pose)
        return True

    def replan(self, t: float, pose: tuple[float, float, float]) -> None:
        """Plan to the current goal now."""
        goal = self.goal
        if goal is None:
            return
        self.path = self.planner.plan(pose, goal)
        self._last_plan_t = t
        self._need_plan = False
        self.replans += 1

    def progress(self, t: float, pose: tuple[float, float, float]) -> list[NavEvent]:
        """Check the current goal against ``pose``; advance and report events."""
        events: list[NavEvent] = []
        while not self.done:
            goal = self.goals[self.index]
            if math.dist(goal, pose[:2]) < self.config.goal_size:
                events.append(NavEvent(t, NavEventKind.REACHED, self.index))
            elif (
                self.goal_timeout is not None
                and self._goal_t is not None
                and t - self._goal_t >= self.goal_timeout
            ):
                events.append(NavEvent(t, NavEventKind.SKIPPED, self.index, "goal timeout"))
            else:
                break
            self.index += 1
            self._goal_t = t
            self._need_plan = True
            self.path = []
            if self.index >= len(self.goals):
                self.done = True
                events.append(NavEvent(t, NavEventKind.DONE, None))
        return events

    def waypoint(self, pose: tuple[float, float, float]) -> tuple[float, float] | None:
        """The first path point farther than waypoint_tolerance (else the path's end)."""
        if self.done or len(self.path) < 2:
            return None
        for p in self.path[1:]:
            if math.dist(p, pose[:2]) > self.config.waypoint_tolerance:
                return p
        return self.path[-1]


# ---------------------------------------------------------------------------- follower
class TrajectoryFollower:
    """P-D heading control toward a waypoint with a laser collision stop (robot module).

    Args (keyword-only):
        config: :class:`RobotConfig`.
        max_speed: task speed limit [m/s] (e.g. the paper's 0.05 or 0.2), or None.
    """

    def __init__(
        self, *, config: RobotConfig | None = None, max_speed: float | None = None
    ) -> None:
        self.config = config or RobotConfig()
        self.max_speed = min(
            self.config.max_t_vel, max_speed if max_speed is not None else math.inf
        )
        self._last_err: float | None = None
        self._last_t: float | None = None
        self.v = 0.0
        self.w = 0.0
        self.collision_limited = False

    def reset(self) -> None:
        """Forget the controller's memory (D term, last speed)."""
        self._last_err = None
        self._last_t = None
        self.v = 0.0
        self.w = 0.0

    def safe_speed(self, points: np.ndarray | None) -> float:
        """Largest forward speed [m/s] that can still stop short of the laser points.

        ``points`` is an (N, 2) array of laser hits in the base frame [m].
        """
        c = self.config
        if not c.collision_avoidance or points is None or len(points) == 0:
            return math.inf
        px, py = points[:, 0], points[:, 1]
        front = c.length / 2.0
        half = c.width / 2.0 + c.min_side_dist
        sel = (px > 0.0) & (np.abs(py) < half)
        if not np.any(sel):
            return math.inf
        dist = float(px[sel].min()) - front - c.min_approach_dist
        if dist <= 0.0:
            return 0.0
        # Solve v * reaction_time + v² / (2 * deceleration) = dist for v.
        a, rt = c.deceleration, c.reaction_time
        return -a * rt + math.sqrt((a * rt) ** 2 + 2.0 * a * dist)

    def command(
        self,
        t: float,
        pose: tuple[float, float, float],
        waypoint: tuple[float, float] | None,
        goal_distance: float,
        scan_points: np.ndarray | None = None,
    ) -> tuple[float, float]:
        """Velocity command (v [m/s], w [rad/s]) at sim time ``t`` [s].

        ``waypoint`` is the point to head for (None = stop), ``goal_distance`` [m] the
        distance left to the goal (sets the approach speed), ``scan_points`` the latest
        laser hits in the base frame for the collision stop.
        """
        c = self.config
        period = 1.0 / c.collision_avoidance_frequency
        dt = (t - self._last_t) if self._last_t is not None else period
        dt = max(dt, 1e-3)
        self._last_t = t
        if waypoint is None:
            v_des, w_des = 0.0, 0.0
            self._last_err = None
        else:
            err = wrap_angle(math.atan2(waypoint[1] - pose[1], waypoint[0] - pose[0]) - pose[2])
            derr = 0.0 if self._last_err is None else wrap_angle(err - self._last_err) / dt
            self._last_err = err
            w_des = c.theta_gain * err + c.theta_d_gain * derr
            w_des = max(-c.max_r_vel, min(c.max_r_vel, w_des))
            if abs(err) > c.turn_before_driving_if_heading_bigger_than:
                v_des = 0.0
            else:
                v_des = min(self.max_speed, c.displacement_gain * goal_distance)
                v_des *= max(0.0, math.cos(err))
        safe = self.safe_speed(scan_points)
        self.collision_limited = safe < v_des
        v_des = min(v_des, safe)
        # Acceleration limits (robot_acceleration / robot_deceleration).
        if v_des > self.v:
            v = min(v_des, self.v + c.acceleration * dt)
        else:
            v = max(v_des, self.v - c.deceleration * dt)
        if safe < v:  # a stop for an obstacle is never delayed by the ramp
            v = safe
        self.v = v
        self.w = w_des
        return v, w_des
