"""Scenarios: a world, its robots and their task, loaded from TOML (pure; no zenoh).

``load_scenario(name_or_path, overrides)`` reads ``sim/scenarios/<name>.toml`` (or a path)
and returns a frozen :class:`Scenario`. Any malformed file raises :class:`ScenarioError`,
whose message names the file and the field (``.path`` and ``.field`` carry them too).
``overrides`` are the CLI's ``--set key=value`` strings (see :data:`OVERRIDES`).

File format (all lengths in m, angles in rad, speeds in m/s, times in s of sim time; map
frame, REP-103)::

    description = "free text"        # optional
    seed = 0                         # optional, default 0

    [world]
    bounds = [xmin, ymin, xmax, ymax]   # the world is walled in along its bounds

    [[world.obstacles]]              # one of polygon / box / wall; convex polygons only
    name = "box"
    polygon = [[x, y], ...]          # or: box = {center = [x, y], size = [w, h]}
                                     # or: wall = {a = [x, y], b = [x, y], thickness = 0.1}
    known = true                     # false: left out of the planner's map (§5.3)
    landmark = true                  # optional, default false: a post, at most 0.3 m
                                     # across, that RADIC's landmark tracker (Fig. 3-E)
                                     # looks for in the laser (Scenario.landmarks())

    [[world.dynamic]]                # a box moving along waypoints
    name = "cart"
    size = [w, h]
    waypoints = [[x, y], ...]        # starts at the first one
    speed = 0.2
    loop = true                      # false: stop at the last waypoint

    [world.places]
    kitchen = [x, y]

    [[robots]]
    id = "r1"
    start = [x, y, theta]
    params = {radius = 0.26}         # optional: any sim.robot.RobotParams field
    odometry_error = {enabled = false}  # optional: sim.robot.OdometryError fields
    sensors = {sonar = true, laser = true}

    [field]                          # optional: the §5.4 transmission field, whose points
    falloff = 0.5                    # are the places named field-*; strength lost per
    strength = {field-1 = 0.6}       # metre [1/m]; peak strength [1] of each point
                                     # (1 for those not named)

    [task]
    points = [[x, y], ...]           # optional plan points
    goal = "kitchen"                 # optional: a place name or [x, y]
    speed = 0.2
    epsilon = 0.15
    floating_points = false          # default false (see TaskSpec)
    goal_timeout = 30                # optional
    avoid_past = false
    time_limit = 300

Exceptions::

    ValueError
    └── ScenarioError     a scenario file, field or override is wrong; names file and field
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

from protocol.keys import is_chunk
from sim.robot import OdometryError, RobotParams

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"

FIELD_PREFIX = "field-"
"""Places whose name starts with this are the transmission field's points (§5.4)."""
FIELD_FALLOFF = 0.5
"""The field's default falloff [1/m]: strength lost per metre from a point."""

Point = tuple[float, float]
Polygon = tuple[Point, ...]


class ScenarioError(ValueError):
    """A scenario cannot be loaded; ``path`` is the file and ``field`` the offending field."""

    def __init__(self, path: str | Path, field: str, detail: str) -> None:
        super().__init__(f"{path}: field '{field}': {detail}")
        self.path = str(path)
        self.field = field
        self.detail = detail


# -- spec dataclasses (field names are a contract: see notes/TEAM.md) -------------------


LANDMARK_MAX_SIZE = 0.3
"""[m] the widest a landmark (a post) may be: its largest vertex-to-vertex distance. The
tracker finds a post as a short cluster of laser beams; a wider obstacle is no post."""


class LandmarkSpec(NamedTuple):
    """A post of the scenario, for a landmark tracker: ``id`` (the obstacle's name), its
    centre ``x``, ``y`` [m] (map frame; the polygon's centroid) and ``radius`` [m] (of the
    circle of the same area: what the laser sees of a round post, within millimetres of
    a regular polygon's inner and outer radius)."""

    id: str
    x: float
    y: float
    radius: float


