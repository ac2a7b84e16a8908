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
Serves ``pose`` queries with the dead-reckoned pose in the map frame.

:class:`RadicNode` is the logic as ``on_<input>(msg) -> [(key, message), ...]``, so a
test drives it with plain messages; :func:`node_spec` declares it for the node runner
(:mod:`protocol.node`), which wires it to a bus.

Configuration: defaults < the scenario (``--scenario NAME --set k=v``: start pose,
robot geometry, speed, epsilon, floating points, goal timeout, avoid-past) < explicit
flags.
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

from protocol import keys
from protocol.bus import Bus, DropOldest, Fifo, Latest, RateLimitedLog
from protocol.messages import (
    CmdVel,
    Compass,
    Encoders,
    FieldStrength,
    Plan,
    Pose,
    RadicEvent,
    RadicStatus,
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
from radic.dead_reckoning import WheelGeometry
from radic.navigation import NavConfig, NavEvent, NavigationRadic, scan_points, sonar_points
from radic.virtual_sensors import CompassRadic, FieldPoint, FieldRadic

log = logging.getLogger("radic.node")


@dataclass(frozen=True)
class NodeConfig:
    """Process-level settings: silence_timeout [s sim time] before a stop;
    status_period, sensor_period [s sim time]; field_falloff [1/m]."""

    silence_timeout: float = 0.5
    status_period: float = 0.5
    sensor_period: float = 0.1
    field_falloff: float = 0.5

    def __post_init__(self) -> None:
        for name in ("silence_timeout", "status_period", "sensor_period", "field_falloff"):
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
    ) -> None:
        """``robot`` id; navigation config; robot ``geometry``; ``start_pose`` (x [m],
        y [m], theta [rad]) map frame; ``field_points`` for the field detector."""
        self.robot = robot
        self.cfg = node_config or NodeConfig()
        self._odom_log = RateLimitedLog(log)
        self._plan_log = RateLimitedLog(log)  # refused plans (a foreign client may flood)
        self.errors = 0  # messages whose handling raised (logged, then skipped)
        self.nav = NavigationRadic(config=nav_config, geometry=geometry, start_pose=start_pose)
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

    def _events(self, events: list[NavEvent]) -> Out:
        out: Out = []
        for e in events:
            log.info("event %s plan=%d index=%s %s", e.kind, e.plan_id, e.index, e.reason)
            out.append(
                (
                    self.k_events,
                    RadicEvent(
                        t=e.t, plan_id=e.plan_id, kind=e.kind, index=e.index, reason=e.reason
                    ),
                )
            )
        return out

    def status(self, t: float) -> RadicStatus:
        """The current status message at sim time t [s]."""
        return RadicStatus(t=t, **self.nav.status())

    def on_encoders(self, msg: Encoders) -> Out:
        """Dead reckoning; silence watchdog; periodic status and virtual sensors."""
        self.last_t = max(self.last_t, msg.t)
        odom = self.nav.odom
        before = odom.rejected
        self.nav.on_encoders(msg.t, msg.left, msg.right)
        if odom.rejected != before:
            self._odom_log.warn(
                "encoders", f"{odom.last_rejection} ({odom.rejected} refused so far)"
            )
        t = msg.t
        out: Out = []
        if self._silence_from is None:
            self._silence_from = t
        last = self._last_reactive_t if self._last_reactive_t is not None else self._silence_from
        if t - last > self.cfg.silence_timeout and (
            self._last_stop_t is None or t - self._last_stop_t >= self.cfg.silence_timeout
        ):
            self._last_stop_t = t
            self.stops += 1
            out.append((self.k_cmd, CmdVel(t=t, v=0.0, w=0.0)))
        if t >= self._next_status:
            self._next_status = t + self.cfg.status_period
            out.append((self.k_status, self.status(t)))
        if t >= self._next_sensor:
            self._next_sensor = t + self.cfg.sensor_period
            c = self.compass.read(t)
            if c.theta is not None and self.listening(self.k_compass):
                out.append((self.k_compass, Compass(t=t, theta=c.theta)))
            if self.field is not None and self.listening(self.k_field):
                f = self.field.read(t)
                if f.distance is not None:
                    out.append(
                        (self.k_field, FieldStrength(t=t, strength=f.strength, distance=f.distance))
                    )
        return out

    def on_reactive(self, msg: CmdVel) -> Out:
        """One intercepted command -> exactly one cmd_vel (F3), plus events/status.

        The silence watchdog (:meth:`on_encoders`) counts the command only once the
        navigation handler has returned one to send: a command whose handling raises
        sends nothing, so it leaves the reactive layer as silent as before."""
        self.last_t = max(self.last_t, msg.t)
        v, w, events = self.nav.on_reactive(t=msg.t, v=msg.v, w=msg.w)
        self._last_reactive_t = msg.t
        self._last_stop_t = None
        self.commands += 1
        out: Out = [(self.k_cmd, CmdVel(t=msg.t, v=v, w=w))]
        if events:
            out += self._events(events)
            out.append((self.k_status, self.status(msg.t)))
        return out

    def on_scan(self, msg: Scan) -> Out:
        """A laser scan: obstacle points for the range guard (S-change)."""
        self._laser_t = msg.t
        fov = (msg.angle_min, msg.angle_min + msg.angle_increment * (len(msg.ranges) - 1))
        self.nav.on_ranges(
            msg.t,
            "laser",
            scan_points(msg.ranges, msg.angle_min, msg.angle_increment, msg.range_max),
            fov,
        )
        return []

    def on_sonar(self, msg: Sonar) -> Out:
        """A sonar cycle: obstacle points for the range guard (S-change). The laser's beams
        cover the ring's field of view at finer resolution, so while the laser is fresh
        the sonar is not processed; when the laser goes stale the guard falls back to it."""
        if self._laser_t is not None and msg.t - self._laser_t <= self.nav.config.guard_max_age:
            self.sonar_skipped += 1
            return []
        self.nav.on_ranges(
            msg.t, "sonar", sonar_points(msg.angles, msg.ranges, msg.fov, msg.range_max)
        )
        return []

    def on_plan(self, msg: Plan) -> Out:
        """Validate and queue a plan; a rejected plan yields a ``rejected`` event, an
        accepted one may end others (``superseded``, or ``cancelled`` by an empty plan)."""
        self.last_t = max(self.last_t, msg.t)
        events = self.nav.submit_plan(
            t=msg.t, plan_id=msg.plan_id, points=msg.points, speed=msg.speed, frame=msg.frame
        )
        rejected = [e for e in events if e.kind == "rejected"]
        if rejected:
            self._plan_log.warn("rejected", f"plan {msg.plan_id} rejected: {rejected[0].reason}")
        elif msg.points:
            log.info("plan %d accepted: %d points", msg.plan_id, len(msg.points))
        else:
            log.info("plan %d (empty) accepted: cancels %d plan(s)", msg.plan_id, len(events))
        out = self._events(events)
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
        """Reply to a pose query: the dead-reckoned pose in the map frame."""
        t, x, y, th = self.nav.pose_map()
        return Pose(t=t, x=x, y=y, theta=th, frame="map")


