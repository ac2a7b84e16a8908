"""Which message type each key carries, JSON Schemas of the message classes, and the stamp
of a raw payload: what a recorder needs to label the raw bus without knowing components.

* :func:`message_type` maps a key (``sim/clock``, ``robot/<id>/scan``, ...) to its message
  class, from the wire contract's table (:data:`ROBOT_TOPICS`, :data:`GLOBAL_TOPICS`);
  None for a key the contract does not name.
* :func:`json_schema` builds a JSON Schema (draft 2020-12) for a message class from its
  dataclass fields and their annotations, the same source the codec's validators are built
  from: ``float`` is ``number``, ``int`` ``integer``, ``X | None`` ``X`` or ``null``,
  ``tuple[float, ...]`` an array of numbers (the wire also accepts a float32 ``bin``, see
  :mod:`protocol.messages`), fixed tuples arrays of that length; a field's ``choices``
  become ``enum``, ``min`` ``minimum``, ``above`` ``exclusiveMinimum``, ``min_len``
  ``minItems`` (on a number array, the bounds apply to each element). Fields with a
  default are optional and carry it as ``default``.
* :func:`read_stamp` reads ``t`` [s of sim time] from a raw msgpack payload without
  validating the rest (cheap: one C-level decode of one field).
* :data:`ON_DEMAND` names the streams their producer computes and sends only while someone
  subscribes (``bus.matched``): RADIC's virtual sensors, map-making, goal memory and field
  vectors. A passive observer (the recorder) subscribes to them only while someone else
  does, so that observing a run does not change what RADIC computes.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from typing import Any

import msgspec

from protocol import keys
from protocol.messages import (
    Clock,
    CmdVel,
    Compass,
    Encoders,
    Fault,
    FieldStrength,
    Goal,
    Landmarks,
    Message,
    Obstacles,
    Plan,
    PlannerEvent,
    Pose,
    RadicEvent,
    RadicMemory,
    RadicStatus,
    RadicVectors,
    Record,
    Scan,
    Sonar,
    Steps,
    Truth,
    World,
)

__all__ = [
    "GLOBAL_TOPICS",
    "ON_DEMAND",
    "QUERY_REPLIES",
    "ROBOT_TOPICS",
    "is_query_reply",
    "json_schema",
    "message_type",
    "read_stamp",
]

ROBOT_TOPICS: dict[str, type[Message]] = {
    keys.leaf(keys.cmd_vel): CmdVel,
    keys.leaf(keys.reactive_cmd_vel): CmdVel,
    keys.leaf(keys.encoders): Encoders,
    keys.leaf(keys.sonar): Sonar,
    keys.leaf(keys.scan): Scan,
    keys.leaf(keys.truth): Truth,
    keys.leaf(keys.goal): Goal,
    keys.leaf(keys.plan): Plan,
    keys.leaf(keys.pose): Pose,
    keys.leaf(keys.radic_status): RadicStatus,
    keys.leaf(keys.radic_events): RadicEvent,
    keys.leaf(keys.radic_obstacles): Obstacles,
    keys.leaf(keys.radic_memory): RadicMemory,
    keys.leaf(keys.radic_vectors): RadicVectors,
    keys.leaf(keys.radic_landmarks): Landmarks,
    keys.leaf(keys.compass): Compass,
    keys.leaf(keys.field): FieldStrength,
    keys.leaf(keys.planner_events): PlannerEvent,
    keys.leaf(keys.baseline_pose): Pose,
    keys.leaf(keys.nav_events): RadicEvent,
    keys.leaf(keys.localizer_pose): Pose,
    keys.leaf(keys.sequencer_steps): Steps,
    keys.leaf(keys.faults): Fault,
}
"""Message type by robot key leaf (``robot/<id>/<leaf>``), as the wire contract lists them.
``pose`` is RADIC's queryable: its replies are Pose messages."""

GLOBAL_TOPICS: dict[str, type[Message]] = {keys.clock(): Clock, keys.world(): World}
"""Message type of the keys outside ``robot/<id>/``; ``sim/world`` is a queryable."""

QUERY_REPLIES: frozenset[str] = frozenset({keys.world(), keys.leaf(keys.pose)})
"""Keys (or robot leaves) that are queryables: their messages are replies, not puts."""

