"""The world survives its simulator's restart, as a real robot survives its driver's.

:func:`snapshot` turns a :class:`sim.simulation.Simulation`'s mutable state into plain data
(sim time; each robot's pose, velocities, wheel speeds, command, cumulative encoder ticks
and contact count; each moving obstacle's position and next waypoint), and :func:`restore`
puts it back into a simulation built from the same scenario. Plain values in, plain values
out: no file, no clock. The node writes the snapshot atomically (:func:`write_atomic`)
every :data:`PERIOD_S` of sim time, so a restarted simulator resumes where its predecessor
was at most that long before it died; sim time and the encoders then step back by as much,
consistently with the pose.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from protocol.durable import write_atomic
from sim.simulation import Simulation

VERSION = 1
PERIOD_S = 0.25
"""Sim seconds between checkpoints."""


class CheckpointError(ValueError):
    """A checkpoint cannot be used; the text names the file and the field."""


def snapshot(sim: Simulation) -> dict[str, Any]:
    """The simulation's mutable state as plain data (JSON-ready)."""
    world = sim.world
    robots = {
        rid: {
            "position": list(robot.body.position),
            "angle": robot.body.angle,
            # chipmunk moves a body by its velocity before it asks for the new one
            "velocity": list(robot.body.velocity),
            "angular_velocity": robot.body.angular_velocity,
            "collisions": robot.collisions,
            "distance": robot.distance,
            "drive": robot.drive.state(),
        }
        for rid, robot in world.robots.items()
    }
    return {
        "version": VERSION,
        "scenario": sim.scenario.name,
        "steps": world.steps,
        "robots": robots,
        "moving": [m.state() for m in world.moving],
    }


def restore(sim: Simulation, data: Any, where: str = "<checkpoint>") -> None:
    """Put ``data`` (from :func:`snapshot` of the same scenario) into ``sim``; raises
    CheckpointError naming ``where`` and the field, leaving ``sim`` untouched."""

    def bad(fld: str, why: str) -> CheckpointError:
        return CheckpointError(f"{where}: field {fld!r}: {why}")

    if not isinstance(data, dict) or data.get("version") != VERSION:
        raise bad("version", f"expected {VERSION}")
    if data.get("scenario") != sim.scenario.name:
        raise bad("scenario", f"from {data.get('scenario')!r}, not {sim.scenario.name!r}")
    steps = data.get("steps")
    if not isinstance(steps, int) or isinstance(steps, bool) or steps < 0:
        raise bad("steps", "expected a step count >= 0")
    world = sim.world
    robots = data.get("robots")
    if not isinstance(robots, dict) or set(robots) != set(world.robots):
        raise bad("robots", f"expected robots {sorted(world.robots)}")
    moving = data.get("moving")
    if not isinstance(moving, list) or len(moving) != len(world.moving):
        raise bad("moving", f"expected {len(world.moving)} moving obstacles")
    parsed = {}
    for rid, r in robots.items():
        try:
            parsed[rid] = _robot(r)
        except (KeyError, TypeError, ValueError) as exc:
            raise bad(f"robots.{rid}", f"malformed: {exc}") from None
    saved = [m.state() for m in world.moving]
    for i, (m, obs) in enumerate(zip(moving, world.moving, strict=True)):
        try:
            obs.load_state(m)
        except (KeyError, TypeError, ValueError) as exc:
            for old, o in zip(saved, world.moving, strict=True):
                o.load_state(old)
            raise bad(f"moving[{i}]", f"malformed: {exc}") from None
    world.steps = steps
    world.t = steps * world.dt
    for rid, r in parsed.items():
        robot = world.robots[rid]
        robot.body.position = r["position"]
        robot.body.angle = r["angle"]
        robot.body.velocity = r["velocity"]
        robot.body.angular_velocity = r["angular_velocity"]
        robot.collisions = r["collisions"]
        robot.distance = r["distance"]
        robot.drive.load_state(r["drive"])
        world.space.reindex_shapes_for_body(robot.body)
    for obs in world.moving:
        world.space.reindex_shapes_for_body(obs.body)


def _pair(value: Any) -> tuple[float, float]:
    x, y = (float(v) for v in value)
    if not all(map(math.isfinite, (x, y))):
        raise ValueError(f"not finite: {value}")
    return (x, y)


def _robot(r: dict[str, Any]) -> dict[str, Any]:
    drive = r["drive"]
    t = drive["command_t"]
    return {
        "position": _pair(r["position"]),
        "angle": float(r["angle"]),
        "velocity": _pair(r["velocity"]),
        "angular_velocity": float(r["angular_velocity"]),
        "collisions": int(r["collisions"]),
        "distance": float(r["distance"]),
        "drive": {
            "wheels": _pair(drive["wheels"]),
            "command": _pair(drive["command"]),
            "command_t": None if t is None else float(t),
            "ticks": _pair(drive["ticks"]),
        },
    }


def write(path: Path, data: dict[str, Any]) -> None:
    """Write ``data`` as JSON to ``path`` atomically (:func:`protocol.durable.write_atomic`):
    a restarted simulator sees the old file or the new one, never half of one. No fsync:
    the page cache outlives a killed process, and the simulated world does not outlive the
    machine."""
    write_atomic(path, json.dumps(data), fsync=False)


def read(path: Path) -> Any:
    """The checkpoint at ``path`` as plain data, or None if there is none; CheckpointError
    if it is not JSON."""
    try:
        text = path.read_text()
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise CheckpointError(f"{path}: cannot read: {exc.strerror}") from None
    try:
        return json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CheckpointError(f"{path}: not JSON: {exc}") from None
