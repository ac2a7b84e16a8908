"""The RADIC process with the sequencer adapter (Fig. 3-B): ``python -m radic.sequencer``.

A thin node around :class:`radic.sequencer.core.SequencerRadic`. Reads
``reactive/cmd_vel`` (DropOldest: one command out per command in, F3), ``encoders``
(DropOldest: every reading is integrated by dead reckoning), ``sequencer/steps`` (Fifo;
a payload the codec refuses gets a ``rejected`` event) and ``scan`` / ``sonar`` (Latest:
the navigator's range guard; while the laser is fresh the sonar is not processed).
Writes one ``cmd_vel`` per intercepted command, stamped with its ``t``; a stop when the
reactive layer has been silent for ``--silence-timeout`` s of sim time (judged by the
encoders' stamps); ``radic/status`` every ``--status-period`` s of sim time and after
every event; ``radic/events`` (the steps' lifecycle, :mod:`radic.sequencer.core`);
``radic/field`` (the field detector's reading) every ``--sensor-period`` while anyone
subscribes. Serves ``pose`` queries with the dead-reckoned pose in the map frame.

Configuration: the scenario (``--scenario NAME --set k=v``) gives the start pose, the
robot's geometry, the speed, epsilon and goal timeout (through :func:`radic.node.configure`,
the navigation RADIC's own), the world's bounds and named places, and the field: its
``field-*`` places with the strengths and falloff of its ``[field]`` table
(:mod:`radic.sequencer.field`). Avoid-past is off unless ``--avoid-past`` asks: a seek
step's line search drives back over its own path, which avoid-past repels. The goal
memory is not checkpointed: a restarted sequencer RADIC starts with no steps (the
sequencer's steps message must be sent again).
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
from typing import Any

from protocol import keys
from protocol.bus import Bus, DropOldest, Fifo, Latest, RateLimitedLog
from protocol.errors import ProtocolError
from protocol.messages import (
    CmdVel,
    Encoders,
    FieldStrength,
    Pose,
    RadicEvent,
    RadicStatus,
    Scan,
    Sonar,
    Steps,
)
from protocol.node import Input, NodeSpec, Out, Output, Queryable, add_bus_args, serve
from radic import node as radic_node
from radic.navigation import NavEvent, laser_fresh, scan_points, sonar_points
from radic.sequencer.core import SeqConfig, SequencerRadic
from radic.sequencer.field import DEFAULT_FALLOFF, FieldFileError, scenario_field
from radic.sequencer.search import SeekConfig

log = logging.getLogger("radic.sequencer")

NAME = "radic"
"""The liveliness name: this is RADIC, with another adapter."""


class SequencerNode:
    """The process's logic, free of I/O: each ``on_*`` returns what to publish."""

    def __init__(
        self,
        *,
        robot: str,
        radic: SequencerRadic,
        silence_timeout: float = 0.5,
        status_period: float = 0.5,
        sensor_period: float = 0.1,
    ) -> None:
        """``robot`` id; the pure ``radic``; silence_timeout, status_period,
        sensor_period [s of sim time] (see the module docstring)."""
        for name, value in (
            ("--silence-timeout", silence_timeout),
            ("--status-period", status_period),
            ("--sensor-period", sensor_period),
        ):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number of seconds, got {value}")
        self.robot = robot
        self.radic = radic
        self.silence_timeout = silence_timeout
        self.status_period = status_period
        self.sensor_period = sensor_period
        self.k_cmd = keys.cmd_vel(robot)
        self.k_status = keys.radic_status(robot)
        self.k_events = keys.radic_events(robot)
        self.k_field = keys.field(robot)
        self.listening: Any = lambda key: True
        """Whether anyone subscribes to a key (the process sets ``bus.matched``)."""
        self.last_t = 0.0
        self.commands = 0
        self.stops = 0
        self._reactive_t: float | None = None
        self._silence_from: float | None = None
        self._last_stop_t: float | None = None
        self._next_status = -math.inf
        self._next_sensor = -math.inf
        self._laser_t: float | None = None
        self._steps_log = RateLimitedLog(log)

    def status(self, t: float) -> RadicStatus:
        """The status message at sim time t [s]."""
        return RadicStatus(t=t, **self.radic.status())

    def _events(self, events: list[NavEvent]) -> Out:
        return radic_node.event_messages(self.k_events, events, "steps")

    def on_reactive(self, msg: CmdVel) -> Out:
        """One intercepted command -> exactly one cmd_vel (F3), plus events and status."""
        self.last_t = max(self.last_t, msg.t)
        v, w, events = self.radic.on_reactive(t=msg.t, v=msg.v, w=msg.w)
        self._reactive_t = msg.t
        self._last_stop_t = None
        self.commands += 1
        out: Out = [(self.k_cmd, CmdVel(t=msg.t, v=v, w=w))]
        if events:
            out += self._events(events)
            out.append((self.k_status, self.status(msg.t)))
        return out

    def on_encoders(self, msg: Encoders) -> Out:
        """Dead reckoning; the silence watchdog; the periodic status and field reading."""
        t = msg.t
        self.last_t = max(self.last_t, t)
        self.radic.on_encoders(t, msg.left, msg.right)
        out: Out = []
        if self._silence_from is None:
            self._silence_from = t
        last = self._reactive_t if self._reactive_t is not None else self._silence_from
        # abs: a reactive stamp far ahead of the encoders' (spoofed) is no sign of life
        if abs(t - last) > self.silence_timeout and (
            self._last_stop_t is None or abs(t - self._last_stop_t) >= self.silence_timeout
        ):
            self._last_stop_t = t
            self.stops += 1
            out.append((self.k_cmd, CmdVel(t=t, v=0.0, w=0.0)))
        # a due time more than a period ahead means the clock went back: re-base
        if t >= self._next_status or self._next_status - t > self.status_period:
            self._next_status = t + self.status_period
            out.append((self.k_status, self.status(t)))
        if t >= self._next_sensor or self._next_sensor - t > self.sensor_period:
            self._next_sensor = t + self.sensor_period
            if self.radic.field is not None and self.listening(self.k_field):
                f = self.radic.read_field(t)
                if f is not None and f.distance is not None:
                    out.append(
                        (self.k_field, FieldStrength(t=t, strength=f.strength, distance=f.distance))
                    )
        return out

    def on_steps(self, msg: Steps) -> Out:
        """A steps message: accepted for the next update, or rejected with a reason."""
        events = self.radic.submit_steps(
            t=msg.t, plan_id=msg.plan_id, steps=msg.steps, append=msg.append
        )
        rejected = [e for e in events if e.kind == "rejected"]
        if rejected:
            self._steps_log.warn("rejected", f"steps {msg.plan_id} rejected: {rejected[0].reason}")
        else:
            log.info(
                "steps %d accepted: %d steps%s",
                msg.plan_id,
                len(msg.steps),
                " (appended)" if msg.append else "",
            )
        # stamped with RADIC's time, not the sender's: the sequencer has no sim clock
        out = self._events([_restamp(e, self.last_t) for e in events])
        out.append((self.k_status, self.status(self.last_t)))
        return out

    def on_bad_steps(self, key: str, error: ProtocolError) -> Out:
        """A steps payload the codec refused: ``rejected`` with plan id -1 (unreadable)."""
        reason = f"malformed steps refused by the codec: {error}"
        self._steps_log.warn("malformed", reason)
        event = RadicEvent(t=self.last_t, plan_id=-1, kind="rejected", reason=reason)
        return [(self.k_events, event)]

    def on_scan(self, msg: Scan) -> Out:
        """A laser scan: obstacle points for the navigator's range guard."""
        self._laser_t = msg.t
        fov = (msg.angle_min, msg.angle_min + msg.angle_increment * (len(msg.ranges) - 1))
        pts = scan_points(msg.ranges, msg.angle_min, msg.angle_increment, msg.range_max)
        self.radic.on_ranges(msg.t, "laser", pts, fov)
        return []

    def wants_sonar(self) -> bool:
        """Whether a sonar cycle is worth decoding now: not while the laser is fresh at the
        newest sim time seen (as :meth:`radic.node.RadicNode.wants_sonar`)."""
        return not laser_fresh(self.last_t, self._laser_t, self.radic.nav.config.guard_max_age)

    def on_sonar(self, msg: Sonar) -> Out:
        """A sonar cycle: obstacle points for the guard, unless the laser is fresh."""
        if laser_fresh(msg.t, self._laser_t, self.radic.nav.config.guard_max_age):
            return []
        pts = sonar_points(msg.angles, msg.ranges, msg.fov, msg.range_max)
        self.radic.on_ranges(msg.t, "sonar", pts)
        return []

    def pose(self, payload: bytes | None = None) -> Pose:
        """Reply to a pose query: the dead-reckoned pose in the map frame."""
        t, x, y, th = self.radic.pose_map()
        return Pose(t=t, x=x, y=y, theta=th, frame="map")

    def stop(self, t: float) -> Out:
        """The safe output: a stop at sim time t [s]."""
        return [(self.k_cmd, CmdVel(t=t, v=0.0, w=0.0))]