@dataclass(frozen=True)
class ObstacleSpec:
    """A static convex obstacle: ``polygon`` vertices [m] (map frame, CCW), ``known`` to the
    planner's map or not, ``landmark``: a post a landmark tracker may track (Fig. 3-E)."""

    name: str
    polygon: Polygon
    known: bool = True
    landmark: bool = False

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form (``landmark`` only when set, so other scenarios' dicts, and the
        checkpoint fingerprints made of them, stay as they were)."""
        out: dict[str, Any] = {
            "name": self.name,
            "polygon": [list(p) for p in self.polygon],
            "known": self.known,
        }
        if self.landmark:
            out["landmark"] = True
        return out

    def landmark_spec(self) -> LandmarkSpec:
        """This obstacle as a post: its name, centroid [m] and equal-area radius [m]."""
        area = _signed_area(self.polygon)
        n = len(self.polygon)
        cx = cy = 0.0
        for i in range(n):
            (x0, y0), (x1, y1) = self.polygon[i], self.polygon[(i + 1) % n]
            cross = x0 * y1 - x1 * y0
            cx += (x0 + x1) * cross
            cy += (y0 + y1) * cross
        return LandmarkSpec(
            self.name, cx / (6.0 * area), cy / (6.0 * area), math.sqrt(abs(area) / math.pi)
        )


@dataclass(frozen=True)
class DynamicObstacleSpec:
    """A box of ``size`` (w, h) [m] whose centre moves along ``waypoints`` [m] at ``speed``
    [m/s], from the first waypoint; ``loop`` returns to the first after the last."""

    name: str
    size: Point
    waypoints: tuple[Point, ...]
    speed: float
    loop: bool = True

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form."""
        return {
            "name": self.name,
            "size": list(self.size),
            "waypoints": [list(p) for p in self.waypoints],
            "speed": self.speed,
            "loop": self.loop,
        }


@dataclass(frozen=True)
class WorldSpec:
    """``bounds`` (xmin, ymin, xmax, ymax) [m], walled; static ``obstacles``; ``dynamic``
    obstacles; named ``places`` {name: (x, y)} [m]."""

    bounds: tuple[float, float, float, float]
    obstacles: tuple[ObstacleSpec, ...] = ()
    dynamic: tuple[DynamicObstacleSpec, ...] = ()
    places: dict[str, Point] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form."""
        return {
            "bounds": list(self.bounds),
            "obstacles": [o.to_dict() for o in self.obstacles],
            "dynamic": [d.to_dict() for d in self.dynamic],
            "places": {k: list(v) for k, v in self.places.items()},
        }

    def known_polygons(self) -> tuple[Polygon, ...]:
        """Polygons of the obstacles a planner may know (``known = true``)."""
        return tuple(o.polygon for o in self.obstacles if o.known)

    def landmarks(self) -> tuple[LandmarkSpec, ...]:
        """The posts (``landmark = true``), in file order."""
        return tuple(o.landmark_spec() for o in self.obstacles if o.landmark)


@dataclass(frozen=True)
class SensorsSpec:
    """Which sensors a robot carries: the 8-sonar front ring and/or the 180-degree laser."""

    sonar: bool = True
    laser: bool = True

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form."""
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class RobotSpec:
    """One robot: ``id``, ``start`` (x [m], y [m], theta [rad]) in the map frame, ``params``,
    ``odometry_error`` model, ``sensors``."""

    id: str
    start: tuple[float, float, float]
    params: RobotParams = field(default_factory=RobotParams)
    odometry_error: OdometryError = field(default_factory=OdometryError)
    sensors: SensorsSpec = field(default_factory=SensorsSpec)
    goal: str | Point | None = None
    """This robot's own goal (a place name or (x, y) [m]) instead of the task's."""
    points: tuple[Point, ...] | None = None
    """This robot's own plan points [m] instead of the task's."""

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form (None fields are left out, as TOML has no null)."""
        out: dict[str, Any] = {
            "id": self.id,
            "start": list(self.start),
            "params": self.params.to_dict(),
            "odometry_error": self.odometry_error.to_dict(),
            "sensors": self.sensors.to_dict(),
        }
        if self.goal is not None:
            out["goal"] = self.goal if isinstance(self.goal, str) else list(self.goal)
        if self.points is not None:
            out["points"] = [list(p) for p in self.points]
        return out


@dataclass(frozen=True)
class TaskSpec:
    """The task: plan ``points`` [m] (map frame) and/or a ``goal`` (place name or (x, y)),
    ``speed`` [m/s], ``epsilon`` [m] (within), ``floating_points``, ``goal_timeout`` [s] or
    None, ``avoid_past``, ``time_limit`` [s of sim time].

    Floating points (§4.3.3), avoid-past and goal timeouts are off unless a scenario
    says otherwise. Measured on the 20 generated clutter worlds (hybrid, rtf 8):
    floating points on, 15/20 successes, median distance 1.26x the ideal (off: 15/20,
    1.37x), but in one of 8 hybrid office runs to the kitchen with them on the robot
    did not finish, a regression not yet understood, so they stay opt-in
    (``--set floating_points=true``); avoid-past on as well made the clutter runs
    longer (median time ~111 s against ~80 s over the first 12 worlds) with no more
    successes; a goal timeout skips a point, which no success allows."""

    points: tuple[Point, ...] | None = None
    goal: str | Point | None = None
    speed: float = 0.2
    epsilon: float = 0.15
    floating_points: bool = False
    goal_timeout: float | None = None
    avoid_past: bool = False
    time_limit: float = 300.0

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form (None fields are left out, as TOML has no null)."""
        out: dict[str, Any] = {
            "speed": self.speed,
            "epsilon": self.epsilon,
            "floating_points": self.floating_points,
            "avoid_past": self.avoid_past,
            "time_limit": self.time_limit,
        }
        if self.points is not None:
            out["points"] = [list(p) for p in self.points]
        if self.goal is not None:
            out["goal"] = self.goal if isinstance(self.goal, str) else list(self.goal)
        if self.goal_timeout is not None:
            out["goal_timeout"] = self.goal_timeout
        return out


