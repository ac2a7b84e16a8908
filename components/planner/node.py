"""The deliberative layer's process: goals in, plans (sequences of grid cells) out.

``python -m components.planner --scenario office`` loads the scenario's map (known
obstacles and bounds, inflated by the robot radius plus ``--clearance``) and named places,
and then, for every goal on ``robot/<id>/goal`` (FIFO, one at a time):

1. a goal with ``points`` (a task of fixed points to pass in order) is checked against
   the map and sent as the plan as it is: the paper's geometric trajectories (§5.1-5.2);
2. a goal with a ``place`` or ``x``, ``y``: it asks for the robot's position with the pose
   query (``robot/<id>/pose``, served by RADIC: §4.4 "informing ThoughtTreasure of the
   updated robot position on request"); with no answer within ``--pose-timeout`` seconds
   it uses the scenario's start pose and says so; then it plans with 8-connected A*
   (:mod:`components.planner.core`);
3. it publishes the ``Plan`` on ``robot/<id>/plan`` (with the goal's ``speed``, else the
   configured one) and a ``PlannerEvent`` on ``robot/<id>/planner/events``: ``planned``
   with the plan id, or ``failed`` with the reason (``unknown_place``, ``outside_map``,
   ``in_obstacle``, ``start_blocked``, ``unreachable``: the codes of
   :class:`components.planner.core.PlanError`). A failed goal leaves the current plan and
   goal as they were; nothing crashes on a bad goal, and a hostile one (a 100 kB place
   name) is quoted cut to 60 characters.

It follows its plans on ``robot/<id>/radic/events``: ``reached`` points (a points task
resumes after the last one reached) and the terminal kinds (done, superseded, cancelled,
rejected). With ``--replan-on skipped,done`` it plans again when a point of its current
plan is skipped, or when the plan is done but the goal is not met: the robot farther than
``--replan-tolerance`` from a place or (x, y) goal (planned again from the current pose),
or points of a points task not reached (those are sent again); at most
``--max-replans`` times per goal.

**Sensed obstacles (Fig. 3-C).** The planner reads RADIC's map-making stream
(``robot/<id>/radic/obstacles``: the obstacle cells RADIC's range sensors saw) into a layer of
its map of its own (:meth:`components.planner.core.GridPlanner.add_sensed`; cells not reported
for ``--sensed-ttl`` s of sim time leave it), and plans round it. While a plan to a place or
(x, y) is under way it checks, at each batch with new cells, whether the rest of the plan
(from the pose query's answer) now crosses the layer, and plans again from the pose when it
does; a ``stalled`` event from RADIC (no progress towards the active point) is answered the
same way. Both at most once every ``--replan-interval`` s of sim time, and a replan that could
only give the known map's plan again (the sensed cells block the goal or cut it off) sends
nothing. A points task is the task itself and is never replanned round boxes. ``--no-sensed``
turns this off.

**A navigator that comes back without the plan.** RADIC publishes ``robot/<id>/radic/status``
periodically. When a plan of ours has had no terminal event and the status shows the
navigator holding no plan (another plan id, nothing remaining, no active goal: a RADIC
restarted without a checkpoint) for ``--resend-after`` seconds of sim time, the planner
sends the task again under a new plan id: planned again from the current pose, or the
points not yet reached. Once per restart: it re-arms only when the status shows that plan.
No status (no RADIC) means no resend; a RADIC that resumed our plan shows its id, so none;
nor after the status showed another plan running (ours was replaced, or waits behind it).

**A planner that comes back.** With ``RADIC_CHECKPOINT_DIR`` set (the launcher sets it for
every child), the planner keeps ``planner-<robot>.ckpt`` there (atomic JSON, see
:mod:`protocol.durable`): its task, the last plan id it issued, whether that
plan ended, the points reached. A restarted planner restores them, so it knows its goal
(the launcher publishes it once), issues only larger plan ids, and sends nothing while the
navigator executes its plan: only the resend above, if the navigator shows no plan. A
file that cannot be used is reported (file and field) and ignored.

Fixed-points mode (``--fixed`` for the scenario's task points, or ``--points
"x1,y1;x2,y2"``) sends the given points as the plan instead: once RADIC is alive (or after
``--fixed-wait`` seconds), and again (all of them) on every place or x, y goal or replan
event. A points goal is served as above in either mode.

``python -m components.planner goto kitchen`` / ``goto 2.0 1.5`` publishes one goal, waits
for the planner's event and prints it (exit status 0 planned, 1 failed or no answer).

:class:`PlannerNode` is the logic as ``on_goal`` / ``on_event`` / ``on_status`` returning
``[(key, message)]``, so tests drive it without a bus (its only I/O is the checkpoint file
it is given); :func:`main` wires it to one.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import math
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from components.planner.core import (
    GoalSpec,
    GridPlanner,
    PlanError,
    PlannerConfig,
    PlannerConfigError,
    goal_label,
)
from protocol import keys
from protocol.bus import Bus, Fifo, Latest, RateLimitedLog
from protocol.durable import (
    CheckpointError,
    CheckpointFile,
    checkpoint_file,
    fingerprint,
)
from protocol.messages import (
    Clock,
    Goal,
    Obstacles,
    Plan,
    PlannerEvent,
    Pose,
    RadicEvent,
    RadicStatus,
)
from protocol.node import Input, NodeSpec, Out, Output, add_bus_args, run_node, run_spec, serve

log = logging.getLogger("components.planner")

COMPONENT = "planner"
"""Liveliness name of this process (``@alive/planner/<id>``)."""

REPLAN_KINDS = ("skipped", "done")

TERMINAL_KINDS = frozenset(("done", "superseded", "cancelled", "rejected"))
"""RADIC event kinds that end a plan (exactly one per plan)."""

REACHED_KINDS = frozenset(("reached", "moved"))
"""RADIC event kinds saying a plan point was reached (``moved``: a goal moved clear of an
obstacle, then reached)."""

CHECKPOINT_FORMAT = "radic-planner-checkpoint/1"

REASON_CHARS = 400
"""Longest reason the planner publishes (its own texts; a guard, not a format)."""

Point = tuple[float, float]


@dataclass(frozen=True)
class NodeConfig:
    """Process settings: ``replan_on`` RADIC event kinds; ``max_replans`` per goal;
    ``replan_tolerance`` [m] within which a done plan counts as arrived; ``speed`` [m/s]
    written into plans unless the goal gives one (None: none); ``resend_after`` [s of sim
    time] a navigator status showing no plan must last before the task is sent again
    (0: never); ``sensed``: read RADIC's sensed obstacles (``radic/obstacles``) and plan
    round them, planning again when they cross the plan or RADIC reports the goal
    ``stalled``, at most once every ``replan_interval`` [s of sim time]."""

    replan_on: frozenset[str] = frozenset()
    max_replans: int = 3
    replan_tolerance: float = 0.3
    speed: float | None = None
    resend_after: float = 1.0
    sensed: bool = True
    replan_interval: float = 2.0


def _cap(text: str, limit: int = REASON_CHARS) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


class PlannerNode:
    """The planner process's logic: each ``on_*`` returns what to publish.

    State of the current *task* (a place or (x, y) ``goal``, or ``task_points``): the id
    of its latest plan (``current``), whether that plan ended (``ended``: a terminal event,
    or a status showing it finished), and for a points task the first point not yet
    reached (``next_point``). ``plan_id`` is the last plan id issued (ids only grow).
    """

    def __init__(
        self,
        *,
        robot: str,
        planner: GridPlanner,
        start_pose: Sequence[float],
        config: NodeConfig | None = None,
        fixed_points: Sequence[Point] | None = None,
        checkpoint: CheckpointFile | None = None,
    ) -> None:
        """``robot`` id; the grid ``planner``; the scenario's ``start_pose`` (x [m], y [m],
        theta [rad], map frame) used when no pose answers; ``fixed_points`` for
        fixed-points mode (validated against the map); ``checkpoint``: the state file to
        restore from (if it exists) and keep up to date, or None."""
        self.robot = robot
        self.errors = 0  # goals or events whose handling raised (logged, then skipped)
        self.planner = planner
        self.start_pose = (float(start_pose[0]), float(start_pose[1]))
        self.cfg = config or NodeConfig()
        self.fixed = planner.fixed_plan(fixed_points) if fixed_points is not None else None
        self.k_plan = keys.plan(robot)
        self.k_events = keys.planner_events(robot)
        self.plan_id = 0
        self.goal: GoalSpec | None = None  # the place or (x, y) of the current task
        self.task_points: tuple[Point, ...] | None = None  # or the points of a points task
        self.task_fixed = False  # the points task is fixed-points mode's own
        self.task_speed: float | None = self.cfg.speed
        self.current: int | None = None  # the task's latest plan id
        self.ended = False  # whether ``current`` has ended
        self.offset = 0  # task index of the current plan's first point (points task)
        self.next_point = 0  # the first task point not reached yet (points task)
        self.replans = 0
        self.resends = 0
        self.failures = 0
        # For replans round sensed obstacles: the current plan's points (a place or x, y
        # task; None for a points task), its first point not reached yet, the last replan.
        self.current_points: tuple[Point, ...] | None = None
        self.current_next = 0
        self._last_replan_t = -math.inf
        self.sensed_replans = 0
        self._log = RateLimitedLog(log)
        self._no_plan_since: float | None = None
        self._resend_armed = True
        self._task_json: dict[str, Any] | None = None
        self.checkpoint = checkpoint
        self._saved: dict[str, Any] | None = None
        self.restored = False
        # The map and planning parameters a checkpoint must have been written under.
        self.fingerprint = fingerprint(
            list(planner.map_bounds),
            planner.places,
            planner.config.to_dict(),
            planner.grid.occupied.shape,
            planner.grid.occupied.tobytes(),
        )
        if checkpoint is not None:
            self._restore()

    # -- helpers
    def position(self, pose: Pose | None) -> tuple[Point, str]:
        """Where to plan from: the pose reply if usable, else the scenario's start pose."""
        if pose is not None and pose.frame == "map":
            return (pose.x, pose.y), "pose query"
        if pose is not None:
            log.warning(
                "pose reply in frame %r, not 'map'; using the scenario start pose", pose.frame
            )
        else:
            log.info(
                "no pose reply; planning from the scenario's start pose (%.2f, %.2f)",
                *self.start_pose,
            )
        return self.start_pose, "scenario start pose"

    def _next_id(self) -> int:
        self.plan_id += 1
        return self.plan_id

    def _speed(self, goal_speed: float | None) -> float | None:
        return goal_speed if goal_speed is not None else self.cfg.speed

    def _new_task(
        self,
        *,
        goal: GoalSpec | None = None,
        points: tuple[Point, ...] | None = None,
        fixed: bool = False,
        speed: float | None = None,
    ) -> None:
        self.goal, self.task_points, self.task_fixed = goal, points, fixed
        self.task_speed = speed
        self.current, self.ended = None, False
        self.offset = self.next_point = self.replans = 0
        if points is not None:
            self._task_json = {"points": [list(p) for p in points], "fixed": fixed}
        elif isinstance(goal, str):
            self._task_json = {"place": goal}
        elif goal is not None:
            self._task_json = {"x": goal[0], "y": goal[1]}
        else:
            self._task_json = None

    def _issued(self, pid: int, *, offset: int = 0, resend: bool = False) -> None:
        """Plan ``pid`` is the task's latest. A resend does not re-arm the resend: that
        waits for a status showing the plan (once per navigator restart)."""
        self.current, self.ended, self.offset = pid, False, offset
        self._no_plan_since = None
        if not resend:
            self._resend_armed = True

    def _failed(self, t: float, label: str, exc: PlanError) -> Out:
        self.failures += 1
        self._log.warn(f"failed/{exc.reason}", f"goal {label}: {exc}")
        reason = _cap(f"{exc.reason}: {exc}")
        return [(self.k_events, PlannerEvent(t=t, kind="failed", plan_id=None, reason=reason))]

    def _points_out(self, t: float, start: int, why: str, *, resend: bool = False) -> Out:
        """The current points task's points from ``start`` on, as a new plan."""
        assert self.task_points is not None
        points = self.task_points[start:]
        pid = self._next_id()
        self._issued(pid, offset=start, resend=resend)
        self.current_points = None  # a points task is the task: not replanned round boxes
        if self.task_fixed and start == 0 and not resend:
            detail = f"{len(points)} fixed points"
        else:
            detail = f"{why}: {len(points)} points" + (
                f" (from point {start} of {len(self.task_points)})" if start else ""
            )
        log.info("plan %d: %s", pid, detail)
        return [
            (self.k_plan, Plan(t=t, plan_id=pid, points=points, speed=self.task_speed)),
            (self.k_events, PlannerEvent(t=t, kind="planned", plan_id=pid, reason=detail)),
        ]

    def _fixed_out(self, t: float) -> Out:
        """Fixed-points mode: its points, as a new task and plan."""
        assert self.fixed is not None
        self._new_task(points=self.fixed, fixed=True, speed=self.cfg.speed)
        out = self._points_out(t, 0, "fixed points")
        self._save()
        return out

    def _plan_out(
        self,
        t: float,
        goal: GoalSpec,
        pose: Pose | None,
        why: str,
        speed: float | None,
        *,
        new: bool,
        resend: bool = False,
    ) -> Out:
        """Plan to ``goal`` from the pose; with ``new``, it becomes the task (on success
        only: a goal that fails leaves the current task and plan alone)."""
        start, source = self.position(pose)
        label = goal_label(goal)
        try:
            res = self.planner.plan(start, goal)
        except PlanError as exc:
            return self._failed(t, f"{label} from ({start[0]:.2f}, {start[1]:.2f})", exc)
        if new:
            self._new_task(goal=goal, speed=speed)
        pid = self._next_id()
        self._issued(pid, resend=resend)
        self.current_points, self.current_next = res.points, 0
        shown = goal if isinstance(goal, str) else f"({goal[0]:.2f}, {goal[1]:.2f})"
        detail = (
            f"{why} {shown}: {len(res.points)} points ({len(res.cells)} cells), "
            f"{res.cost:.2f} m from ({start[0]:.2f}, {start[1]:.2f}) [{source}]"
        )
        if res.start_snapped:
            detail += ", start moved out of the inflated map"
        if self.planner.sensed_cells:
            detail += (
                ", sensed obstacles left out (they block the goal or cut it off)"
                if res.sensed_ignored
                else f", round {self.planner.sensed_cells} sensed obstacle cells"
            )
        log.info("plan %d: %s", pid, detail)
        return [
            (self.k_plan, Plan(t=t, plan_id=pid, points=res.points, speed=self.task_speed)),
            (self.k_events, PlannerEvent(t=t, kind="planned", plan_id=pid, reason=detail)),
        ]

    # -- inputs
    def on_goal(self, goal: Goal, pose: Pose | None) -> Out:
        """A goal (points, place or x, y) and the pose reply (None if none came) -> plan +
        event, or a ``failed`` event (the current plan stays)."""
        t = max(goal.t, pose.t) if pose is not None else goal.t
        out = self._goal_out(t, goal, pose)
        self._save()
        return out

    def _goal_out(self, t: float, goal: Goal, pose: Pose | None) -> Out:
        if goal.points is not None:
            try:
                points = self.planner.fixed_plan(goal.points)
            except PlanError as exc:
                return self._failed(t, f"of {len(goal.points)} points", exc)
            self._new_task(points=points, speed=self._speed(goal.speed))
            return self._points_out(t, 0, "points goal")
        target: GoalSpec = goal.place if goal.place is not None else (goal.x, goal.y)  # type: ignore[assignment]
        if self.fixed is not None:
            log.info(
                "fixed-points mode: goal %s ignored, sending the fixed plan", goal_label(target)
            )
            return self._fixed_out(t)
        return self._plan_out(t, target, pose, "goal", self._speed(goal.speed), new=True)

    def wants_replan(self, event: RadicEvent) -> bool:
        """Whether a RADIC event on the current plan calls for a replan (before the pose)."""
        return (
            event.kind in self.cfg.replan_on
            and self.current is not None
            and event.plan_id == self.current
            and (self.goal is not None or self.task_points is not None)
            and self.replans < self.cfg.max_replans
        )

    def replan_needs_pose(self) -> bool:
        """Whether a replan or resend plans from the robot's pose (a place or x, y goal)."""
        return self.task_points is None

    def _note(self, event: RadicEvent) -> None:
        """Follow the current plan's progress: points reached, its end."""
        if self.current is None or event.plan_id != self.current:
            return
        if event.kind in REACHED_KINDS | {"skipped"} and event.index is not None:
            self.current_next = max(self.current_next, event.index + 1)
        if event.kind in REACHED_KINDS and event.index is not None and self.task_points:
            reached = min(len(self.task_points), max(0, self.offset + event.index + 1))
            self.next_point = max(self.next_point, reached)
        elif event.kind in TERMINAL_KINDS and not self.ended:
            self.ended = True
            if event.kind != "done":
                log.info("plan %d %s: %s", event.plan_id, event.kind, _cap(event.reason, 120))

    def on_event(self, event: RadicEvent, pose: Pose | None) -> Out:
        """A RADIC event (and the pose reply) -> a new plan if configured and needed: a
        ``stalled`` goal of a place or x, y task is planned again from the pose, round
        the sensed obstacles (see :meth:`sensed_replan_due`)."""
        replan = self.wants_replan(event)
        stalled = not replan and self.wants_stalled_replan(event)
        self._note(event)
        if replan:
            out = self._replan(event, pose)
        elif stalled:
            out = self._sensed_replan(event.t, pose, "stalled: " + _cap(event.reason, 80))
        else:
            out = []
        self._save()
        return out

    def wants_stalled_replan(self, event: RadicEvent) -> bool:
        """Whether a ``stalled`` event on the current plan calls for a replan (before the
        pose): a place or x, y task, at most once every ``replan_interval``."""
        return (
            event.kind == "stalled"
            and self.cfg.sensed
            and self.current is not None
            and event.plan_id == self.current
            and not self.ended
            and self.goal is not None
            and self.task_points is None
            and self._interval_passed(event.t)
        )

    def _interval_passed(self, t: float) -> bool:
        last = self._last_replan_t
        return not 0.0 <= t - last < self.cfg.replan_interval

    def on_obstacles(self, msg: Obstacles) -> bool:
        """RADIC's sensed obstacles into the planner's map (expiring old ones); True when
        the current plan should be checked against them now (a place or x, y task whose
        plan is under way, new cells, and no replan within ``replan_interval``)."""
        if not self.cfg.sensed:
            return False
        new = self.planner.add_sensed(msg.points, msg.t)
        self.planner.expire(msg.t)
        return (
            new > 0
            and self.current is not None
            and not self.ended
            and self.goal is not None
            and self.current_points is not None
            and self._interval_passed(msg.t)
        )

    def check_sensed(self, t: float, pose: Pose | None) -> Out:
        """After :meth:`on_obstacles` said so: plan again from the pose when the rest of
        the current plan crosses a sensed obstacle."""
        if pose is None or pose.frame != "map" or self.current_points is None:
            return []
        rest = self.current_points[self.current_next :]
        if not self.planner.path_blocked((pose.x, pose.y), rest):
            return []
        out = self._sensed_replan(max(t, pose.t), pose, "sensed obstacles on the plan")
        self._save()
        return out

    def _sensed_replan(self, t: float, pose: Pose | None, why: str) -> Out:
        """Plan the current goal again from the pose, round the sensed obstacles; nothing
        when they cannot be planned round (the plan would be the known map's again)."""
        if self.goal is None or pose is None:
            return []
        self._last_replan_t = t
        (x, y), _ = self.position(pose)
        try:
            res = self.planner.plan((x, y), self.goal)
        except PlanError as exc:
            self._log.warn(f"replan/{exc.reason}", f"replan ({why}) failed: {exc}")
            return []
        if res.sensed_ignored:
            log.info("replan (%s): the sensed obstacles cannot be planned round; plan stays", why)
            return []
        self.sensed_replans += 1
        return self._plan_out(t, self.goal, pose, f"replan ({why}) to", self.task_speed, new=False)

    def _replan(self, event: RadicEvent, pose: Pose | None) -> Out:
        t = max(event.t, pose.t) if pose is not None else event.t
        why = f"replan {self.replans + 1} ({event.kind})"
        if self.task_points is not None:
            if self.task_fixed:  # fixed-points mode sends all its points again
                self.replans += 1
                return self._points_out(t, 0, why)
            if self.next_point >= len(self.task_points):
                log.info("plan %d %s: every point reached; no replan", event.plan_id, event.kind)
                return []
            self.replans += 1
            return self._points_out(t, self.next_point, why)
        assert self.goal is not None
        if event.kind == "done":
            (x, y), _ = self.position(pose)
            gx, gy = self.planner.resolve(self.goal)
            if math.hypot(gx - x, gy - y) <= self.cfg.replan_tolerance:
                log.info("plan %d done at the goal; no replan", event.plan_id)
                self.goal = self._task_json = None
                return []
        self.replans += 1
        return self._plan_out(t, self.goal, pose, f"{why} to", self.task_speed, new=False)

    def check_status(self, status: RadicStatus) -> bool:
        """Follow the navigator's status; True when the task must be sent again now (see
        the module docstring: a plan of ours unended, the navigator showing none for
        ``resend_after`` s of sim time, once per navigator restart)."""
        ended = self.ended
        due = self._check_status(status)
        if self.ended != ended:
            self._save()
        return due

    def _check_status(self, st: RadicStatus) -> bool:
        if self.current is None or self.ended or self.cfg.resend_after <= 0:
            self._no_plan_since = None
            return False
        idle = st.remaining == 0 and st.active is None
        if st.plan_id == self.current:
            self._no_plan_since = None
            if idle:  # it finished our plan while we did not hear the end (we were down)
                log.info("plan %d: the navigator's status shows it finished", self.current)
                self.ended = True
            else:
                self._resend_armed = True
            return False
        if not idle:
            # Busy with another plan: ours was replaced (an event we may have missed while
            # down) or waits behind it. Its end is no reason to send ours again: only a
            # status showing our plan re-arms the resend.
            self._no_plan_since = None
            self._resend_armed = False
            return False
        if not self._resend_armed:
            return False
        if self._no_plan_since is None or st.t < self._no_plan_since:
            self._no_plan_since = st.t
            return False
        if st.t - self._no_plan_since < self.cfg.resend_after:
            return False
        log.warning(
            "the navigator shows no plan (status plan %d, nothing remaining) for %.1f s "
            "while plan %d has not ended: sending the task again",
            st.plan_id,
            st.t - self._no_plan_since,
            self.current,
        )
        self._resend_armed = False
        self._no_plan_since = None
        return True

    def resend(self, t: float, pose: Pose | None) -> Out:
        """Send the task again under a new plan id: the points not reached yet, or a plan
        from the pose to the goal."""
        t = max(t, pose.t) if pose is not None else t
        out = self._resend_out(t, pose)
        self._save()
        return out

    def _resend_out(self, t: float, pose: Pose | None) -> Out:
        why = "resend (the navigator had no plan)"
        if self.task_points is not None:
            if self.next_point >= len(self.task_points):
                self.ended = True
                return []
            self.resends += 1
            return self._points_out(t, self.next_point, why, resend=True)
        if self.goal is None:
            return []
        self.resends += 1
        return self._plan_out(
            t, self.goal, pose, f"{why} to", self.task_speed, new=False, resend=True
        )

    def on_status(self, status: RadicStatus, pose: Pose | None = None) -> Out:
        """A RADIC status (and, for a place or x, y goal, the pose reply) -> the task again
        if the navigator came back without it, else nothing."""
        return self.resend(status.t, pose) if self.check_status(status) else []

    def needs_initial_plan(self) -> bool:
        """Fixed-points mode sends its plan at start, unless a restored state already has one."""
        return self.fixed is not None and self.current is None

    # -- checkpoint
    def checkpoint_state(self) -> dict[str, Any]:
        """The state a restarted planner needs, as plain JSON data."""
        return {
            "format": CHECKPOINT_FORMAT,
            "robot": self.robot,
            "fingerprint": self.fingerprint,
            "plan_id": self.plan_id,
            "task": self._task_json,
            "speed": self.task_speed,
            "current": self.current,
            "ended": self.ended,
            "offset": self.offset,
            "next_point": self.next_point,
            "replans": self.replans,
        }

    def _save(self) -> None:
        if self.checkpoint is None:
            return
        state = self.checkpoint_state()
        if state == self._saved:
            return
        try:
            self.checkpoint.save(state)
        except (OSError, ValueError) as exc:
            self._log.warn("checkpoint", f"cannot write checkpoint {self.checkpoint.path}: {exc}")
            return
        self._saved = state

    def _restore(self) -> None:
        assert self.checkpoint is not None
        path = self.checkpoint.path
        try:
            data = self.checkpoint.load()
            if data is None:
                return
            self._apply(data, str(path))
        except CheckpointError as exc:
            log.error("%s; ignoring it", exc)
            return
        self.restored = True
        self._saved = self.checkpoint_state()
        log.info(
            "restored from %s: last plan id %d, task %s, plan %s %s",
            path,
            self.plan_id,
            "none" if self._task_json is None else next(iter(self._task_json)),
            self.current,
            "ended" if self.ended else "not ended",
        )

    def _apply(self, data: Mapping[str, Any], path: str) -> None:
        """Restore from checkpoint ``data``; CheckpointError naming ``path`` and the field
        (nothing is changed then)."""

        def bad(name: str, why: str) -> CheckpointError:
            return CheckpointError(f"checkpoint {path}: field {name!r}: {why}")

        def integer(name: str, low: int = 0) -> int:
            v = data.get(name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise bad(name, f"expected an integer >= {low}, got {_cap(repr(v), 60)}")
            return v

        def number(where: str, v: Any) -> float:
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise bad(where, f"expected a finite number, got {_cap(repr(v), 60)}")
            return float(v)

        if data.get("format") != CHECKPOINT_FORMAT:
            raise bad(
                "format",
                f"expected {CHECKPOINT_FORMAT!r}, got {_cap(repr(data.get('format')), 60)}",
            )
        if data.get("robot") != self.robot:
            raise bad(
                "robot",
                f"the file is for robot {_cap(repr(data.get('robot')), 60)}, not {self.robot!r}",
            )
        if data.get("fingerprint") != self.fingerprint:
            raise bad(
                "fingerprint",
                f"written under another map or planner configuration "
                f"({_cap(repr(data.get('fingerprint')), 40)}, this one is {self.fingerprint!r})",
            )
        plan_id = integer("plan_id")
        task = data.get("task")
        goal: GoalSpec | None = None
        points: tuple[Point, ...] | None = None
        fixed = False
        if task is not None:
            if not isinstance(task, dict):
                raise bad("task", f"expected an object or null, got {type(task).__name__}")
            if "place" in task:
                place = task["place"]
                if not isinstance(place, str) or place not in self.planner.places:
                    raise bad("task.place", f"{goal_label(str(place))} is not a place of this map")
                goal = place
            elif "x" in task or "y" in task:
                goal = (number("task.x", task.get("x")), number("task.y", task.get("y")))
            elif "points" in task:
                raw = task["points"]
                if not isinstance(raw, list):
                    raise bad("task.points", "expected a list of [x, y]")
                for i, p in enumerate(raw):
                    if not isinstance(p, list) or len(p) != 2:
                        raise bad(f"task.points[{i}]", "expected [x, y]")
                    number(f"task.points[{i}]", p[0])
                    number(f"task.points[{i}]", p[1])
                try:
                    points = self.planner.fixed_plan(raw)
                except PlanError as exc:
                    raise bad("task.points", str(exc)) from None
                fixed = task.get("fixed", False)
                if not isinstance(fixed, bool):
                    raise bad("task.fixed", f"expected true/false, got {_cap(repr(fixed), 60)}")
            else:
                raise bad("task", "expected one of place, x and y, points")
        speed = data.get("speed")
        if speed is not None and number("speed", speed) <= 0:
            raise bad("speed", f"must be > 0 [m/s] or null, got {speed!r}")
        current = data.get("current")
        if current is not None:
            current = integer("current", 1)
            if current > plan_id:
                raise bad("current", f"plan {current} is newer than the last issued, {plan_id}")
        ended = data.get("ended")
        if not isinstance(ended, bool):
            raise bad("ended", f"expected true/false, got {_cap(repr(ended), 60)}")
        n = len(points) if points is not None else 0
        offset, next_point = integer("offset"), integer("next_point")
        if offset > n or next_point > n:
            raise bad("offset" if offset > n else "next_point", f"beyond the task's {n} points")
        replans = integer("replans")
        self._new_task(goal=goal, points=points, fixed=fixed, speed=speed)
        self.plan_id, self.current, self.ended = plan_id, current, ended
        self.offset, self.next_point, self.replans = offset, next_point, replans


# --- command line -------------------------------------------------------------------------


def _points_arg(text: str) -> tuple[Point, ...]:
    pts = []
    for chunk in text.split(";"):
        xy = chunk.split(",")
        try:
            x, y = (float(v) for v in xy)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"--points: expected 'x1,y1;x2,y2;...' [m], got {text!r}"
            ) from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise argparse.ArgumentTypeError(f"--points: {chunk!r} is not finite")
        pts.append((x, y))
    return tuple(pts)