def _restamp(e: NavEvent, t: float) -> NavEvent:
    return NavEvent(t, e.plan_id, e.kind, e.index, e.reason, e.x, e.y)


# --- configuration ---------------------------------------------------------------


def _pose_arg(text: str) -> tuple[float, float, float]:
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError("expected X,Y,THETA (numbers)") from None
    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError("expected X,Y,THETA (three finite numbers)")
    return vals[0], vals[1], vals[2]


def build_parser() -> argparse.ArgumentParser:
    """The node's CLI."""
    p = argparse.ArgumentParser(
        prog="python -m radic.sequencer",
        description="RADIC with the sequencer adapter (Kramer & Scheutz, Fig. 3-B): maps a "
        "sequencer's discrete steps (goto, face, wait, seek) to continuous goals for the "
        "intercepted reactive layer.",
    )
    s = p.add_argument_group("scenario")
    s.add_argument(
        "--scenario",
        help="scenario name or TOML path (start pose, geometry, speed, bounds, places, field)",
    )
    s.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="scenario override, repeatable (e.g. speed=0.3)",
    )
    s.add_argument(
        "--start",
        type=_pose_arg,
        metavar="X,Y,THETA",
        help="start pose in the map frame [m, m, rad] (default: the scenario's)",
    )
    n = p.add_argument_group("driving to points (the navigation RADIC beneath)")
    n.add_argument("--speed", type=float, help="speed limit [m/s] (default: the scenario's)")
    n.add_argument("--epsilon", type=float, help="goto's within(eps) radius [m]")
    n.add_argument("--goal-gain", type=float, help="attraction length vs the reactive vector [1]")
    n.add_argument(
        "--goal-timeout", type=float, help="give a goto's place up after this long [s sim]"
    )
    n.add_argument(
        "--avoid-past",
        action=argparse.BooleanOptionalAction,
        default=False,
        help="§4.3.2 avoid-past repulsors (default: off, see the module docstring)",
    )
    q = p.add_argument_group("steps")
    q.add_argument(
        "--face-tolerance",
        type=float,
        default=SeqConfig().face_tolerance,
        metavar="RAD",
        help="face's condition: heading error within this [rad] (default: %(default)s)",
    )
    seek = SeekConfig()
    q.add_argument(
        "--seek-strength",
        type=float,
        default=seek.strength,
        metavar="S",
        help="seek's condition: field strength >= S [1] when the step gives none "
        "(default: %(default)s)",
    )
    q.add_argument(
        "--sweep",
        type=float,
        default=seek.sweep,
        metavar="M",
        help="seek's exploration lane spacing [m] (default: %(default)s)",
    )
    q.add_argument(
        "--field-file",
        metavar="FILE",
        help="a TOML file of the field's strengths and falloff (default: the scenario's "
        "[field] table)",
    )
    q.add_argument(
        "--field-falloff",
        type=float,
        metavar="PER_M",
        help=f"the field's falloff [1/m] (default: the field file's, else {DEFAULT_FALLOFF})",
    )
    o = p.add_argument_group("outputs")
    o.add_argument(
        "--silence-timeout",
        type=float,
        default=0.5,
        help="publish a stop after this much reactive silence [s sim time]",
    )
    o.add_argument("--status-period", type=float, default=0.5, help="status period [s sim]")
    o.add_argument("--sensor-period", type=float, default=0.1, help="field period [s sim]")
    add_bus_args(p)
    return p


