"""Pure conversions from bus messages to Foxglove well-known messages (no zenoh, no sinks).

Frames (REP-103, z up): ``map`` (the world), ``odom`` (the dead-reckoning origin: the
robot's start pose in ``map``), ``base`` (the robot as its navigator estimates it, a child
of ``odom``) and ``truth`` (the robot as the simulator has it, a child of ``map``). Every
function takes the sim time ``t`` [s] it stamps its output with; :func:`timestamp` turns it
into a Foxglove ``Timestamp`` (a negative or non-finite stamp becomes 0, one beyond 2**32 s
the largest representable time: the conversion never raises on a hostile stamp).

Colours say what a thing is: known obstacles grey, unknown ones (left out of the map)
orange, moving ones purple, places cyan with a white label; the plan a blue line with its
points coloured by RADIC's goal memory (reached green, skipped red, active yellow and
larger, blocked — waiting behind the active one — light blue); a goal moved clear of an
obstacle magenta, a stall red; the true robot green, the estimate blue; the reactive
command orange and the command sent to the base green.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from foxglove.messages import (
    ArrowPrimitive,
    Color,
    CubePrimitive,
    CylinderPrimitive,
    FrameTransform,
    FrameTransforms,
    LaserScan,
    LinePrimitive,
    LinePrimitiveLineType,
    Log,
    LogLevel,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Timestamp,
    TriangleListPrimitive,
    Vector3,
)

from protocol.messages import (
    CmdVel,
    Fault,
    PlannerEvent,
    RadicEvent,
    RadicMemory,
    RadicStatus,
    RadicVectors,
    Scan,
    Sonar,
    World,
)

MAP, ODOM, BASE, TRUTH = "map", "odom", "base", "truth"
"""Frame ids."""

REACTIVE_HORIZON_S = 0.5
"""[s] A command (v, w) is drawn as an arrow at angle clip(w * horizon, ±pi): the reading of
a motor command as a robot-centric vector that RADIC's default_action uses (§4,
``radic.navigation``)."""

Point = tuple[float, float]
PoseXY = tuple[float, float, float]


def rgba(r: float, g: float, b: float, a: float = 1.0) -> Color:
    """A Foxglove colour from components in 0..1."""
    return Color(r=r, g=g, b=b, a=a)


KNOWN = rgba(0.45, 0.47, 0.52, 0.9)
UNKNOWN = rgba(1.0, 0.55, 0.1, 0.9)
DYNAMIC = rgba(0.62, 0.32, 0.92, 0.9)
BOUNDS = rgba(0.2, 0.2, 0.22, 1.0)
PLACE = rgba(0.1, 0.8, 0.9, 0.9)
LABEL = rgba(1.0, 1.0, 1.0, 1.0)
PLAN = rgba(0.25, 0.45, 1.0, 0.9)
REACHED = rgba(0.15, 0.85, 0.3, 1.0)
SKIPPED = rgba(0.9, 0.2, 0.2, 1.0)
ACTIVE = rgba(1.0, 0.9, 0.1, 1.0)
BLOCKED = rgba(0.55, 0.75, 1.0, 0.8)
MOVED = rgba(0.95, 0.2, 0.85, 1.0)
STALLED = rgba(0.85, 0.1, 0.1, 1.0)
TRUE_ROBOT = rgba(0.15, 0.75, 0.3, 0.45)
TRUE_SOLID = rgba(0.15, 0.75, 0.3, 1.0)
EST_ROBOT = rgba(0.25, 0.45, 1.0, 0.45)
EST_SOLID = rgba(0.25, 0.45, 1.0, 1.0)
REACTIVE_CMD = rgba(1.0, 0.55, 0.1, 1.0)
SENT_CMD = rgba(0.15, 0.85, 0.3, 1.0)
SENSED = rgba(0.95, 0.35, 0.1, 0.8)
FIELD_REACTIVE = rgba(1.0, 0.55, 0.1, 1.0)
FIELD_GOAL = rgba(0.1, 0.8, 0.9, 1.0)
FIELD_RESULT = rgba(1.0, 1.0, 1.0, 1.0)
FLOATING = rgba(0.75, 0.45, 1.0, 1.0)
REPULSOR_RGB = (0.9, 0.2, 0.2)

FIELD_SCALE_M = 0.6
"""[m per unit] Length of a potential-field vector's arrow per unit of its magnitude."""