@dataclass(frozen=True)
class Scenario:
    """A loaded scenario: ``name``, source ``path``, ``world``, ``robots``, ``task``, ``seed``."""

    name: str
    path: str
    world: WorldSpec
    robots: tuple[RobotSpec, ...]
    task: TaskSpec
    seed: int = 0
    description: str = ""
    field_falloff: float = FIELD_FALLOFF
    """The transmission field's falloff [1/m] (``[field] falloff``)."""
    field_strength: dict[str, float] = field(default_factory=dict)
    """Peak strength [1] of the field points named in ``[field] strength`` (others: 1)."""

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form, TOML-shaped: ``Scenario.from_dict(s.to_dict(), s.path)`` == s."""
        out: dict[str, Any] = {
            "name": self.name,
            "seed": self.seed,
            "world": self.world.to_dict(),
            "robots": [r.to_dict() for r in self.robots],
            "task": self.task.to_dict(),
        }
        if self.description:
            out["description"] = self.description
        if self.field_strength or self.field_falloff != FIELD_FALLOFF:
            out["field"] = {"falloff": self.field_falloff, "strength": dict(self.field_strength)}
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any], path: str | Path = "<dict>") -> Scenario:
        """Validate a TOML-shaped dict; errors name ``path`` and the field."""
        return _Parser(Path(path) if not isinstance(path, Path) else path).scenario(data)

    def robot(self, robot_id: str) -> RobotSpec:
        """The robot with this id (KeyError if none)."""
        for r in self.robots:
            if r.id == robot_id:
                return r
        raise KeyError(robot_id)

    def landmarks(self) -> tuple[LandmarkSpec, ...]:
        """The world's posts (``landmark = true``): (id, x [m], y [m], radius [m]) each,
        map frame."""
        return self.world.landmarks()

    def task_for(self, robot_id: str) -> TaskSpec:
        """The task of robot ``robot_id``: the scenario's, with the robot's own goal or
        points in place of the task's when it has them (KeyError if no such robot)."""
        r = self.robot(robot_id)
        if r.goal is not None:
            return dataclasses.replace(self.task, goal=r.goal, points=None)
        if r.points is not None:
            return dataclasses.replace(self.task, goal=None, points=r.points)
        return self.task


# -- parsing ----------------------------------------------------------------------------


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