# --- configuration from scenario and CLI --------------------------------------------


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
        "--goal-clearance",
        type=float,
        metavar="M",
        help="move blocked goals this far clear of sensed obstacles [m]; 0 = off",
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
        "--sensor-period", type=float, default=0.1, help="compass/field period [s sim time]"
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
    add_bus_args(p)
    return p


def configure(args: argparse.Namespace) -> dict[str, Any]:
    """RadicNode keyword arguments from the CLI (and the scenario it names).

    Raises ValueError (ScenarioError included) naming the file/flag and the field.
    """
    nav: dict[str, Any] = {}
    params: dict[str, Any] = {}
    start = (0.0, 0.0, 0.0)
    if args.scenario:
        from sim.scenario import load_scenario, parse_set_args

        sc = load_scenario(args.scenario, parse_set_args(args.set))
        robot = next((r for r in sc.robots if r.id == args.robot), None)
        if robot is None:
            raise ValueError(f"scenario {sc.path}: no robot with id {args.robot!r}")
        start = robot.start
        params = robot.params.to_dict()
        task = sc.task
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
    cfg = NavConfig()
    eps = nav.get("epsilon", cfg.epsilon)
    if "floating_epsilon" not in nav and eps >= cfg.floating_epsilon:
        nav["floating_epsilon"] = 2.0 * eps  # keep eps' > eps for large eps
    nav_config = replace(cfg, **nav)
    return {
        "robot": args.robot,
        "nav_config": nav_config,
        "geometry": WheelGeometry.from_params(params),
        "start_pose": (float(start[0]), float(start[1]), float(start[2])),
        "node_config": NodeConfig(
            silence_timeout=args.silence_timeout,
            status_period=args.status_period,
            sensor_period=args.sensor_period,
            field_falloff=args.field_falloff,
        ),
        "field_points": tuple(args.field),
    }


# --- process -------------------------------------------------------------------------


def node_spec(node: RadicNode) -> NodeSpec:
    """The mediator as data: what it reads, writes and serves, and its safe output (a stop)."""
    r = node.robot

    async def start(bus: Bus) -> Out:
        node.listening = bus.matched
        log.info(
            "ready: robot %s, start %s, %s",
            r,
            node.nav.adapter.start_pose,
            node.nav.config.to_dict(),
        )
        return []

    return NodeSpec(
        name="radic",
        robot=r,
        inputs=[
            # F3, one command out per command in: a bounded window rather than latest-only,
            # so a momentary stall delays commands instead of skipping them (drops counted).
            Input(keys.reactive_cmd_vel(r), CmdVel, node.on_reactive, DropOldest(64)),
            Input(keys.encoders(r), Encoders, node.on_encoders, DropOldest(64)),
            Input(keys.plan(r), Plan, node.on_plan, Fifo(), on_invalid=node.on_bad_plan),
            Input(keys.scan(r), Scan, node.on_scan, Latest()),
            Input(keys.sonar(r), Sonar, node.on_sonar, Latest()),
        ],
        outputs=[
            Output(node.k_cmd, CmdVel),
            Output(node.k_status, RadicStatus),
            Output(node.k_events, RadicEvent),
            Output(node.k_compass, Compass),
            Output(node.k_field, FieldStrength),
        ],
        queryables=[Queryable(keys.pose(r), Pose, node.pose)],
        safe=node.stop,
        inline=True,
        start=start,
        stop=lambda: log.info("stopping after %d commands, %d stops", node.commands, node.stops),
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
