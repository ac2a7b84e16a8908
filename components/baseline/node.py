"""The CARMEN-style baseline process: ``python -m components.baseline --scenario square``.

A thin node around :class:`components.baseline.core.BaselineCore` (Monte Carlo
localization + conventional grid navigator + P-D follower with a laser collision stop,
after CARMEN's localize, navigator and robot modules). It

* loads the scenario (``--set`` overrides as the simulator takes them) and builds its map
  from the *known* obstacles only, with the world's bounds as walls (the §5.3 unknown box
  is left out: the navigator must find it with its laser);
* starts the localizer's particles in a small spread around the robot's start pose;
* reads ``robot/<id>/encoders`` (odometry), ``robot/<id>/scan`` (each scan runs one
  localize/navigate/follow cycle: 10 Hz), ``robot/<id>/plan`` (a plan's points become
  successive goals) and ``robot/<id>/goal`` (one goal, a place name or x, y);
* publishes ``robot/<id>/cmd_vel``, its pose estimate on ``robot/<id>/baseline/pose`` and
  progress events (reached / skipped / done, shaped as RADIC's) on
  ``robot/<id>/baseline/events``.

It waits for a plan or goal message (``run_all.py --mode baseline`` sends the scenario's
task as a plan, as it does for RADIC); with ``--task`` it instead starts the scenario's own
task (its points, or its goal) on the first scan, so ``sim`` + this node run a scenario
alone. Every parameter is
settable with ``--param NAME=VALUE`` using carmen.ini's name (``navigator_goal_size=0.3``,
``localize_num_particles=500``, ``robot_max_r_vel=0.8``); ``--print-config`` shows them.
Bad input (a message that fails to decode, an unknown place) is logged, counted and
skipped; it never stops the process.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import math
import sys
from typing import Any

from components.baseline.core import BaselineCore, map_with_walls
from components.baseline.mcl import MCLConfig
from components.baseline.navigator import NavigatorConfig, RobotConfig
from components.grid import OccupancyGrid
from protocol import keys
from protocol.bus import Bus, Fifo, Latest
from protocol.messages import CmdVel, Encoders, Goal, Plan, Pose, RadicEvent, Scan
from protocol.node import Input, NodeSpec, Out, Output, add_bus_args, run_spec, serve

COMPONENT = "baseline"
NAME = "CARMEN-style baseline"

log = logging.getLogger("components.baseline")

# carmen.ini prefix -> config class; a field's carmen.ini name is prefix + field name,
# except for the few listed in _ALIASES.
_PREFIXES: tuple[tuple[str, type], ...] = (
    ("localize_", MCLConfig),
    ("navigator_", NavigatorConfig),
    ("robot_", RobotConfig),
)
_ALIASES: dict[tuple[type, str], str] = {
    (MCLConfig, "laser_offset"): "robot_frontlaser_offset",
    (NavigatorConfig, "robot_width"): "robot_width",  # the navigator reads robot_width too
}


def _parameter_table() -> dict[str, list[tuple[type, str]]]:
    """carmen.ini name -> the config fields it sets."""
    table: dict[str, list[tuple[type, str]]] = {}
    for prefix, cls in _PREFIXES:
        for f in dataclasses.fields(cls):
            name = _ALIASES.get((cls, f.name), prefix + f.name)
            table.setdefault(name, []).append((cls, f.name))
    return table


def _parse_value(text: str, current: Any) -> Any:
    if isinstance(current, bool):
        low = text.strip().lower()
        if low in ("on", "true", "1", "yes"):
            return True
        if low in ("off", "false", "0", "no"):
            return False
        raise ValueError(f"expected on/off, got {text!r}")
    if isinstance(current, int):
        return int(text)
    return float(text)


def build_configs(
    params: list[str], *, robot_diameter: float | None = None
) -> tuple[MCLConfig, NavigatorConfig, RobotConfig]:
    """Configs from carmen.ini-named ``NAME=VALUE`` overrides (ValueError names the bad one).

    ``robot_diameter`` [m], the simulated body's, sets robot_width and robot_length unless
    they are given explicitly.
    """
    table = _parameter_table()
    data: dict[type, dict[str, Any]] = {cls: {} for _, cls in _PREFIXES}
    if robot_diameter is not None:
        data[NavigatorConfig]["robot_width"] = robot_diameter
        data[RobotConfig]["width"] = robot_diameter
        data[RobotConfig]["length"] = robot_diameter
    defaults = {cls: cls() for _, cls in _PREFIXES}
    for item in params:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep:
            raise ValueError(f"--param {item!r}: expected NAME=VALUE")
        if name not in table:
            raise ValueError(f"--param {name}: unknown parameter (known: {', '.join(table)})")
        for cls, fld in table[name]:
            try:
                data[cls][fld] = _parse_value(text, getattr(defaults[cls], fld))
            except ValueError as exc:
                raise ValueError(f"--param {name}: {exc}") from None
    try:
        return (
            MCLConfig.from_dict(data[MCLConfig]),
            NavigatorConfig.from_dict(data[NavigatorConfig]),
            RobotConfig.from_dict(data[RobotConfig]),
        )
    except (TypeError, ValueError) as exc:
        raise ValueError(f"--param: {exc}") from None


def carmen_names() -> list[str]:
    """Every settable parameter, by its carmen.ini name."""
    return list(_parameter_table())


def config_dict(mcl: MCLConfig, nav: NavigatorConfig, robot: RobotConfig) -> dict[str, Any]:
    """All parameters keyed by carmen.ini name."""
    cfgs = {MCLConfig: mcl, NavigatorConfig: nav, RobotConfig: robot}
    return {
        name: getattr(cfgs[targets[-1][0]], targets[-1][1])
        for name, targets in _parameter_table().items()
    }


def build_core(scenario: Any, robot_id: str, args: argparse.Namespace) -> BaselineCore:
    """The core for one robot of a loaded scenario (known obstacles only)."""
    spec = scenario.robot(robot_id)
    params = spec.params
    mcl, nav, robot = build_configs(args.param, robot_diameter=2.0 * params.radius)
    grid = OccupancyGrid.from_world(scenario.world, resolution=args.resolution)
    occ, origin = map_with_walls(grid.occupied, grid.resolution, grid.origin)
    task = scenario.task
    return BaselineCore(
        occupied=occ,
        resolution=grid.resolution,
        origin=origin,
        start=spec.start,
        wheel_diameter=params.wheel_diameter,
        wheel_base=params.wheel_base,
        counts_per_rev=params.counts_per_rev,
        gear_ratio=params.gear_ratio,
        speed=task.speed,
        goal_timeout=task.goal_timeout,
        mcl=mcl,
        navigator=nav,
        robot=robot,
        init_std_xy=args.init_spread,
        init_std_theta=args.init_spread_theta,
        seed=scenario.seed,
    )


def task_points(scenario: Any) -> list[tuple[float, float]] | None:
    """The scenario task's goals: its points, else its goal (a place or (x, y))."""
    task = scenario.task
    if task.points:
        return [tuple(p) for p in task.points]
    if isinstance(task.goal, str):
        return [tuple(scenario.world.places[task.goal])]
    if task.goal is not None:
        return [tuple(task.goal)]
    return None


