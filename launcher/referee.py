"""The run's referee: what the launcher observes of a run (ground truth, the navigator's
events and status, sim time) and the summary it judges from them.

The metrics themselves are :mod:`experiments.metrics` (numpy only, unit-tested): one
implementation for the ``--json`` summary and the experiments' tables. What the referee
watches is data (:class:`launcher.description.RefereeSpec`), so nothing here depends on
which components run.

**Steps (Fig. 3-B).** When a sequencer's steps messages appear on
``robot/<id>/sequencer/steps`` (:meth:`Progress.on_steps`), RADIC's events about their
ids are the steps' progress (``reached``/``skipped`` per step index, one terminal event
per message), and the run is judged on them: ``done`` once every message seen has
ended, ``ok`` when each ended ``done`` (or was superseded by a later one), no step was
skipped, nothing was rejected and nothing touched anything. For each seek step reached,
the summary's ``seek`` list gives the point found (the ground-truth pose at the event's
sim time, where the seek condition held), the field's strength there and the field's
strongest point (the scenario's field, :mod:`radic.sequencer.field`, set with
:meth:`Progress.use_field`), and the distance between the two.
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from experiments import metrics
from protocol.messages import Plan, PlannerEvent, RadicEvent, RadicStatus, Steps, Truth

SEEN_PLANS = 64
"""Plans (and foreign rejections) remembered by id: a flood of strangers' plans stays small."""

EARLY_EVENTS = 100_000
"""Events held at most per plan not followed yet (a navigator's largest plan)."""

MIN_MOTION_M = 0.05
"""A run whose robot travelled less than this [m] (ground truth) did nothing: not ok."""


def _samples(samples: list[tuple[float, float, float, float]]) -> np.ndarray:
    """(t, x, y, theta) pose samples as an (n, 4) array (empty: shape (0, 4))."""
    return np.asarray(samples, dtype=float).reshape(-1, 4)


def _xy(samples: list[tuple[float, float, float, float]]) -> np.ndarray:
    """The (x, y) columns of (t, x, y, theta) samples, as an (n, 2) array."""
    return _samples(samples)[:, 1:3]


