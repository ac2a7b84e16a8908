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
  progress events shaped as RADIC's on ``robot/<id>/baseline/events``: reached, skipped,
  and the plan lifecycle: every plan or goal it takes ends in exactly one of done,
  superseded (replaced by a newer one) or cancelled (by an empty plan, which stops the
  robot and gets no event itself); one with a point outside the map (or an unknown
  place) is rejected with a reason naming it, and the current plan stays. A goal (a
  place, x, y, or points) gets the plan id after the highest seen.

With ``RADIC_CHECKPOINT_DIR`` set (``run_all.py`` sets it), it keeps
``baseline-<robot>.ckpt`` there (atomic JSON): its pose estimate with the encoder ticks it
belongs to (every 0.5 s of sim time) and its plan with the index of the next goal (at
every plan or progress change, before the events go out). Restarted, it resumes: the
localizer starts around that pose advanced by the ticks counted since, and the plan goes
on at the first goal not reached, so no point is reported twice or skipped. A file that
cannot be used is reported (file and field) and ignored.

It waits for a plan or goal message (``run_all.py --mode baseline`` sends the scenario's
task as a plan, as it does for RADIC); with ``--task`` it instead starts the scenario's own
task (its points, or its goal) on the first scan, so ``sim`` + this node run a scenario
alone. Every parameter is
settable with ``--param NAME=VALUE`` using carmen.ini's name (``navigator_goal_size=0.3``,
``localize_num_particles=500``, ``robot_max_r_vel=0.8``); ``--print-config`` shows them.
Bad input (a message that fails to decode, an unknown place) is logged (rate-limited),
counted and skipped; it never stops the process.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import math
import sys
from collections.abc import Mapping, Sequence
from typing import Any

from components.baseline.core import BaselineCore, map_with_walls
from components.baseline.mcl import MCLConfig
from components.baseline.navigator import NavigatorConfig, RobotConfig
from components.grid import OccupancyGrid
from protocol import keys
from protocol.bus import Bus, Fifo, Latest, RateLimitedLog
from protocol.durable import (
    CheckpointError,
    CheckpointFile,
    checkpoint_file,
    fingerprint,
)
from protocol.messages import CmdVel, Encoders, Goal, Message, Plan, Pose, RadicEvent, Scan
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


def task_points(scenario: Any, robot: str | None = None) -> list[tuple[float, float]] | None:
    """The goals of ``robot``'s task (the scenario's, or the robot's own in a fleet): its
    points, else its goal (a place or (x, y))."""
    task = scenario.task_for(robot) if robot is not None else scenario.task
    if task.points:
        return [tuple(p) for p in task.points]
    if isinstance(task.goal, str):
        return [tuple(scenario.world.places[task.goal])]
    if task.goal is not None:
        return [tuple(task.goal)]
    return None


CHECKPOINT_FORMAT = "radic-baseline-checkpoint/1"

CHECKPOINT_PERIOD = 0.5
"""Sim seconds between checkpoints of the pose alone (a plan or progress change writes
one at once)."""

LABEL_CHARS = 60
"""Longest part of a place name quoted in a log line or event (a goal may name 100 kB)."""


def _label(place: str) -> str:
    if len(place) <= LABEL_CHARS:
        return repr(place)
    return f"{place[:LABEL_CHARS]!r}... ({len(place)} characters)"