class _Parser:
    def __init__(self, path: Path) -> None:
        self.path = path

    def err(self, fld: str, detail: str) -> ScenarioError:
        return ScenarioError(self.path, fld, detail)

    # primitives
    def number(self, value: Any, fld: str, *, positive: bool = False, min0: bool = False) -> float:
        if not _is_number(value) or not math.isfinite(value):
            raise self.err(fld, f"expected a finite number, got {value!r}")
        if positive and value <= 0:
            raise self.err(fld, f"must be > 0, got {value!r}")
        if min0 and value < 0:
            raise self.err(fld, f"must be >= 0, got {value!r}")
        return float(value)

    def boolean(self, value: Any, fld: str) -> bool:
        if not isinstance(value, bool):
            raise self.err(fld, f"expected true or false, got {value!r}")
        return value

    def string(self, value: Any, fld: str) -> str:
        if not isinstance(value, str) or not value:
            raise self.err(fld, f"expected a non-empty string, got {value!r}")
        return value

    def table(self, value: Any, fld: str) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.err(fld, f"expected a table, got {type(value).__name__}")
        return value

    def array(self, value: Any, fld: str) -> list[Any]:
        if not isinstance(value, list):
            raise self.err(fld, f"expected an array, got {type(value).__name__}")
        return value

    def point(self, value: Any, fld: str, n: int = 2) -> tuple[float, ...]:
        if not isinstance(value, list) or len(value) != n:
            raise self.err(fld, f"expected [{', '.join('xyθ'[:n])}] ({n} numbers), got {value!r}")
        return tuple(self.number(v, f"{fld}[{i}]") for i, v in enumerate(value))

    def points(self, value: Any, fld: str, minimum: int = 1) -> tuple[Point, ...]:
        arr = self.array(value, fld)
        if len(arr) < minimum:
            raise self.err(fld, f"expected at least {minimum} point(s), got {len(arr)}")
        return tuple(self.point(p, f"{fld}[{i}]") for i, p in enumerate(arr))  # type: ignore[misc]

    def keys(self, tbl: dict[str, Any], fld: str, allowed: set[str], required: set[str]) -> None:
        unknown = sorted(set(tbl) - allowed)
        if unknown:
            where = f"{fld}.{unknown[0]}" if fld else unknown[0]
            raise self.err(where, f"unknown field (allowed: {', '.join(sorted(allowed))})")
        for key in sorted(required):
            if key not in tbl:
                raise self.err(f"{fld}.{key}" if fld else key, "missing required field")

    # sections
    def scenario(self, data: dict[str, Any]) -> Scenario:
        data = self.table(data, "<top>")
        self.keys(
            data,
            "",
            {"name", "description", "seed", "world", "robots", "task", "field"},
            {"world", "robots"},
        )
        name = self.string(data.get("name", self.path.stem), "name")
        seed = data.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise self.err("seed", f"expected a non-negative integer, got {seed!r}")
        description = data.get("description", "")
        if not isinstance(description, str):
            raise self.err("description", f"expected a string, got {description!r}")
        world = self.world(data["world"])
        robots_raw = self.array(data["robots"], "robots")
        if not robots_raw:
            raise self.err("robots", "at least one robot is needed")
        robots = tuple(self.robot(r, f"robots[{i}]", world) for i, r in enumerate(robots_raw))
        ids = [r.id for r in robots]
        for i, rid in enumerate(ids):
            if rid in ids[:i]:
                raise self.err(f"robots[{i}].id", f"duplicate robot id {rid!r}")
        task = self.task(data.get("task", {}), world)
        falloff, strength = self.field(data.get("field", {}), world)
        return Scenario(
            name=name,
            path=str(self.path),
            world=world,
            robots=robots,
            task=task,
            seed=seed,
            description=description,
            field_falloff=falloff,
            field_strength=strength,
        )

    def field(self, value: Any, world: WorldSpec) -> tuple[float, dict[str, float]]:
        tbl = self.table(value, "field")
        self.keys(tbl, "field", {"falloff", "strength"}, set())
        falloff = self.number(tbl.get("falloff", FIELD_FALLOFF), "field.falloff", positive=True)
        strength: dict[str, float] = {}
        points = sorted(n for n in world.places if n.startswith(FIELD_PREFIX))
        for name, v in self.table(tbl.get("strength", {}), "field.strength").items():
            if name not in points:
                raise self.err(
                    f"field.strength.{name}",
                    f"no field point of that name (places named {FIELD_PREFIX}*: "
                    f"{', '.join(points) or 'none'})",
                )
            strength[name] = self.number(v, f"field.strength.{name}", positive=True)
        return falloff, strength

    def world(self, value: Any) -> WorldSpec:
        tbl = self.table(value, "world")
        self.keys(tbl, "world", {"bounds", "obstacles", "dynamic", "places"}, {"bounds"})
        b = self.point(tbl["bounds"], "world.bounds", 4)
        if not (b[0] < b[2] and b[1] < b[3]):
            raise self.err("world.bounds", f"need xmin < xmax and ymin < ymax, got {list(b)}")
        bounds = (b[0], b[1], b[2], b[3])
        obstacles = tuple(
            self.obstacle(o, f"world.obstacles[{i}]")
            for i, o in enumerate(self.array(tbl.get("obstacles", []), "world.obstacles"))
        )
        dynamic = tuple(
            self.dynamic(o, f"world.dynamic[{i}]", bounds)
            for i, o in enumerate(self.array(tbl.get("dynamic", []), "world.dynamic"))
        )
        names = [o.name for o in obstacles] + [d.name for d in dynamic]
        for i, n in enumerate(names):
            if n in names[:i]:
                raise self.err("world.obstacles", f"duplicate obstacle name {n!r}")
        places: dict[str, Point] = {}
        for key, p in self.table(tbl.get("places", {}), "world.places").items():
            pt = self.point(p, f"world.places.{key}")
            self.inside(pt, bounds, f"world.places.{key}")
            places[key] = (pt[0], pt[1])
        return WorldSpec(bounds=bounds, obstacles=obstacles, dynamic=dynamic, places=places)

    def inside(self, p: tuple[float, ...], bounds: tuple[float, ...], fld: str) -> None:
        if not (bounds[0] <= p[0] <= bounds[2] and bounds[1] <= p[1] <= bounds[3]):
            raise self.err(fld, f"point ({p[0]}, {p[1]}) is outside world.bounds {list(bounds)}")

    def obstacle(self, value: Any, fld: str) -> ObstacleSpec:
        tbl = self.table(value, fld)
        self.keys(tbl, fld, {"name", "polygon", "box", "wall", "known", "landmark"}, {"name"})
        name = self.string(tbl["name"], f"{fld}.name")
        shapes = [k for k in ("polygon", "box", "wall") if k in tbl]
        if len(shapes) != 1:
            raise self.err(fld, "give exactly one of polygon, box or wall")
        kind = shapes[0]
        sub = f"{fld}.{kind}"
        if kind == "polygon":
            poly = self.points(tbl["polygon"], sub, minimum=3)
        elif kind == "box":
            box = self.table(tbl["box"], sub)
            self.keys(box, sub, {"center", "size", "angle"}, {"center", "size"})
            c = self.point(box["center"], f"{sub}.center")
            s = self.point(box["size"], f"{sub}.size")
            if s[0] <= 0 or s[1] <= 0:
                raise self.err(f"{sub}.size", f"sizes must be > 0, got {list(s)}")
            ang = self.number(box.get("angle", 0.0), f"{sub}.angle")
            poly = box_polygon(c, s, ang)
        else:
            wall = self.table(tbl["wall"], sub)
            self.keys(wall, sub, {"a", "b", "thickness"}, {"a", "b"})
            a = self.point(wall["a"], f"{sub}.a")
            bpt = self.point(wall["b"], f"{sub}.b")
            th = self.number(wall.get("thickness", 0.1), f"{sub}.thickness", positive=True)
            if math.dist(a, bpt) <= 0:
                raise self.err(sub, "wall ends a and b coincide")
            poly = wall_polygon(a, bpt, th)
        poly = _ccw(poly)
        detail = _convexity_problem(poly)
        if detail:
            raise self.err(sub, detail)
        known = self.boolean(tbl.get("known", True), f"{fld}.known")
        landmark = self.boolean(tbl.get("landmark", False), f"{fld}.landmark")
        if landmark:
            size = max(math.dist(a, b) for a in poly for b in poly)
            if size > LANDMARK_MAX_SIZE:
                raise self.err(
                    f"{fld}.landmark",
                    f"a landmark is a post at most {LANDMARK_MAX_SIZE} m across; "
                    f"{name!r} is {size:.3g} m across",
                )
        return ObstacleSpec(name=name, polygon=poly, known=known, landmark=landmark)

    def dynamic(self, value: Any, fld: str, bounds: tuple[float, ...]) -> DynamicObstacleSpec:
        tbl = self.table(value, fld)
        self.keys(
            tbl,
            fld,
            {"name", "size", "waypoints", "speed", "loop"},
            {"name", "size", "waypoints", "speed"},
        )
        name = self.string(tbl["name"], f"{fld}.name")
        size = self.point(tbl["size"], f"{fld}.size")
        if size[0] <= 0 or size[1] <= 0:
            raise self.err(f"{fld}.size", f"sizes must be > 0, got {list(size)}")
        wps = self.points(tbl["waypoints"], f"{fld}.waypoints", minimum=1)
        for i, p in enumerate(wps):
            self.inside(p, bounds, f"{fld}.waypoints[{i}]")
        speed = self.number(tbl["speed"], f"{fld}.speed", min0=True)
        loop = self.boolean(tbl.get("loop", True), f"{fld}.loop")
        return DynamicObstacleSpec(
            name=name, size=(size[0], size[1]), waypoints=wps, speed=speed, loop=loop
        )

    def robot(self, value: Any, fld: str, world: WorldSpec) -> RobotSpec:
        tbl = self.table(value, fld)
        self.keys(
            tbl,
            fld,
            {"id", "start", "params", "odometry_error", "sensors", "goal", "points"},
            {"id", "start"},
        )
        rid = self.string(tbl["id"], f"{fld}.id")
        if not is_chunk(rid):
            raise self.err(
                f"{fld}.id",
                f"robot id {rid!r}: use letters, digits, '_', '-' or "
                "'.' (it is a key chunk: robot/<id>/...)",
            )
        start = self.point(tbl["start"], f"{fld}.start", 3)
        self.inside(start, world.bounds, f"{fld}.start")
        try:
            params = RobotParams.from_dict(self.table(tbl.get("params", {}), f"{fld}.params"))
        except (ValueError, TypeError) as exc:
            raise self.err(f"{fld}.params", str(exc)) from None
        try:
            odo = OdometryError.from_dict(
                self.table(tbl.get("odometry_error", {}), f"{fld}.odometry_error")
            )
        except (ValueError, TypeError) as exc:
            raise self.err(f"{fld}.odometry_error", str(exc)) from None
        sens = self.table(tbl.get("sensors", {}), f"{fld}.sensors")
        self.keys(sens, f"{fld}.sensors", {"sonar", "laser"}, set())
        sensors = SensorsSpec(
            sonar=self.boolean(sens.get("sonar", True), f"{fld}.sensors.sonar"),
            laser=self.boolean(sens.get("laser", True), f"{fld}.sensors.laser"),
        )
        for o in world.obstacles:
            if _circle_polygon_overlap((start[0], start[1]), params.radius, o.polygon):
                raise self.err(f"{fld}.start", f"the robot's body overlaps obstacle {o.name!r}")
        b = world.bounds
        r = params.radius
        if not (b[0] + r <= start[0] <= b[2] - r and b[1] + r <= start[1] <= b[3] - r):
            raise self.err(f"{fld}.start", "the robot's body crosses the world's bounds")
        points = self.task_points(tbl, fld, world) if "points" in tbl else None
        goal = self.task_goal(tbl["goal"], f"{fld}.goal", world) if "goal" in tbl else None
        if goal is not None and points is not None:
            raise self.err(fld, "give a robot its own goal or its own points, not both")
        return RobotSpec(
            id=rid,
            start=(start[0], start[1], start[2]),
            params=params,
            odometry_error=odo,
            sensors=sensors,
            goal=goal,
            points=points,
        )

    def task_points(self, tbl: dict[str, Any], fld: str, world: WorldSpec) -> tuple[Point, ...]:
        """``tbl["points"]``: plan points inside the world's bounds."""
        points = self.points(tbl["points"], f"{fld}.points")
        for i, p in enumerate(points):
            self.inside(p, world.bounds, f"{fld}.points[{i}]")
        return points

    def task_goal(self, g: Any, fld: str, world: WorldSpec) -> str | Point:
        """A goal: a place of the world, or an (x, y) point inside its bounds."""
        if isinstance(g, str):
            if g not in world.places:
                raise self.err(
                    fld,
                    f"unknown place {g!r} (places: {', '.join(sorted(world.places)) or 'none'})",
                )
            return g
        gp = self.point(g, fld)
        self.inside(gp, world.bounds, fld)
        return (gp[0], gp[1])

    def task(self, value: Any, world: WorldSpec) -> TaskSpec:
        tbl = self.table(value, "task")
        self.keys(tbl, "task", {f.name for f in dataclasses.fields(TaskSpec)}, set())
        points = self.task_points(tbl, "task", world) if "points" in tbl else None
        goal = self.task_goal(tbl["goal"], "task.goal", world) if "goal" in tbl else None
        timeout = tbl.get("goal_timeout")
        return TaskSpec(
            points=points,
            goal=goal,
            speed=self.number(tbl.get("speed", 0.2), "task.speed", positive=True),
            epsilon=self.number(tbl.get("epsilon", 0.15), "task.epsilon", positive=True),
            floating_points=self.boolean(tbl.get("floating_points", False), "task.floating_points"),
            goal_timeout=None
            if timeout is None
            else self.number(timeout, "task.goal_timeout", positive=True),
            avoid_past=self.boolean(tbl.get("avoid_past", False), "task.avoid_past"),
            time_limit=self.number(tbl.get("time_limit", 300.0), "task.time_limit", positive=True),
        )


