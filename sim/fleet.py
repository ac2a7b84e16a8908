"""A fleet from one robot: ``--robots N`` (``--set robots=N``) replicates a scenario's single
robot with spread-out starts and goals (pure; no zenoh).

:func:`replicate` keeps the first robot as it is and gives robot k (k = 2..N) the same
start heading, sensors and odometry model, a start shifted by an offset on a square
lattice of pitch ``spacing`` [m], and its own task: the scenario's goal (a place or x, y)
or its plan points shifted by the same offset. Offsets are tried nearest first (then by
angle, so the order is fixed), and one is taken when the shifted start and every shifted
goal point lie inside the world's bounds and clear of every static obstacle by the robot's
radius plus ``clearance`` [m]. Distinct lattice offsets keep starts (and goals) at least
``spacing`` apart, so with the default 1.5 m pitch two robots waiting at neighbouring
goals leave a gap of about a metre for a third to pass.

Robot ids: ``r1`` becomes ``r1, r2, ..., rN``; any other id ``x`` becomes ``x, x-2, ...,
x-N``.
"""

from __future__ import annotations

import dataclasses
import math
import re

from sim.scenario import Point, RobotSpec, Scenario, _circle_polygon_overlap

__all__ = ["FleetError", "MAX_ROBOTS", "fleet_ids", "replicate"]

MAX_ROBOTS = 64
"""The most robots ``--robots`` makes (each runs its own processes)."""


class FleetError(ValueError):
    """A fleet cannot be made from this scenario (several robots already, no room, ...)."""


def fleet_ids(first: str, n: int) -> list[str]:
    """The ids of an ``n``-robot fleet whose first robot is ``first``."""
    m = re.fullmatch(r"(.*?)(\d+)", first)
    if m is not None:
        prefix, k = m.group(1), int(m.group(2))
        return [f"{prefix}{k + i}" for i in range(n)]
    return [first] + [f"{first}-{i + 1}" for i in range(1, n)]


def _offsets(spacing: float, rings: int) -> list[tuple[float, float]]:
    """Lattice offsets [m] other than (0, 0), nearest first, then counter-clockwise from +x."""
    cells = [(i, j) for i in range(-rings, rings + 1) for j in range(-rings, rings + 1)]
    cells.remove((0, 0))
    cells.sort(key=lambda c: (c[0] ** 2 + c[1] ** 2, math.atan2(c[1], c[0]) % (2 * math.pi)))
    return [(i * spacing, j * spacing) for i, j in cells]


def _clear(scenario: Scenario, p: Point, radius: float) -> bool:
    b = scenario.world.bounds
    if not (b[0] + radius <= p[0] <= b[2] - radius and b[1] + radius <= p[1] <= b[3] - radius):
        return False
    return not any(_circle_polygon_overlap(p, radius, o.polygon) for o in scenario.world.obstacles)


def _goal_points(scenario: Scenario, robot: RobotSpec) -> tuple[Point, ...]:
    task = scenario.task_for(robot.id)
    if task.goal is not None:
        if isinstance(task.goal, str):
            return (scenario.world.places[task.goal],)
        return (task.goal,)
    return tuple(task.points or ())


def replicate(
    scenario: Scenario, n: int, *, spacing: float = 1.5, clearance: float = 0.15
) -> Scenario:
    """``scenario`` with its one robot replicated to ``n`` robots (see the module
    docstring); ``spacing`` [m] is the lattice pitch, ``clearance`` [m] the free margin
    beyond the robot's radius around each start and goal. Raises :class:`FleetError`."""
    if not 1 <= n <= MAX_ROBOTS:
        raise FleetError(f"expected 1 to {MAX_ROBOTS} robots, got {n}")
    if not (math.isfinite(spacing) and spacing > 0 and math.isfinite(clearance) and clearance >= 0):
        raise FleetError(f"bad spacing {spacing} m or clearance {clearance} m")
    if n == 1:
        return scenario
    if len(scenario.robots) != 1:
        raise FleetError(
            f"the scenario has {len(scenario.robots)} robots already; --robots replicates one"
        )
    base = scenario.robots[0]
    goals = _goal_points(scenario, base)
    task = scenario.task_for(base.id)
    r = base.params.radius + clearance
    b = scenario.world.bounds
    rings = int(max(b[2] - b[0], b[3] - b[1]) / spacing) + 1
    robots: list[RobotSpec] = [base]
    ids = fleet_ids(base.id, n)
    for dx, dy in _offsets(spacing, rings):
        if len(robots) == n:
            break
        start = (base.start[0] + dx, base.start[1] + dy)
        moved = tuple((gx + dx, gy + dy) for gx, gy in goals)
        if not _clear(scenario, start, r) or not all(_clear(scenario, g, r) for g in moved):
            continue
        own: dict[str, object] = {}
        if task.goal is not None:
            own["goal"] = moved[0]
        elif task.points:
            own["points"] = moved
        robots.append(
            dataclasses.replace(
                base,
                id=ids[len(robots)],
                start=(start[0], start[1], base.start[2]),
                goal=own.get("goal"),  # type: ignore[arg-type]
                points=own.get("points"),  # type: ignore[arg-type]
            )
        )
    if len(robots) < n:
        raise FleetError(
            f"room for only {len(robots)} robots {spacing:g} m apart in this world (asked for {n})"
        )
    return dataclasses.replace(scenario, robots=tuple(robots))