class BaselineNode:
    """The baseline's handlers, free of I/O: decoded messages in, core calls, what to
    publish out (``on_*`` return ``[(key, message), ...]``)."""

    def __init__(
        self, core: BaselineCore, robot: str, scenario: Any, *, use_task: bool = True
    ) -> None:
        """``core`` the navigator; ``robot`` id; the ``scenario`` (places, task);
        ``use_task`` starts the scenario's own task on the first scan."""
        self.core = core
        self.robot = robot
        self.scenario = scenario
        self.pending_task = task_points(scenario) if use_task else None
        self.bad_goals = 0
        self.k_cmd = keys.cmd_vel(robot)
        self.k_pose = keys.baseline_pose(robot)
        self.k_events = keys.nav_events(robot)

    def on_encoders(self, msg: Encoders) -> Out:
        """Odometry for the localizer."""
        self.core.on_encoders(msg.t, msg.left, msg.right)
        return []

    def on_scan(self, msg: Scan) -> Out:
        """One cycle: cmd_vel, the pose estimate and events."""
        if self.pending_task is not None:
            self.core.set_plan(msg.t, self.pending_task, plan_id=0)
            log.info("%s: scenario task, %d goal(s)", NAME, len(self.pending_task))
            self.pending_task = None
        out = self.core.on_scan(
            msg.t, msg.angle_min, msg.angle_increment, msg.range_max, msg.ranges
        )
        x, y, th = out.pose
        outs: Out = [
            (self.k_cmd, CmdVel(t=msg.t, v=out.v, w=out.w)),
            (self.k_pose, Pose(t=msg.t, x=x, y=y, theta=th, frame="map")),
        ]
        for ev in out.events:
            outs.append(
                (
                    self.k_events,
                    RadicEvent(
                        t=ev.t,
                        plan_id=out.plan_id,
                        kind=ev.kind.value,
                        index=ev.index,
                        reason=ev.reason,
                    ),
                )
            )
            log.info("%s: %s %s", NAME, ev.kind.value, "" if ev.index is None else ev.index)
        return outs

    def on_plan(self, msg: Plan) -> Out:
        """A plan's points become successive goals; an empty or zero-speed plan is rejected."""
        reason = ""
        if not msg.points:
            reason = "plan has no points"
        elif msg.speed is not None and msg.speed <= 0.0:
            reason = f"plan speed {msg.speed} m/s is not positive"
        if reason:
            self.bad_goals += 1
            log.warning("%s: plan %d rejected: %s", NAME, msg.plan_id, reason)
            return [
                (
                    self.k_events,
                    RadicEvent(t=msg.t, plan_id=msg.plan_id, kind="rejected", reason=reason),
                )
            ]
        self.pending_task = None
        self.core.set_plan(msg.t, msg.points, plan_id=msg.plan_id, speed=msg.speed)
        log.info("%s: plan %d, %d point(s)", NAME, msg.plan_id, len(msg.points))
        return []

    def on_goal(self, msg: Goal) -> Out:
        """One goal: a named place of the scenario, or x, y."""
        if msg.place is not None:
            places = self.scenario.world.places
            if msg.place not in places:
                self.bad_goals += 1
                log.warning(
                    "%s: goal: unknown place %r (known: %s); ignored",
                    NAME,
                    msg.place,
                    ", ".join(sorted(places)) or "none",
                )
                return []
            point = tuple(places[msg.place])
        else:
            point = (float(msg.x), float(msg.y))
        self.pending_task = None
        self.core.set_plan(msg.t, [point], plan_id=self.core.plan_id + 1)
        return []

    def stop(self, t: float) -> Out:
        """The safe output: a stop at sim time t [s]."""
        return [(self.k_cmd, CmdVel(t=t, v=0.0, w=0.0))]