# -- geometry helpers -------------------------------------------------------------------


def box_polygon(center: tuple[float, ...], size: tuple[float, ...], angle: float = 0.0) -> Polygon:
    """Corners (CCW) of a w x h box [m] centred at ``center`` [m], rotated by ``angle`` [rad]."""
    hw, hh = 0.5 * size[0], 0.5 * size[1]
    c, s = math.cos(angle), math.sin(angle)
    out = []
    for dx, dy in ((-hw, -hh), (hw, -hh), (hw, hh), (-hw, hh)):
        out.append((center[0] + c * dx - s * dy, center[1] + s * dx + c * dy))
    return tuple(out)


def wall_polygon(a: tuple[float, ...], b: tuple[float, ...], thickness: float) -> Polygon:
    """A wall from a to b [m] as a rectangle ``thickness`` [m] thick, centred on the line."""
    length = math.dist(a, b)
    ang = math.atan2(b[1] - a[1], b[0] - a[0])
    mid = (0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]))
    return box_polygon(mid, (length, thickness), ang)


def _signed_area(poly: Polygon) -> float:
    return 0.5 * sum(
        poly[i][0] * poly[(i + 1) % len(poly)][1] - poly[(i + 1) % len(poly)][0] * poly[i][1]
        for i in range(len(poly))
    )