def _timeout_arg(text: str) -> float:
    """A wait in seconds: finite and > 0 (a NaN or infinite wait would never end)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0 [s], got {text!r}")
    return value


def _kinds_arg(text: str) -> frozenset[str]:
    kinds = frozenset(k.strip() for k in text.split(",") if k.strip())
    bad = sorted(kinds - set(REPLAN_KINDS))
    if bad:
        raise argparse.ArgumentTypeError(
            f"--replan-on: unknown kind(s) {', '.join(bad)}; choose from {', '.join(REPLAN_KINDS)}"
        )
    return kinds


def build_parser() -> argparse.ArgumentParser:
    """The planner's CLI (serving mode; ``goto`` has its own, see :func:`build_goto_parser`)."""
    p = argparse.ArgumentParser(
        prog="python -m components.planner",
        description="Grid planner (the deliberative layer): goals on the goal key -> plans of "
        "grid cells on the plan key. Subcommand: 'goto PLACE' or 'goto X Y' sends a goal.",
    )
    s = p.add_argument_group("map")
    s.add_argument(
        "--scenario",
        default="office",
        help="scenario name or TOML path for the map, places and start pose (default: %(default)s)",
    )
    s.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="scenario override, repeatable (e.g. goal=kitchen)",
    )
    s.add_argument(
        "--resolution",
        type=float,
        default=0.1,
        metavar="M",
        help="grid cell side [m] (default: %(default)s)",
    )
    s.add_argument(
        "--inflate",
        type=float,
        metavar="M",
        help="obstacle inflation [m] (default: robot radius + --clearance)",
    )
    s.add_argument(
        "--clearance",
        type=float,
        default=0.1,
        metavar="M",
        help="extra inflation beyond the robot radius [m] (default: %(default)s)",
    )
    s.add_argument(
        "--clearance-band",
        type=float,
        default=PlannerConfig.clearance_band,
        metavar="M",
        help="plans pay for passing within M of the inflated obstacles; 0: the shortest "
        "path [m] (default: %(default)s)",
    )
    s.add_argument(
        "--clearance-weight",
        type=float,
        default=PlannerConfig.clearance_weight,
        metavar="W",
        help="extra cost of a step at the inflated boundary, falling to 0 across the band "
        "[1, times the step's length]; 0: the shortest path (default: %(default)s)",
    )
    s.add_argument(
        "--include-unknown",
        action="store_true",
        help="also map obstacles marked known=false (default: leave them out)",
    )
    s.add_argument(
        "--no-thin",
        dest="thin",
        action="store_false",
        help="send every grid cell (default: drop cells inside straight runs)",
    )
    s.add_argument(
        "--no-smooth",
        dest="smooth",
        action="store_false",
        help="with thinning, keep the grid path's 45-degree steps (default: pull the plan "
        "straight between cells that see each other)",
    )
    s.add_argument(
        "--max-spacing",
        type=float,
        default=1.0,
        metavar="M",
        help="with thinning, keep a cell at least every M of path (default: %(default)s)",
    )
    s.add_argument(
        "--start-snap",
        type=float,
        default=0.5,
        metavar="M",
        help="how far to look for a free cell when the start is blocked [m] (default: %(default)s)",
    )
    g = p.add_argument_group("planning")
    g.add_argument(
        "--speed",
        type=float,
        metavar="M/S",
        help="speed written into plans [m/s]; 0 = none (default: the scenario's)",
    )
    g.add_argument(
        "--pose-timeout",
        type=float,
        default=1.0,
        metavar="S",
        help="wait this long for the pose query's answer [s] (default: %(default)s)",
    )
    g.add_argument(
        "--replan-on",
        type=_kinds_arg,
        default=frozenset(),
        metavar="KINDS",
        help="replan on these RADIC events of the current plan: skipped,done (default: never)",
    )
    g.add_argument(
        "--max-replans",
        type=int,
        default=3,
        metavar="N",
        help="replans per goal at most (default: %(default)s)",
    )
    g.add_argument(
        "--resend-after",
        type=float,
        default=1.0,
        metavar="S",
        help="send the task again when RADIC's status shows no plan for this long while "
        "ours has not ended (a restarted RADIC) [s of sim time]; 0 = never "
        "(default: %(default)s)",
    )
    g.add_argument(
        "--replan-tolerance",
        type=float,
        default=0.3,
        metavar="M",
        help="a done plan this close to the goal needs no replan [m] (default: %(default)s)",
    )
    g.add_argument(
        "--sensed",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="read RADIC's sensed obstacles (radic/obstacles), plan round them and plan "
        "again when they cross the plan or RADIC reports the goal stalled (default: on)",
    )
    g.add_argument(
        "--sensed-ttl",
        type=float,
        default=30.0,
        metavar="S",
        help="forget a sensed obstacle cell not reported for this long [s of sim time] "
        "(default: %(default)s)",
    )
    g.add_argument(
        "--replan-interval",
        type=float,
        default=2.0,
        metavar="S",
        help="plan again round sensed obstacles at most this often [s of sim time] "
        "(default: %(default)s)",
    )
    f = p.add_argument_group("fixed-points mode")
    f.add_argument(
        "--fixed",
        action="store_true",
        help="send the scenario's task points as the plan instead of planning",
    )
    f.add_argument(
        "--points",
        type=_points_arg,
        metavar="X,Y;X,Y",
        help="send these map-frame points [m] as the plan instead of planning",
    )
    f.add_argument(
        "--fixed-wait",
        type=float,
        default=10.0,
        metavar="S",
        help="wait this long for RADIC's liveliness before sending [s] (default: %(default)s)",
    )
    add_bus_args(p)
    return p