ON_DEMAND: frozenset[str] = frozenset(
    keys.leaf(fn)
    for fn in (
        keys.compass,
        keys.field,
        keys.radic_obstacles,
        keys.radic_memory,
        keys.radic_vectors,
        keys.radic_landmarks,
    )
)
"""Robot leaves of the streams sent only while someone subscribes (RADIC checks
``bus.matched`` before computing them): subscribing to one makes its producer work."""


def message_type(key: str) -> type[Message] | None:
    """The message class ``key`` carries, or None if the wire contract names no such key."""
    found = GLOBAL_TOPICS.get(key)
    if found is not None:
        return found
    split = keys.robot_leaf(key)
    if split is None:
        return None
    return ROBOT_TOPICS.get(split[1])


def is_query_reply(key: str) -> bool:
    """Whether ``key`` is a queryable's (its messages are replies to queries, not puts)."""
    split = keys.robot_leaf(key)
    return key in QUERY_REPLIES or (split is not None and split[1] in QUERY_REPLIES)


_SCALAR: dict[Any, dict[str, Any]] = {
    float: {"type": "number"},
    int: {"type": "integer"},
    str: {"type": "string"},
    bool: {"type": "boolean"},
}


def _type_schema(tp: Any) -> dict[str, Any]:
    """The JSON Schema of one annotated field type (the codec's supported shapes)."""
    if tp in _SCALAR:
        return dict(_SCALAR[tp])
    if isinstance(tp, type) and issubclass(tp, Record):
        fields = msgspec.structs.fields(tp)
        hints = typing.get_type_hints(tp)
        return {
            "type": "object",
            "properties": {f.name: _type_schema(hints[f.name]) for f in fields},
            "required": [f.name for f in fields if f.required],
        }
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        rest = [a for a in args if a is not type(None)]
        if len(rest) != 1:
            raise TypeError(f"unsupported union {tp}")
        return {"anyOf": [_type_schema(rest[0]), {"type": "null"}]}
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return {"type": "array", "items": _type_schema(args[0])}
        items = [_type_schema(a) for a in args]
        return {
            "type": "array",
            "prefixItems": items,
            "minItems": len(items),
            "maxItems": len(items),
        }
    raise TypeError(f"unsupported field type {tp}")


def _plain(value: Any) -> Any:
    return [_plain(v) for v in value] if isinstance(value, tuple) else value


def _constrain(node: dict[str, Any], meta: Any, per_element: bool) -> None:
    """Put a field's metadata bounds and choices on its schema ``node``."""
    target = node
    if "anyOf" in node:
        target = node["anyOf"][0]
    if per_element:
        target = target["items"]
    if "choices" in meta:
        node["enum"] = list(meta["choices"])
    if "min" in meta:
        target["minimum"] = meta["min"]
    if "above" in meta:
        target["exclusiveMinimum"] = meta["above"]
    if "min_len" in meta:
        (node["anyOf"][0] if "anyOf" in node else node)["minItems"] = meta["min_len"]


def json_schema(cls: type[Message]) -> dict[str, Any]:
    """A JSON Schema (draft 2020-12) for message class ``cls``, from its dataclass fields
    (see the module docstring); ``title`` is the class name, ``description`` its docstring."""
    hints = typing.get_type_hints(cls)
    props: dict[str, Any] = {}
    required: list[str] = []
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        tp = hints[f.name]
        node = _type_schema(tp)
        optional = typing.get_origin(tp) in (typing.Union, types.UnionType)
        inner = typing.get_args(tp)[0] if optional else tp
        _constrain(node, f.metadata, per_element=inner == tuple[float, ...])
        if f.default is not dataclasses.MISSING:
            node["default"] = _plain(f.default)
        elif not optional:
            required.append(f.name)
        props[f.name] = node
    schema: dict[str, Any] = {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": cls.__name__,
        "description": " ".join((cls.__doc__ or "").split()),
        "type": "object",
        "properties": props,
        "required": required,
    }
    return schema


class _Stamped(msgspec.Struct):
    t: float


_STAMP = msgspec.msgpack.Decoder(_Stamped).decode


def read_stamp(payload: bytes) -> float | None:
    """The ``t`` field [s of sim time] of a msgpack map payload, or None when the payload
    is not a map with a finite number ``t`` (nothing else is validated)."""
    try:
        t = _STAMP(payload).t
    except (msgspec.DecodeError, msgspec.ValidationError, OverflowError):
        return None
    return t if math.isfinite(t) else None