_MAX_SEC = 2**32 - 1


def ns(t: float) -> int:
    """Sim time ``t`` [s] as integer nanoseconds, clamped to 0..2**32 s (non-finite: 0)."""
    if not math.isfinite(t) or t <= 0.0:
        return 0
    if t >= _MAX_SEC:
        return _MAX_SEC * 1_000_000_000
    return int(round(t * 1e9))


def timestamp(t: float) -> Timestamp:
    """Sim time ``t`` [s] as a Foxglove Timestamp (clamped as :func:`ns`)."""
    sec, nsec = divmod(ns(t), 1_000_000_000)
    return Timestamp(sec, nsec)


def yaw(theta: float) -> Quaternion:
    """The rotation by ``theta`` [rad] about z."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * theta), w=math.cos(0.5 * theta))


def pose(x: float = 0.0, y: float = 0.0, theta: float = 0.0, z: float = 0.0) -> Pose:
    """A Foxglove pose at (x, y, z) [m] heading ``theta`` [rad]."""
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=yaw(theta))


def compose(a: PoseXY, b: PoseXY) -> PoseXY:
    """The 2-D pose ``b`` (given in frame ``a``) expressed in ``a``'s parent frame."""
    c, s = math.cos(a[2]), math.sin(a[2])
    th = math.atan2(math.sin(a[2] + b[2]), math.cos(a[2] + b[2]))
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], th)


def invert(a: PoseXY) -> PoseXY:
    """The inverse of the 2-D rigid motion ``a``."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (-c * a[0] - s * a[1], s * a[0] - c * a[1], -a[2])


def _p3(x: float, y: float, z: float = 0.0) -> Point3:
    return Point3(x=x, y=y, z=z)


def _fan(poly: Sequence[Point], z: float) -> list[Point3]:
    """Triangles (three points each) filling a convex polygon, as a fan from vertex 0."""
    out: list[Point3] = []
    for i in range(1, len(poly) - 1):
        out += [_p3(*poly[0], z), _p3(*poly[i], z), _p3(*poly[i + 1], z)]
    return out


def _polygons_entity(
    eid: str, polys: Iterable[Sequence[Point]], color: Color, t: float, z: float = 0.0
) -> SceneEntity:
    """One entity: each polygon filled (a triangle fan; scenario obstacles are convex) and
    outlined in a darker line."""
    polys = [p for p in polys if len(p) >= 3]
    fill = [p for poly in polys for p in _fan(poly, z)]
    outline = rgba(0.1, 0.1, 0.1, 1.0)
    lines = [
        LinePrimitive(
            type=LinePrimitiveLineType.LineLoop,
            points=[_p3(x, y, z + 0.001) for x, y in poly],
            thickness=0.02,
            color=outline,
        )
        for poly in polys
    ]
    triangles = [TriangleListPrimitive(points=fill, color=color)] if fill else []
    return SceneEntity(
        timestamp=timestamp(t), frame_id=MAP, id=eid, triangles=triangles, lines=lines
    )


def world_scene(world: World, places: dict[str, Point] | None = None) -> SceneUpdate:
    """The world as a scene: bounds, known, unknown and moving obstacles, and the named
    ``places`` (sphere and label each), all in ``map``, stamped with the world's ``t``."""
    t = world.t
    xmin, ymin, xmax, ymax = world.bounds
    bounds = SceneEntity(
        timestamp=timestamp(t),
        frame_id=MAP,
        id="world/bounds",
        lines=[
            LinePrimitive(
                type=LinePrimitiveLineType.LineLoop,
                points=[_p3(xmin, ymin), _p3(xmax, ymin), _p3(xmax, ymax), _p3(xmin, ymax)],
                thickness=0.04,
                color=BOUNDS,
            )
        ],
    )
    entities = [
        bounds,
        _polygons_entity("world/known", world.polygons, KNOWN, t),
        _polygons_entity("world/unknown", world.unknown, UNKNOWN, t),
        dynamic_scene_entity(world),
    ]
    spheres, texts = [], []
    for name, (x, y) in sorted((places or {}).items()):
        spheres.append(
            SpherePrimitive(
                pose=pose(x, y, 0.0, 0.02), size=Vector3(x=0.12, y=0.12, z=0.02), color=PLACE
            )
        )
        texts.append(
            TextPrimitive(
                pose=pose(x, y, 0.0, 0.25),
                billboard=True,
                font_size=14.0,
                scale_invariant=True,
                color=LABEL,
                text=name,
            )
        )
    entities.append(
        SceneEntity(
            timestamp=timestamp(t), frame_id=MAP, id="world/places", spheres=spheres, texts=texts
        )
    )
    return SceneUpdate(entities=entities)