def _ccw(poly: Polygon) -> Polygon:
    return poly if _signed_area(poly) >= 0 else tuple(reversed(poly))


def _convexity_problem(poly: Polygon) -> str:
    n = len(poly)
    if abs(_signed_area(poly)) < 1e-9:
        return "polygon has no area"
    for i in range(n):
        (x0, y0), (x1, y1), (x2, y2) = poly[i], poly[(i + 1) % n], poly[(i + 2) % n]
        cross = (x1 - x0) * (y2 - y1) - (y1 - y0) * (x2 - x1)
        if cross < -1e-12:
            return "polygon is not convex (split it into convex pieces)"
    return ""


def _circle_polygon_overlap(c: Point, r: float, poly: Polygon) -> bool:
    n = len(poly)
    inside = all(
        (poly[(i + 1) % n][0] - poly[i][0]) * (c[1] - poly[i][1])
        - (poly[(i + 1) % n][1] - poly[i][1]) * (c[0] - poly[i][0])
        >= 0
        for i in range(n)
    )
    if inside:
        return True
    for i in range(n):
        ax, ay = poly[i]
        bx, by = poly[(i + 1) % n]
        dx, dy = bx - ax, by - ay
        t = max(0.0, min(1.0, ((c[0] - ax) * dx + (c[1] - ay) * dy) / (dx * dx + dy * dy)))
        if math.hypot(ax + t * dx - c[0], ay + t * dy - c[1]) < r:
            return True
    return False


