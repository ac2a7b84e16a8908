"""The RADIC mediator process: a thin node around :class:`radic.navigation.NavigationRadic`.

Reads ``reactive/cmd_vel`` (DropOldest: one output per command, F3), ``encoders``
(DropOldest: every reading is integrated by dead reckoning), ``plan`` (Fifo; a payload the
codec refuses gets a ``rejected`` event naming the reason) and ``scan`` / ``sonar``
(Latest: the exteroceptive S-change for the range guard, see :mod:`radic.navigation`; while the
laser is fresh the sonar is not processed, and when it goes stale the guard falls back to the
sonar). Writes one
``cmd_vel`` per intercepted reactive command, stamped with that command's ``t`` (F3); a stop
when the reactive layer has been silent for more than ``--silence-timeout`` seconds of sim time
(judged by encoder stamps; repeated every timeout while silent); ``radic/status``
(every ``--status-period`` s of sim time and after every event); ``radic/events``;
``compass`` (every ``--sensor-period``, while anyone subscribes); ``field`` when field points
are configured (likewise while anyone subscribes).
Serves ``pose`` queries with the dead-reckoned pose in the map frame (corrected by the
localizer's last fix with ``--localizer``, which also reads ``localizer/pose``, Latest).
Map-making (Fig. 3-C, :mod:`radic.mapping`; ``--no-map-making`` turns it off): while anyone
subscribes to ``radic/obstacles``, the laser's (else the sonar's) points within
``--map-range`` go into an obstacle map at the current pose, and every ``--map-period`` s
of sim time the cells seen since the last batch that were not sent within ``--map-refresh``
s go out as one ``Obstacles`` message.
Landmark tracking (Fig. 3-E, :mod:`radic.landmarks`; ``--landmarks``, on by default when the
scenario marks posts with ``landmark = true``): every scan is kept for the tracker, and every
``--sensor-period`` while anyone subscribes to ``radic/landmarks`` the tracker takes the scans
kept, each at the dead-reckoned pose of its stamp, and a ``Landmarks`` message goes out with
the posts' positions in the robot's frame (``base``) at the encoders' stamp.

:class:`RadicNode` is the logic as ``on_<input>(msg) -> [(key, message), ...]``, so a
test drives it with plain messages; :func:`node_spec` declares it for the node runner
(:mod:`protocol.node`), which wires it to a bus.

Configuration: defaults < the scenario (``--scenario NAME --set k=v``: start pose,
robot geometry, speed, epsilon, floating points, goal timeout, avoid-past, the world's
bounds) < explicit flags.

Restart without loss
--------------------
With ``--checkpoint FILE`` (or, without it, ``$RADIC_CHECKPOINT_DIR/radic-<robot>.ckpt``
when that variable is set) RADIC keeps a checkpoint (:mod:`radic.checkpoint`): the
dead-reckoned pose with the encoder counts and sim time it belongs to, and the goal
memory. It is written atomically whenever the goal memory changes (a plan accepted,
applied, cancelled or ended; a point reached, skipped, placed or moved), *before* the
handler's events are published (a ``reached`` that went out is always in the
checkpoint, so a restart never reaches a point twice), and with the pose at most every
``--checkpoint-period`` s of sim time, from the encoders handler (in place, into one of
two slots of ``FILE.pose``). On start a valid
checkpoint is taken up at the first stamped input: the next encoder reading is
integrated relative to the checkpoint's counts, the goal memory continues at the first
point not reached or skipped (no new event for earlier ones; a finished plan leaves the
pose and the status counters only), RADIC's clock continues from the checkpoint's (the
downtime does not count towards a goal timeout) and a status with the resumed plan id is
published. A checkpoint that is malformed, of another robot, of another scenario or
configuration (fingerprint), or from the future (taken more than 1 s of sim time after
the first input's stamp: an earlier run, or a simulator restarted afresh; a simulator
restored from its own, slightly older, checkpoint is within that and rewinds the pose
with its counters) is logged as an error naming the file and the field, counted
(``checkpoint.load_errors``) and ignored: RADIC starts fresh and overwrites it.

Hostile input
-------------
Well-formed but hostile messages neither crash RADIC nor wedge it:

* **Stamps going back or far ahead** (``t`` from 100 to 0, -1e9 or 1e300; the codec
  accepts any finite number): goal timeouts, activation and repulsor decay run on
  RADIC's own clock, which never goes back and advances by at most 5 s per update
  (:meth:`NavigationRadic.clock`, counted in ``nav.clock_jumps``); repulsor ages are
  clamped at 0, so exp(-age/decay) cannot overflow. The periodic status, compass and
  field re-base when their due time lies more than a period ahead; the silence watchdog
  takes a reactive stamp more than the timeout away from the encoders' (either way) as
  silence; ``last_t`` re-bases on a jump back of more than 1 s. Every reactive command
  still gets its one cmd_vel, stamped with its own t.
* **Encoder jumps** (2**31 counts in one message, and back): dead reckoning refuses any
  reading implying more than 5 m/s of wheel speed over the elapsed time, which counts as
  at most 2 s (so at most 10 m per reading, whatever the stamps), or stamped more than
  1 s before the last good one (a shorter step back, with counts to match, is a
  simulator restored from its checkpoint and is integrated); it logs and counts it
  (``odom.rejected``) and integrates the next reading from the last good one. When two
  readings agree with each other but not with the last good one (a counter reset) it
  re-anchors on them (``odom.reanchored``) and goes on; the jump itself is never
  integrated, so the pose stays finite and does not teleport.
* **NaN/inf in a scan or sonar** (also inside a float32 ``bin``): the codec refuses the
  message (NotFinite, counted as invalid by the runner); the node never sees it, and
  scan_points/sonar_points would drop non-finite ranges anyway. A reading stamped more
  than 5 s ahead of an update is not taken as fresh.
* **Huge values**: a stamp of 1e300 is finite and accepted by the codec (see the first
  point); negative or zero speed limits, NaN/inf anywhere, and wrong types are refused by
  the codec (a plan so refused gets a ``rejected`` event with plan id -1). A plan with a
  point farther than ``bounds_margin`` (1 m) outside the scenario's world, or beyond
  1e7 m when no map is known, is rejected with a reason naming the point, and the
  current plan stays.
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from protocol import keys
from protocol.bus import Bus, DropOldest, Fifo, Latest, RateLimitedLog
from protocol.durable import CHECKPOINT_ENV
from protocol.messages import (
    CmdVel,
    Compass,
    Encoders,
    FieldStrength,
    Landmark,
    Landmarks,
    Obstacles,
    Plan,
    Pose,
    RadicEvent,
    RadicMemory,
    RadicStatus,
    RadicVectors,
    Scan,
    Sonar,
)
from protocol.node import (
    Input,
    NodeSpec,
    Out,
    Output,
    Queryable,
    add_bus_args,
    run_spec,
    serve,
)
from radic.checkpoint import Checkpoint, CheckpointFile, OdomRecord, fingerprint
from radic.dead_reckoning import OdomPose, WheelGeometry
from radic.landmarks import KnownLandmark, LandmarkConfig, LandmarkRadic
from radic.mapping import MappingConfig, ObstacleMap
from radic.navigation import (
    NavConfig,
    NavEvent,
    NavigationRadic,
    laser_fresh,
    scan_points,
    sonar_points,
)
from radic.virtual_sensors import CompassRadic, FieldPoint, FieldRadic

log = logging.getLogger("radic.node")

"""Environment variable naming the directory of ``radic-<robot>.ckpt`` when no
``--checkpoint`` is given (the launcher sets it for every child)."""
CLOCK_SLACK = 1.0
"""[s] stamps this much older than the newest seen are reordering, not the clock going
back; a checkpoint taken more than this after the first input's stamp is from the future."""