def node_spec(node: BaselineNode) -> NodeSpec:
    """The baseline as data: encoders and scans (sampled), plans and goals (lossless) in;
    cmd_vel, its pose estimate and its events out; a stop as its safe output."""
    r = node.robot
    core = node.core

    async def start(bus: Bus) -> Out:
        log.info(
            "%s up: robot %s, scenario %s, map %dx%d cells at %.3f m",
            NAME,
            r,
            node.scenario.name,
            core.planner.nx,
            core.planner.ny,
            core.planner.resolution,
        )
        return []

    return NodeSpec(
        name=COMPONENT,
        robot=r,
        inputs=[
            # Encoders are cumulative ticks, so the newest reading carries all the odometry.
            Input(keys.encoders(r), Encoders, node.on_encoders, Latest()),
            Input(keys.scan(r), Scan, node.on_scan, Latest()),
            Input(keys.plan(r), Plan, node.on_plan, Fifo()),
            Input(keys.goal(r), Goal, node.on_goal, Fifo()),
        ],
        outputs=[
            Output(node.k_cmd, CmdVel),
            Output(node.k_pose, Pose),
            Output(node.k_events, RadicEvent),
        ],
        safe=node.stop,
        start=start,
    )


def prepare(args: argparse.Namespace) -> tuple[Any, BaselineCore]:
    """Load the scenario and build the core; raises ValueError naming the bad input."""
    from sim.scenario import load_scenario, parse_set_args

    for flag in ("resolution", "init_spread", "init_spread_theta"):
        value = getattr(args, flag)
        if not math.isfinite(value) or value < 0 or (flag == "resolution" and value == 0):
            raise ValueError(
                f"--{flag.replace('_', '-')} must be a finite number "
                f"{'> 0' if flag == 'resolution' else '>= 0'}, got {value}"
            )
    scenario = load_scenario(args.scenario, parse_set_args(args.set))
    if args.robot not in {r.id for r in scenario.robots}:
        raise ValueError(
            f"--robot {args.robot}: scenario {scenario.name} has robots "
            f"{', '.join(r.id for r in scenario.robots)}"
        )
    return scenario, build_core(scenario, args.robot, args)


