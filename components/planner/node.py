"""The deliberative layer's process: goals in, plans (sequences of grid cells) out.

``python -m components.planner --scenario office`` loads the scenario's map (known
obstacles and bounds, inflated by the robot radius plus ``--clearance``) and named places,
and then, for every goal on ``robot/<id>/goal`` (FIFO, one at a time):

1. asks for the robot's position with the pose query (``robot/<id>/pose``, served by RADIC:
   §4.4 "informing ThoughtTreasure of the updated robot position on request"); with no
   answer within ``--pose-timeout`` seconds it uses the scenario's start pose and says so;
2. plans with 8-connected A* (:mod:`components.planner.core`);
3. publishes the ``Plan`` on ``robot/<id>/plan`` and a ``PlannerEvent`` on
   ``robot/<id>/planner/events``: ``planned`` with the plan id, or ``failed`` with the
   reason (``unknown_place``, ``outside_map``, ``in_obstacle``, ``start_blocked``,
   ``unreachable``: the codes of :class:`components.planner.core.PlanError`). Nothing crashes
   on a bad goal.

With ``--replan-on skipped,done`` it also listens to ``robot/<id>/radic/events`` and plans
again from the current pose to the same goal when a point of its current plan is skipped,
or when the plan is done but the robot is still farther than ``--replan-tolerance`` from
the goal (at most ``--max-replans`` times per goal).

Fixed-points mode (``--fixed`` for the scenario's task points, or ``--points
"x1,y1;x2,y2"``) sends the given points as the plan instead: once RADIC is alive (or after
``--fixed-wait`` seconds), and again on every goal or replan event (the paper's geometric
trajectories, §5.1-5.2).

``python -m components.planner goto kitchen`` / ``goto 2.0 1.5`` publishes one goal, waits
for the planner's event and prints it (exit status 0 planned, 1 failed or no answer).

:class:`PlannerNode` is the logic as ``on_goal`` / ``on_event`` returning ``[(key,
message)]``, so tests drive it without a bus; :func:`main` wires it to one.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from components.planner.core import GridPlanner, PlanError, PlannerConfig, PlannerConfigError
from protocol import keys
from protocol.bus import Bus, Fifo, Latest
from protocol.messages import Clock, Goal, Plan, PlannerEvent, Pose, RadicEvent
from protocol.node import Input, NodeSpec, Out, Output, add_bus_args, run_node, run_spec, serve

log = logging.getLogger("components.planner")

COMPONENT = "planner"
"""Liveliness name of this process (``@alive/planner/<id>``)."""

REPLAN_KINDS = ("skipped", "done")

Point = tuple[float, float]


@dataclass(frozen=True)
class NodeConfig:
    """Process settings: ``replan_on`` RADIC event kinds; ``max_replans`` per goal;
    ``replan_tolerance`` [m] within which a done plan counts as arrived; ``speed`` [m/s]
    written into plans (None: none)."""

    replan_on: frozenset[str] = frozenset()
    max_replans: int = 3
    replan_tolerance: float = 0.3
    speed: float | None = None


class PlannerNode:
    """The planner process's logic, free of I/O: each ``on_*`` returns what to publish."""

    def __init__(
        self,
        *,
        robot: str,
        planner: GridPlanner,
        start_pose: Sequence[float],
        config: NodeConfig | None = None,
        fixed_points: Sequence[Point] | None = None,
    ) -> None:
        """``robot`` id; the grid ``planner``; the scenario's ``start_pose`` (x [m], y [m],
        theta [rad], map frame) used when no pose answers; ``fixed_points`` for
        fixed-points mode (validated against the map)."""
        self.robot = robot
        self.errors = 0  # goals or events whose handling raised (logged, then skipped)
        self.planner = planner
        self.start_pose = (float(start_pose[0]), float(start_pose[1]))
        self.cfg = config or NodeConfig()
        self.fixed = planner.fixed_plan(fixed_points) if fixed_points is not None else None
        self.k_plan = keys.plan(robot)
        self.k_events = keys.planner_events(robot)
        self.plan_id = 0
        self.goal: str | Point | None = None  # the goal of the current plan
        self.replans = 0
        self.failures = 0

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

    def _fixed_out(self, t: float) -> Out:
        assert self.fixed is not None
        pid = self._next_id()
        log.info("plan %d: %d fixed points", pid, len(self.fixed))
        return [
            (self.k_plan, Plan(t=t, plan_id=pid, points=self.fixed, speed=self.cfg.speed)),
            (
                self.k_events,
                PlannerEvent(
                    t=t, kind="planned", plan_id=pid, reason=f"{len(self.fixed)} fixed points"
                ),
            ),
        ]

    def _plan_out(self, t: float, goal: str | Point, pose: Pose | None, why: str) -> Out:
        start, source = self.position(pose)
        label = goal if isinstance(goal, str) else f"({goal[0]:.2f}, {goal[1]:.2f})"
        try:
            res = self.planner.plan(start, goal)
        except PlanError as exc:
            self.failures += 1
            log.warning("goal %s from (%.2f, %.2f): %s", label, *start, exc)
            return [
                (
                    self.k_events,
                    PlannerEvent(t=t, kind="failed", plan_id=None, reason=f"{exc.reason}: {exc}"),
                )
            ]
        pid = self._next_id()
        self.goal = goal
        detail = (
            f"{why} {label}: {len(res.points)} points ({len(res.cells)} cells), "
            f"{res.cost:.2f} m from ({start[0]:.2f}, {start[1]:.2f}) [{source}]"
        )
        if res.start_snapped:
            detail += ", start moved out of the inflated map"
        log.info("plan %d: %s", pid, detail)
        return [
            (self.k_plan, Plan(t=t, plan_id=pid, points=res.points, speed=self.cfg.speed)),
            (self.k_events, PlannerEvent(t=t, kind="planned", plan_id=pid, reason=detail)),
        ]

    # -- inputs
    def on_goal(self, goal: Goal, pose: Pose | None) -> Out:
        """A goal (place or x, y) and the pose reply (None if none came) -> plan + event."""
        t = max(goal.t, pose.t) if pose is not None else goal.t
        self.replans = 0
        if self.fixed is not None:
            log.info(
                "fixed-points mode: goal %s ignored, sending the fixed plan",
                goal.place or (goal.x, goal.y),
            )
            return self._fixed_out(t)
        target: str | Point = goal.place if goal.place is not None else (goal.x, goal.y)
        return self._plan_out(t, target, pose, "goal")

    def wants_replan(self, event: RadicEvent) -> bool:
        """Whether a RADIC event on the current plan calls for a replan (before the pose)."""
        return (
            event.kind in self.cfg.replan_on
            and event.plan_id == self.plan_id
            and (self.goal is not None or self.fixed is not None)
            and self.replans < self.cfg.max_replans
        )

    def on_event(self, event: RadicEvent, pose: Pose | None) -> Out:
        """A RADIC event (and the pose reply) -> a new plan if configured and needed."""
        if not self.wants_replan(event):
            return []
        t = max(event.t, pose.t) if pose is not None else event.t
        if self.fixed is not None:
            self.replans += 1
            return self._fixed_out(t)
        assert self.goal is not None
        if event.kind == "done":
            (x, y), _ = self.position(pose)
            gx, gy = self.planner.resolve(self.goal)
            if math.hypot(gx - x, gy - y) <= self.cfg.replan_tolerance:
                log.info("plan %d done at the goal; no replan", event.plan_id)
                self.goal = None
                return []
        self.replans += 1
        return self._plan_out(t, self.goal, pose, f"replan {self.replans} ({event.kind}) to")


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
        "--replan-tolerance",
        type=float,
        default=0.3,
        metavar="M",
        help="a done plan this close to the goal needs no replan [m] (default: %(default)s)",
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
            start_snap=args.start_snap,
        )
    except PlannerConfigError as exc:
        raise ValueError(f"planner parameter {exc}") from None
    if args.speed is not None and not (math.isfinite(args.speed) and args.speed >= 0):
        raise ValueError(f"--speed must be >= 0 m/s (0 = no limit), got {args.speed}")
    speed = sc.task.speed if args.speed is None else (args.speed if args.speed > 0 else None)
    for flag in ("pose_timeout", "max_replans", "replan_tolerance", "fixed_wait"):
        value = getattr(args, flag, 0)
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(
                f"--{flag.replace('_', '-')} must be a finite number >= 0, got {value}"
            )
    fixed: tuple[Point, ...] | None = None
    if args.points is not None:
        fixed = args.points
    elif args.fixed:
        if not sc.task.points:
            raise ValueError(f"scenario {sc.path}: field 'task.points': --fixed needs plan points")
        fixed = tuple(sc.task.points)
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
        ),
        "fixed_points": fixed,
    }