@dataclass
class Progress:
    """What the launcher observes of a run (ground truth, navigator events, sim time)."""

    start: tuple[float, float] | None = None
    t_sim: float = 0.0
    t_motion: float | None = None
    t_end: float | None = None
    i_motion: int | None = None
    """Index in ``trajectory`` of the last sample before the first motion."""
    i_end: int | None = None
    """Length of ``trajectory`` when the plan's ``done`` arrived (samples after it not counted)."""
    contacts: int = 0
    plan_id: int | None = None
    points: tuple[tuple[float, float], ...] = ()
    has_goal: bool = False
    """Whether the task is a goal (a place or x, y) rather than points or nothing."""
    reached: set[int] = field(default_factory=set)
    moved: set[int] = field(default_factory=set)
    """Those of ``reached`` the navigator reached only after moving them clear of an
    obstacle (``moved`` events): the point reached is not the plan's, so the summary
    names them (``moved``), and the ground truth (``truth_reached``) may not count them."""
    skipped: set[int] = field(default_factory=set)
    done: bool = False
    status: RadicStatus | None = None
    rejected: list[str] = field(default_factory=list)
    """Why the run failed: a planner failure, or the navigator rejecting one of our plans."""
    ours: set[int] = field(default_factory=set)
    """Plan ids the launcher sent or the planner announced (``planned``)."""
    foreign_rejected: deque[tuple[int, str]] = field(
        default_factory=lambda: deque(maxlen=SEEN_PLANS)
    )
    """(plan id, reason) of rejected events for plans not (yet) known as ours: they do
    not fail the run (a malformed foreign payload has plan id -1) unless the id is
    announced later (the planner's event may arrive after the navigator's answer)."""
    seen: dict[int, tuple[tuple[float, float], ...]] = field(default_factory=dict)
    """Points of the plans seen on the plan key, by id (the newest :data:`SEEN_PLANS`)."""
    planner_failures: list[str] = field(default_factory=list)
    """Planner failures once a plan of ours was under way (recorded, not fatal)."""
    ended: dict[int, str] = field(default_factory=dict)
    """Plan id -> ``superseded`` or ``cancelled`` with its reason, for our plans."""
    early: dict[int, list[RadicEvent]] = field(default_factory=dict)
    """Progress events of plans not followed yet, by id (the newest :data:`SEEN_PLANS`):
    the navigator may reach a replanned path's first point before the planner's
    ``planned`` event makes the plan ours; following it replays them."""
    trajectory: list[tuple[float, float, float, float]] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)
    estimates: list[tuple[float, float, float, float]] = field(default_factory=list)
    cpu: dict[str, list[tuple[float, float]]] = field(default_factory=dict)
    epsilon: float = 0.15
    by_truth: bool = False
    """Judge progress from ground truth (no navigator reports it), not from events."""
    wander: bool = False
    """With no task (no points, no goal), a run that moved without contact is ok."""

    steps: dict[int, tuple[Any, ...]] = field(default_factory=dict)
    """A sequencer's steps messages seen, by id (their :class:`protocol.messages.Step` s)."""
    steps_reached: dict[int, set[int]] = field(default_factory=dict)
    steps_skipped: dict[int, set[int]] = field(default_factory=dict)
    steps_ended: dict[int, str] = field(default_factory=dict)
    steps_more: bool = False
    """The newest steps message said more follow (:meth:`on_steps`)."""
    """Steps id -> its terminal event's kind."""
    seeks: list[dict[str, Any]] = field(default_factory=list)
    """One entry per seek step reached: steps id, step index, t [s], and the point RADIC
    believed it was at (``estimate`` [m]); :meth:`summary` adds the truth."""
    field_spec: Any = None
    """The scenario's transmission field (a :class:`radic.sequencer.field.FieldSpec`), or
    None: what a seek step's point found is judged against."""

    clock_refused: int = 0
    """sim/clock messages refused as implausible (:meth:`on_clock`)."""
    _clock_wall: float | None = None

    MOTION_THRESHOLD = 0.005
    """Displacement from the start [m] that counts as the first motion."""

    def on_clock(self, t: float, wall: float, rtf: float) -> bool:
        """Take the sim time ``t`` [s] of a ``sim/clock`` message received at wall time
        ``wall`` [s] from a simulator asked for real-time factor ``rtf``; False (and
        counted in ``clock_refused``) for a time no simulator could have reached: more
        than 1 s back, or further ahead than four times ``rtf`` allows plus 1 s. A
        spoofed clock then cannot end the run at its time limit."""
        if self._clock_wall is not None:
            ahead = t - self.t_sim
            if ahead < -1.0 or ahead > 4.0 * rtf * (wall - self._clock_wall) + 1.0:
                self.clock_refused += 1
                return False
        self.t_sim = t
        self._clock_wall = wall
        return True

    def on_truth(self, msg: Truth) -> None:
        """Record the ground truth; mark the first motion (where distance starts)."""
        xy = (msg.x, msg.y)
        self.trajectory.append((msg.t, msg.x, msg.y, msg.theta))
        self.contacts = max(self.contacts, msg.collisions)
        if self.start is None:
            self.start = xy
        if self.t_motion is None and math.dist(xy, self.start) >= self.MOTION_THRESHOLD:
            # motion (time and distance) counts from the last sample at rest; the start
            # sample never moves, so there is one before this
            self.i_motion = len(self.trajectory) - 2
            self.t_motion = self.trajectory[self.i_motion][0]

    @property
    def distance(self) -> float:
        """Distance travelled [m]: the truth path from the first motion to ``done``."""
        if self.i_motion is None:
            return 0.0
        return metrics.path_length(_xy(self.trajectory[self.i_motion : self.i_end]))

    def own(self, plan_id: int) -> None:
        """``plan_id`` was sent by the launcher or announced by the planner: progress
        follows it (the newest), and a rejection of it fails the run."""
        self.ours.add(plan_id)
        self._follow(plan_id)
        for pid, reason in list(self.foreign_rejected):
            if pid == plan_id:
                self.foreign_rejected.remove((pid, reason))
                self.rejected.append(reason)

    def _follow(self, plan_id: int) -> None:
        if plan_id != self.plan_id:
            self.plan_id = plan_id
            self.reached.clear()
            self.moved.clear()
            self.skipped.clear()
            for msg in self.early.pop(plan_id, []):
                self._progress(msg)
        if plan_id in self.seen:
            self.points = self.seen[plan_id]

    def on_planner(self, msg: PlannerEvent) -> None:
        """The planner's report. A failure fails the run only before any plan of ours is
        under way: later ones (a stranger's unplannable goal, a failed replan) are
        recorded, and the run's outcome is left to the navigator and the time limit."""
        self.events.append(msg.to_dict())
        if msg.kind == "planned" and msg.plan_id is not None:
            self.own(msg.plan_id)
        elif msg.kind == "failed":
            if self.ours:
                self.planner_failures.append(msg.reason)
            else:
                self.rejected.append(f"planner: {msg.reason}")

    def on_plan(self, msg: Plan) -> None:
        """A plan seen on the plan key. Progress follows it (its id and points) once it
        is ours (:meth:`own`) or the navigator reports it as the plan it executes
        (:meth:`on_status`): a stranger's plan the navigator refused changes nothing."""
        self.seen[msg.plan_id] = msg.points
        while len(self.seen) > SEEN_PLANS:
            self.seen.pop(next(iter(self.seen)))
        if msg.plan_id in self.ours:
            self._follow(msg.plan_id)

    def on_status(self, msg: RadicStatus) -> None:
        """The navigator's status; a plan it executes is followed (a planner that does
        not announce its plans is refereed all the same)."""
        self.status = msg
        if msg.plan_id is not None and msg.plan_id != self.plan_id and msg.plan_id in self.seen:
            self._follow(msg.plan_id)

    def use_field(self, scenario: Any) -> None:
        """Judge seek steps against ``scenario``'s field (its ``field-*`` places and its
        ``[field]`` table), if it has one."""
        from radic.sequencer.field import scenario_field

        spec = scenario_field(scenario)
        self.field_spec = spec if spec.points else None

    def on_steps(self, msg: Steps) -> None:
        """A sequencer's steps message: RADIC's events about its id are steps from now on.
        While the newest says ``more`` (a person typing steps), the sequence is not done
        even when every message so far has ended."""
        self.steps[msg.plan_id] = msg.steps
        self.steps_more = msg.more
        while len(self.steps) > SEEN_PLANS:
            old = next(iter(self.steps))
            del self.steps[old]
            self.steps_reached.pop(old, None)
            self.steps_skipped.pop(old, None)
            self.steps_ended.pop(old, None)
        self.done = False

    def _step_event(self, msg: RadicEvent) -> None:
        """Progress of a steps message: per step, and its end."""
        pid, kind = msg.plan_id, msg.kind
        entries = self.steps[pid]
        if kind in ("reached", "moved") and msg.index is not None:
            self.steps_reached.setdefault(pid, set()).add(msg.index)
            if 0 <= msg.index < len(entries) and entries[msg.index].kind == "seek":
                self.seeks.append(
                    {
                        "steps": pid,
                        "step": msg.index,
                        "t": msg.t,
                        "estimate": None if msg.x is None else [msg.x, msg.y],
                        "reason": msg.reason,
                    }
                )
        elif kind == "skipped" and msg.index is not None:
            self.steps_skipped.setdefault(pid, set()).add(msg.index)
        elif kind in ("done", "superseded", "cancelled", "rejected"):
            self.steps_ended.setdefault(pid, kind)
            if kind == "rejected":
                self.rejected.append(f"steps {pid} rejected: {msg.reason}")
            if not self.steps_more and all(p in self.steps_ended for p in self.steps):
                self.done = True
                self.t_end = msg.t
                if self.i_end is None:
                    self.i_end = len(self.trajectory)

    def truth_at(self, t: float) -> tuple[float, float] | None:
        """The ground-truth position [m] at sim time t [s] (the nearest sample), or None."""
        traj = self.trajectory
        if not traj:
            return None
        i = bisect.bisect_left([s[0] for s in traj], t)
        near = [k for k in (i - 1, i) if 0 <= k < len(traj)]
        k = min(near, key=lambda k: abs(traj[k][0] - t))
        return traj[k][1], traj[k][2]

    def steps_summary(self) -> dict[str, Any]:
        """The summary's fields for steps: counts, and each seek step's point found."""
        out: dict[str, Any] = {
            "steps_total": sum(len(e) for e in self.steps.values()),
            "steps_done": sum(len(r) for r in self.steps_reached.values()),
            "steps_skipped": sum(len(r) for r in self.steps_skipped.values()),
            "steps_ended": {str(k): v for k, v in self.steps_ended.items()},
        }
        seeks = []
        best = self.field_spec.strongest() if self.field_spec is not None else None
        for s in self.seeks:
            entry = dict(s)
            found = self.truth_at(s["t"])
            entry["found"] = None if found is None else [round(found[0], 4), round(found[1], 4)]
            if best is not None and found is not None:
                name, p = best
                entry["strength"] = round(self.field_spec.strength_at(*found), 4)
                entry["field_max"] = [p.x, p.y]
                entry["field_max_place"] = name
                entry["field_max_strength"] = p.strength
                entry["error_m"] = round(math.dist(found, (p.x, p.y)), 4)
            seeks.append(entry)
        out["seek"] = seeks
        return out

    def on_event(self, msg: RadicEvent) -> None:
        """Track reached / skipped / done for the current plan. A rejection fails the
        run only for one of our plans (:meth:`own`); superseded and cancelled end one of
        our plans without failing (a newer plan is followed, or the run is not done).
        Events about a steps message seen go to the steps' progress instead."""
        self.events.append(msg.to_dict())
        if msg.plan_id in self.steps:
            self._step_event(msg)
            return
        if msg.kind == "rejected":
            if msg.plan_id in self.ours:
                self.rejected.append(msg.reason)
            else:
                self.foreign_rejected.append((msg.plan_id, msg.reason))
            return
        if msg.kind in ("superseded", "cancelled"):
            if msg.plan_id in self.ours or msg.plan_id == self.plan_id:
                self.ended[msg.plan_id] = f"plan {msg.plan_id} {msg.kind}: {msg.reason}"
            return
        if self.plan_id is not None and msg.plan_id != self.plan_id:
            if msg.plan_id > self.plan_id:  # a newer plan, perhaps ours soon
                held = self.early.setdefault(msg.plan_id, [])
                if len(held) < EARLY_EVENTS:  # a stranger's flood stays bounded
                    held.append(msg)
                while len(self.early) > SEEN_PLANS:
                    self.early.pop(next(iter(self.early)))
            return
        self._progress(msg)

    def _progress(self, msg: RadicEvent) -> None:
        """A progress event (reached, moved, skipped, done) of the followed plan."""
        if msg.kind == "reached" and msg.index is not None:
            self.reached.add(msg.index)
        elif msg.kind == "moved" and msg.index is not None:
            self.reached.add(msg.index)
            self.moved.add(msg.index)
        elif msg.kind == "skipped" and msg.index is not None:
            self.skipped.add(msg.index)
        elif msg.kind == "done":
            self.done = True
            self.t_end = msg.t
            if self.i_end is None:
                self.i_end = len(self.trajectory)

    def summary(self, mode: str, cpu: dict[str, float], failed: str | None) -> dict[str, Any]:
        """The ``--json`` summary fields; ``mode`` is only a label."""
        total = len(self.points)
        if self.status is not None and self.status.plan_id == self.plan_id:
            total = max(total, self.status.reached + self.status.skipped + self.status.remaining)
        end = self.t_end if self.t_end is not None else self.t_sim
        start = self.t_motion if self.t_motion is not None else end
        moving = [(x, y) for t, x, y, _ in self.trajectory if start <= t <= end]
        extra: dict[str, Any] = {}
        if self.points and self.start is not None:
            ideal = [self.start, *self.points]
            rms, mx = metrics.cross_track_error(moving or [self.start], ideal)
            extra["truth_reached"] = metrics.points_reached_in_order(
                moving, self.points, self.epsilon
            )
            extra["truth_epsilon_m"] = self.epsilon
            extra["cte_rms_m"] = round(rms, 4)
            extra["cte_max_m"] = round(mx, 4)
            end_error = metrics.end_point_error(_xy(self.trajectory), self.points[-1])
            extra["end_error_m"] = round(end_error, 4)
        if self.estimates and self.trajectory:
            extra["loc_error_m"] = round(self.localization_error(), 4)
        reached, done = len(self.reached), self.done
        skipped = len(self.skipped)
        if self.steps:
            # a sequencer's steps are the task: judged on RADIC's reports about them
            extra.update(self.steps_summary())
            total, reached, skipped = (
                extra["steps_total"],
                extra["steps_done"],
                extra["steps_skipped"],
            )
            ended_well = all(k in ("done", "superseded") for k in self.steps_ended.values())
            done = done and ended_well and "done" in self.steps_ended.values()
        if self.by_truth and self.points and "truth_reached" in extra:
            # no navigator reports progress: the ground-truth referee is all there is
            reached = extra["truth_reached"]
            done = reached == len(self.points)
        # A run is ok when nothing failed, nothing touched anything, the robot moved, and
        # every point was reached. Only a task without points or a goal (wandering) may
        # have no points to count; with a task and nothing counted, nothing was done.
        wandering = self.wander and not self.points and not self.has_goal
        # steps need not move the robot (a script may only wait and turn)
        moved = self.distance >= MIN_MOTION_M or bool(self.steps)
        ok = (
            failed is None
            and not self.rejected
            and self.contacts == 0
            and moved
            and (done and not skipped if total else wandering)
        )
        return {
            "ok": bool(ok),
            "mode": mode,
            "reached": reached,
            "moved": len(self.moved),
            "skipped": skipped,
            "total": total,
            "sim_time_s": round(max(0.0, end - start), 3),
            "distance_m": round(self.distance, 3),
            "contacts": self.contacts,
            "cpu_percent": {k: round(v, 2) for k, v in cpu.items()},
            **extra,
            "failed": failed or (self.rejected[-1] if self.rejected else None) or self._ended(),
        }

    def _ended(self) -> str | None:
        """Why the followed plan stopped short (cancelled or superseded), if it did and
        the run is not done."""
        if self.done or self.plan_id is None:
            return None
        return self.ended.get(self.plan_id)

    def localization_error(self) -> float:
        """Mean distance [m] between the navigator's pose estimates and the truth at that time."""
        return metrics.localization_error(
            _samples(self.estimates)[:, :3], _samples(self.trajectory)[:, :3]
        )

    def record(self) -> dict[str, Any]:
        """Everything observed, for ``--record`` (trajectory, events, estimates, CPU series)."""
        return {
            "trajectory": self.trajectory,
            "plan": {"plan_id": self.plan_id, "points": self.points},
            "events": self.events,
            "estimates": self.estimates,
            "cpu": self.cpu,
            "t_motion": self.t_motion,
            "t_end": self.t_end,
        }