def configure(args: argparse.Namespace) -> dict[str, Any]:
    """PlannerNode keyword arguments from the CLI and its scenario; ValueError names the field."""
    from sim.scenario import load_scenario, parse_set_args

    sc = load_scenario(args.scenario, parse_set_args(args.set))
    robot = next((r for r in sc.robots if r.id == args.robot), None)
    if robot is None:
        ids = ", ".join(r.id for r in sc.robots)
        raise ValueError(f"scenario {sc.path}: no robot with id {args.robot!r} (robots: {ids})")
    if not (math.isfinite(args.clearance) and args.clearance >= 0):
        raise ValueError(f"--clearance: must be >= 0 [m], got {args.clearance}")
    inflate = args.inflate if args.inflate is not None else robot.params.radius + args.clearance
    try:
        pcfg = PlannerConfig(
            resolution=args.resolution,
            inflate=inflate,
            include_unknown=args.include_unknown,
            thin=args.thin,
            max_spacing=args.max_spacing,
            smooth=args.smooth,
            start_snap=args.start_snap,
            sensed_ttl=args.sensed_ttl,
            clearance_band=args.clearance_band,
            clearance_weight=args.clearance_weight,
        )
    except PlannerConfigError as exc:
        raise ValueError(f"planner parameter {exc}") from None
    if args.speed is not None and not (math.isfinite(args.speed) and args.speed >= 0):
        raise ValueError(f"--speed must be >= 0 m/s (0 = no limit), got {args.speed}")
    speed = sc.task.speed if args.speed is None else (args.speed if args.speed > 0 else None)
    for flag in (
        "pose_timeout",
        "max_replans",
        "replan_tolerance",
        "fixed_wait",
        "resend_after",
        "replan_interval",
    ):
        value = getattr(args, flag, 0)
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(
                f"--{flag.replace('_', '-')} must be a finite number >= 0, got {value}"
            )
    fixed: tuple[Point, ...] | None = None
    if args.points is not None:
        fixed = args.points
    elif args.fixed:
        own = sc.task_for(robot.id).points
        if not own:
            raise ValueError(f"scenario {sc.path}: field 'task.points': --fixed needs plan points")
        fixed = tuple(own)
    planner = GridPlanner(world=sc.world, places=sc.world.places, config=pcfg)
    if fixed is not None:
        try:
            planner.fixed_plan(fixed)
        except PlanError as exc:
            raise ValueError(f"fixed points: {exc}") from None
    return {
        "robot": args.robot,
        "planner": planner,
        "start_pose": robot.start,
        "config": NodeConfig(
            replan_on=args.replan_on,
            max_replans=args.max_replans,
            replan_tolerance=args.replan_tolerance,
            speed=speed,
            resend_after=args.resend_after,
            sensed=args.sensed,
            replan_interval=args.replan_interval,
        ),
        "fixed_points": fixed,
        "checkpoint": checkpoint_file(COMPONENT, args.robot),
    }


