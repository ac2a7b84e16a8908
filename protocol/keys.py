"""Key expressions of the wire contract (DESIGN.md, "Wire contract").

One function per key, built from the robot id (and, for liveliness, the component name).
No other module spells a key. Robot ids and component names are single key chunks: they
must be non-empty and must not contain ``/``, ``*``, ``$``, ``?``, ``#`` or whitespace.
"""

from __future__ import annotations

import re
from collections.abc import Callable

DEFAULT_ROBOT = "r1"
"""Robot id used when none is given."""

ALIVE_PREFIX = "@alive"

_CHUNK = re.compile(r"^[A-Za-z0-9_.\-]+$")


class InvalidKey(ValueError):
    """A robot id or component name cannot be used as a key chunk."""


def is_chunk(value: object) -> bool:
    """True if ``value`` can be one key chunk (a robot id, a component name): a
    non-empty string of letters, digits, ``_``, ``-`` and ``.``."""
    return isinstance(value, str) and _CHUNK.match(value) is not None


def _chunk(value: str, what: str) -> str:
    if not is_chunk(value):
        raise InvalidKey(
            f"invalid {what} {value!r}: use letters, digits, '_', '-' or '.' (no '/', '*', spaces)"
        )
    return value


def _robot(robot: str, leaf: str) -> str:
    return f"robot/{_chunk(robot, 'robot id')}/{leaf}"


def clock() -> str:
    """``sim/clock``: simulator time, published by the simulator."""
    return "sim/clock"


def world() -> str:
    """``sim/world``: queryable world description (bounds, obstacles)."""
    return "sim/world"


def cmd_vel(robot: str = DEFAULT_ROBOT) -> str:
    """``robot/<id>/cmd_vel``: the motor command the base executes."""
    return _robot(robot, "cmd_vel")


def reactive_cmd_vel(robot: str = DEFAULT_ROBOT) -> str:
    """``robot/<id>/reactive/cmd_vel``: the reactive layer's output when remapped (intercepted)."""
    return _robot(robot, "reactive/cmd_vel")


def encoders(robot: str = DEFAULT_ROBOT) -> str:
    """``robot/<id>/encoders``: cumulative wheel encoder ticks."""
    return _robot(robot, "encoders")


def sonar(robot: str = DEFAULT_ROBOT) -> str:
    """``robot/<id>/sonar``: one sonar ring cycle."""
    return _robot(robot, "sonar")


def scan(robot: str = DEFAULT_ROBOT) -> str:
    """``robot/<id>/scan``: one laser scan."""
    return _robot(robot, "scan")


def truth(robot: str = DEFAULT_ROBOT) -> str:
    """``robot/<id>/truth``: ground-truth pose, for metrics and viewers only."""
    return _robot(robot, "truth")


def goal(robot: str = DEFAULT_ROBOT) -> str:
    """``robot/<id>/goal``: a goal for the planner (place name or coordinates)."""
    return _robot(robot, "goal")


def plan(robot: str = DEFAULT_ROBOT) -> str:
    """``robot/<id>/plan``: a plan (map-frame points) from the deliberative layer."""
    return _robot(robot, "plan")


def pose(robot: str = DEFAULT_ROBOT) -> str:
    """``robot/<id>/pose``: RADIC's queryable map-frame pose."""
    return _robot(robot, "pose")


def radic_status(robot: str = DEFAULT_ROBOT) -> str:
    """``robot/<id>/radic/status``: RADIC's goal memory summary."""
    return _robot(robot, "radic/status")


def radic_events(robot: str = DEFAULT_ROBOT) -> str:
    """``robot/<id>/radic/events``: reached / skipped / done / rejected events."""
    return _robot(robot, "radic/events")


def radic_obstacles(robot: str = DEFAULT_ROBOT) -> str:
    """``robot/<id>/radic/obstacles``: obstacles RADIC has sensed (Fig. 3-C map-making)."""
    return _robot(robot, "radic/obstacles")


