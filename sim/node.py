"""The simulator process: ``python -m sim --scenario square --rtf 10``.

A thin node around :class:`sim.simulation.Simulation`. It loads the scenario (with ``--set``
overrides), steps the world at ``--rtf`` times real time and publishes, for every robot of
the scenario: ``robot/<id>/encoders`` (10 Hz of sim time), ``robot/<id>/sonar`` and
``robot/<id>/scan`` (10 Hz, if the robot carries them) and ``robot/<id>/truth`` (20 Hz), plus
``sim/clock`` (50 Hz). It answers ``sim/world`` queries and takes each robot's
``robot/<id>/cmd_vel`` (latest only: a stale command is worth nothing to a base).

The wall clock is used here, and only here, to pace the stepping; every message carries the
sim time. A cmd_vel that cannot be decoded (NaN and inf fail the codec) is counted and logged
by the bus; one that decodes but is absurd is rejected by the base with a logged (rate
limited) reason and counted; speeds beyond the robot's limits are clamped. With no valid
command for 0.5 s of sim time a robot stops (its watchdog). When the machine cannot keep up,
the node runs as fast as it can and logs the real-time factor it achieves.
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from protocol import keys
from protocol.bus import Bus, Latest, RateLimitedLog
from protocol.durable import CHECKPOINT_ENV
from protocol.messages import Clock, CmdVel, Encoders, Scan, Sonar, Truth, World
from protocol.node import (
    Input,
    NodeSpec,
    Out,
    Output,
    Queryable,
    Timer,
    add_bus_args,
    run_spec,
    serve,
)
from sim import checkpoint as ckpt
from sim.robot import CommandStatus
from sim.scenario import ScenarioError, list_scenarios, load_scenario, parse_set_args
from sim.simulation import Output as SimOutput
from sim.simulation import Rates, Simulation
from sim.world import DT

COMPONENT = "sim"
REPORT_INTERVAL = 5.0  # wall seconds between real-time-factor checks
MAX_BATCH = 10  # physics steps between yields to the event loop

log = logging.getLogger("sim.node")


def to_message(out: SimOutput) -> tuple[str, Any]:
    """The key and message for one simulation output."""
    d = out.data
    if out.kind == "clock":
        return keys.clock(), Clock(t=out.t)
    rid = out.robot
    assert rid is not None
    if out.kind == "encoders":
        return keys.encoders(rid), Encoders(t=out.t, left=d["left"], right=d["right"])
    if out.kind == "truth":
        return keys.truth(rid), Truth(
            t=out.t, x=d["x"], y=d["y"], theta=d["theta"], collisions=d["collisions"]
        )
    if out.kind == "sonar":
        return keys.sonar(rid), Sonar(
            t=out.t,
            angles=tuple(d["angles"]),
            ranges=tuple(d["ranges"]),
            fov=d["fov"],
            range_min=d["range_min"],
            range_max=d["range_max"],
        )
    if out.kind == "scan":
        return keys.scan(rid), Scan(
            t=out.t,
            angle_min=d["angle_min"],
            angle_increment=d["angle_increment"],
            range_min=d["range_min"],
            range_max=d["range_max"],
            ranges=tuple(d["ranges"]),
        )
    raise ValueError(f"unknown output kind {out.kind!r}")


class SimNode:
    """The simulator process's handlers, free of I/O: commands in, the stepping paced by
    a wall-clock timer (:meth:`tick`), sensor streams out."""

    def __init__(
        self,
        *,
        sim: Simulation,
        rtf: float = 1.0,
        duration: float | None = None,
        report_interval: float = REPORT_INTERVAL,
        checkpoint: Path | None = None,
    ) -> None:
        """sim: the simulation; rtf: real-time factor (> 0); duration [s of sim time] after
        which the node finishes (None: run until stopped); report_interval [s of wall
        time]: how often to check the achieved factor; checkpoint: a file the world's
        state is kept in (:mod:`sim.checkpoint`), resumed from if it exists."""
        if not rtf > 0:
            raise ValueError(f"--rtf must be > 0, got {rtf}")
        self.sim = sim
        self.rtf = rtf
        self.rejected: dict[str, int] = {rid: 0 for rid in sim.robots}
        self.clamped: dict[str, int] = {rid: 0 for rid in sim.robots}
        self._warn = RateLimitedLog(log)
        self.achieved_rtf: float | None = None
        self.report_interval = report_interval
        dt = sim.world.dt
        self._end = None if duration is None else sim.t + duration - 0.5 * dt
        self._wall0: float | None = None
        self._sim0 = sim.t
        self._report_wall = 0.0
        self._report_sim = sim.t
        self.checkpoint = checkpoint
        self.checkpoint_errors = 0
        self.resumed = False
        if checkpoint is not None:
            self._resume(checkpoint)
        self._ckpt_t = sim.t

    def _resume(self, path: Path) -> None:
        try:
            data = ckpt.read(path)
            if data is None:
                return
            ckpt.restore(self.sim, data, str(path))
        except ckpt.CheckpointError as exc:
            self.checkpoint_errors += 1
            log.error("ignoring the checkpoint, starting the scenario afresh: %s", exc)
            return
        self.resumed = True
        self._sim0 = self._report_sim = self.sim.t
        if self._end is not None:
            self._end += self.sim.t
        log.warning("resumed the world from %s at t=%.2f s", path, self.sim.t)

    def _save(self) -> None:
        if self.checkpoint is None or self.sim.t - self._ckpt_t < ckpt.PERIOD_S:
            return
        self._ckpt_t = self.sim.t
        try:
            ckpt.write(self.checkpoint, ckpt.snapshot(self.sim))
        except OSError as exc:
            self.checkpoint_errors += 1
            self._warn.warn("checkpoint", f"cannot write the checkpoint {self.checkpoint}: {exc}")

    def world_message(self, payload: bytes | None = None) -> World:
        """The ``sim/world`` reply: bounds, known and unknown static obstacles, moving ones."""
        w = self.sim.world
        return World(
            t=w.t,
            bounds=w.spec.bounds,
            polygons=w.static_polygons(known=True),
            unknown=w.static_polygons(known=False),
            dynamic=w.dynamic_polygons(),
        )

    def on_cmd_vel(self, rid: str) -> Callable[[CmdVel], Out]:
        """The handler of robot ``rid``'s cmd_vel: the base takes it at the next step."""

        def handle(msg: CmdVel) -> Out:
            result = self.sim.command(rid, msg.v, msg.w)
            if result.status is CommandStatus.REJECTED:
                self.rejected[rid] += 1
                self._warn.warn(
                    f"reject/{rid}",
                    f"{keys.cmd_vel(rid)}: rejected ({result.reason}); {self.rejected[rid]} so far",
                )
            elif result.status is CommandStatus.CLAMPED:
                self.clamped[rid] += 1
                self._warn.warn(f"clamp/{rid}", f"{keys.cmd_vel(rid)}: {result.reason}")
            return []

        return handle

    def step(self) -> Out:
        """One physics step; what fell due, as messages."""
        return [to_message(o) for o in self.sim.step()]

    def finished(self) -> bool:
        """Whether the sim-time duration has run out."""
        return self._end is not None and self.sim.t >= self._end

    def tick(self, now: float) -> tuple[Out, float | None]:
        """Pace the stepping at ``rtf``: given the wall time ``now`` [s, monotonic], run the
        steps due by then (at most MAX_BATCH) and return their messages and the wall time
        of the next step, or None once the duration has run out. The first call publishes
        the state at the start time."""
        sim = self.sim
        if self._wall0 is None:
            self._wall0, self._sim0 = now, sim.t
            self._report_wall, self._report_sim = now, sim.t
            return [to_message(o) for o in sim.outputs_now()], now
        if self.finished():
            return [], None
        dt = sim.world.dt
        target = self._sim0 + (now - self._wall0) * self.rtf  # the sim time due by now
        if target - sim.t > 0.1 * self.rtf:
            # Over 0.1 s of wall time behind: run flat out but drop the backlog, so the
            # world never fast-forwards in a burst past the other components.
            self._wall0, self._sim0 = now, sim.t
            target = sim.t + dt
        out: Out = []
        n = 0
        while n < MAX_BATCH and sim.t < target and not self.finished():
            out += self.step()
            n += 1
        self._save()
        if now - self._report_wall >= self.report_interval:
            self.achieved_rtf = (sim.t - self._report_sim) / (now - self._report_wall)
            if self.achieved_rtf < 0.9 * self.rtf:
                log.warning(
                    "cannot keep up: real-time factor %.2f of the %.2f asked for",
                    self.achieved_rtf,
                    self.rtf,
                )
            self._report_wall, self._report_sim = now, sim.t
        if self.finished():
            return out, None
        return out, self._wall0 + (sim.t - self._sim0) / self.rtf

    def stats(self) -> dict[str, Any]:
        """Counters: rejected and clamped commands, per robot."""
        return {
            rid: {"rejected": self.rejected[rid], "clamped": self.clamped[rid]}
            for rid in self.sim.robots
        }