def node_spec(
    node: PlannerNode, *, pose_timeout: float = 1.0, fixed_wait: float = 10.0
) -> NodeSpec:
    """The planner as data: goals, RADIC's events (progress, replans) and status (resends)
    in; plans and its events out. Its handlers await the pose query, so they run on the
    loop, one at a time. ``pose_timeout`` [s] bounds the pose query; in fixed-points mode
    the plan goes out once RADIC is alive, or after ``fixed_wait`` [s]."""
    robot = node.robot

    async def ask_pose(bus: Bus) -> Pose | None:
        asked = time.monotonic()  # wall clock for a diagnostic only, never for control
        try:
            return await bus.request(keys.pose(robot), Pose, timeout=pose_timeout)
        except Exception:  # a transport problem is the same as no answer
            log.exception("pose query failed")
            return None
        finally:
            took = time.monotonic() - asked
            if took > 0.25:
                node._log.warn("slow-pose", f"the pose query took {took:.2f} s of wall time")

    async def on_goal(goal: Goal, bus: Bus) -> Out:
        # A points goal plans nothing: no pose needed.
        return node.on_goal(goal, None if goal.points is not None else await ask_pose(bus))

    async def on_event(event: RadicEvent, bus: Bus) -> Out:
        need = (node.wants_replan(event) and node.replan_needs_pose()) or node.wants_stalled_replan(
            event
        )
        return node.on_event(event, await ask_pose(bus) if need else None)

    async def on_status(status: RadicStatus, bus: Bus) -> Out:
        if not node.check_status(status):
            return []
        return node.resend(status.t, await ask_pose(bus) if node.replan_needs_pose() else None)

    async def on_obstacles(msg: Obstacles, bus: Bus) -> Out:
        if not node.on_obstacles(msg):
            return []
        return node.check_sensed(msg.t, await ask_pose(bus))

    async def start(bus: Bus) -> Out:
        grid = node.planner.grid
        log.info(
            "ready: robot %s, map %dx%d cells of %.2f m (inflated %.2f m, %.0f%% blocked), "
            "places: %s%s%s",
            robot,
            grid.nx,
            grid.ny,
            grid.resolution,
            grid.inflation,
            100 * grid.occupied_fraction(),
            ", ".join(sorted(node.planner.places)) or "none",
            ", fixed-points mode" if node.fixed is not None else "",
            f", checkpoint {node.checkpoint.path}" if node.checkpoint is not None else "",
        )
        if not node.needs_initial_plan():
            return []
        try:
            await bus.wait_alive([("radic", robot)], timeout=fixed_wait)
        except TimeoutError:
            log.info("RADIC not alive after %.1f s; sending the fixed plan anyway", fixed_wait)
        return node._fixed_out(await _sim_time(bus))

    inputs: list[Input[Any]] = [
        Input(keys.goal(robot), Goal, on_goal, Fifo(), on_loop=True),
        Input(keys.radic_events(robot), RadicEvent, on_event, Fifo(), on_loop=True),
        Input(keys.radic_status(robot), RadicStatus, on_status, Latest(), on_loop=True),
    ]
    if node.cfg.sensed:
        # lossless: each batch holds only the cells new since the one before
        inputs.append(
            Input(keys.radic_obstacles(robot), Obstacles, on_obstacles, Fifo(), on_loop=True)
        )
    return NodeSpec(
        name=COMPONENT,
        robot=robot,
        inputs=inputs,
        outputs=[Output(node.k_plan, Plan), Output(node.k_events, PlannerEvent)],
        queries=[keys.pose(robot)],
        start=start,
        stop=lambda: log.info(
            "stopping: %d plans, %d failed goals, %d resends, %d replans round %d sensed cells",
            node.plan_id,
            node.failures,
            node.resends,
            node.sensed_replans,
            node.planner.sensed_cells,
        ),
    )