def node_spec(
    node: PlannerNode, *, pose_timeout: float = 1.0, fixed_wait: float = 10.0
) -> NodeSpec:
    """The planner as data: goals (and RADIC's events, to replan) in, plans and its events
    out. Its handlers await the pose query, so they run on the loop, one at a time.
    ``pose_timeout`` [s] bounds the pose query; in fixed-points mode the plan goes out once
    RADIC is alive, or after ``fixed_wait`` [s]."""
    robot = node.robot

    async def ask_pose(bus: Bus) -> Pose | None:
        try:
            return await bus.request(keys.pose(robot), Pose, timeout=pose_timeout)
        except Exception:  # a transport problem is the same as no answer
            log.exception("pose query failed")
            return None

    async def on_goal(goal: Goal, bus: Bus) -> Out:
        return node.on_goal(goal, await ask_pose(bus))

    async def on_event(event: RadicEvent, bus: Bus) -> Out:
        if not node.wants_replan(event):
            return []
        return node.on_event(event, await ask_pose(bus))

    async def start(bus: Bus) -> Out:
        grid = node.planner.grid
        log.info(
            "ready: robot %s, map %dx%d cells of %.2f m (inflated %.2f m, %.0f%% blocked), "
            "places: %s%s",
            robot,
            grid.nx,
            grid.ny,
            grid.resolution,
            grid.inflation,
            100 * grid.occupied_fraction(),
            ", ".join(sorted(node.planner.places)) or "none",
            ", fixed-points mode" if node.fixed is not None else "",
        )
        if node.fixed is None:
            return []
        try:
            await bus.wait_alive([("radic", robot)], timeout=fixed_wait)
        except TimeoutError:
            log.info("RADIC not alive after %.1f s; sending the fixed plan anyway", fixed_wait)
        return node._fixed_out(await _sim_time(bus))

    inputs: list[Input[Any]] = [Input(keys.goal(robot), Goal, on_goal, Fifo(), on_loop=True)]
    if node.cfg.replan_on:
        inputs.append(Input(keys.radic_events(robot), RadicEvent, on_event, Fifo(), on_loop=True))
    return NodeSpec(
        name=COMPONENT,
        robot=robot,
        inputs=inputs,
        outputs=[Output(node.k_plan, Plan), Output(node.k_events, PlannerEvent)],
        queries=[keys.pose(robot)],
        start=start,
        stop=lambda: log.info("stopping: %d plans, %d failed goals", node.plan_id, node.failures),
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