def dynamic_scene_entity(world: World) -> SceneEntity:
    """The moving obstacles at the world's ``t``."""
    return _polygons_entity("world/dynamic", world.dynamic, DYNAMIC, world.t, z=0.002)


def dynamic_scene(world: World) -> SceneUpdate:
    """Only the moving obstacles (a cheap update between full world scenes)."""
    return SceneUpdate(entities=[dynamic_scene_entity(world)])


def plan_scene(t: float, points: Sequence[Point], plan_id: int) -> SceneUpdate:
    """The plan as a line strip through its points, in ``map``."""
    line = LinePrimitive(
        type=LinePrimitiveLineType.LineStrip,
        points=[_p3(x, y, 0.01) for x, y in points],
        thickness=0.03,
        color=PLAN,
    )
    texts = [
        TextPrimitive(
            pose=pose(x, y, 0.0, 0.15),
            billboard=True,
            font_size=12.0,
            scale_invariant=True,
            color=PLAN,
            text=f"{plan_id}:{i}",
        )
        for i, (x, y) in enumerate(points)
    ]
    return SceneUpdate(
        entities=[
            SceneEntity(timestamp=timestamp(t), frame_id=MAP, id="plan", lines=[line], texts=texts)
        ]
    )


@dataclass(frozen=True)
class GoalMemory:
    """What the viewer knows of RADIC's goal memory, from ``radic/status`` and
    ``radic/events`` against the plan: point indexes ``reached`` and ``skipped``, the
    ``active`` index (None: none), points ``moved`` clear of an obstacle and ``stalled``
    positions [m, map]. Points after the active one are blocked (B_G: each waits for the
    ones before it)."""

    points: tuple[Point, ...] = ()
    active: int | None = None
    reached: frozenset[int] = frozenset()
    skipped: frozenset[int] = frozenset()
    moved: tuple[Point, ...] = ()
    stalled: tuple[Point, ...] = ()


def goals_scene(t: float, memory: GoalMemory) -> SceneUpdate:
    """RADIC's goal memory as coloured markers in ``map``: reached, skipped, active,
    blocked, moved and stalled each distinct (see the module docstring)."""
    spheres = []
    for i, (x, y) in enumerate(memory.points):
        if i in memory.reached:
            color, size = REACHED, 0.12
        elif i in memory.skipped:
            color, size = SKIPPED, 0.12
        elif i == memory.active:
            color, size = ACTIVE, 0.22
        else:
            color, size = BLOCKED, 0.1
        spheres.append(
            SpherePrimitive(
                pose=pose(x, y, 0.0, 0.03), size=Vector3(x=size, y=size, z=size), color=color
            )
        )
    for x, y in memory.moved:
        spheres.append(
            SpherePrimitive(
                pose=pose(x, y, 0.0, 0.04), size=Vector3(x=0.14, y=0.14, z=0.14), color=MOVED
            )
        )
    cubes = [
        CubePrimitive(pose=pose(x, y, 0.0, 0.04), size=Vector3(x=0.1, y=0.1, z=0.1), color=STALLED)
        for x, y in memory.stalled
    ]
    return SceneUpdate(
        entities=[
            SceneEntity(
                timestamp=timestamp(t), frame_id=MAP, id="goals", spheres=spheres, cubes=cubes
            )
        ]
    )


def transform(t: float, parent: str, child: str, p: PoseXY) -> FrameTransform:
    """The transform placing frame ``child`` at pose ``p`` (x, y [m], theta [rad]) in
    ``parent``."""
    return FrameTransform(
        timestamp=timestamp(t),
        parent_frame_id=parent,
        child_frame_id=child,
        translation=Vector3(x=p[0], y=p[1], z=0.0),
        rotation=yaw(p[2]),
    )