def spec_from_args(args: argparse.Namespace) -> NodeSpec:
    """The node spec the command line describes; ValueError (ScenarioError, KeyError) names
    a bad flag or field."""
    prepared = getattr(args, "prepared", None)
    scenario, core = prepared if prepared is not None else prepare(args)
    return node_spec(
        BaselineNode(core=core, robot=args.robot, scenario=scenario, use_task=args.task)
    )


async def main(bus: Bus, args: argparse.Namespace) -> None:
    """Run the baseline on ``bus`` until cancelled: one cycle per laser scan."""
    prepared = getattr(args, "prepared", None)
    scenario, core = prepared if prepared is not None else prepare(args)
    await run_spec(
        bus,
        node_spec(BaselineNode(core=core, robot=args.robot, scenario=scenario, use_task=args.task)),
    )


def build_parser() -> argparse.ArgumentParser:
    """The command line of the CARMEN-style baseline node."""
    p = argparse.ArgumentParser(
        prog="python -m components.baseline",
        description=f"{NAME} navigator (Monte Carlo localization, conventional DP planner with "
        "continuous replanning, P-D trajectory follower with laser collision stop), after "
        "CARMEN's localize/navigator/robot modules and carmen.ini defaults.",
    )
    p.add_argument(
        "--scenario",
        default="square",
        help="scenario name (sim/scenarios/<name>.toml) or path (default: %(default)s)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="scenario override, as the simulator takes them (repeatable)",
    )
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="parameter by its carmen.ini name, e.g. navigator_goal_size=0.3 "
        "(repeatable; see --print-config)",
    )
    p.add_argument(
        "--resolution", type=float, default=0.05, help="map cell size [m] (default: %(default)s)"
    )
    p.add_argument(
        "--init-spread",
        type=float,
        default=0.05,
        help="initial particle spread (std) around the start [m] (default: %(default)s)",
    )
    p.add_argument(
        "--init-spread-theta",
        type=float,
        default=0.03,
        help="initial heading spread (std) [rad] (default: %(default)s)",
    )
    p.add_argument(
        "--task",
        action="store_true",
        help="start the scenario's own task on the first scan instead of waiting "
        "for a plan or goal message",
    )
    p.add_argument(
        "--print-config",
        action="store_true",
        help="print every parameter (carmen.ini names) as JSON and exit",
    )
    add_bus_args(p)
    return p


def cli(argv: list[str] | None = None) -> int:
    """Entry point: parse, then run the node (or print the config)."""
    args = build_parser().parse_args(argv)
    if args.print_config:
        try:
            cfgs = build_configs(args.param)
        except ValueError as exc:
            print(f"{NAME}: {exc}", file=sys.stderr)
            return 2
        print(json.dumps(config_dict(*cfgs), indent=2))
        return 0
    from sim.scenario import ScenarioError

    try:
        spec = spec_from_args(args)
    except (ScenarioError, ValueError, KeyError) as exc:
        print(f"{NAME}: error: {exc}", file=sys.stderr)
        return 2
    return serve(spec, args)