def spec_from_args(args: argparse.Namespace) -> NodeSpec:
    """The node spec the command line describes; ValueError names a bad flag or field."""
    kwargs = getattr(args, "node_kwargs", None) or configure(args)
    return node_spec(
        PlannerNode(**kwargs), pose_timeout=args.pose_timeout, fixed_wait=args.fixed_wait
    )


async def main(bus: Bus, args: argparse.Namespace, node: PlannerNode | None = None) -> None:
    """Run the planner on ``bus`` until cancelled."""
    if node is None:
        kwargs = getattr(args, "node_kwargs", None) or configure(args)
        node = PlannerNode(**kwargs)
    await run_spec(bus, node_spec(node, pose_timeout=args.pose_timeout, fixed_wait=args.fixed_wait))


async def _sim_time(bus: Bus, timeout: float = 1.0) -> float:
    """Sim time from one ``sim/clock`` sample (0.0 if none within ``timeout`` s)."""
    sub = bus.subscribe(keys.clock(), Clock, Latest())
    try:
        msg = await asyncio.wait_for(sub.get(), timeout)
        return msg.t
    except TimeoutError:
        return 0.0
    finally:
        sub.close()


# --- goto subcommand ---------------------------------------------------------------------


def build_goto_parser() -> argparse.ArgumentParser:
    """``python -m components.planner goto PLACE | X Y``."""
    p = argparse.ArgumentParser(
        prog="python -m components.planner goto",
        description="Send one goal to the planner (a named place, or map-frame x y in m), "
        "wait for its answer and print it. Exit status 0 planned, 1 failed or no answer.",
    )
    p.add_argument(
        "target",
        nargs="+",
        metavar="PLACE | X Y",
        help="a place of the map (e.g. kitchen) or two numbers x y [m]",
    )
    p.add_argument(
        "--timeout",
        type=_timeout_arg,
        default=10.0,
        metavar="S",
        help="wait this long for the planner (alive, then its answer) [s] (default: %(default)s)",
    )
    p.add_argument(
        "--no-wait",
        dest="wait",
        action="store_false",
        help="send the goal and exit without waiting for the answer",
    )
    add_bus_args(p)
    return p