def estimate_transforms(t: float, start: PoseXY, estimate: PoseXY) -> FrameTransforms:
    """map -> odom (the start pose) and odom -> base for a map-frame ``estimate``."""
    in_odom = compose(invert(start), estimate)
    return FrameTransforms(
        transforms=[transform(t, MAP, ODOM, start), transform(t, ODOM, BASE, in_odom)]
    )


def truth_transforms(t: float, truth: PoseXY) -> FrameTransforms:
    """map -> truth for a ground-truth pose."""
    return FrameTransforms(transforms=[transform(t, MAP, TRUTH, truth)])


def robot_scene(t: float, radius: float) -> SceneUpdate:
    """The robot's body in ``truth`` (green) and in ``base`` (blue): a disc of ``radius``
    [m] with a heading arrow, locked to its frame."""
    entities = []
    for frame, color, solid in ((TRUTH, TRUE_ROBOT, TRUE_SOLID), (BASE, EST_ROBOT, EST_SOLID)):
        entities.append(
            SceneEntity(
                timestamp=timestamp(t),
                frame_id=frame,
                id=f"robot/{frame}",
                frame_locked=True,
                cylinders=[
                    CylinderPrimitive(
                        pose=pose(0.0, 0.0, 0.0, 0.1),
                        size=Vector3(x=2 * radius, y=2 * radius, z=0.2),
                        bottom_scale=1.0,
                        top_scale=1.0,
                        color=color,
                    )
                ],
                arrows=[
                    ArrowPrimitive(
                        pose=pose(0.0, 0.0, 0.0, 0.21),
                        shaft_length=radius,
                        shaft_diameter=0.03,
                        head_length=0.08,
                        head_diameter=0.08,
                        color=solid,
                    )
                ],
            )
        )
    return SceneUpdate(entities=entities)


def laser_scan(scan: Scan, frame: str = BASE) -> LaserScan:
    """A laser scan in ``frame`` (the laser sits at the robot's centre)."""
    n = len(scan.ranges)
    return LaserScan(
        timestamp=timestamp(scan.t),
        frame_id=frame,
        pose=pose(),
        start_angle=scan.angle_min,
        end_angle=scan.angle_min + scan.angle_increment * (n - 1),
        ranges=list(scan.ranges),
    )


def _range_color(r: float, r_max: float) -> Color:
    """Red near, green far (alpha 0.35)."""
    q = max(0.0, min(1.0, r / r_max)) if r_max > 0 else 1.0
    return rgba(1.0 - q, q, 0.15, 0.35)


def sonar_scene(sonar: Sonar, frame: str = BASE, arc_steps: int = 2) -> SceneUpdate:
    """Each sonar beam as a filled cone (a fan of ``arc_steps`` triangles) from the robot's
    centre out to its range, coloured by range; ranges are from the centre (the wire's)."""
    triangles = []
    half = 0.5 * sonar.fov
    for a, r in zip(sonar.angles, sonar.ranges, strict=True):
        pts: list[Point3] = []
        for k in range(arc_steps):
            a0 = a - half + sonar.fov * k / arc_steps
            a1 = a - half + sonar.fov * (k + 1) / arc_steps
            pts += [
                _p3(0.0, 0.0, 0.05),
                _p3(r * math.cos(a0), r * math.sin(a0), 0.05),
                _p3(r * math.cos(a1), r * math.sin(a1), 0.05),
            ]
        triangles.append(TriangleListPrimitive(points=pts, color=_range_color(r, sonar.range_max)))
    return SceneUpdate(
        entities=[
            SceneEntity(
                timestamp=timestamp(sonar.t),
                frame_id=frame,
                id="sonar",
                frame_locked=True,
                triangles=triangles,
            )
        ]
    )


def command_angle(cmd: CmdVel, horizon: float = REACTIVE_HORIZON_S) -> float:
    """The direction [rad, base frame] of the arrow for a command: clip(w * horizon, ±pi)."""
    return max(-math.pi, min(math.pi, cmd.w * horizon))