def configure(args: argparse.Namespace) -> dict[str, Any]:
    """SequencerNode keyword arguments from the CLI; ValueError (ScenarioError and
    FieldFileError included) names the file or flag and the field."""
    forward = ["--robot", args.robot]
    if args.scenario:
        forward += ["--scenario", args.scenario]
    for item in args.set:
        forward += ["--set", item]
    if args.start is not None:
        forward += ["--start", ",".join(repr(v) for v in args.start)]
    for flag in ("speed", "epsilon", "goal_gain", "goal_timeout"):
        value = getattr(args, flag)
        if value is not None:
            forward += ["--" + flag.replace("_", "-"), repr(value)]
    forward.append("--avoid-past" if args.avoid_past else "--no-avoid-past")
    # the navigation RADIC's own configuration (scenario, geometry, nav config), from
    # flags this parser has already checked
    base = radic_node.configure(radic_node.build_parser().parse_args(forward))
    places: dict[str, tuple[float, float]] = {}
    points: tuple[Any, ...] = ()
    falloff = DEFAULT_FALLOFF
    if args.scenario:
        from sim.scenario import load_scenario, parse_set_args

        sc = load_scenario(args.scenario, parse_set_args(args.set))
        places = dict(sc.world.places)
        spec = scenario_field(sc, args.field_file)
        points, falloff = spec.points, spec.falloff
    elif args.field_file:
        raise ValueError("--field-file needs --scenario (the field points are its places)")
    if args.field_falloff is not None:
        falloff = args.field_falloff
    if not (math.isfinite(falloff) and falloff > 0):
        raise ValueError(f"--field-falloff must be a positive number [1/m], got {falloff}")
    config = SeqConfig(
        face_tolerance=args.face_tolerance,
        seek=SeekConfig(strength=args.seek_strength, sweep=args.sweep),
    )
    radic = SequencerRadic(
        nav_config=base["nav_config"],
        geometry=base["geometry"],
        start_pose=base["start_pose"],
        bounds=base["bounds"],
        places=places,
        field_points=points,
        falloff=falloff,
        config=config,
    )
    return {
        "robot": args.robot,
        "radic": radic,
        "silence_timeout": args.silence_timeout,
        "status_period": args.status_period,
        "sensor_period": args.sensor_period,
    }


