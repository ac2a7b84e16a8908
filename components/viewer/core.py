"""The viewer's logic, free of I/O: bus messages in, Foxglove messages out.

:class:`ViewerCore` keeps what a picture of the run needs (the plan, RADIC's goal memory as
its status and events tell it, the start pose, the trajectories, the newest commands) and
answers every input with the ``(topic, message, t)`` triples to log, ``t`` the sim time
[s] the message is stamped and logged with. A test drives it with plain messages; the
process (:mod:`components.viewer.node`) feeds it from the bus and logs what it returns.

Topics (Foxglove channels, all well-known schemas):

=================  ================  ===========================================================
topic              schema            content
=================  ================  ===========================================================
``/world``         SceneUpdate       bounds, known / unknown / moving obstacles, named places
``/plan``          SceneUpdate       the newest plan as a line, labelled ``plan_id:index``
``/goals``         SceneUpdate       RADIC's goal memory: reached, skipped, active, blocked,
                                     moved, stalled points
``/tf``            FrameTransforms   map -> odom -> base (the estimate), map -> truth
``/robot``         SceneUpdate       the robot's body in ``truth`` and in ``base``
``/scan``          LaserScan         the laser, in ``base``
``/sonar``         SceneUpdate       sonar cones, in ``base``
``/commands``      SceneUpdate       reactive command and command sent, as arrows in ``base``
``/paths``         SceneUpdate       true and estimated trajectories
``/sensed``        SceneUpdate       obstacle cells RADIC has sensed (``radic/obstacles``)
``/field``         SceneUpdate       RADIC's potential field: reactive, goal and resulting
                                     vectors as arrows in ``base`` (``radic/vectors``)
``/memory``        SceneUpdate       RADIC's goal memory as it reports it (``radic/memory``):
                                     active targets, blocked goals, floating points, repulsors
``/log``           Log               status changes, events, planner events, faults, notes
=================  ================  ===========================================================

High-rate streams are drawn at most once per :attr:`ViewerConfig.sensor_period` of sim time
(the laser, the sonar, the commands and the field: 5 Hz by default) and the true pose every
:attr:`ViewerConfig.tf_period` (10 Hz); :meth:`ViewerCore.needed` tells the process, from a
message's key and stamp alone, whether to decode it at all. :data:`DEMAND` names, per
topic, the keys that feed only that topic: the process subscribes to them only while
someone takes the topic (RADIC's on-demand streams among them are then computed at all).

The estimate is, by priority: RADIC's pose (the process queries ``robot/<id>/pose``), a
localizer's ``localizer/pose``, the baseline's ``baseline/pose``; a source is used while no
better one has answered for :attr:`ViewerConfig.estimate_hold` s of sim time. With no
estimate at all for ``estimate_grace`` s after the first truth (the reactive layer alone),
``base`` follows the truth, and a note says so.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

from foxglove.messages import LogLevel

from components.viewer import convert as cv
from protocol import keys
from protocol.messages import (
    CmdVel,
    Fault,
    Goal,
    Message,
    Obstacles,
    Plan,
    PlannerEvent,
    Pose,
    RadicEvent,
    RadicMemory,
    RadicStatus,
    RadicVectors,
    Scan,
    Sonar,
    Truth,
    World,
)

WORLD, PLAN, GOALS, TF, ROBOT, SCAN, SONAR, COMMANDS, PATHS, SENSED, FIELD, MEMORY, LOG = (
    "/world",
    "/plan",
    "/goals",
    "/tf",
    "/robot",
    "/scan",
    "/sonar",
    "/commands",
    "/paths",
    "/sensed",
    "/field",
    "/memory",
    "/log",
)
TOPICS: dict[str, str] = {
    WORLD: "SceneUpdate",
    PLAN: "SceneUpdate",
    GOALS: "SceneUpdate",
    TF: "FrameTransforms",
    ROBOT: "SceneUpdate",
    SCAN: "LaserScan",
    SONAR: "SceneUpdate",
    COMMANDS: "SceneUpdate",
    PATHS: "SceneUpdate",
    SENSED: "SceneUpdate",
    FIELD: "SceneUpdate",
    MEMORY: "SceneUpdate",
    LOG: "Log",
}
"""Every viewer topic and its Foxglove schema (the name without the ``foxglove.`` prefix)."""

DEMAND: dict[str, tuple[Callable[[str], str], ...]] = {
    SCAN: (keys.scan,),
    SONAR: (keys.sonar,),
    COMMANDS: (keys.reactive_cmd_vel, keys.cmd_vel),
    SENSED: (keys.radic_obstacles,),
    FIELD: (keys.radic_vectors,),
    MEMORY: (keys.radic_memory,),
}
"""Per topic, the robot keys (as key functions) that feed only it: the process needs them
only while someone takes the topic."""

Out = list[tuple[str, Any, float]]
"""``(topic, Foxglove message, t)`` triples to log, ``t`` the sim time [s]."""

QUERY, LOCALIZER, BASELINE, FROM_TRUTH = 0, 1, 2, 3
"""Estimate sources, best first."""


@dataclass(frozen=True)
class ViewerConfig:
    """``robot`` id; named ``places`` [m, map]; ``start`` pose (x, y [m], theta [rad]) of
    the odom frame (None: the first truth); robot body ``radius`` [m]. Periods are in s of
    sim time: the full world scene again every ``world_period`` (for a client that joins
    late), the trajectories every ``path_period``, sensed obstacles every
    ``sensed_period``, the laser, sonar, commands and field at most every
    ``sensor_period`` and the true pose every ``tf_period``. Trajectory points are kept
    ``path_spacing`` [m] apart, at most ``max_path_points`` each (then every other one is
    dropped)."""

    robot: str = keys.DEFAULT_ROBOT
    places: dict[str, tuple[float, float]] = field(default_factory=dict)
    start: tuple[float, float, float] | None = None
    radius: float = 0.26
    world_period: float = 5.0
    path_period: float = 1.0
    sensed_period: float = 1.0
    sensor_period: float = 0.2
    tf_period: float = 0.1
    path_spacing: float = 0.03
    max_path_points: int = 4000
    estimate_grace: float = 1.0
    estimate_hold: float = 2.0


class _Path:
    """A trajectory decimated by distance and bounded in length."""

    def __init__(self, spacing: float, limit: int) -> None:
        self.points: list[tuple[float, float]] = []
        self._spacing2 = spacing * spacing
        self._limit = max(2, limit)

    def add(self, x: float, y: float) -> None:
        pts = self.points
        if pts:
            dx, dy = x - pts[-1][0], y - pts[-1][1]
            if dx * dx + dy * dy < self._spacing2:
                return
        pts.append((x, y))
        if len(pts) > self._limit:
            del pts[1:-1:2]


class ViewerCore:
    """Bus messages -> Foxglove messages (see the module docstring).

    ``wanted(topic)`` tells whether anyone takes a topic now (a connected client or a
    recording); a message for a topic nobody wants is not built, but the state it would
    show is kept, so a client that joins later sees the current plan and goal memory.
    Counters: ``handled`` messages, ``stale`` estimates ignored for a better source.
    """

    def __init__(
        self, config: ViewerConfig, wanted: Callable[[str], bool] = lambda topic: True
    ) -> None:
        self.config = config
        self.wanted = wanted
        self.t = 0.0
        """The newest sim time [s] seen (sim/clock or any stamped input)."""
        self.world: World | None = None
        self.start: tuple[float, float, float] | None = config.start
        self.plans: dict[int, tuple[tuple[float, float], ...]] = {}
        self.memory = cv.GoalMemory()
        self.plan_id: int | None = None
        self.reactive: CmdVel | None = None
        self.sent: CmdVel | None = None
        self.handled = 0
        self.stale = 0
        self._status_key: tuple[Any, ...] | None = None
        self._truth_path = _Path(config.path_spacing, config.max_path_points)
        self._est_path = _Path(config.path_spacing, config.max_path_points)
        self._est_src: int | None = None
        self._est_t = -math.inf
        self._first_truth_t: float | None = None
        self._next_world = -math.inf
        self._next_path = -math.inf
        self._next_sensed = -math.inf
        self._sensed: dict[tuple[int, int], tuple[float, float]] = {}
        self._sensed_res = 0.1
        self._sensed_dirty = False
        self._robot_sent = False
        self._due: dict[str, float] = {}
        r = config.robot
        self._handlers: dict[str, Callable[[Any, str], Out]] = {
            keys.world(): self._on_world,
            keys.truth(r): self._on_truth,
            keys.scan(r): self._on_scan,
            keys.sonar(r): self._on_sonar,
            keys.reactive_cmd_vel(r): self._on_reactive,
            keys.cmd_vel(r): self._on_cmd_vel,
            keys.plan(r): self._on_plan,
            keys.goal(r): self._on_goal,
            keys.radic_status(r): self._on_status,
            keys.radic_events(r): self._on_event,
            keys.nav_events(r): self._on_event,
            keys.planner_events(r): self._on_planner,
            keys.faults(r): self._on_fault,
            keys.pose(r): self._on_query_pose,
            keys.localizer_pose(r): self._on_localizer,
            keys.baseline_pose(r): self._on_baseline,
            keys.radic_obstacles(r): self._on_obstacles,
            keys.radic_vectors(r): self._on_vectors,
            keys.radic_memory(r): self._on_memory,
        }
        self.drawn: frozenset[str] = frozenset(self._handlers)
        """The keys whose messages the viewer draws (others are only recorded)."""
        self._stateless: dict[str, str] = {
            keys.scan(r): SCAN,
            keys.sonar(r): SONAR,
            keys.radic_vectors(r): FIELD,
            keys.radic_memory(r): MEMORY,
        }
        """Keys whose messages only feed one topic and change no state."""

    def needed(self, key: str, t: float | None = None) -> bool:
        """Whether a message on ``key`` stamped ``t`` [s] (None: unknown) must be decoded
        and handed to :meth:`on_message`: the viewer draws ``key``, and the message changes
        the state, or someone takes the topic it feeds and that topic is due at ``t``
        (see :attr:`ViewerConfig.sensor_period`)."""
        if key not in self.drawn:
            return False
        topic = self._stateless.get(key)
        if topic is None:
            return True
        return self.wanted(topic) and (t is None or self._is_due(topic, t))

    def _is_due(self, topic: str, t: float) -> bool:
        period = self.config.sensor_period
        due = self._due.get(topic, -math.inf)
        return t >= due - 0.05 * period or due - t > 2.0 * period  # or the clock went back

    def _take(self, topic: str, t: float, period: float, slot: str = "") -> bool:
        """Whether ``topic`` is wanted and its ``slot`` (one source of it) is due at ``t``
        (or the clock went back); if so the slot is next due a ``period`` later."""
        if not self.wanted(topic):
            return False
        slot = slot or topic
        due = self._due.get(slot, -math.inf)
        # a stamp a hair early (float sums of the sender's dt) counts as on time
        if t < due - 0.05 * period and due - t <= 2.0 * period:
            return False
        self._due[slot] = t + period
        return True

    # -- entry points ------------------------------------------------------------------
    def on_clock(self, t: float) -> None:
        """The simulator's clock reads ``t`` [s] (``sim/clock``, read without decoding):
        the newest sim time moves on; nothing is drawn for it."""
        if t > self.t:
            self.t = t

    def on_message(self, key: str, msg: Message) -> Out:
        """One decoded bus message (or query reply) on ``key``; what to log for it."""
        handler = self._handlers.get(key)
        if handler is None:
            return []
        self.handled += 1
        t = getattr(msg, "t", None)
        if isinstance(t, float) and t > self.t and key != keys.plan(self.config.robot):
            self.t = t  # a plan's stamp is its sender's clock, not necessarily the sim's
        out = handler(msg, key)
        return out + self._periodic()

    def refresh(self) -> Out:
        """Everything static again (a client has just subscribed): world, plan, goals, robot."""
        self._next_world = -math.inf
        self._robot_sent = False
        out = self._periodic()
        out += self._plan_out(self.t)
        out += self._goals_out(self.t)
        return out

    def note(self, level: LogLevel, message: str) -> Out:
        """A log line of the viewer's own (bad input, a source found), at the newest t."""
        if not self.wanted(LOG):
            return []
        return [(LOG, cv.text_log(self.t, level, message, "viewer"), self.t)]

    # -- periodic ----------------------------------------------------------------------
    def _periodic(self) -> Out:
        t, cfg, out = self.t, self.config, []
        if self.world is not None and t >= self._next_world:
            self._next_world = t + cfg.world_period
            if self.wanted(WORLD):
                out.append((WORLD, cv.world_scene(self._world_at(t), cfg.places), t))
        if not self._robot_sent and self.wanted(ROBOT):
            self._robot_sent = True
            out.append((ROBOT, cv.robot_scene(t, cfg.radius), t))
        if t >= self._next_path:
            self._next_path = t + cfg.path_period
            if self.wanted(PATHS) and (self._truth_path.points or self._est_path.points):
                out.append(
                    (PATHS, cv.path_scene(t, self._truth_path.points, self._est_path.points), t)
                )
        if self._sensed_dirty and t >= self._next_sensed:
            self._next_sensed = t + cfg.sensed_period
            self._sensed_dirty = False
            if self.wanted(SENSED):
                pts = list(self._sensed.values())
                out.append((SENSED, cv.obstacles_scene(t, pts, self._sensed_res), t))
        return out

    def _world_at(self, t: float) -> World:
        assert self.world is not None
        return self.world if self.world.t == t else replace(self.world, t=t)

    # -- handlers ----------------------------------------------------------------------
    def _on_world(self, msg: World, key: str) -> Out:
        first = self.world is None
        moving_before = self.world is not None and bool(self.world.dynamic)
        self.world = msg
        if first:
            self._next_world = -math.inf  # _periodic sends it
            return []
        if (msg.dynamic or moving_before) and self.wanted(WORLD):
            return [(WORLD, cv.dynamic_scene(msg), msg.t)]
        return []

    def _on_truth(self, msg: Truth, key: str) -> Out:
        t, p = msg.t, (msg.x, msg.y, msg.theta)
        out: Out = []
        if self._first_truth_t is None:
            self._first_truth_t = t
            if self.start is None:
                self.start = p
        self._truth_path.add(msg.x, msg.y)
        due = self._take(TF, t, self.config.tf_period, slot="truth")
        if due:
            out.append((TF, cv.truth_transforms(t, p), t))
        no_estimate = self._est_src is None or self._est_src == FROM_TRUTH
        late = t - self._first_truth_t >= self.config.estimate_grace
        if no_estimate and late and (due or self._est_src is None):
            if self._est_src is None:
                out += self.note(
                    LogLevel.Info, "no pose estimate on the bus: the base frame follows the truth"
                )
            out += self._estimate(FROM_TRUTH, t, p)
        return out

    def _estimate(self, source: int, t: float, p: tuple[float, float, float]) -> Out:
        if (
            self._est_src is not None
            and source > self._est_src
            and t - self._est_t < self.config.estimate_hold
        ):
            self.stale += 1
            return []
        self._est_src, self._est_t = source, t
        if source != FROM_TRUTH:
            self._est_path.add(p[0], p[1])
        if self.start is None:
            self.start = p
        if not self.wanted(TF):
            return []
        return [(TF, cv.estimate_transforms(t, self.start, p), t)]

    def _on_query_pose(self, msg: Pose, key: str) -> Out:
        return self._estimate(QUERY, msg.t, (msg.x, msg.y, msg.theta))

    def _on_localizer(self, msg: Pose, key: str) -> Out:
        return self._estimate(LOCALIZER, msg.t, (msg.x, msg.y, msg.theta))

    def _on_baseline(self, msg: Pose, key: str) -> Out:
        return self._estimate(BASELINE, msg.t, (msg.x, msg.y, msg.theta))

    def _on_scan(self, msg: Scan, key: str) -> Out:
        if not self._take(SCAN, msg.t, self.config.sensor_period):
            return []
        return [(SCAN, cv.laser_scan(msg), msg.t)]

    def _on_sonar(self, msg: Sonar, key: str) -> Out:
        if not self._take(SONAR, msg.t, self.config.sensor_period):
            return []
        return [(SONAR, cv.sonar_scene(msg), msg.t)]

    def _on_vectors(self, msg: RadicVectors, key: str) -> Out:
        if not self._take(FIELD, msg.t, self.config.sensor_period):
            return []
        return [(FIELD, cv.field_scene(msg), msg.t)]

    def _on_memory(self, msg: RadicMemory, key: str) -> Out:
        return [(MEMORY, cv.memory_scene(msg), msg.t)] if self.wanted(MEMORY) else []

    def _commands(self, t: float) -> Out:
        if not self._take(COMMANDS, t, self.config.sensor_period):
            return []
        return [(COMMANDS, cv.commands_scene(t, self.reactive, self.sent), t)]

    def _on_reactive(self, msg: CmdVel, key: str) -> Out:
        self.reactive = msg
        return []  # drawn with the command it becomes (RADIC stamps it with the same t)

    def _on_cmd_vel(self, msg: CmdVel, key: str) -> Out:
        self.sent = msg
        if self.reactive is not None and abs(self.reactive.t - msg.t) > 1.0:
            self.reactive = None  # nothing intercepted (reactive mode, or the baseline)
        return self._commands(msg.t)

    def _plan_out(self, t: float) -> Out:
        if self.plan_id is None or not self.wanted(PLAN):
            return []
        points = self.plans.get(self.plan_id, ())
        return [(PLAN, cv.plan_scene(t, points, self.plan_id), t)]

    def _goals_out(self, t: float) -> Out:
        if self.plan_id is None or not self.wanted(GOALS):
            return []
        return [(GOALS, cv.goals_scene(t, self.memory), t)]

    def _on_plan(self, msg: Plan, key: str) -> Out:
        t = self.t
        if len(self.plans) >= 16:
            self.plans.pop(next(iter(self.plans)))
        self.plans[msg.plan_id] = msg.points
        out: Out = []
        if self.wanted(LOG):
            text = f"plan {msg.plan_id}: {len(msg.points)} points" + (
                f" at {msg.speed} m/s" if msg.speed is not None else ""
            )
            out.append((LOG, cv.text_log(t, LogLevel.Info, text, key), t))
        if self.plan_id is None or not msg.points or self.memory.active is None:
            self._show_plan(msg.plan_id)  # else the status says when RADIC takes it up
            out += self._plan_out(t) + self._goals_out(t)
        return out

    def _show_plan(self, plan_id: int) -> None:
        if plan_id == self.plan_id:
            return
        self.plan_id = plan_id
        self.memory = cv.GoalMemory(points=self.plans.get(plan_id, ()))

    def _on_goal(self, msg: Goal, key: str) -> Out:
        if not self.wanted(LOG):
            return []
        if msg.place is not None:
            what = f"place {msg.place}"
        elif msg.points is not None:
            what = f"{len(msg.points)} points"
        else:
            what = f"({msg.x}, {msg.y})"
        return [(LOG, cv.text_log(msg.t, LogLevel.Info, f"goal: {what}", key), msg.t)]

    def _on_status(self, msg: RadicStatus, key: str) -> Out:
        out: Out = []
        changed_plan = msg.plan_id != self.plan_id and msg.plan_id in self.plans
        if changed_plan:
            self._show_plan(msg.plan_id)
            out += self._plan_out(msg.t)
        if msg.plan_id == self.plan_id and msg.active != self.memory.active:
            self.memory = replace(self.memory, active=msg.active)
            out += self._goals_out(msg.t)
        status_key = (msg.plan_id, msg.active, msg.reached, msg.skipped, msg.remaining)
        if status_key != self._status_key:
            self._status_key = status_key
            if self.wanted(LOG):
                out.append((LOG, cv.status_log(msg, key), msg.t))
        return out

    def _on_event(self, msg: RadicEvent, key: str) -> Out:
        out: Out = [(LOG, cv.event_log(msg, key), msg.t)] if self.wanted(LOG) else []
        if msg.plan_id != self.plan_id and msg.plan_id in self.plans:
            self._show_plan(msg.plan_id)
            out += self._plan_out(msg.t)
        if msg.plan_id != self.plan_id:
            return out
        m = self.memory
        if msg.kind in ("reached", "moved") and msg.index is not None:
            m = replace(m, reached=m.reached | {msg.index})
        if msg.kind == "skipped" and msg.index is not None:
            m = replace(m, skipped=m.skipped | {msg.index})
        if msg.kind == "moved" and msg.x is not None and msg.y is not None:
            m = replace(m, moved=(*m.moved, (msg.x, msg.y))[-64:])
        if msg.kind == "stalled" and msg.x is not None and msg.y is not None:
            m = replace(m, stalled=(*m.stalled, (msg.x, msg.y))[-64:])
        if msg.kind in ("done", "cancelled", "superseded"):
            m = replace(m, active=None)
        if m != self.memory:
            self.memory = m
            out += self._goals_out(msg.t)
        return out

    def _on_planner(self, msg: PlannerEvent, key: str) -> Out:
        return [(LOG, cv.planner_log(msg, key), msg.t)] if self.wanted(LOG) else []

    def _on_fault(self, msg: Fault, key: str) -> Out:
        return [(LOG, cv.fault_log(msg, key), msg.t)] if self.wanted(LOG) else []

    def _on_obstacles(self, msg: Obstacles, key: str) -> Out:
        res = msg.resolution
        self._sensed_res = res
        for x, y in msg.points:
            if len(self._sensed) >= 50_000:
                break
            self._sensed[(int(math.floor(x / res)), int(math.floor(y / res)))] = (x, y)
        self._sensed_dirty = bool(msg.points) or self._sensed_dirty
        return []
