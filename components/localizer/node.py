"""The localizer process: ``python -m components.localizer --scenario office``.

A thin node around :class:`components.localizer.core.LocalizerCore`, the baseline's Monte
Carlo localizer run AMCL-style (the filter only after the robot moved, a few beams,
resampling when the weights degenerate). It

* loads the scenario (``--set`` overrides as the simulator takes them) and builds its map
  from the *known* obstacles only, with the world's bounds as walls, as the baseline does
  (:func:`components.baseline.core.map_with_walls`): unknown and dynamic obstacles are left
  out, and their beams count as outliers;
* starts its particles in a small spread around the robot's start pose;
* reads ``robot/<id>/encoders`` (every reading integrated) and ``robot/<id>/scan``;
* publishes, on every scan, ``Pose(frame="map")`` on ``robot/<id>/localizer/pose``,
  stamped with that scan's sim time: the filter's estimate when the scan ran the filter,
  else the last estimate carried along by the odometry since.

With ``RADIC_CHECKPOINT_DIR`` set (``run_all.py`` sets it), it keeps
``localizer-<robot>.ckpt`` there (atomic JSON, :mod:`protocol.durable`), every
``CHECKPOINT_PERIOD`` s of sim time: its pose with the encoder ticks and the sim time it
belongs to. Restarted, it resumes from it: the pose is advanced by the ticks counted since
(see :mod:`components.localizer.core`). A file that cannot be used (malformed, another
robot's, written under another map or start pose) is reported, naming the file and the
field, and ignored.

Bad input is the runner's to count and log (:mod:`protocol.node`): a payload the codec
refuses, and an encoder reading no wheel could have produced (the core takes it as the new
reference and raises). It never stops the process. The localizer drives nothing, so it has
no safe output: after repeated failures the runner reports a ``Fault``.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from collections.abc import Mapping
from typing import Any

from components.baseline.core import map_with_walls
from components.grid import OccupancyGrid
from components.localizer.core import LocalizerConfig, LocalizerCore
from protocol import keys
from protocol.bus import Bus, Latest, RateLimitedLog
from protocol.durable import CheckpointError, CheckpointFile, checkpoint_file, fingerprint
from protocol.messages import Encoders, Pose, Scan
from protocol.node import (
    Input,
    NodeSpec,
    Out,
    Output,
    add_bus_args,
    run_spec,
    serve,
    setup_logging,
)

COMPONENT = "localizer"
NAME = "localizer"

log = logging.getLogger("components.localizer")

CHECKPOINT_FORMAT = "radic-localizer-checkpoint/1"

CHECKPOINT_PERIOD = 0.5
"""Sim seconds [s] between checkpoints of the pose."""


class LocalizerNode:
    """The localizer's handlers: decoded messages in, core calls, what to publish out
    (``on_*`` return ``[(key, message), ...]``). Its only I/O is the checkpoint file it is
    given.

    Args:
        core: the filter. robot: robot id. bounds: the map's (xmin, ymin, xmax, ymax) [m]:
        a checkpoint pose outside them is refused. fingerprint: a digest of the map and
        start pose (:func:`protocol.durable.fingerprint`) a checkpoint must carry.
        checkpoint: the state file to resume from (if it exists) and keep up to date.
    """

    def __init__(
        self,
        core: LocalizerCore,
        robot: str,
        *,
        bounds: tuple[float, float, float, float],
        fingerprint: str,
        checkpoint: CheckpointFile | None = None,
    ) -> None:
        self.core = core
        self.robot = robot
        self.bounds = bounds
        self.k_pose = keys.localizer_pose(robot)
        self.checkpoint = checkpoint
        self.restored = False
        self._saved_t = -math.inf
        self._log = RateLimitedLog(log)
        self.fingerprint = fingerprint
        if checkpoint is not None:
            self._restore(checkpoint)

    # ------------------------------------------------------------------ inputs
    def on_encoders(self, msg: Encoders) -> Out:
        """Odometry: every reading is integrated (an implausible one raises, counted)."""
        self.core.on_encoders(msg.t, msg.left, msg.right)
        return []

    def on_scan(self, msg: Scan) -> Out:
        """The pose at this scan's time (the filter runs if the robot moved enough)."""
        x, y, th = self.core.on_scan(
            msg.t, msg.angle_min, msg.angle_increment, msg.range_max, msg.ranges
        )
        if msg.t - self._saved_t >= CHECKPOINT_PERIOD or msg.t < self._saved_t:
            self._save(msg.t)
        return [(self.k_pose, Pose(t=msg.t, x=x, y=y, theta=th, frame="map"))]

    # ------------------------------------------------------------------ checkpoint
    def checkpoint_state(self, t: float) -> dict[str, Any]:
        """What a restarted localizer needs (plain JSON data): the pose with the encoder
        ticks and the sim time it belongs to."""
        core = self.core
        ticks = core.pose_ticks
        return {
            "format": CHECKPOINT_FORMAT,
            "robot": self.robot,
            "fingerprint": self.fingerprint,
            "t": t if core.pose_t is None else core.pose_t,
            "pose": list(core.pose),
            "ticks": None if ticks is None else list(ticks),
        }

    def _save(self, t: float) -> None:
        """Write the checkpoint, if there is one. A write that fails is logged, not raised:
        it costs a later restart its pose, not this run its localization."""
        self._saved_t = t
        if self.checkpoint is not None:
            where = self.checkpoint.path
            try:
                self.checkpoint.save(self.checkpoint_state(t))
            except (OSError, ValueError) as exc:
                self._log.warn("checkpoint", f"{NAME}: checkpoint {where} not written: {exc}")

    def _restore(self, checkpoint: CheckpointFile) -> None:
        """Resume from ``checkpoint`` if it holds a usable state (else log why not)."""
        try:
            data = checkpoint.load()
            state = None if data is None else self.parse_checkpoint(data, str(checkpoint.path))
        except CheckpointError as exc:
            log.error("%s: %s; starting from the scenario's start pose", NAME, exc)
            return
        if state is None:
            return
        t, pose, ticks = state
        self.core.resume(pose, ticks, t)
        self._saved_t, self.restored = t, True
        log.info(
            "%s: resumed from %s: pose (%.2f, %.2f, %.2f) at t=%.2f s",
            NAME,
            checkpoint.path,
            *pose,
            t,
        )

    def parse_checkpoint(
        self, data: Mapping[str, Any], path: str
    ) -> tuple[float, tuple[float, float, float], tuple[int, int] | None]:
        """(t [s], pose, ticks) of checkpoint ``data``; CheckpointError naming ``path`` and
        the field when it is malformed or was written for another robot or map."""

        def refuse(name: str, why: str) -> CheckpointError:
            return CheckpointError(f"checkpoint {path}: field {name!r}: {why}")

        def finite(name: str, value: Any) -> float:
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise refuse(name, f"expected a number, got {type(value).__name__}")
            if not math.isfinite(value):
                raise refuse(name, f"expected a finite number, got {value!r}")
            return float(value)

        def tick(name: str, value: Any) -> int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise refuse(name, f"expected an integer, got {type(value).__name__}")
            return value

        expected = {
            "format": CHECKPOINT_FORMAT,
            "robot": self.robot,
            "fingerprint": self.fingerprint,
        }
        for name, want in expected.items():
            got = data.get(name)
            if got != want:
                shown = repr(got) if len(repr(got)) <= 60 else repr(got)[:60] + "..."
                raise refuse(name, f"expected {want!r}, got {shown}")
        raw = data.get("pose")
        if not isinstance(raw, list) or len(raw) != 3:
            raise refuse("pose", "expected [x, y, theta]")
        x, y, th = (finite(f"pose[{i}]", v) for i, v in enumerate(raw))
        xmin, ymin, xmax, ymax = self.bounds
        if not (xmin <= x <= xmax and ymin <= y <= ymax):
            raise refuse("pose", f"({x:.3f}, {y:.3f}) is outside the map")
        raw_ticks = data.get("ticks")
        ticks = None
        if raw_ticks is not None:
            if not isinstance(raw_ticks, list) or len(raw_ticks) != 2:
                raise refuse("ticks", "expected [left, right] or null")
            ticks = (tick("ticks[0]", raw_ticks[0]), tick("ticks[1]", raw_ticks[1]))
        return finite("t", data.get("t")), (x, y, th), ticks