def node_spec(node: SimNode, robot: str = keys.DEFAULT_ROBOT) -> NodeSpec:
    """The simulator as data: every robot's cmd_vel in (latest only: a stale command is
    worth nothing to a base); clock, encoders, sonar, scan and truth out; the world
    queryable; the stepping as a wall-clock timer. ``robot`` is the id its liveliness
    token carries."""
    sim = node.sim
    outputs = [Output(keys.clock(), Clock)]
    for rid in sim.robots:
        outputs += [
            Output(keys.encoders(rid), Encoders),
            Output(keys.truth(rid), Truth),
            Output(keys.sonar(rid), Sonar),
            Output(keys.scan(rid), Scan),
        ]

    def stop() -> None:
        log.info("stopped at t=%.2f s; commands: %s", sim.t, node.stats())

    return NodeSpec(
        name=COMPONENT,
        robot=robot,
        inputs=[
            Input(keys.cmd_vel(rid), CmdVel, node.on_cmd_vel(rid), Latest()) for rid in sim.robots
        ],
        outputs=outputs,
        queryables=[Queryable(keys.world(), World, node.world_message)],
        timers=[Timer(node.tick)],
        stop=stop,
    )


def build_parser() -> argparse.ArgumentParser:
    """The simulator's command line."""
    parser = argparse.ArgumentParser(
        prog="python -m sim",
        description="radic simulator: a pymunk world with Pioneer-2DX-class robots, "
        "publishing clock, encoders, sonar, scan and truth, serving sim/world.",
    )
    names = ", ".join(list_scenarios())
    parser.add_argument(
        "--scenario",
        default="square",
        help=f"scenario name (one of: {names}) or a TOML file (default: %(default)s)",
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario field, e.g. speed=0.05, odometry_error=true, seed=3 (repeatable)",
    )
    parser.add_argument(
        "--rtf",
        type=float,
        default=1.0,
        help="real-time factor: sim seconds per wall second (default: %(default)s)",
    )
    parser.add_argument(
        "--dt", type=float, default=DT, help="physics step [s of sim time] (default: %(default)s)"
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        help="stop after this many seconds of sim time (default: run until stopped)",
    )
    parser.add_argument(
        "--encoder-rate",
        type=float,
        default=Rates.encoders,
        help="encoders rate [Hz of sim time] (default: %(default)s)",
    )
    parser.add_argument(
        "--truth-rate",
        type=float,
        default=Rates.truth,
        help="truth rate [Hz of sim time] (default: %(default)s)",
    )
    parser.add_argument(
        "--clock-rate",
        type=float,
        default=Rates.clock,
        help="sim/clock rate [Hz of sim time] (default: %(default)s)",
    )
    parser.add_argument(
        "--checkpoint",
        type=Path,
        metavar="FILE",
        help="keep the world's state in FILE and resume from it on start (default: "
        f"${CHECKPOINT_ENV}/sim.ckpt when the launcher sets {CHECKPOINT_ENV}, else none)",
    )
    add_bus_args(parser)
    return parser