def parse_target(target: Sequence[str]) -> tuple[str | None, float | None, float | None]:
    """``["kitchen"]`` -> place; ``["2.0", "1.5"]`` -> x, y. ValueError otherwise."""
    if len(target) == 1:
        return target[0], None, None
    if len(target) == 2:
        try:
            x, y = float(target[0]), float(target[1])
        except ValueError:
            raise ValueError(f"goto: expected a place or two numbers x y, got {target}") from None
        if math.isfinite(x) and math.isfinite(y):
            return None, x, y
    raise ValueError(f"goto: expected a place or two finite numbers x y, got {target}")


async def goto_main(bus: Bus, args: argparse.Namespace) -> None:
    """Publish one goal; wait for the planner's event; set ``args.exit_code``."""
    robot = args.robot
    args.exit_code = 1
    try:
        await bus.wait_alive([(COMPONENT, robot)], timeout=args.timeout)
    except TimeoutError:
        print(
            f"goto: no planner alive for robot {robot} after {args.timeout:.1f} s", file=sys.stderr
        )
        return
    events = bus.subscribe(keys.planner_events(robot), PlannerEvent, Fifo())
    goal = Goal(t=await _sim_time(bus), place=args.place, x=args.x, y=args.y)
    bus.publish(keys.goal(robot), goal)
    label = args.place if args.place is not None else f"({args.x}, {args.y})"
    if not args.wait:
        print(f"goal sent: {label}")
        args.exit_code = 0
        return
    try:
        ev = await asyncio.wait_for(events.get(), args.timeout)
    except TimeoutError:
        print(f"goto: goal {label} sent, no answer within {args.timeout:.1f} s", file=sys.stderr)
        return
    if ev.kind == "planned":
        print(f"planned: plan {ev.plan_id}: {ev.reason}")
        args.exit_code = 0
    else:
        print(f"failed: {ev.reason}", file=sys.stderr)


def cli(argv: list[str] | None = None) -> int:
    """Entry point: serving mode, or the ``goto`` subcommand; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "goto":
        parser = build_goto_parser()
        args = parser.parse_args(argv[1:])
        try:
            args.place, args.x, args.y = parse_target(args.target)
        except ValueError as exc:
            print(f"{parser.prog}: error: {exc}", file=sys.stderr)
            return 2
        code = run_node("planner-goto", args, goto_main)
        return code if code else getattr(args, "exit_code", 1)
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        spec = spec_from_args(args)
    except ValueError as exc:  # ScenarioError included: names the file and the field
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2
    return serve(spec, args)


if __name__ == "__main__":
    sys.exit(cli())