def node_spec(node: LocalizerNode) -> NodeSpec:
    """The localizer as data: encoders and scans in (newest only: the ticks are cumulative,
    and an old scan is worth nothing), its pose out; no safe output (it drives nothing)."""
    r = node.robot

    async def start(bus: Bus) -> Out:
        c = node.core.config
        log.info(
            "%s up: robot %s, %d particles, at most %d beams per scan, a filter run every "
            "%g m or %g rad",
            NAME,
            r,
            c.particles,
            c.beams,
            c.update_distance,
            c.update_angle,
        )
        return []

    return NodeSpec(
        name=COMPONENT,
        robot=r,
        inputs=[
            Input(keys.encoders(r), Encoders, node.on_encoders, Latest()),
            Input(keys.scan(r), Scan, node.on_scan, Latest()),
        ],
        outputs=[Output(node.k_pose, Pose)],
        # The handlers take tens of microseconds between filter runs and about a
        # millisecond at one (tens of ms for the few runs of a wide cloud after a
        # restart), next to 100 ms of sim time between scans: no dispatch-thread hand-off.
        inline=True,
        start=start,
    )


FILTER_FLAGS: dict[str, tuple[str, str, str]] = {
    "--particles": ("particles", "N", "particle count"),
    "--beams": ("beams", "N", "most beams weighed per scan, spread over those with an echo"),
    "--update-distance": ("update_distance", "M", "travel [m] that triggers a filter run"),
    "--update-angle": ("update_angle", "RAD", "turn [rad] that triggers a filter run"),
    "--resample-ess": (
        "resample_ess",
        "FRACTION",
        "resample when the effective sample size falls below this fraction of the "
        "particles (1: at every filter run)",
    ),
    "--init-spread": ("init_std_xy", "M", "initial particle spread (std) around the start [m]"),
    "--init-spread-theta": ("init_std_theta", "RAD", "initial heading spread (std) [rad]"),
}
"""Command-line flag -> (:class:`LocalizerConfig` field, metavar, help)."""