def node_spec(node: SequencerNode) -> NodeSpec:
    """The process as data: what it reads, writes and serves, and its safe output."""
    r = node.robot

    async def start(bus: Bus) -> Out:
        node.listening = bus.matched
        rad = node.radic
        log.info(
            "ready: robot %s, start %s, %d places, %d field points, %s",
            r,
            rad.nav.adapter.start_pose,
            len(rad.places),
            len(rad.field.core.memory) if rad.field is not None else 0,
            rad.config,
        )
        return []

    def stop() -> None:
        log.info("stopping after %d commands, %d stops", node.commands, node.stops)

    return NodeSpec(
        name=NAME,
        robot=r,
        inputs=[
            Input(keys.reactive_cmd_vel(r), CmdVel, node.on_reactive, DropOldest(64)),
            Input(keys.encoders(r), Encoders, node.on_encoders, DropOldest(64)),
            Input(
                keys.sequencer_steps(r), Steps, node.on_steps, Fifo(), on_invalid=node.on_bad_steps
            ),
            Input(keys.scan(r), Scan, node.on_scan, Latest()),
            Input(keys.sonar(r), Sonar, node.on_sonar, Latest(), wanted=node.wants_sonar),
        ],
        outputs=[
            Output(node.k_cmd, CmdVel),
            Output(node.k_status, RadicStatus),
            Output(node.k_events, RadicEvent),
            Output(node.k_field, FieldStrength),
        ],
        queryables=[Queryable(keys.pose(r), Pose, node.pose)],
        safe=node.stop,
        inline=True,
        start=start,
        stop=stop,
    )


def spec_from_args(args: argparse.Namespace) -> NodeSpec:
    """The node spec the command line describes; ValueError names a bad flag or field."""
    return node_spec(SequencerNode(**configure(args)))


def cli(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m radic.sequencer``."""
    args = build_parser().parse_args(argv)
    try:
        spec = spec_from_args(args)
    except (ValueError, FieldFileError) as exc:
        print(f"radic.sequencer: {exc}", file=sys.stderr)
        return 2
    return serve(spec, args)


if __name__ == "__main__":
    sys.exit(cli())