def _command_arrow(cmd: CmdVel, color: Color, z: float) -> ArrowPrimitive:
    # length: 0.15 m for turning on the spot, plus 2 m per m/s of forward speed
    length = 0.15 + 2.0 * abs(cmd.v)
    return ArrowPrimitive(
        pose=pose(0.0, 0.0, command_angle(cmd) + (math.pi if cmd.v < 0 else 0.0), z),
        shaft_length=length,
        shaft_diameter=0.025,
        head_length=0.07,
        head_diameter=0.07,
        color=color,
    )


def commands_scene(t: float, reactive: CmdVel | None, sent: CmdVel | None) -> SceneUpdate:
    """The reactive layer's command (orange) and the command sent to the base (green) as
    arrows in ``base`` (see :data:`REACTIVE_HORIZON_S`); the goal's pull is their
    difference as RADIC sums it (RADIC does not publish its own vectors)."""
    arrows = []
    if reactive is not None:
        arrows.append(_command_arrow(reactive, REACTIVE_CMD, 0.25))
    if sent is not None:
        arrows.append(_command_arrow(sent, SENT_CMD, 0.27))
    return SceneUpdate(
        entities=[
            SceneEntity(
                timestamp=timestamp(t),
                frame_id=BASE,
                id="commands",
                frame_locked=True,
                arrows=arrows,
            )
        ]
    )


def _vector_arrow(v: Point, color: Color, z: float) -> ArrowPrimitive | None:
    length = FIELD_SCALE_M * math.hypot(v[0], v[1])
    if length < 1e-3:
        return None
    return ArrowPrimitive(
        pose=pose(0.0, 0.0, math.atan2(v[1], v[0]), z),
        shaft_length=length,
        shaft_diameter=0.025,
        head_length=0.07,
        head_diameter=0.07,
        color=color,
    )


def field_scene(vectors: RadicVectors, frame: str = BASE) -> SceneUpdate:
    """RADIC's potential field of one update as arrows in ``base`` (robot-centric):
    the reactive vector (orange), the goals' pull (cyan) and their sum, the result
    (white), :data:`FIELD_SCALE_M` m per unit; a zero vector draws no arrow."""
    drawn = (
        _vector_arrow(vectors.reactive, FIELD_REACTIVE, 0.30),
        _vector_arrow(vectors.goal, FIELD_GOAL, 0.32),
        _vector_arrow(vectors.result, FIELD_RESULT, 0.34),
    )
    arrows = [a for a in drawn if a is not None]
    return SceneUpdate(
        entities=[
            SceneEntity(
                timestamp=timestamp(vectors.t),
                frame_id=frame,
                id="field",
                frame_locked=True,
                arrows=arrows,
            )
        ]
    )


def memory_scene(memory: RadicMemory) -> SceneUpdate:
    """RADIC's goal memory M as it reports it, in ``map``: the active targets (yellow
    spheres), the blocked goals in order (light blue, joined by a line), the floating
    points among them (violet rings) and the avoid-past repulsors (red discs, their
    opacity growing with strength)."""
    t = memory.t
    spheres = [
        SpherePrimitive(pose=pose(x, y, 0.0, 0.06), size=Vector3(x=0.16, y=0.16, z=0.16), color=c)
        for pts, c in ((memory.active, ACTIVE), (memory.blocked, BLOCKED))
        for x, y in pts
    ]
    rings = [
        CylinderPrimitive(
            pose=pose(x, y, 0.0, 0.06),
            size=Vector3(x=0.24, y=0.24, z=0.02),
            bottom_scale=1.0,
            top_scale=1.0,
            color=FLOATING,
        )
        for x, y in memory.floating
    ]
    discs = [
        CylinderPrimitive(
            pose=pose(x, y, 0.0, 0.01),
            size=Vector3(x=0.3, y=0.3, z=0.01),
            bottom_scale=1.0,
            top_scale=1.0,
            color=rgba(*REPULSOR_RGB, max(0.1, min(0.8, 0.2 + 0.6 * s))),
        )
        for x, y, s in memory.repulsors
    ]
    chain = [*memory.active[:1], *memory.blocked]
    lines = (
        [
            LinePrimitive(
                type=LinePrimitiveLineType.LineStrip,
                points=[_p3(x, y, 0.05) for x, y in chain],
                thickness=0.015,
                color=BLOCKED,
            )
        ]
        if len(chain) >= 2
        else []
    )
    return SceneUpdate(
        entities=[
            SceneEntity(
                timestamp=timestamp(t),
                frame_id=MAP,
                id="memory",
                spheres=spheres,
                cylinders=[*rings, *discs],
                lines=lines,
            )
        ]
    )