def radic_memory(robot: str = DEFAULT_ROBOT) -> str:
    """``robot/<id>/radic/memory``: RADIC's goal memory M, for viewers."""
    return _robot(robot, "radic/memory")


def radic_vectors(robot: str = DEFAULT_ROBOT) -> str:
    """``robot/<id>/radic/vectors``: the potential field's vectors of the last update."""
    return _robot(robot, "radic/vectors")


def radic_landmarks(robot: str = DEFAULT_ROBOT) -> str:
    """``robot/<id>/radic/landmarks``: landmarks RADIC tracks robot-centrically (Fig. 3-E)."""
    return _robot(robot, "radic/landmarks")


def localizer_pose(robot: str = DEFAULT_ROBOT) -> str:
    """``robot/<id>/localizer/pose``: a localizer's map-frame pose estimate."""
    return _robot(robot, "localizer/pose")


def sequencer_steps(robot: str = DEFAULT_ROBOT) -> str:
    """``robot/<id>/sequencer/steps``: a sequencer's discrete steps for RADIC (Fig. 3-B)."""
    return _robot(robot, "sequencer/steps")


def compass(robot: str = DEFAULT_ROBOT) -> str:
    """``robot/<id>/radic/compass``: RADIC's compass virtual sensor (heading)."""
    return _robot(robot, "radic/compass")


def field(robot: str = DEFAULT_ROBOT) -> str:
    """``robot/<id>/radic/field``: RADIC's field-detector virtual sensor (§5.4)."""
    return _robot(robot, "radic/field")


def planner_events(robot: str = DEFAULT_ROBOT) -> str:
    """``robot/<id>/planner/events``: the planner's events (planned, unreachable, ...)."""
    return _robot(robot, "planner/events")


def baseline_pose(robot: str = DEFAULT_ROBOT) -> str:
    """``robot/<id>/baseline/pose``: the CARMEN-style baseline's localizer estimate."""
    return _robot(robot, "baseline/pose")


def nav_events(robot: str = DEFAULT_ROBOT) -> str:
    """``robot/<id>/baseline/events``: the baseline navigator's progress events."""
    return _robot(robot, "baseline/events")


def faults(robot: str = DEFAULT_ROBOT) -> str:
    """``robot/<id>/faults``: a node's report that its handlers keep failing (any component)."""
    return _robot(robot, "faults")


def alive(component: str, robot: str = DEFAULT_ROBOT) -> str:
    """``@alive/<component>/<id>``: a component's liveliness token."""
    return f"{ALIVE_PREFIX}/{_chunk(component, 'component name')}/{_chunk(robot, 'robot id')}"


def alive_all() -> str:
    """Key expression matching every liveliness token."""
    return f"{ALIVE_PREFIX}/**"


def parse_alive(key: str) -> tuple[str, str] | None:
    """Split a liveliness key into ``(component, robot)``, or None if it is not one."""
    parts = key.split("/")
    if len(parts) != 3 or parts[0] != ALIVE_PREFIX:
        return None
    return parts[1], parts[2]


def robot_leaf(key: str) -> tuple[str, str] | None:
    """Split ``robot/<id>/<leaf...>`` into ``(id, leaf)``, or None for other keys."""
    parts = key.split("/", 2)
    if len(parts) != 3 or parts[0] != "robot":
        return None
    return parts[1], parts[2]


def robot_key(robot: str, leaf: str) -> str:
    """The key ``robot/<id>/<leaf>`` (the inverse of :func:`robot_leaf`; remaps use it)."""
    return _robot(robot, leaf)


def leaf(key_fn: Callable[[str], str]) -> str:
    """The robot-relative leaf of a robot key function: ``leaf(reactive_cmd_vel)`` is
    ``reactive/cmd_vel``. Remaps and launch descriptions name keys by these leaves."""
    split = robot_leaf(key_fn(DEFAULT_ROBOT))
    if split is None:
        raise InvalidKey(f"{key_fn.__name__} does not build a robot/<id>/... key")
    return split[1]