@dataclass(frozen=True)
class NodeConfig:
    """Process-level settings: silence_timeout [s sim time] before a stop;
    status_period, sensor_period [s sim time]; field_falloff [1/m]; checkpoint_period
    [s sim time] between checkpoints of the pose alone; map_period [s sim time] between
    batches of the map-making stream (``radic/obstacles``)."""

    silence_timeout: float = 0.5
    status_period: float = 0.5
    sensor_period: float = 0.1
    field_falloff: float = 0.5
    checkpoint_period: float = 0.5
    map_period: float = 1.0

    def __post_init__(self) -> None:
        for name in (
            "silence_timeout",
            "status_period",
            "sensor_period",
            "field_falloff",
            "checkpoint_period",
            "map_period",
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                flag = "--" + name.replace("_", "-")
                raise ValueError(f"{flag} must be a positive finite number, got {value}")


class RadicNode:
    """The mediator's logic, free of I/O: each ``on_*`` returns what to publish."""

    def __init__(
        self,
        *,
        robot: str,
        nav_config: NavConfig,
        geometry: WheelGeometry,
        start_pose: tuple[float, float, float],
        node_config: NodeConfig | None = None,
        field_points: Sequence[FieldPoint] = (),
        bounds: tuple[float, float, float, float] | None = None,
        checkpoint: CheckpointFile | None = None,
        mapping: MappingConfig | None = None,
        localizer: bool = False,
        landmarks: LandmarkConfig | None = None,
        landmark_posts: Sequence[KnownLandmark] = (),
    ) -> None:
        """``robot`` id; navigation config; robot ``geometry``; ``start_pose`` (x [m],
        y [m], theta [rad]) map frame; ``field_points`` for the field detector; the
        world's ``bounds`` (xmin, ymin, xmax, ymax) [m] when the map is known (plans
        outside are rejected); ``checkpoint``: the file to resume from (read here) and
        keep up to date, or None; ``mapping``: the map-making stream's parameters (None:
        no map-making); ``localizer``: read a localizer's pose (``localizer/pose``);
        ``landmarks``: the landmark tracker's parameters (None: no tracker) and
        ``landmark_posts`` the posts it knows at the start (map frame)."""
        self.robot = robot
        self.cfg = node_config or NodeConfig()
        self._odom_log = RateLimitedLog(log)
        self._plan_log = RateLimitedLog(log)  # refused plans (a foreign client may flood)
        self._clock_log = RateLimitedLog(log)
        self._ckpt_log = RateLimitedLog(log)
        self.errors = 0  # messages whose handling raised (logged, then skipped)
        self.clock_jumps = 0  # inputs whose stamp went back by more than CLOCK_SLACK
        self.nav = NavigationRadic(
            config=nav_config, geometry=geometry, start_pose=start_pose, bounds=bounds
        )
        self.compass = CompassRadic(
            geometry=geometry, start_theta=start_pose[2], odom=self.nav.odom
        )
        self.field = (
            FieldRadic(
                geometry=geometry,
                start_pose=start_pose,
                points=field_points,
                falloff=self.cfg.field_falloff,
                odom=self.nav.odom,
            )
            if field_points
            else None
        )
        self.k_cmd = keys.cmd_vel(robot)
        self.k_status = keys.radic_status(robot)
        self.k_events = keys.radic_events(robot)
        self.k_compass = keys.compass(robot)
        self.k_field = keys.field(robot)
        self.k_obstacles = keys.radic_obstacles(robot)
        self.k_localizer = keys.localizer_pose(robot)
        self.k_memory = keys.radic_memory(robot)
        self.k_vectors = keys.radic_vectors(robot)
        self.k_landmarks = keys.radic_landmarks(robot)
        self.landmark_posts = tuple(landmark_posts)
        # the tracker shares the navigator's raw dead reckoning (never the localizer's
        # corrections: a fix moves the map estimate, not the robot relative to a post)
        self.landmarks = (
            LandmarkRadic(
                start_pose=start_pose,
                landmarks=landmark_posts,
                config=landmarks,
                odom=self.nav.odom,
            )
            if landmarks is not None
            else None
        )
        self.mapping = ObstacleMap(mapping) if mapping is not None else None
        self.localizer = localizer
        self._next_map = -math.inf
        self._loc_log = RateLimitedLog(log)
        self._last_reactive_t: float | None = None
        self.last_t = 0.0  # the newest sim time [s] seen on any input
        self._silence_from: float | None = None  # first encoder stamp (clock of silence)
        self._last_stop_t: float | None = None
        self._next_status = -math.inf
        self._next_sensor = -math.inf
        self.stops = 0
        self.commands = 0
        self._laser_t: float | None = None  # stamp of the newest laser scan [s]
        self.sonar_skipped = 0  # sonar cycles left unprocessed while the laser was fresh
        self.listening: Callable[[str], bool] = lambda key: True
        """Whether anyone subscribes to a key; the process sets it to ``bus.matched`` so that
        the compass and field detector are computed and sent only while someone listens."""
        self.checkpoint = checkpoint
        self._resume = checkpoint.load() if checkpoint is not None else None
        self.resumed: Checkpoint | None = None  # the checkpoint taken up, if any
        self._saved_changes = -1  # nav.changes at the last checkpoint written
        self._saved_t = -math.inf  # the sim time [s] of that checkpoint
        self._memory: tuple[int, Any] = (-1, None)  # (nav.changes, MemoryState) cache

    # --- time and checkpoints -----------------------------------------------------

    def _seen(self, t: float) -> None:
        """Note an input's stamp t [s] in ``last_t``: the newest, unless t went back by
        more than CLOCK_SLACK (a restarted clock, or a spoofed stamp far ahead before):
        then t, so one hostile stamp does not hold ``last_t`` for ever."""
        if t > self.last_t:
            self.last_t = t
        elif t < self.last_t - CLOCK_SLACK:
            self.clock_jumps += 1
            self._clock_log.warn(
                "back", f"sim time went back from {self.last_t:.6g} s to {t:.6g} s; re-based"
            )
            self.last_t = t

    def _take_up(self, t: float) -> Out:
        """At the first stamped input (t [s]): resume from the checkpoint read at start,
        unless it is from the future (then it is ignored). Returns the status to publish."""
        ck, self._resume = self._resume, None
        store = self.checkpoint
        if ck is None or store is None:
            return []
        if t < ck.t - CLOCK_SLACK:
            store.refuse(
                f"t: taken at sim time {ck.t:.3f} s, but the clock reads {t:.6g} s "
                f"(an earlier run, or a restarted simulator)"
            )
            return []
        o = ck.odom
        pose = None
        where = "no pose"
        if o is not None:
            pose = OdomPose(o.t, o.x, o.y, o.theta)
            self.nav.odom.resume(pose, (o.left, o.right), o.distance)
            _, x, y, th = self.nav.pose_map()
            where = f"pose ({x:.3f}, {y:.3f}, {th:.3f}) at counts ({o.left}, {o.right})"
        self.nav.restore(ck.memory, pose=pose, clock=ck.clock, v_ref=ck.v_ref)
        self.resumed = ck
        self._saved_changes = self.nav.changes
        self._saved_t = ck.t
        st = self.nav.status()
        log.info(
            "resumed from checkpoint %s taken at t=%.3f s: %s; plan %d, active point %s, "
            "%d reached, %d skipped, %d left",
            store.path,
            ck.t,
            where,
            st["plan_id"],
            st["active"],
            st["reached"],
            st["skipped"],
            st["remaining"],
        )
        self._next_status = t + self.cfg.status_period
        return [(self.k_status, self.status(t))]

    def _save(self, t: float) -> None:
        """Write a checkpoint (the memory records are rebuilt only when it changed)."""
        store = self.checkpoint
        if store is None:
            return
        nav = self.nav
        changes = nav.changes
        if self._memory[0] != changes:
            self._memory = (changes, nav.memory_state())
        odom = nav.odom
        p, ticks = odom.pose, odom.ticks
        rec = (
            None
            if p is None or ticks is None
            else OdomRecord(p.t, p.x, p.y, p.theta, ticks[0], ticks[1], odom.distance)
        )
        ck = Checkpoint(
            robot=self.robot,
            fingerprint=store.fingerprint,
            t=p.t if p is not None else self.last_t,
            odom=rec,
            memory=self._memory[1],
            clock=nav.clock_now,
            v_ref=nav.v_ref,
        )
        self._saved_changes = changes
        self._saved_t = t
        if not store.save(ck):
            self._ckpt_log.warn(
                "write",
                f"checkpoint not written ({store.write_errors} failures): {store.last_error}",
            )

    def _save_if_changed(self) -> None:
        """Checkpoint now if the goal memory changed since the last checkpoint."""
        if self.checkpoint is not None and self.nav.changes != self._saved_changes:
            self._save(self.last_t)

    def _events(self, events: list[NavEvent]) -> Out:
        return event_messages(self.k_events, events)

    def status(self, t: float) -> RadicStatus:
        """The current status message at sim time t [s]."""
        return RadicStatus(t=t, **self.nav.status())

    def on_encoders(self, msg: Encoders) -> Out:
        """Dead reckoning; silence watchdog; periodic status and virtual sensors; the
        checkpoint when due."""
        t = msg.t
        out: Out = self._take_up(t) if self._resume is not None else []
        self._seen(t)
        odom = self.nav.odom
        before = (odom.rejected, odom.reanchored)
        self.nav.on_encoders(t, msg.left, msg.right)
        if (odom.rejected, odom.reanchored) != before:
            self._odom_log.warn(
                "encoders",
                f"{odom.last_rejection} ({odom.rejected} refused, {odom.reanchored} "
                "re-anchored so far)",
            )
        if self.landmarks is not None and odom.pose is not None:
            self.landmarks.on_pose(odom.pose)
        if self._silence_from is None:
            self._silence_from = t
        last = self._last_reactive_t if self._last_reactive_t is not None else self._silence_from
        # abs: a reactive stamp far ahead of the encoders' (spoofed) is no sign of life,
        # and a stop stamped far ahead must not hold the next one off for ever
        timeout = self.cfg.silence_timeout
        if abs(t - last) > timeout and (
            self._last_stop_t is None or abs(t - self._last_stop_t) >= timeout
        ):
            self._last_stop_t = t
            self.stops += 1
            out.append((self.k_cmd, CmdVel(t=t, v=0.0, w=0.0)))
        # a due time more than a period ahead means the clock went back: re-base
        if t >= self._next_status or self._next_status - t > self.cfg.status_period:
            self._next_status = t + self.cfg.status_period
            out.append((self.k_status, self.status(t)))
            if self.listening(self.k_memory):
                active, blocked, floating, repulsors = self.nav.memory_view()
                out.append(
                    (
                        self.k_memory,
                        RadicMemory(
                            t=t,
                            plan_id=self.nav.plan_id,
                            active=tuple(active),
                            blocked=tuple(blocked),
                            floating=tuple(floating),
                            repulsors=tuple(repulsors),
                        ),
                    )
                )
        if self.checkpoint is not None and (
            self.nav.changes != self._saved_changes
            or not 0.0 <= t - self._saved_t < self.cfg.checkpoint_period
        ):
            self._save(t)
        m = self.mapping
        if m is not None and (t >= self._next_map or self._next_map - t > self.cfg.map_period):
            self._next_map = t + self.cfg.map_period
            cells = m.take(t)
            if cells:
                out.append(
                    (
                        self.k_obstacles,
                        Obstacles(t=t, points=tuple(cells), resolution=m.config.resolution),
                    )
                )
        if t >= self._next_sensor or self._next_sensor - t > self.cfg.sensor_period:
            self._next_sensor = t + self.cfg.sensor_period
            # read only for a listener: a reading is a whole updateRADIC of the compass
            # core, and it depends on nothing but the pose (no reading is lost)
            if self.listening(self.k_compass):
                c = self.compass.read(t)
                if c.theta is not None:
                    out.append((self.k_compass, Compass(t=t, theta=c.theta)))
            if self.field is not None and self.listening(self.k_field):
                f = self.field.read(t)
                if f.distance is not None:
                    out.append(
                        (self.k_field, FieldStrength(t=t, strength=f.strength, distance=f.distance))
                    )
            if self.landmarks is not None and self.listening(self.k_landmarks):
                seen = self.landmarks.read(t).landmarks
                out.append(
                    (
                        self.k_landmarks,
                        Landmarks(
                            t=t,
                            landmarks=tuple(Landmark(id=lm.id, x=lm.x, y=lm.y) for lm in seen),
                            age=tuple(lm.age for lm in seen),
                        ),
                    )
                )
        return out

    def on_reactive(self, msg: CmdVel) -> Out:
        """One intercepted command -> exactly one cmd_vel (F3), plus events/status.

        The silence watchdog (:meth:`on_encoders`) counts the command only once the
        navigation handler has returned one to send: a command whose handling raises
        sends nothing, so it leaves the reactive layer as silent as before.

        A change of the goal memory is checkpointed before the events are returned."""
        taken = self._take_up(msg.t) if self._resume is not None else []
        self._seen(msg.t)
        nav = self.nav
        jumps = nav.clock_jumps
        # the field's vectors cost a second default_action: only while someone listens
        nav.keep_vectors = self.listening(self.k_vectors)
        v, w, events = nav.on_reactive(t=msg.t, v=msg.v, w=msg.w)
        if nav.clock_jumps != jumps:
            self._clock_log.warn(
                "reactive",
                f"reactive command stamped {msg.t:.6g} s: sim time went back or jumped ahead; "
                f"RADIC's clock moves on by at most 5 s ({nav.clock_jumps} so far)",
            )
        self._last_reactive_t = msg.t
        self._last_stop_t = None
        self.commands += 1
        self._save_if_changed()
        out: Out = [(self.k_cmd, CmdVel(t=msg.t, v=v, w=w)), *taken]
        if nav.keep_vectors:
            react, goal, result, q = nav.vectors
            out.append(
                (
                    self.k_vectors,
                    RadicVectors(t=msg.t, reactive=react, goal=goal, result=result, q=q),
                )
            )
        if events:
            out += self._events(events)
            out.append((self.k_status, self.status(msg.t)))
        return out

    def on_scan(self, msg: Scan) -> Out:
        """A laser scan: obstacle points for the range guard (S-change)."""
        self._laser_t = msg.t
        fov = (msg.angle_min, msg.angle_min + msg.angle_increment * (len(msg.ranges) - 1))
        pts = scan_points(msg.ranges, msg.angle_min, msg.angle_increment, msg.range_max)
        self.nav.on_ranges(msg.t, "laser", pts, fov)
        self.nav.on_scan(msg.t, msg.ranges, msg.angle_min, msg.angle_increment, msg.range_max)
        self._map(pts)
        if self.landmarks is not None:
            self.landmarks.on_scan(msg)
        return []

    def _map(self, points: Any) -> None:
        """Map-making: range points (N, 2) [m, base frame] at the current pose, while
        anyone listens to the obstacles stream."""
        if self.mapping is not None and self.listening(self.k_obstacles):
            _, x, y, th = self.nav.pose_map()
            self.mapping.observe(points, (x, y, th))

    def on_localizer(self, msg: Pose) -> Out:
        """A localizer's map-frame pose: update_state's pose from now on (see
        :meth:`radic.navigation.NavigationRadic.on_localizer`); a fix refused (stale,
        unmatched, an unconfirmed jump, or not in the map frame) is counted and logged."""
        if msg.frame != "map":
            self.nav.fixes_refused += 1
            self._loc_log.warn(
                "frame", f"localizer pose in frame {msg.frame!r}, not 'map': refused"
            )
            return []
        if not self.nav.on_localizer(msg.t, msg.x, msg.y, msg.theta):
            self._loc_log.warn(
                "refused",
                f"localizer pose at t={msg.t:.3f} s refused: {self.nav.last_refusal} "
                f"({self.nav.fixes_refused} so far); dead reckoning goes on",
            )
        return []

    def wants_sonar(self) -> bool:
        """Whether a sonar cycle is worth decoding now: not while the laser is fresh at the
        newest sim time seen (:meth:`on_sonar` then skips it anyway, by its own stamp). A
        cycle refused here counts in ``sonar_skipped`` too."""
        if not laser_fresh(self.last_t, self._laser_t, self.nav.config.guard_max_age):
            return True
        self.sonar_skipped += 1
        return False

    def sonar_redundant(self) -> bool:
        """Whether the laser is fresh at the newest sim time seen, so a sonar cycle would
        be skipped (:meth:`wants_sonar`'s test, without counting): the runner pauses the
        sonar subscription while this holds (``protocol.node.Input.pause``) and declares
        it again as soon as the laser goes stale."""
        return laser_fresh(self.last_t, self._laser_t, self.nav.config.guard_max_age)

    def on_sonar(self, msg: Sonar) -> Out:
        """A sonar cycle: obstacle points for the range guard (S-change). The laser's beams
        cover the ring's field of view at finer resolution, so while the laser is fresh
        the sonar is not processed; when the laser goes stale the guard falls back to it."""
        if laser_fresh(msg.t, self._laser_t, self.nav.config.guard_max_age):
            self.sonar_skipped += 1
            return []
        pts = sonar_points(msg.angles, msg.ranges, msg.fov, msg.range_max)
        self.nav.on_ranges(msg.t, "sonar", pts)
        self._map(pts)
        return []

    def on_plan(self, msg: Plan) -> Out:
        """Validate and queue a plan; a rejected plan yields a ``rejected`` event, an
        accepted one may end others (``superseded``, or ``cancelled`` by an empty plan).
        An accepted plan is checkpointed before the events are returned."""
        taken = self._take_up(msg.t) if self._resume is not None else []
        # no self._seen(msg.t): a plan's stamp is its sender's clock, not the simulator's,
        # and a stranger's plan stamped in the past must not re-base RADIC's time
        events = self.nav.submit_plan(
            t=msg.t, plan_id=msg.plan_id, points=msg.points, speed=msg.speed, frame=msg.frame
        )
        self._save_if_changed()
        rejected = [e for e in events if e.kind == "rejected"]
        if rejected:
            self._plan_log.warn("rejected", f"plan {msg.plan_id} rejected: {rejected[0].reason}")
        elif msg.points:
            log.info("plan %d accepted: %d points", msg.plan_id, len(msg.points))
        else:
            log.info("plan %d (empty) accepted: cancels %d plan(s)", msg.plan_id, len(events))
        out = taken + self._events(events)
        if not msg.points and not rejected:
            out.append((self.k_status, self.status(self.last_t)))
        return out

    def stop(self, t: float) -> Out:
        """The safe output: a stop at sim time t [s]."""
        return [(self.k_cmd, CmdVel(t=t, v=0.0, w=0.0))]

    def on_bad_plan(self, key: str, error: Exception) -> Out:
        """A plan payload the codec refused (NaN, wrong types, mismatched fields...): a
        ``rejected`` event naming the reason; the current plan stands. Its plan id could
        not be read, so the event carries -1; it is stamped with the last sim time seen."""
        reason = f"malformed plan refused by the codec: {error}"
        self._plan_log.warn("malformed", reason)
        return [
            (self.k_events, RadicEvent(t=self.last_t, plan_id=-1, kind="rejected", reason=reason))
        ]

    def pose(self, payload: bytes | None = None) -> Pose:
        """Reply to a pose query: the pose in the map frame (dead reckoning, corrected by
        the localizer's last fix when one runs)."""
        t, x, y, th = self.nav.pose_map()
        return Pose(t=t, x=x, y=y, theta=th, frame="map")


# --- configuration from scenario and CLI --------------------------------------------


def event_messages(key: str, events: list[NavEvent], what: str = "plan") -> Out:
    """The navigator's events as RadicEvent messages on ``key``, each logged (``what``
    names the id's kind in the log: ``plan``, ``steps``)."""
    out: Out = []
    for e in events:
        log.info("event %s %s=%d index=%s %s", e.kind, what, e.plan_id, e.index, e.reason)
        msg = RadicEvent(
            t=e.t, plan_id=e.plan_id, kind=e.kind, index=e.index, reason=e.reason, x=e.x, y=e.y
        )
        out.append((key, msg))
    return out


def _floats(text: str, n: tuple[int, ...], what: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what}: expected numbers separated by commas") from None
    if len(vals) not in n or not all(math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(
            f"{what}: expected {' or '.join(map(str, n))} finite numbers"
        )
    return vals


def _pose_arg(text: str) -> tuple[float, float, float]:
    x, y, th = _floats(text, (3,), "--start")
    return x, y, th


def _field_arg(text: str) -> FieldPoint:
    vals = _floats(text, (2, 3), "--field")
    return FieldPoint(*vals)


def build_parser() -> argparse.ArgumentParser:
    """The node's CLI."""
    p = argparse.ArgumentParser(
        prog="python -m radic",
        description="RADIC mediator: joins the reactive layer's commands with a plan "
        "(Kramer & Scheutz, Fig. 2 and §4).",
    )
    s = p.add_argument_group("scenario")
    s.add_argument("--scenario", help="scenario name or TOML path (start pose, geometry, task)")
    s.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="scenario override, repeatable (e.g. speed=0.05)",
    )
    s.add_argument(
        "--start",
        type=_pose_arg,
        metavar="X,Y,THETA",
        help="start pose in the map frame [m, m, rad] (default: scenario, else 0,0,0)",
    )
    g = p.add_argument_group("robot geometry (default: scenario, else Pioneer-like)")
    g.add_argument("--wheel-diameter", type=float, metavar="M", help="wheel diameter [m]")
    g.add_argument("--wheel-base", type=float, metavar="M", help="wheel base d [m]")
    g.add_argument("--counts-per-rev", type=float, help="encoder counts per revolution C_e")
    g.add_argument("--gear-ratio", type=float, help="encoder-to-wheel gear ratio n")
    n = p.add_argument_group("navigation (default: scenario task, else NavConfig)")
    n.add_argument("--speed", type=float, help="speed limit when a plan has none [m/s]")
    n.add_argument("--epsilon", type=float, help="within(eps) radius [m]")
    n.add_argument(
        "--floating-points",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="§4.3.3 floating points",
    )
    n.add_argument("--floating-epsilon", type=float, help="eps' for floating points [m]")
    n.add_argument(
        "--floating-lookahead",
        type=float,
        metavar="M",
        help="pure-pursuit carrot distance along the leg while floating points "
        "are on [m]; 0 = no carrot",
    )
    n.add_argument(
        "--floating-type2",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="also create type-2 outgoing points at sharp turns",
    )
    n.add_argument("--goal-timeout", type=float, help="per-goal timeout [s sim time]; 0 = off")
    n.add_argument(
        "--avoid-past",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="§4.3.2 avoid-past repulsors",
    )
    n.add_argument(
        "--append-plans",
        action="store_true",
        help="queue a new plan behind the current one instead of replacing it",
    )
    n.add_argument("--max-plan-points", type=int, help="reject larger plans")
    n.add_argument("--goal-gain", type=float, help="attraction length vs the reactive vector")
    n.add_argument(
        "--range-guard",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="use scan/sonar: cap RADIC's arc by the reactive governor's rule "
        "and weight the reactive vector by the free distance (default on)",
    )
    n.add_argument(
        "--mover-avoidance",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="track moving obstacles in the laser scans and push the robot out of their "
        "predicted sweep (default off; see radic/movers.py)",
    )
    n.add_argument(
        "--goal-clearance",
        type=float,
        metavar="M",
        help="move blocked goals this far clear of sensed obstacles [m]; 0 = off",
    )
    n.add_argument(
        "--reactive-range",
        type=float,
        metavar="M",
        help="with no range point this near, the reactive vector is wander: its slowdown "
        "adds no weight and its length falls off as the inverse square of the nearest "
        f"point's distance [m]; 0 = off (default {NavConfig.reactive_range})",
    )
    o = p.add_argument_group("outputs")
    o.add_argument(
        "--silence-timeout",
        type=float,
        default=0.5,
        help="publish a stop after this much reactive silence [s sim time]",
    )
    o.add_argument("--status-period", type=float, default=0.5, help="status period [s sim]")
    o.add_argument(
        "--sensor-period",
        type=float,
        default=0.1,
        help="compass/field/landmarks period [s sim time]",
    )
    o.add_argument(
        "--field",
        type=_field_arg,
        action="append",
        default=[],
        metavar="X,Y[,STRENGTH]",
        help="a §5.4 field-strength point (repeatable)",
    )
    o.add_argument("--field-falloff", type=float, default=0.5, help="strength lost per m [1/m]")
    o.add_argument(
        "--landmarks",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="track posts in the laser robot-centrically and publish them on "
        "radic/landmarks (Fig. 3-E) every --sensor-period while anyone subscribes "
        "(default: on when the scenario marks posts with landmark = true; with no posts "
        "known, posts are discovered in the laser)",
    )
    o.add_argument(
        "--landmark-radius",
        type=float,
        default=0.08,
        metavar="M",
        help="radius of a post the tracker discovers [m] (known posts take theirs from "
        "the scenario; default: %(default)s)",
    )
    o.add_argument(
        "--landmark-max-age",
        type=float,
        default=0.0,
        metavar="S",
        help="report only posts the laser saw within this long [s sim]; 0 = every "
        "tracked post, with its age (default)",
    )
    o.add_argument(
        "--map-making",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="publish the sensed obstacles on radic/obstacles (Fig. 3-C) while anyone "
        "subscribes (default: on)",
    )
    o.add_argument(
        "--map-period", type=float, default=1.0, metavar="S", help="map-making batch period [s sim]"
    )
    o.add_argument(
        "--map-range",
        type=float,
        default=3.0,
        metavar="M",
        help="map-making uses range points this near [m] (default: %(default)s)",
    )
    o.add_argument(
        "--map-refresh",
        type=float,
        default=5.0,
        metavar="S",
        help="send a cell still in view again after this long [s sim] (default: %(default)s)",
    )
    n.add_argument(
        "--localizer",
        action="store_true",
        help="read a localizer's map-frame pose on localizer/pose and use it in "
        "update_state while it is fresh (default: dead reckoning only)",
    )
    n.add_argument(
        "--stall-time",
        type=float,
        metavar="S",
        help="a 'stalled' event after this long without progress [s sim]; 0 = off (default: 15)",
    )
    c = p.add_argument_group("checkpoint (restart without loss)")
    c.add_argument(
        "--checkpoint",
        metavar="FILE",
        help=f"keep a checkpoint in FILE and resume from it at start (default: "
        f"${CHECKPOINT_ENV}/radic-<robot>.ckpt when {CHECKPOINT_ENV} is set, else none)",
    )
    c.add_argument(
        "--checkpoint-period",
        type=float,
        default=0.5,
        metavar="S",
        help="checkpoint the pose at most this often [s sim time]; goal-memory changes "
        "are checkpointed at once (default: %(default)s)",
    )
    add_bus_args(p)
    return p


def configure(args: argparse.Namespace) -> dict[str, Any]:
    """RadicNode keyword arguments from the CLI (and the scenario it names).

    Raises ValueError (ScenarioError included) naming the file/flag and the field.
    """
    nav: dict[str, Any] = {}
    params: dict[str, Any] = {}
    start = (0.0, 0.0, 0.0)
    bounds: tuple[float, float, float, float] | None = None
    scenario: dict[str, Any] | None = None
    posts: tuple[KnownLandmark, ...] = ()
    if args.scenario:
        from sim.scenario import load_scenario, parse_set_args

        sc = load_scenario(args.scenario, parse_set_args(args.set))
        robot = next((r for r in sc.robots if r.id == args.robot), None)
        if robot is None:
            raise ValueError(f"scenario {sc.path}: no robot with id {args.robot!r}")
        start = robot.start
        params = robot.params.to_dict()
        bounds = sc.world.bounds
        scenario = sc.to_dict()
        posts = tuple(KnownLandmark(lm.id, lm.x, lm.y, lm.radius) for lm in sc.landmarks())
        task = sc.task_for(robot.id)
        nav.update(
            speed=task.speed,
            epsilon=task.epsilon,
            floating_points=task.floating_points,
            goal_timeout=task.goal_timeout,
            avoid_past=task.avoid_past,
        )
    elif args.set:
        raise ValueError("--set needs --scenario")
    if args.start is not None:
        start = args.start
    for flag, key in (
        ("wheel_diameter", "wheel_diameter"),
        ("wheel_base", "wheel_base"),
        ("counts_per_rev", "counts_per_rev"),
        ("gear_ratio", "gear_ratio"),
    ):
        if getattr(args, flag) is not None:
            params[key] = getattr(args, flag)
    for flag in (
        "speed",
        "epsilon",
        "floating_points",
        "floating_epsilon",
        "floating_type2",
        "floating_lookahead",
        "avoid_past",
        "max_plan_points",
        "goal_gain",
        "range_guard",
        "mover_avoidance",
        "goal_clearance",
    ):
        if getattr(args, flag) is not None:
            nav[flag] = getattr(args, flag)
    if args.goal_timeout is not None:
        if not math.isfinite(args.goal_timeout) or args.goal_timeout < 0:
            raise ValueError(f"--goal-timeout must be >= 0 s (0 = off), got {args.goal_timeout}")
        nav["goal_timeout"] = args.goal_timeout if args.goal_timeout > 0 else None
    if args.append_plans:
        nav["append_plans"] = True
    if args.stall_time is not None:
        if not math.isfinite(args.stall_time) or args.stall_time < 0:
            raise ValueError(f"--stall-time must be >= 0 s (0 = off), got {args.stall_time}")
        nav["stall_time"] = args.stall_time if args.stall_time > 0 else None
    if args.reactive_range is not None:
        if not math.isfinite(args.reactive_range) or args.reactive_range < 0:
            raise ValueError(
                f"--reactive-range must be >= 0 m (0 = off), got {args.reactive_range}"
            )
        nav["reactive_range"] = args.reactive_range if args.reactive_range > 0 else None
    landmarks = None
    if args.landmarks if args.landmarks is not None else bool(posts):
        radius, max_age = args.landmark_radius, args.landmark_max_age
        if not (math.isfinite(radius) and radius > 0):
            raise ValueError(f"--landmark-radius must be > 0 m, got {radius}")
        if not (math.isfinite(max_age) and max_age >= 0):
            raise ValueError(f"--landmark-max-age must be >= 0 s (0 = all), got {max_age}")
        landmarks = LandmarkConfig(
            radius=radius,
            max_width=max(LandmarkConfig.max_width, 2.0 * radius + 0.05),
            discover=not posts,
            max_age=max_age if max_age > 0 else None,
        )
    cfg = NavConfig()
    eps = nav.get("epsilon", cfg.epsilon)
    if "floating_epsilon" not in nav and eps >= cfg.floating_epsilon:
        nav["floating_epsilon"] = 2.0 * eps  # keep eps' > eps for large eps
    nav_config = replace(cfg, **nav)
    geometry = WheelGeometry.from_params(params)
    start_pose = (float(start[0]), float(start[1]), float(start[2]))
    checkpoint = None
    path = checkpoint_path(args.checkpoint, args.robot)
    if path is not None:
        # a checkpoint resumes only under the same scenario and configuration
        fp = fingerprint(
            {
                "scenario": scenario,
                "start": start_pose,
                "geometry": geometry.to_dict(),
                "nav": nav_config.to_dict(),
            }
        )
        checkpoint = CheckpointFile(path, robot=args.robot, fingerprint=fp)
    return {
        "robot": args.robot,
        "nav_config": nav_config,
        "geometry": geometry,
        "start_pose": start_pose,
        "node_config": NodeConfig(
            silence_timeout=args.silence_timeout,
            status_period=args.status_period,
            sensor_period=args.sensor_period,
            field_falloff=args.field_falloff,
            checkpoint_period=args.checkpoint_period,
            map_period=args.map_period,
        ),
        "mapping": MappingConfig(max_range=args.map_range, refresh=args.map_refresh)
        if args.map_making
        else None,
        "localizer": args.localizer,
        "landmarks": landmarks,
        "landmark_posts": posts,
        "field_points": tuple(args.field),
        "bounds": bounds,
        "checkpoint": checkpoint,
    }


def checkpoint_path(flag: str | None, robot: str) -> Path | None:
    """The checkpoint file: ``--checkpoint``, else ``$RADIC_CHECKPOINT_DIR/radic-<robot>.ckpt``
    when the variable is set (and not empty), else None (no checkpoint)."""
    if flag:
        return Path(flag)
    folder = os.environ.get(CHECKPOINT_ENV)
    if folder:
        return Path(folder) / f"radic-{robot}.ckpt"
    return None


# --- process -------------------------------------------------------------------------


SENSOR_DEFER = 2
"""Samples of one sensor input that may wait for the next reactive command (see
:class:`protocol.node.Input`): 2 keeps at most one reading waiting."""

SONAR_PAUSE_AFTER = 1.0
"""How long [s of sim time] the laser must have been fresh before the sonar subscription
is paused (``protocol.node.Input.pause``): a laser that flickers does not make the sonar
come and go with it. When the laser goes stale the sonar is declared again at the next
drain, and its next cycle (0.1 s later at 10 Hz) feeds the range guard."""


def node_spec(node: RadicNode) -> NodeSpec:
    """The mediator as data: what it reads, writes and serves, and its safe output (a stop)."""
    r = node.robot

    async def start(bus: Bus) -> Out:
        node.listening = bus.matched
        if node.landmarks is not None:
            cfg = node.landmarks.config
            log.info(
                "landmark tracker on: %d posts known%s",
                len(node.landmark_posts),
                ", discovering posts in the laser" if cfg.discover else "",
            )
        log.info(
            "ready: robot %s, start %s, checkpoint %s, %s",
            r,
            node.nav.adapter.start_pose,
            node.checkpoint.path if node.checkpoint is not None else "none",
            node.nav.config.to_dict(),
        )
        return []

    def stop() -> None:
        ck = node.checkpoint
        if ck is not None:
            ck.close()
        log.info(
            "stopping after %d commands, %d stops%s",
            node.commands,
            node.stops,
            ""
            if ck is None
            else f"; {ck.writes} checkpoints written, {ck.write_errors} failed, "
            f"{ck.load_errors} refused",
        )

    return NodeSpec(
        name="radic",
        robot=r,
        inputs=[
            # F3, one command out per command in: a bounded window rather than latest-only,
            # so a momentary stall delays commands instead of skipping them (drops counted).
            Input(keys.reactive_cmd_vel(r), CmdVel, node.on_reactive, DropOldest(64)),
            # The sensors are deferred (protocol.node): a tick's readings are handled with
            # the reactive command that follows them, in one drain, or at the latest when a
            # second reading of the same sensor comes in (the silence watchdog then stops
            # one encoder period later).
            Input(keys.encoders(r), Encoders, node.on_encoders, DropOldest(64), defer=SENSOR_DEFER),
            Input(keys.plan(r), Plan, node.on_plan, Fifo(), on_invalid=node.on_bad_plan),
            Input(keys.scan(r), Scan, node.on_scan, Latest(), defer=SENSOR_DEFER),
            # The sonar is undecoded while the laser is fresh (the runner counts it
            # skipped), and its subscription is paused once the laser has been fresh for
            # SONAR_PAUSE_AFTER: the range guard needs it only when the laser goes stale.
            Input(
                keys.sonar(r),
                Sonar,
                node.on_sonar,
                Latest(),
                wanted=node.wants_sonar,
                defer=SENSOR_DEFER,
                pause=node.sonar_redundant,
                pause_after=SONAR_PAUSE_AFTER,
            ),
            *(
                [Input(node.k_localizer, Pose, node.on_localizer, Latest())]
                if node.localizer
                else []
            ),
        ],
        outputs=[
            Output(node.k_cmd, CmdVel),
            Output(node.k_status, RadicStatus),
            Output(node.k_events, RadicEvent),
            Output(node.k_compass, Compass),
            Output(node.k_field, FieldStrength),
            Output(node.k_landmarks, Landmarks),
            *([Output(node.k_obstacles, Obstacles)] if node.mapping is not None else []),
            Output(node.k_memory, RadicMemory),
            Output(node.k_vectors, RadicVectors),
        ],
        queryables=[Queryable(keys.pose(r), Pose, node.pose)],
        safe=node.stop,
        inline=True,
        start=start,
        stop=stop,
    )


def spec_from_args(args: argparse.Namespace) -> NodeSpec:
    """The node spec the command line describes; ValueError names a bad flag or field."""
    return node_spec(RadicNode(**configure(args)))


async def main(bus: Bus, args: argparse.Namespace, node: RadicNode | None = None) -> None:
    """Run the mediator on ``bus`` until cancelled."""
    await run_spec(bus, node_spec(node if node is not None else RadicNode(**configure(args))))


def cli(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m radic``."""
    args = build_parser().parse_args(argv)
    try:
        spec = spec_from_args(args)
    except ValueError as exc:
        print(f"radic: {exc}", file=sys.stderr)
        return 2
    return serve(spec, args)


if __name__ == "__main__":
    sys.exit(cli())