# -- loading and overrides --------------------------------------------------------------


def list_scenarios() -> list[str]:
    """Names of the shipped scenarios (``sim/scenarios/*.toml``)."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def scenario_path(name_or_path: str | Path) -> Path:
    """The file for a shipped scenario name, or the given path."""
    text = str(name_or_path)
    if text.endswith(".toml") or "/" in text or "\\" in text:
        return Path(text)
    return SCENARIO_DIR / f"{text}.toml"


def _parse_bool(text: str) -> bool:
    low = text.strip().lower()
    if low in ("true", "1", "yes", "on"):
        return True
    if low in ("false", "0", "no", "off"):
        return False
    raise ValueError(f"expected true or false, got {text!r}")


def _parse_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"expected a finite number, got {text!r}")
    return value


def _parse_optional_float(text: str) -> float | None:
    return None if text.strip().lower() in ("none", "null", "off", "") else _parse_float(text)


def _parse_int(text: str) -> int:
    return int(text.strip())


def _parse_goal(text: str) -> str | list[float]:
    parts = text.split(",")
    if len(parts) == 2:
        try:
            return [_parse_float(parts[0]), _parse_float(parts[1])]
        except ValueError:
            pass
    return text.strip()


def _parse_points(text: str) -> list[list[float]]:
    # "x1,y1;x2,y2;..."
    out = []
    for chunk in text.split(";"):
        xy = chunk.split(",")
        if len(xy) != 2:
            raise ValueError(f"expected 'x1,y1;x2,y2;...', got {text!r}")
        out.append([_parse_float(xy[0]), _parse_float(xy[1])])
    return out


OVERRIDES: dict[str, tuple[str, Any, str]] = {
    # key: (where, parser, help)
    "speed": ("task", _parse_float, "task speed [m/s]"),
    "epsilon": ("task", _parse_float, "within(eps) radius [m]"),
    "floating_points": ("task", _parse_bool, "insert floating points (true/false)"),
    "goal_timeout": ("task", _parse_optional_float, "per-goal timeout [s] or none"),
    "avoid_past": ("task", _parse_bool, "avoid-past behaviour (true/false)"),
    "time_limit": ("task", _parse_float, "sim-time limit of the run [s]"),
    "goal": ("task", _parse_goal, "a place name or 'x,y' [m]"),
    "points": ("task", _parse_points, "plan points 'x1,y1;x2,y2;...' [m]"),
    "seed": ("top", _parse_int, "random seed (integer)"),
    "odometry_error": ("robots", _parse_bool, "odometry error model on all robots"),
    "sonar": ("robots", _parse_bool, "sonar ring on all robots"),
    "laser": ("robots", _parse_bool, "laser on all robots"),
    "robots": ("fleet", _parse_int, "replicate the scenario's one robot N times (sim.fleet)"),
}
"""``--set key=value`` overrides: key -> (section, parser, help). ``task.<key>`` also works."""


def parse_set_args(items: list[str] | None) -> dict[str, str]:
    """Turn ``["key=value", ...]`` (the CLI's repeated ``--set``) into a dict."""
    out: dict[str, str] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ScenarioError("<command line>", item, "expected --set key=value")
        out[key.strip()] = value.strip()
    return out


def _apply_overrides(data: dict[str, Any], overrides: dict[str, str], path: Path) -> None:
    for raw_key, text in overrides.items():
        key = raw_key[5:] if raw_key.startswith("task.") else raw_key
        if key not in OVERRIDES:
            raise ScenarioError(
                path,
                f"--set {raw_key}",
                f"unknown override (known: {', '.join(sorted(OVERRIDES))})",
            )
        where, parser, help_text = OVERRIDES[key]
        try:
            value = parser(str(text))
        except ValueError as exc:
            raise ScenarioError(path, f"--set {raw_key}", f"{help_text}: {exc}") from None
        if where == "task":
            task = data.setdefault("task", {})
            if value is None:
                task.pop(key, None)
            else:
                task[key] = value
        elif where == "top":
            data[key] = value
        elif where == "fleet":
            continue  # applied to the parsed scenario (load_scenario)
        else:
            for robot in data.get("robots", []):
                if not isinstance(robot, dict):
                    continue
                if key == "odometry_error":
                    odo = robot.setdefault("odometry_error", {})
                    if isinstance(odo, dict):
                        odo["enabled"] = value
                else:
                    sens = robot.setdefault("sensors", {})
                    if isinstance(sens, dict):
                        sens[key] = value


def decode_error_at(exc: UnicodeDecodeError) -> str:
    """Where a UTF-8 decode failed: the byte offset and the offending byte."""
    bad = exc.object[exc.start : exc.start + 1]
    return f"invalid byte 0x{bad.hex()} at byte offset {exc.start} ({exc.reason})"


def load_scenario(name_or_path: str | Path, overrides: dict[str, str] | None = None) -> Scenario:
    """Load a shipped scenario by name (``sim/scenarios/<name>.toml``) or a TOML file by path,
    apply ``--set`` overrides, validate. Raises :class:`ScenarioError` naming file and field."""
    path = scenario_path(name_or_path)
    if not path.is_file():
        known = ", ".join(list_scenarios())
        raise ScenarioError(path, "<file>", f"no such scenario file (shipped: {known})")
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(path, "<toml>", f"not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:  # TOML is UTF-8; tomllib does not catch this itself
        raise ScenarioError(path, "<file>", f"not UTF-8 text: {decode_error_at(exc)}") from None
    except OSError as exc:
        raise ScenarioError(path, "<file>", f"cannot read: {exc}") from None
    if overrides:
        _apply_overrides(data, overrides, path)
    scenario = Scenario.from_dict(data, path)
    key = next((k for k in (overrides or {}) if k in ("robots", "task.robots")), None)
    if key is not None:
        from sim.fleet import FleetError, replicate

        n = _parse_int(str((overrides or {})[key]))
        try:
            scenario = replicate(scenario, n)
        except FleetError as exc:
            raise ScenarioError(path, f"--set {key}", str(exc)) from None
    return scenario