class BaselineNode:
    """The baseline's handlers: decoded messages in, core calls, what to publish out
    (``on_*`` return ``[(key, message), ...]``). Its only I/O is the checkpoint file it is
    given, written before the handler's output goes out.

    Plan lifecycle, as RADIC's: every plan (or goal) it takes ends in exactly one of
    ``done``, ``superseded`` (a newer plan or goal replaced it) or ``cancelled`` (an empty
    plan: the robot stops); a plan or goal it refuses (a point outside the map, an unknown
    place) gets ``rejected`` with the reason, and the current plan stays. The empty plan
    itself gets no event.
    """

    def __init__(
        self,
        core: BaselineCore,
        robot: str,
        scenario: Any,
        *,
        use_task: bool = True,
        checkpoint: CheckpointFile | None = None,
    ) -> None:
        """``core`` the navigator; ``robot`` id; the ``scenario`` (places, task, map
        bounds); ``use_task`` starts the scenario's own task on the first scan;
        ``checkpoint``: the state file to resume from (if it exists) and keep up to date."""
        self.core = core
        self.robot = robot
        self.scenario = scenario
        self.bounds = tuple(float(v) for v in scenario.world.bounds)
        self.pending_task = task_points(scenario, robot) if use_task else None
        self.bad_goals = 0
        self.last_id = 0  # the highest plan id seen or given to a goal
        self.k_cmd = keys.cmd_vel(robot)
        self.k_pose = keys.baseline_pose(robot)
        self.k_events = keys.nav_events(robot)
        self._log = RateLimitedLog(log)
        self.checkpoint = checkpoint
        self.restored = False
        self._saved_t = -math.inf
        plan_map = core.planner
        # The map a checkpoint must have been written under (a reused directory).
        self.fingerprint = fingerprint(
            list(self.bounds),
            plan_map.resolution,
            list(plan_map.origin),
            plan_map.static.shape,
            plan_map.static.tobytes(),
        )
        if checkpoint is not None:
            self._restore()

    # ------------------------------------------------------------------ helpers
    def _outside(self, points: Sequence[Sequence[float]]) -> str:
        """Why a plan cannot be taken (a point outside the map), or ""."""
        xmin, ymin, xmax, ymax = self.bounds
        for i, (x, y) in enumerate(points):
            if not (xmin <= x <= xmax and ymin <= y <= ymax):
                return (
                    f"point {i} ({x:.3f}, {y:.3f}) is outside the map "
                    f"[{xmin:g}, {ymin:g}, {xmax:g}, {ymax:g}]"
                )
        return ""

    def _event(self, t: float, plan_id: int, kind: str, reason: str = "") -> tuple[str, Message]:
        return (self.k_events, RadicEvent(t=t, plan_id=plan_id, kind=kind, reason=reason))

    def _reject(self, t: float, plan_id: int, what: str, reason: str) -> Out:
        self.bad_goals += 1
        self._log.warn(f"rejected/{what}", f"{NAME}: {what} {plan_id} rejected: {reason}")
        return [self._event(t, plan_id, "rejected", reason)]

    def _end_current(self, t: float, kind: str, reason: str) -> Out:
        """``kind`` (superseded or cancelled) for the plan being pursued, if any."""
        if not self.core.active:
            return []
        log.info("%s: plan %d %s (%s)", NAME, self.core.plan_id, kind, reason)
        return [self._event(t, self.core.plan_id, kind, reason)]

    def _take(
        self, t: float, points: Sequence[tuple[float, float]], plan_id: int, speed: float | None
    ) -> Out:
        """Pursue ``points`` as plan ``plan_id``; the current plan is superseded."""
        out = self._end_current(t, "superseded", f"superseded by plan {plan_id}")
        self.pending_task = None
        self.last_id = max(self.last_id, plan_id)
        self.core.set_plan(t, points, plan_id=plan_id, speed=speed)
        log.info("%s: plan %d, %d point(s)", NAME, plan_id, len(points))
        self._save(t)
        return out

    # ------------------------------------------------------------------ inputs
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
        # Progress is written at once (before its events go out: a restart never reports
        # a point twice); the pose alone at most every CHECKPOINT_PERIOD of sim time.
        if out.events or msg.t - self._saved_t >= CHECKPOINT_PERIOD or msg.t < self._saved_t:
            self._save(msg.t)
        return outs

    def on_plan(self, msg: Plan) -> Out:
        """A plan's points become successive goals (the current plan is superseded); an
        empty plan cancels the current one and stops the robot; a plan with a point
        outside the map is rejected and the current plan stays."""
        self.last_id = max(self.last_id, msg.plan_id)
        reason = self._outside(msg.points)
        if not reason and msg.speed is not None and msg.speed <= 0.0:
            reason = f"plan speed {msg.speed} m/s is not positive"
        if reason:
            return self._reject(msg.t, msg.plan_id, "plan", reason)
        if msg.points:
            return self._take(msg.t, msg.points, msg.plan_id, msg.speed)
        out = self._end_current(msg.t, "cancelled", f"cancelled by plan {msg.plan_id}")
        self.pending_task = None
        self.core.cancel(msg.t, msg.plan_id)
        log.info("%s: plan %d (empty): stopped", NAME, msg.plan_id)
        self._save(msg.t)
        out.append((self.k_cmd, CmdVel(t=msg.t, v=0.0, w=0.0)))
        return out

    def on_goal(self, msg: Goal) -> Out:
        """One goal: a named place of the scenario, x, y, or points to pass in order; it
        gets the next plan id and replaces the current plan. An unknown place or a point
        outside the map is rejected under that id; the current plan stays."""
        plan_id = self.last_id + 1
        self.last_id = plan_id
        points: list[tuple[float, float]]
        if msg.points is not None:
            points = [(float(x), float(y)) for x, y in msg.points]
            if not points:
                return self._reject(msg.t, plan_id, "goal", "the goal has no points")
        elif msg.place is not None:
            places = self.scenario.world.places
            if msg.place not in places:
                known = ", ".join(sorted(places)) or "none"
                return self._reject(
                    msg.t, plan_id, "goal", f"unknown place {_label(msg.place)} (known: {known})"
                )
            px, py = places[msg.place]
            points = [(float(px), float(py))]
        else:
            points = [(float(msg.x), float(msg.y))]  # type: ignore[arg-type]
        reason = self._outside(points)
        if reason:
            return self._reject(msg.t, plan_id, "goal", reason)
        return self._take(msg.t, points, plan_id, msg.speed)

    def stop(self, t: float) -> Out:
        """The safe output: a stop at sim time t [s]."""
        return [(self.k_cmd, CmdVel(t=t, v=0.0, w=0.0))]

    # ------------------------------------------------------------------ checkpoint
    def checkpoint_state(self, t: float) -> dict[str, Any]:
        """What a restarted baseline needs (plain JSON data): the pose estimate with the
        encoder ticks it belongs to, and the plan with the index of its next goal."""
        core, nav = self.core, self.core.navigator
        plan = None
        if nav.goals:
            plan = {
                "plan_id": core.plan_id,
                "points": [list(p) for p in nav.goals],
                "index": nav.index,
                "speed": core.plan_speed,
                "goal_since": nav.goal_since,
            }
        return {
            "format": CHECKPOINT_FORMAT,
            "robot": self.robot,
            "fingerprint": self.fingerprint,
            "t": t,
            "pose": list(core.pose),
            "ticks": None if core.pose_ticks is None else list(core.pose_ticks),
            "plan": plan,
            "last_id": self.last_id,
        }

    def _save(self, t: float) -> None:
        if self.checkpoint is None:
            return
        self._saved_t = t
        try:
            self.checkpoint.save(self.checkpoint_state(t))
        except (OSError, ValueError) as exc:
            self._log.warn("checkpoint", f"cannot write checkpoint {self.checkpoint.path}: {exc}")

    def _restore(self) -> None:
        assert self.checkpoint is not None
        try:
            data = self.checkpoint.load()
            if data is None:
                return
            self._apply(data, str(self.checkpoint.path))
        except CheckpointError as exc:
            log.error("%s; ignoring it", exc)
            return
        self.restored = True
        nav = self.core.navigator
        log.info(
            "%s: resumed from %s: pose (%.2f, %.2f, %.2f), plan %d at goal %d of %d",
            NAME,
            self.checkpoint.path,
            *self.core.pose,
            self.core.plan_id,
            nav.index,
            len(nav.goals),
        )

    def _apply(self, data: Mapping[str, Any], path: str) -> None:
        """Resume from checkpoint ``data``; CheckpointError naming ``path`` and the field
        (nothing is changed then)."""

        def bad(name: str, why: str) -> CheckpointError:
            return CheckpointError(f"checkpoint {path}: field {name!r}: {why}")

        def shown(v: Any) -> str:
            text = repr(v)
            return text if len(text) <= LABEL_CHARS else text[:LABEL_CHARS] + "..."

        def number(name: str, v: Any) -> float:
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise bad(name, f"expected a finite number, got {shown(v)}")
            return float(v)

        def integer(name: str, v: Any, low: int | None = 0) -> int:
            if isinstance(v, bool) or not isinstance(v, int) or (low is not None and v < low):
                raise bad(
                    name,
                    f"expected an integer{'' if low is None else f' >= {low}'}, got {shown(v)}",
                )
            return v

        def pair(name: str, v: Any) -> list[Any]:
            if not isinstance(v, list) or len(v) != 2:
                raise bad(name, f"expected a pair, got {shown(v)}")
            return v

        if data.get("format") != CHECKPOINT_FORMAT:
            raise bad("format", f"expected {CHECKPOINT_FORMAT!r}, got {shown(data.get('format'))}")
        if data.get("robot") != self.robot:
            raise bad(
                "robot", f"the file is for robot {shown(data.get('robot'))}, not {self.robot!r}"
            )
        if data.get("fingerprint") != self.fingerprint:
            raise bad(
                "fingerprint",
                f"written under another map ({shown(data.get('fingerprint'))}, this one is "
                f"{self.fingerprint!r})",
            )
        t = number("t", data.get("t"))
        raw_pose = data.get("pose")
        if not isinstance(raw_pose, list) or len(raw_pose) != 3:
            raise bad("pose", f"expected [x, y, theta], got {shown(raw_pose)}")
        pose = tuple(number(f"pose[{i}]", v) for i, v in enumerate(raw_pose))
        if self._outside([pose[:2]]):
            raise bad("pose", f"({pose[0]:.3f}, {pose[1]:.3f}) is outside the map")
        raw_ticks = data.get("ticks")
        ticks = None
        if raw_ticks is not None:
            left, right = pair("ticks", raw_ticks)
            ticks = (integer("ticks[0]", left, None), integer("ticks[1]", right, None))
        last_id = integer("last_id", data.get("last_id"), None)
        plan = data.get("plan")
        resume: dict[str, Any] | None = None
        if plan is not None:
            if not isinstance(plan, dict):
                raise bad("plan", f"expected an object or null, got {shown(plan)}")
            plan_id = integer("plan.plan_id", plan.get("plan_id"), None)
            raw = plan.get("points")
            if not isinstance(raw, list) or not raw:
                raise bad("plan.points", "expected a non-empty list of [x, y]")
            points = []
            for i, p in enumerate(raw):
                x, y = pair(f"plan.points[{i}]", p)
                points.append((number(f"plan.points[{i}]", x), number(f"plan.points[{i}]", y)))
            reason = self._outside(points)
            if reason:
                raise bad("plan.points", reason)
            index = integer("plan.index", plan.get("index"))
            if index > len(points):
                raise bad("plan.index", f"{index} is beyond the plan's {len(points)} points")
            speed = plan.get("speed")
            if speed is not None and number("plan.speed", speed) <= 0:
                raise bad("plan.speed", f"must be > 0 [m/s] or null, got {shown(speed)}")
            since = plan.get("goal_since")
            resume = {
                "points": points,
                "plan_id": plan_id,
                "index": index,
                "speed": speed,
                "goal_since": None if since is None else number("plan.goal_since", since),
            }
        self.core.resume_pose(pose, ticks)
        if resume is not None:
            self.core.resume_plan(t, resume.pop("points"), **resume)
            self.pending_task = None  # the task was started before the restart
        self.last_id = max(last_id, self.core.plan_id)
        self._saved_t = t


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
    return node_spec(node_from_args(args, scenario, core))


async def main(bus: Bus, args: argparse.Namespace) -> None:
    """Run the baseline on ``bus`` until cancelled: one cycle per laser scan."""
    prepared = getattr(args, "prepared", None)
    scenario, core = prepared if prepared is not None else prepare(args)
    await run_spec(bus, node_spec(node_from_args(args, scenario, core)))


def node_from_args(args: argparse.Namespace, scenario: Any, core: BaselineCore) -> BaselineNode:
    """The node for the command line; it resumes from ``$RADIC_CHECKPOINT_DIR`` when set."""
    return BaselineNode(
        core=core,
        robot=args.robot,
        scenario=scenario,
        use_task=args.task,
        checkpoint=checkpoint_file(COMPONENT, args.robot),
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