def config_from_args(args: argparse.Namespace) -> LocalizerConfig:
    """The filter configuration the flags describe; ValueError names the bad one."""
    try:
        return LocalizerConfig(
            **{name: getattr(args, name) for name, _, _ in FILTER_FLAGS.values()}
        )
    except ValueError as exc:
        raise ValueError(f"bad filter parameter: {exc}") from None


def node_from_args(args: argparse.Namespace) -> LocalizerNode:
    """Load the scenario and build the node for the command line; it resumes from
    ``$RADIC_CHECKPOINT_DIR`` when set. ValueError (ScenarioError, GridError) names the bad
    flag or field."""
    from sim.scenario import load_scenario, parse_set_args

    config = config_from_args(args)
    if not (math.isfinite(args.resolution) and args.resolution > 0):
        raise ValueError(f"--resolution must be a finite number > 0 [m], got {args.resolution}")
    scenario = load_scenario(args.scenario, parse_set_args(args.set))
    spec = next((rb for rb in scenario.robots if rb.id == args.robot), None)
    if spec is None:
        ids = ", ".join(rb.id for rb in scenario.robots)
        raise ValueError(f"--robot {args.robot}: scenario {scenario.name} has robots {ids}")
    grid = OccupancyGrid.from_world(scenario.world, resolution=args.resolution)
    occupied, origin = map_with_walls(grid.occupied, grid.resolution, grid.origin)
    p = spec.params
    core = LocalizerCore(
        occupied=occupied,
        resolution=grid.resolution,
        origin=origin,
        start=spec.start,
        wheel_diameter=p.wheel_diameter,
        wheel_base=p.wheel_base,
        counts_per_rev=p.counts_per_rev,
        gear_ratio=p.gear_ratio,
        config=config,
        seed=scenario.seed,
    )
    xmin, ymin, xmax, ymax = (float(v) for v in scenario.world.bounds)
    return LocalizerNode(
        core,
        args.robot,
        bounds=(xmin, ymin, xmax, ymax),
        # A checkpoint in a reused directory must have been written under this very map
        # and start pose.
        fingerprint=fingerprint(
            [xmin, ymin, xmax, ymax],
            [float(v) for v in spec.start],
            grid.resolution,
            list(origin),
            occupied.shape,
            occupied.tobytes(),
        ),
        checkpoint=checkpoint_file(COMPONENT, args.robot),
    )


def spec_from_args(args: argparse.Namespace) -> NodeSpec:
    """The node spec the command line describes; ValueError names a bad flag or field."""
    return node_spec(node_from_args(args))


def build_parser() -> argparse.ArgumentParser:
    """The command line of the localizer node."""
    p = argparse.ArgumentParser(
        prog="python -m components.localizer",
        description="Monte Carlo localizer on the scenario's known map (the CARMEN-style "
        "baseline's filter, run AMCL-style): reads scan and encoders, publishes the "
        "map-frame pose on robot/<id>/localizer/pose at every scan.",
    )
    p.add_argument(
        "--scenario",
        default="office",
        help="scenario name (sim/scenarios/<name>.toml) or path (default: %(default)s)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="scenario override, as the simulator takes them (repeatable)",
    )
    f = p.add_argument_group("filter")
    defaults = LocalizerConfig()
    for flag, (name, metavar, what) in FILTER_FLAGS.items():
        default = getattr(defaults, name)
        f.add_argument(
            flag,
            dest=name,
            type=type(default),
            default=default,
            metavar=metavar,
            help=f"{what} (default: %(default)s)",
        )
    f.add_argument(
        "--resolution",
        type=float,
        default=0.05,
        metavar="M",
        help="map cell size [m] (default: %(default)s)",
    )
    p.add_argument(
        "--print-config",
        action="store_true",
        help="print the filter configuration as JSON and exit",
    )
    add_bus_args(p)
    return p


def cli(argv: list[str] | None = None) -> int:
    """Entry point: parse, then run the node (or print the configuration)."""
    args = build_parser().parse_args(argv)
    from sim.scenario import ScenarioError

    # Before the node is built: what it says about its checkpoint is logged too.
    setup_logging(args.log_level, COMPONENT)
    try:
        if args.print_config:
            print(json.dumps(config_from_args(args).to_dict(), indent=2))
            return 0
        spec = spec_from_args(args)
    except (ScenarioError, ValueError, KeyError) as exc:
        print(f"{NAME}: error: {exc}", file=sys.stderr)
        return 2
    return serve(spec, args)


async def main(bus: Bus, args: argparse.Namespace) -> None:
    """Run the localizer on ``bus`` until cancelled (for in-process use and tests)."""
    await run_spec(bus, spec_from_args(args))
