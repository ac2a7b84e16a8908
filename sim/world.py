"""The physics world: a pymunk 7 Space with robots, static and moving obstacles (pure core).

Zero gravity, a fixed step (10 ms of sim time by default), no wall clock. Each robot is a
dynamic pymunk body (a circle of the robot's radius, infinite moment of inertia so contacts
never spin it) whose velocity is set every step from its :class:`sim.robot.DiffDrive`; the
contact solver then removes whatever part of that velocity would drive it into a wall, a
moving box or another robot. The body's *actual* displacement over the step is fed back to
the drive's encoders, so a blocked robot's encoders stop counting as the robot stops moving.

The world is walled in along its bounds. Static obstacles are convex polygons on the static
body; moving obstacles are kinematic boxes following their waypoints. Contacts are counted per
robot: one per contact start (a pymunk ``begin`` with any other shape).

Ray casting for the sensors (:meth:`World.cast_rays`) is an analytic numpy caster over the
same geometry pymunk collides with (polygon edges, moving boxes' current edges, other robots'
circles), excluding the casting robot's own body. :meth:`World.cast_rays_pymunk` does the same
with pymunk segment queries and a :class:`pymunk.ShapeFilter` (group = the robot's own
group); it is the reference the tests compare against, and ``benchmarks/bench_sim.py`` shows
why the numpy caster is the default.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np
import pymunk

from sim.robot import DiffDrive, RobotParams
from sim.scenario import DynamicObstacleSpec, Polygon, RobotSpec, Scenario, WorldSpec

DT = 0.01
"""Default physics step [s of sim time]."""

ROBOT_TYPE = 1
STATIC_TYPE = 2
MOVING_TYPE = 3
BOUNDS_THICKNESS = 1.0  # [m]; thick so nothing tunnels out


class SimRobot:
    """A robot in the world: its spec, drive model, pymunk body and contact count."""

    def __init__(
        self,
        *,
        spec: RobotSpec,
        drive: DiffDrive,
        body: pymunk.Body,
        shape: pymunk.Circle,
        group: int,
    ) -> None:
        """spec: scenario robot; drive: its base; body/shape: pymunk objects; group: filter
        group of its shape (excluded from its own ray casts)."""
        self.spec = spec
        self.id = spec.id
        self.params: RobotParams = spec.params
        self.drive = drive
        self.body = body
        self.shape = shape
        self.group = group
        self.collisions = 0
        self.distance = 0.0  # true path length travelled [m]
        self.command_velocity = (0.0, 0.0)  # (v [m/s], w [rad/s]) the drive asks for
        body.velocity_func = self._velocity_func

    def _velocity_func(self, body: pymunk.Body, gravity: object, damping: float, dt: float) -> None:
        # Chipmunk integrates positions first, then calls this, then solves contacts. Setting
        # the velocity here (and not before the step) lets the solver remove the part that
        # would push into an obstacle before the next step's position update uses it;
        # setting it before the step would let the body sink into walls by v*dt every step.
        v, w = self.command_velocity
        heading = body.angle + 0.5 * w * dt  # mid-step heading over the coming step
        body.velocity = (v * math.cos(heading), v * math.sin(heading))
        body.angular_velocity = w

    @property
    def pose(self) -> tuple[float, float, float]:
        """Ground-truth (x [m], y [m], theta [rad], wrapped to (-pi, pi]) in the map frame."""
        x, y = self.body.position
        th = math.atan2(math.sin(self.body.angle), math.cos(self.body.angle))
        return float(x), float(y), th


class MovingObstacle:
    """A kinematic box whose centre follows waypoints at a constant speed."""

    def __init__(self, *, spec: DynamicObstacleSpec, body: pymunk.Body, shape: pymunk.Poly) -> None:
        """spec: scenario obstacle; body/shape: its kinematic pymunk body and box."""
        self.spec = spec
        self.body = body
        self.shape = shape
        self._next = 1 if len(spec.waypoints) > 1 else 0
        self.done = len(spec.waypoints) < 2 or spec.speed == 0.0

    def set_velocity(self, dt: float) -> None:
        """Point the body at its next waypoint so that it lands on it, not past it."""
        if self.done:
            self.body.velocity = (0.0, 0.0)
            return
        wps = self.spec.waypoints
        budget = self.spec.speed * dt  # distance to cover this step [m]
        pos = np.array(self.body.position, dtype=float)
        target = pos.copy()
        # Walk along the waypoint list for this step's travel (several waypoints if close).
        while budget > 1e-12 and not self.done:
            wp = np.array(wps[self._next], dtype=float)
            gap = float(np.linalg.norm(wp - target))
            if gap > budget:
                target = target + (wp - target) * (budget / gap)
                budget = 0.0
            else:
                target = wp
                budget -= gap
                self._advance()
        self.body.velocity = tuple((target - pos) / dt)

    def _advance(self) -> None:
        n = len(self.spec.waypoints)
        if self._next + 1 < n:
            self._next += 1
        elif self.spec.loop:
            self._next = 0
        else:
            self.done = True

    def state(self) -> dict[str, Any]:
        """Where it is [m] and where it heads (index of its next waypoint), as plain data."""
        return {"position": list(self.body.position), "next": self._next, "done": self.done}

    def load_state(self, state: dict[str, Any]) -> None:
        """Put back a :meth:`state`; ValueError if the waypoint index does not fit."""
        nxt = int(state["next"])
        if not 0 <= nxt < max(len(self.spec.waypoints), 1):
            raise ValueError(f"next waypoint {nxt} of {len(self.spec.waypoints)}")
        x, y = (float(v) for v in state["position"])
        self.body.position = (x, y)
        self._next = nxt
        self.done = bool(state["done"])

    def polygon(self) -> Polygon:
        """The box's current corners [m] (map frame, CCW)."""
        return tuple(
            (float(v.x), float(v.y))
            for v in (self.body.local_to_world(p) for p in self.shape.get_vertices())
        )


