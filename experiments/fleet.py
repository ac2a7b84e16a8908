"""Seeded worlds for a fleet: a large walled floor with known boxes, and N robots that each
cross it in a lane of their own (pure; no I/O).

``generate(seed, n)`` returns a scenario dict (the TOML shape
:meth:`sim.scenario.Scenario.from_dict` reads): bounds ``width`` x ``height`` [m]
(20 m x 14 m), :data:`BOXES` known boxes (sides 0.4-1.0 m, any angle) in the middle of
the floor, at least :data:`GAP` apart and from the walls, and ``n`` robots whose starts lie
evenly spaced on the left (x = 1.5 m, facing +x) and whose goals lie on the right (x =
width - 1.5 m) at the same height, each robot's own ``goal``. The boxes come from the
seed alone, so the same seed gives the same floor for every ``n``; a box set on which a
robot's route cannot be planned (the planner's own A*, as the planner process runs it)
is drawn again from the sub-seed ``(seed, attempt)``. Lengths in metres, rounded to the
millimetre; speeds in m/s; times in s of sim time.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from experiments.worlds import _plan, _polys_world, polygon_distance
from sim.scenario import box_polygon

__all__ = ["BOXES", "GAP", "FleetWorldError", "generate"]

BOXES = 14
"""Known boxes on the floor."""

GAP = 1.0
"""Least distance [m] between two boxes, and between a box and a wall or a lane's end."""

MAX_ATTEMPTS = 50
"""Box sets drawn at most before :class:`FleetWorldError`."""


class FleetWorldError(ValueError):
    """Bad arguments, or no box set within :data:`MAX_ATTEMPTS` lets every robot through."""


def _r(x: float) -> float:
    return round(float(x), 3)


def lanes(n: int, height: float) -> list[float]:
    """The heights [m] of ``n`` lanes, evenly spread 1.5 m inside the walls."""
    if n == 1:
        return [height / 2]
    return [1.5 + i * (height - 3.0) / (n - 1) for i in range(n)]


def _boxes(rng: np.random.Generator, width: float, height: float) -> list[Any]:
    walls = [
        box_polygon((width / 2, -0.5), (width + 2, 1.0)),
        box_polygon((width / 2, height + 0.5), (width + 2, 1.0)),
        box_polygon((-0.5, height / 2), (1.0, height + 2)),
        box_polygon((width + 0.5, height / 2), (1.0, height + 2)),
    ]
    out: list[Any] = []
    for _ in range(BOXES * 40):
        if len(out) == BOXES:
            break
        size = (rng.uniform(0.4, 1.0), rng.uniform(0.4, 1.0))
        c = (rng.uniform(4.0, width - 4.0), rng.uniform(1.0, height - 1.0))
        poly = box_polygon(c, size, rng.uniform(0, math.pi))
        if all(polygon_distance(poly, o) >= GAP for o in [*out, *walls]):
            out.append(poly)
    return out


def generate(
    seed: int, n: int, *, width: float = 20.0, height: float = 14.0, speed: float = 0.3
) -> dict[str, Any]:
    """The fleet scenario of ``seed`` with ``n`` robots (see the module docstring):
    ``width``, ``height`` [m], ``speed`` [m/s]. Raises :class:`FleetWorldError`."""
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise FleetWorldError(f"seed: expected a non-negative integer, got {seed!r}")
    if not 1 <= n <= int((height - 3.0) / 1.2) + 1:
        raise FleetWorldError(f"n: 1 to {int((height - 3.0) / 1.2) + 1} robots fit, got {n}")
    if not (width >= 12.0 and height >= 6.0 and speed > 0):
        raise FleetWorldError("need width >= 12 m, height >= 6 m and speed > 0 m/s")
    ys = lanes(n, height)
    starts = [(1.5, y) for y in ys]
    goals = [(width - 1.5, y) for y in ys]
    for attempt in range(MAX_ATTEMPTS):
        rng = np.random.default_rng([seed, attempt])
        boxes = _boxes(rng, width, height)
        world = _polys_world((0.0, 0.0, width, height), boxes)
        routes = [_plan(world, s, g, full=True) for s, g in zip(starts, goals, strict=True)]
        if all(r is not None for r in routes):
            break
    else:
        raise FleetWorldError(f"seed {seed}: no box set lets {n} robots through")
    longest = max(r[1] for r in routes if r is not None)
    return {
        "name": f"fleet-{seed}-{n}",
        "description": (
            f"Fleet floor, seed {seed}: {len(boxes)} known boxes, {n} robot(s) crossing "
            f"{width:g} m in lanes of their own (experiments/fleet.py); longest route "
            f"{longest:.2f} m."
        ),
        "seed": seed,
        "world": {
            "bounds": [0.0, 0.0, width, height],
            "obstacles": [
                {"name": f"box-{i}", "polygon": [[_r(x), _r(y)] for x, y in poly]}
                for i, poly in enumerate(boxes)
            ],
        },
        "robots": [
            {
                "id": f"r{i + 1}",
                "start": [_r(s[0]), _r(s[1]), 0.0],
                "goal": [_r(g[0]), _r(g[1])],
                "sensors": {"sonar": True, "laser": True},
            }
            for i, (s, g) in enumerate(zip(starts, goals, strict=True))
        ],
        "task": {
            "goal": [_r(goals[0][0]), _r(goals[0][1])],
            "speed": speed,
            "epsilon": 0.2,
            "time_limit": _r(max(120.0, 4.0 * longest / speed)),
        },
    }