def checkpoint_path(args: argparse.Namespace) -> Path | None:
    """The checkpoint file: ``--checkpoint``, else ``sim.ckpt`` in the launcher's
    checkpoint directory, else None."""
    if getattr(args, "checkpoint", None) is not None:
        return Path(args.checkpoint)
    directory = os.environ.get(CHECKPOINT_ENV)
    return Path(directory) / "sim.ckpt" if directory else None


def make_simulation(args: argparse.Namespace) -> Simulation:
    """Load the scenario named on the command line and build its simulation."""
    scenario = load_scenario(args.scenario, parse_set_args(args.set))
    return Simulation(
        scenario=scenario,
        dt=args.dt,
        rates=Rates(clock=args.clock_rate, encoders=args.encoder_rate, truth=args.truth_rate),
    )


def spec_from_args(args: argparse.Namespace) -> NodeSpec:
    """The node spec the command line describes; ScenarioError or ValueError names a bad
    flag or field."""
    for flag in ("rtf", "dt", "duration", "encoder_rate", "truth_rate", "clock_rate"):
        value = getattr(args, flag)
        if value is not None and not (math.isfinite(value) and value > 0):
            raise ValueError(
                f"--{flag.replace('_', '-')} must be a positive finite number, got {value}"
            )
    sim = getattr(args, "simulation", None) or make_simulation(args)
    node = SimNode(sim=sim, rtf=args.rtf, duration=args.duration, checkpoint=checkpoint_path(args))
    return node_spec(node, args.robot)


async def main(bus: Bus, args: argparse.Namespace) -> None:
    """Run the simulator node on ``bus``."""
    sim = args.simulation
    node = SimNode(sim=sim, rtf=args.rtf, duration=args.duration, checkpoint=checkpoint_path(args))
    log.info("scenario %s: %d robot(s), rtf %g", sim.scenario.name, len(sim.robots), args.rtf)
    await run_spec(bus, node_spec(node, args.robot))


def cli(argv: list[str] | None = None) -> int:
    """Parse arguments, check the scenario before opening the bus, run."""
    args = build_parser().parse_args(argv)
    try:
        spec = spec_from_args(args)
    except (ScenarioError, ValueError) as exc:
        print(f"sim: {exc}", file=sys.stderr)
        return 2
    return serve(spec, args)