class World:
    """The simulated world; ``step()`` advances it by ``dt`` [s] of sim time."""

    def __init__(self, *, spec: WorldSpec, dt: float = DT) -> None:
        """spec: world geometry; dt: fixed physics step [s]."""
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
        self.spec = spec
        self.dt = dt
        self.t = 0.0
        self.steps = 0
        self.space = pymunk.Space()
        self.space.gravity = (0.0, 0.0)
        self.space.damping = 1.0
        # pymunk's default slop (0.1) is tuned for pixels; in metres allow 1 mm of overlap.
        self.space.collision_slop = 0.001
        self.robots: dict[str, SimRobot] = {}
        self._shape_robot: dict[pymunk.Shape, SimRobot] = {}
        self.moving: list[MovingObstacle] = []
        self._add_bounds()
        for obs in spec.obstacles:
            shape = pymunk.Poly(self.space.static_body, list(obs.polygon))
            shape.friction = 0.0
            shape.collision_type = STATIC_TYPE
            self.space.add(shape)
        for dyn in spec.dynamic:
            self._add_moving(dyn)
        self.space.on_collision(ROBOT_TYPE, None, begin=self._on_begin)
        # Static edges for the numpy ray caster: rows of (px, py, ex, ey), segment p -> p + e.
        polys = [o.polygon for o in spec.obstacles]
        self._static_edges = np.vstack([_edges(polys), _edges([self._bounds_polygon()])])
        # Where each obstacle polygon's edges start (the bounds' edges, last, are a room).
        self._static_starts = _starts(polys)
        self._cache_step = -1
        self._cache: tuple[Any, ...] | None = None

    # -- construction -------------------------------------------------------------------
    def _bounds_polygon(self) -> Polygon:
        x0, y0, x1, y1 = self.spec.bounds
        return ((x0, y0), (x1, y0), (x1, y1), (x0, y1))

    def _add_bounds(self) -> None:
        x0, y0, x1, y1 = self.spec.bounds
        t = BOUNDS_THICKNESS
        for box in (
            ((x0 - t, y0 - t), (x1 + t, y0)),
            ((x0 - t, y1), (x1 + t, y1 + t)),
            ((x0 - t, y0), (x0, y1)),
            ((x1, y0), (x1 + t, y1)),
        ):
            (ax, ay), (bx, by) = box
            shape = pymunk.Poly(self.space.static_body, [(ax, ay), (bx, ay), (bx, by), (ax, by)])
            shape.friction = 0.0
            shape.collision_type = STATIC_TYPE
            self.space.add(shape)

    def _add_moving(self, dyn: DynamicObstacleSpec) -> None:
        body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        body.position = dyn.waypoints[0]
        shape = pymunk.Poly.create_box(body, dyn.size)
        shape.friction = 0.0
        shape.collision_type = MOVING_TYPE
        self.space.add(body, shape)
        self.moving.append(MovingObstacle(spec=dyn, body=body, shape=shape))

    def add_robot(self, spec: RobotSpec, *, rng: np.random.Generator | None = None) -> SimRobot:
        """Put a robot at its start pose; rng seeds its odometry noise."""
        if spec.id in self.robots:
            raise ValueError(f"robot id {spec.id!r} is already in the world")
        p = spec.params
        body = pymunk.Body(p.mass, math.inf)
        body.position = (spec.start[0], spec.start[1])
        body.angle = spec.start[2]
        shape = pymunk.Circle(body, p.radius)
        shape.friction = 0.0
        shape.elasticity = 0.0
        shape.collision_type = ROBOT_TYPE
        group = len(self.robots) + 1
        shape.filter = pymunk.ShapeFilter(group=group)
        self.space.add(body, shape)
        drive = DiffDrive(params=p, odometry_error=spec.odometry_error, rng=rng)
        robot = SimRobot(spec=spec, drive=drive, body=body, shape=shape, group=group)
        self.robots[spec.id] = robot
        self._shape_robot[shape] = robot
        return robot

    @classmethod
    def from_scenario(cls, scenario: Scenario, *, dt: float = DT) -> World:
        """A world with the scenario's geometry and robots; odometry noise seeded from
        ``scenario.seed`` and each robot's index."""
        world = cls(spec=scenario.world, dt=dt)
        for i, r in enumerate(scenario.robots):
            world.add_robot(r, rng=np.random.default_rng([scenario.seed, i, 1]))
        return world

    # -- stepping -----------------------------------------------------------------------
    def _on_begin(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        # A wildcard handler runs once per robot shape in the pair (robot-robot: twice, once
        # from each side), so count only the first shape of this call.
        robot = self._shape_robot.get(arbiter.shapes[0])
        if robot is not None:
            robot.collisions += 1

    def step(self) -> None:
        """Advance the world by one fixed step of ``dt`` seconds."""
        dt = self.dt
        before = []
        for robot in self.robots.values():
            # Applied inside the step by the body's velocity_func, so that the contact solver
            # corrects it before it moves the body (see SimRobot._velocity_func).
            robot.command_velocity = robot.drive.body_velocity(self.t, dt)
            before.append((robot, robot.body.position, robot.body.angle))
        for obs in self.moving:
            obs.set_velocity(dt)
        self.space.step(dt)
        for robot, pos0, ang0 in before:
            body = robot.body
            dx, dy = body.position - pos0
            dth = body.angle - ang0
            mid = ang0 + 0.5 * dth
            ds = dx * math.cos(mid) + dy * math.sin(mid)  # sideways slip turns no wheel
            robot.drive.record_motion(ds, dth)
            robot.distance += math.hypot(dx, dy)
        self.steps += 1
        self.t = self.steps * dt

    def run(self, seconds: float) -> None:
        """Step for ``seconds`` [s] of sim time (rounded to whole steps)."""
        for _ in range(int(round(seconds / self.dt))):
            self.step()

    # -- queries ------------------------------------------------------------------------
    def static_polygons(self, *, known: bool | None = None) -> tuple[Polygon, ...]:
        """Static obstacle polygons [m]; ``known`` = True/False filters by ObstacleSpec.known."""
        return tuple(o.polygon for o in self.spec.obstacles if known is None or o.known == known)

    def dynamic_polygons(self) -> tuple[Polygon, ...]:
        """Moving obstacles' current corners [m]."""
        return tuple(m.polygon() for m in self.moving)

    def _geometry(self) -> tuple[Any, ...]:
        if self._cache_step != self.steps or self._cache is None:
            edges = self._static_edges
            solid, starts = self._static_edges[:-4], self._static_starts
            if self.moving:
                boxes = [m.polygon() for m in self.moving]
                moving = _edges(boxes)
                edges = np.vstack([edges, moving])
                starts = np.concatenate([starts, len(solid) + _starts(boxes)])
                solid = np.vstack([solid, moving])
            ids = list(self.robots)
            centres = np.array(
                [tuple(self.robots[i].body.position) for i in ids], dtype=float
            ).reshape(-1, 2)
            radii = np.array([self.robots[i].params.radius for i in ids], dtype=float)
            self._cache = (edges, centres, radii, ids, solid, starts)
            self._cache_step = self.steps
        return self._cache

    def cast_rays(
        self,
        origins: np.ndarray,
        angles: np.ndarray,
        max_range: float,
        exclude: str | None = None,
        *,
        check_inside: bool = True,
    ) -> np.ndarray:
        """Distance [m] along each ray (origin [m], angle [rad], map frame) to the first hit,
        or ``inf`` when nothing lies within ``max_range`` [m]. The robot ``exclude`` (its id)
        is transparent to its own rays. A ray starting inside an obstacle reads 0; a caller
        whose origins cannot be inside one (a laser at the robot's centre) may skip that
        test with ``check_inside=False``."""
        edges, centres, radii, ids, solid, starts = self._geometry()
        o = np.asarray(origins, dtype=float).reshape(-1, 2)
        a = np.asarray(angles, dtype=float).reshape(-1)
        d = np.stack([np.cos(a), np.sin(a)], axis=1)
        best = _ray_edges(o, d, edges)
        # A ray that starts inside an obstacle (a sonar pressed into a wall by the contact
        # solver's millimetre of slop) hits it at once, not at its far side.
        if check_inside:
            best[_inside_any(o, solid, starts)] = 0.0
        if len(ids):
            mask = np.array([i != exclude for i in ids])
            if mask.any():
                best = np.minimum(best, _ray_circles(o, d, centres[mask], radii[mask]))
        best[best > max_range] = np.inf
        return best

    def cast_rays_pymunk(
        self, origins: np.ndarray, angles: np.ndarray, max_range: float, exclude: str | None = None
    ) -> np.ndarray:
        """As :meth:`cast_rays`, with pymunk segment queries (reference implementation)."""
        group = self.robots[exclude].group if exclude is not None else 0
        filt = pymunk.ShapeFilter(group=group)
        out = np.full(len(angles), np.inf)
        for k, ((ox, oy), ang) in enumerate(
            zip(np.asarray(origins, float), np.asarray(angles, float), strict=True)
        ):
            end = (ox + max_range * math.cos(ang), oy + max_range * math.sin(ang))
            hit = self.space.segment_query_first((ox, oy), end, 0.0, filt)
            if hit is not None:
                out[k] = hit.alpha * max_range
        return out


def _edges(polys: Iterable[Polygon]) -> np.ndarray:
    rows = []
    for poly in polys:
        n = len(poly)
        for i in range(n):
            (ax, ay), (bx, by) = poly[i], poly[(i + 1) % n]
            rows.append((ax, ay, bx - ax, by - ay))
    return np.array(rows, dtype=float).reshape(-1, 4)


def _starts(polys: Iterable[Polygon]) -> np.ndarray:
    """Index of each polygon's first edge in ``_edges(polys)``."""
    sizes = [len(p) for p in polys]
    return np.cumsum([0] + sizes[:-1]).astype(int) if sizes else np.zeros(0, dtype=int)


def _inside_any(o: np.ndarray, edges: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """For each point, whether it lies inside any of the convex polygons whose edges are
    ``edges`` grouped from ``starts`` (either winding)."""
    if len(starts) == 0:
        return np.zeros(len(o), dtype=bool)
    px, py, ex, ey = (edges[:, i][None, :] for i in range(4))
    cross = ex * (o[:, 1:2] - py) - ey * (o[:, 0:1] - px)
    left = np.logical_and.reduceat(cross >= 0.0, starts, axis=1)
    right = np.logical_and.reduceat(cross <= 0.0, starts, axis=1)
    return (left | right).any(axis=1)


def _ray_edges(o: np.ndarray, d: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Nearest t >= 0 with o + t d on any segment (rows of edges), inf if none."""
    if len(edges) == 0:
        return np.full(len(o), np.inf)
    px, py, ex, ey = (edges[:, i][None, :] for i in range(4))
    dx, dy = d[:, 0:1], d[:, 1:2]
    wx, wy = px - o[:, 0:1], py - o[:, 1:2]
    den = dx * ey - dy * ex
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (wx * ey - wy * ex) / den
        s = (wx * dy - wy * dx) / den
    ok = (np.abs(den) > 1e-12) & (t >= 0.0) & (s >= -1e-9) & (s <= 1.0 + 1e-9)
    t = np.where(ok, t, np.inf)
    return t.min(axis=1)


def _ray_circles(o: np.ndarray, d: np.ndarray, c: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Nearest t >= 0 where o + t d enters any circle (centres c, radii r), inf if none."""
    if len(c) == 0:
        return np.full(len(o), np.inf)
    mx = o[:, 0:1] - c[None, :, 0]
    my = o[:, 1:2] - c[None, :, 1]
    b = mx * d[:, 0:1] + my * d[:, 1:2]
    cc = mx * mx + my * my - (r * r)[None, :]
    disc = b * b - cc
    with np.errstate(invalid="ignore"):
        t = -b - np.sqrt(disc)
    t = np.where(cc < 0.0, 0.0, t)  # starting inside another robot's body: hit at once
    ok = (disc >= 0.0) & (t >= 0.0)
    return np.where(ok, t, np.inf).min(axis=1)