def path_scene(t: float, truth: Sequence[Point], estimate: Sequence[Point]) -> SceneUpdate:
    """The true (green) and estimated (blue) trajectories as line strips in ``map``."""
    entities = []
    pairs = (("path/truth", truth, TRUE_SOLID), ("path/estimate", estimate, EST_SOLID))
    for eid, pts, solid in pairs:
        lines = (
            [
                LinePrimitive(
                    type=LinePrimitiveLineType.LineStrip,
                    points=[_p3(x, y, 0.005) for x, y in pts],
                    thickness=0.02,
                    color=solid,
                )
            ]
            if len(pts) >= 2
            else []
        )
        entities.append(SceneEntity(timestamp=timestamp(t), frame_id=MAP, id=eid, lines=lines))
    return SceneUpdate(entities=entities)


def obstacles_scene(t: float, points: Sequence[Point], resolution: float) -> SceneUpdate:
    """Obstacle cells RADIC has sensed (``radic/obstacles``, accumulated) as small cubes."""
    size = max(0.02, min(resolution, 0.5))
    cubes = [
        CubePrimitive(
            pose=pose(x, y, 0.0, 0.02), size=Vector3(x=size, y=size, z=0.04), color=SENSED
        )
        for x, y in points
    ]
    return SceneUpdate(
        entities=[SceneEntity(timestamp=timestamp(t), frame_id=MAP, id="sensed", cubes=cubes)]
    )


_EVENT_LEVEL = {
    "reached": LogLevel.Info,
    "moved": LogLevel.Info,
    "done": LogLevel.Info,
    "superseded": LogLevel.Info,
    "cancelled": LogLevel.Info,
    "skipped": LogLevel.Warning,
    "stalled": LogLevel.Warning,
    "rejected": LogLevel.Error,
}


def event_log(event: RadicEvent, source: str) -> Log:
    """A navigator's progress event as a log line named ``source`` (the key it came on)."""
    where = f" point {event.index}" if event.index is not None else ""
    at = ""
    if event.x is not None and event.y is not None:
        at = f" at ({event.x:.2f}, {event.y:.2f})"
    reason = f": {event.reason}" if event.reason else ""
    return Log(
        timestamp=timestamp(event.t),
        level=_EVENT_LEVEL.get(event.kind, LogLevel.Info),
        message=f"plan {event.plan_id}{where} {event.kind}{at}{reason}",
        name=source,
    )


def status_log(status: RadicStatus, source: str) -> Log:
    """RADIC's status as a log line."""
    return Log(
        timestamp=timestamp(status.t),
        level=LogLevel.Info,
        message=(
            f"plan {status.plan_id}: active {status.active}, {status.reached} reached, "
            f"{status.skipped} skipped, {status.remaining} remaining"
        ),
        name=source,
    )


def planner_log(event: PlannerEvent, source: str) -> Log:
    """A planner event as a log line (a failure is a warning)."""
    reason = f": {event.reason}" if event.reason else ""
    return Log(
        timestamp=timestamp(event.t),
        level=LogLevel.Warning if event.kind == "failed" else LogLevel.Info,
        message=f"{event.kind} plan {event.plan_id}{reason}",
        name=source,
    )


def fault_log(fault: Fault, source: str) -> Log:
    """A node's fault report as an error line."""
    return Log(
        timestamp=timestamp(fault.t),
        level=LogLevel.Error,
        message=(
            f"{fault.component}: {fault.failures} failures in a row on {fault.input}: "
            f"{fault.reason}"
        ),
        name=source,
    )


def text_log(t: float, level: LogLevel, message: str, source: str) -> Log:
    """A free-form log line (the viewer's own notes: bad input, sources found)."""
    return Log(timestamp=timestamp(t), level=level, message=message, name=source)
