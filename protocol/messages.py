"""Message types of the wire contract and their msgpack codec.

Every message is a frozen dataclass. ``msg.encode()`` gives the msgpack bytes and
``Type.decode(data)`` gives the message back, or raises a :class:`ProtocolError`
subclass whose text names the message type and the field (see ``protocol.errors``).

Validation is one generic mechanism driven by each class's field annotations, run both
when a message is constructed and when it is decoded:

* ``float`` fields accept msgpack ints or floats and must be finite (every float on the
  wire is physical: metres, seconds, radians).
* ``int``, ``str`` and ``bool`` fields must have exactly that type (a bool is not an int).
* ``X | None`` fields may be nil or absent; a field with a default may be absent.
* ``tuple[float, ...]`` is a number array. On the wire it is a msgpack array of floats
  (what ``encode`` writes) *or* a msgpack bin of little-endian float32 values; both decode
  to the same tuple of Python floats.
* ``tuple[float, float]`` and the like are fixed-length arrays; nested tuples (points,
  polygons) validate element by element.
* ``__same_length__`` lists groups of array fields that must agree in length.
* ``__one_of__`` lists alternative groups of optional fields: exactly one group is set.
* a field's ``metadata={"choices": (...)}`` restricts it to a set of values,
  ``metadata={"min": x}`` gives an inclusive lower bound (value >= x), ``metadata={"above":
  x}`` a strict one (value > x), and ``metadata={"min_len": n}`` a minimum array length.
  On a number array (``tuple[float, ...]``) ``min`` and ``above`` bound every element.
* ``__ordered__`` lists pairs of fields where the first must not exceed the second.
* a :class:`Record` subclass (a frozen ``msgspec.Struct`` of scalar fields) is a msgpack
  map inside a message, e.g. ``tuple[Landmark, ...]`` is an array of ``{id, x, y}`` maps;
  its fields validate as above, its unknown keys are ignored, and errors name the
  element and the key (``landmarks[2].x``).

Payloads are msgpack maps with string keys; unknown keys are ignored so that newer
senders can add fields. Any msgpack client can read and write these messages.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar, TypeVar

import msgpack
import msgspec
import numpy as np

from protocol.errors import (
    BadValue,
    LengthMismatch,
    MissingField,
    NotFinite,
    NotMsgpack,
    PayloadTooLarge,
    ProtocolError,
    WrongType,
)

MAX_PAYLOAD = 4 * 1024 * 1024
"""Largest accepted payload [bytes]; a 10,000-point plan is about 200 KB."""

_Check = Callable[[Any, str, str], Any]
M = TypeVar("M", bound="Message")

MESSAGE_TYPES: dict[str, type[Message]] = {}
"""Every message class by name."""


def _describe(value: Any) -> str:
    return type(value).__name__


def _check_float(value: Any, name: str, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise WrongType(name, where, f"expected a number, got {_describe(value)}")
    out = float(value)
    if not math.isfinite(out):
        raise NotFinite(name, where, f"must be finite, got {out}")
    return out


def _check_int(value: Any, name: str, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise WrongType(name, where, f"expected an integer, got {_describe(value)}")
    return int(value)


def _check_str(value: Any, name: str, where: str) -> str:
    if not isinstance(value, str):
        raise WrongType(name, where, f"expected a string, got {_describe(value)}")
    return value


def _check_bool(value: Any, name: str, where: str) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise WrongType(name, where, f"expected a boolean, got {_describe(value)}")
    return bool(value)


_PLAIN_NUMBERS = frozenset((float, int))


def _check_float_array(value: Any, name: str, where: str) -> tuple[float, ...]:
    if isinstance(value, (bytes, bytearray, memoryview)):
        raw = bytes(value)
        if len(raw) % 4:
            raise WrongType(name, where, f"float32 bytes of length {len(raw)}, not a multiple of 4")
        arr = np.frombuffer(raw, dtype="<f4").astype(float)
    elif isinstance(value, np.ndarray):
        if value.ndim != 1:
            raise WrongType(name, where, f"expected a 1-D array, got shape {value.shape}")
        try:
            arr = value.astype(float)
        except (TypeError, ValueError):
            raise WrongType(name, where, f"array of {value.dtype} is not numeric") from None
    elif isinstance(value, (list, tuple)):
        # msgpack decodes numbers as exactly float or int: one C-level pass over the types
        # settles the common case; only a payload with something else is walked item by item.
        if _PLAIN_NUMBERS.issuperset(map(type, value)):
            arr = np.asarray(value, dtype=float)
            if arr.size and not np.isfinite(arr).all():
                bad = int(np.flatnonzero(~np.isfinite(arr))[0])
                raise NotFinite(name, f"{where}[{bad}]", f"must be finite, got {arr[bad]}")
            return tuple(arr.tolist())
        for i, item in enumerate(value):
            if isinstance(item, bool) or not isinstance(
                item, (int, float, np.floating, np.integer)
            ):
                raise WrongType(name, f"{where}[{i}]", f"expected a number, got {_describe(item)}")
        arr = np.asarray(value, dtype=float)
    else:
        raise WrongType(name, where, f"expected an array of numbers, got {_describe(value)}")
    if arr.size and not np.isfinite(arr).all():
        bad = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise NotFinite(name, f"{where}[{bad}]", f"must be finite, got {arr[bad]}")
    return tuple(arr.tolist())


_SCALARS: dict[Any, _Check] = {
    float: _check_float,
    int: _check_int,
    str: _check_str,
    bool: _check_bool,
}


def _optional(inner: _Check) -> _Check:
    def check(value: Any, name: str, where: str) -> Any:
        return None if value is None else inner(value, name, where)

    return check


def _fixed(inners: list[_Check]) -> _Check:
    def check(value: Any, name: str, where: str) -> tuple:
        if isinstance(value, np.ndarray):
            value = value.tolist()
        if not isinstance(value, (list, tuple)):
            raise WrongType(name, where, f"expected an array, got {_describe(value)}")
        if len(value) != len(inners):
            raise LengthMismatch(name, where, f"expected {len(inners)} elements, got {len(value)}")
        pairs = enumerate(zip(inners, value, strict=True))
        return tuple(c(v, name, f"{where}[{i}]") for i, (c, v) in pairs)

    return check


def _variadic(inner: _Check) -> _Check:
    def check(value: Any, name: str, where: str) -> tuple:
        if isinstance(value, np.ndarray):
            value = value.tolist()
        if not isinstance(value, (list, tuple)):
            raise WrongType(name, where, f"expected an array, got {_describe(value)}")
        return tuple(inner(v, name, f"{where}[{i}]") for i, v in enumerate(value))

    return check


class Record(msgspec.Struct, frozen=True):
    """Base of the maps nested in messages (see the module docstring): subclass it with
    scalar fields (``float``, ``int``, ``str``, ``bool``, optionally ``| None``)."""


def _is_record(tp: Any) -> bool:
    return isinstance(tp, type) and issubclass(tp, Record)


def _record(tp: type[Record]) -> _Check:
    hints = typing.get_type_hints(tp)
    fields = [(f.name, _checker(hints[f.name]), f.required) for f in msgspec.structs.fields(tp)]

    def check(value: Any, name: str, where: str) -> Record:
        if isinstance(value, tp):
            value = msgspec.structs.asdict(value)
        if not isinstance(value, dict):
            raise WrongType(name, where, f"expected a map, got {_describe(value)}")
        kwargs: dict[str, Any] = {}
        for key, inner, required in fields:
            if key in value:
                kwargs[key] = inner(value[key], name, f"{where}.{key}")
            elif required:
                raise MissingField(name, f"{where}.{key}", "is required")
        return tp(**kwargs)

    return check


def _checker(tp: Any) -> _Check:
    """Build the validator for one annotated type."""
    if tp in _SCALARS:
        return _SCALARS[tp]
    if _is_record(tp):
        return _record(tp)
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        rest = [a for a in args if a is not type(None)]
        if len(rest) != 1:
            raise TypeError(f"unsupported union {tp}")
        return _optional(_checker(rest[0]))
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            if args[0] is float:
                return _check_float_array
            return _variadic(_checker(args[0]))
        return _fixed([_checker(a) for a in args])
    raise TypeError(f"unsupported field type {tp}")


@dataclass(frozen=True)
class _Spec:
    name: str
    check: _Check
    required: bool
    choices: tuple | None
    minimum: float | None
    min_len: int | None = None
    above: float | None = None
    per_element: bool = False
    """True when ``minimum``/``above`` bound each element of a number array."""

    def check_lower(self, value: Any, cls_name: str) -> None:
        """BadValue naming the field (and the element) when ``value`` is below its bound."""
        items = value if self.per_element else (value,)
        if not items:
            return
        low = min(items)
        if self.minimum is not None and low < self.minimum:
            bound = f"below {self.minimum}"
        elif self.above is not None and low <= self.above:
            bound = f"not above {self.above}"
        else:
            return
        where = f"{self.name}[{items.index(low)}]" if self.per_element else self.name
        raise BadValue(cls_name, where, f"{low} is {bound}")


class Message:
    """Base of every message: validation on construction, ``encode`` and ``decode``."""

    __specs__: ClassVar[tuple[_Spec, ...]] = ()
    __constrained__: ClassVar[tuple[_Spec, ...]] = ()
    """The specs with a choice, bound or minimum length (checked after the types)."""
    __fast__: ClassVar[Callable[[bytes], Any] | None] = None
    """msgspec's decoder for the common case (see :meth:`decode`)."""
    __field_names__: ClassVar[tuple[str, ...]] = ()
    __float_fields__: ClassVar[tuple[int, ...]] = ()
    """Indexes of the fields that hold floats, checked finite after msgspec."""
    __reliable__: ClassVar[bool] = False
    """True for messages that must never be dropped under congestion (plans, goals, events);
    sensor streams and commands are False: a stale one is worth less than the next."""
    __same_length__: ClassVar[tuple[tuple[str, ...], ...]] = ()
    __ordered__: ClassVar[tuple[tuple[str, str], ...]] = ()
    __one_of__: ClassVar[tuple[tuple[str, ...], ...]] = ()
    __unconstrained__: ClassVar[bool] = False
    """True when the fields' types are all there is to check (no :meth:`_check_constraints`
    work): CmdVel, Encoders... skip the call on the hot path."""

    def __post_init__(self) -> None:
        cls_name = type(self).__name__
        for spec in self.__specs__:
            value = getattr(self, spec.name)
            if spec.required and value is None:
                raise MissingField(cls_name, spec.name, "is required")
            object.__setattr__(self, spec.name, spec.check(value, cls_name, spec.name))
        if not self.__unconstrained__:
            self._check_constraints()

    def _check_constraints(self) -> None:
        """Everything beyond the fields' types: choices, bounds, lengths, orderings."""
        cls_name = type(self).__name__
        for spec in self.__constrained__:
            value = getattr(self, spec.name)
            if value is None:
                continue
            if spec.choices is not None and value not in spec.choices:
                raise BadValue(cls_name, spec.name, f"{value!r} is not one of {list(spec.choices)}")
            if spec.minimum is not None or spec.above is not None:
                spec.check_lower(value, cls_name)
            if spec.min_len is not None and len(value) < spec.min_len:
                raise LengthMismatch(cls_name, spec.name, f"needs at least {spec.min_len} elements")
        for group in self.__same_length__:
            lengths = {n: len(getattr(self, n)) for n in group}
            if len(set(lengths.values())) > 1:
                desc = ", ".join(f"{n}={k}" for n, k in lengths.items())
                raise LengthMismatch(cls_name, group[-1], f"lengths must agree ({desc})")
        for low, high in self.__ordered__:
            if getattr(self, low) > getattr(self, high):
                raise BadValue(
                    cls_name,
                    high,
                    f"{high} {getattr(self, high)} is below {low} {getattr(self, low)}",
                )
        if self.__one_of__:
            chosen = [g for g in self.__one_of__ if all(getattr(self, n) is not None for n in g)]
            partial = [
                g
                for g in self.__one_of__
                if g not in chosen and any(getattr(self, n) is not None for n in g)
            ]
            if len(chosen) != 1 or partial:
                options = " or ".join("+".join(g) for g in self.__one_of__)
                raise MissingField(
                    cls_name, "+".join(self.__one_of__[0]), f"give exactly one of {options}"
                )

    def to_dict(self) -> dict[str, Any]:
        """The message as a plain dict of wire fields (tuples become lists)."""
        return {spec.name: _plain(getattr(self, spec.name)) for spec in self.__specs__}

    def encode(self) -> bytes:
        """Serialise to msgpack bytes (a map with string keys, tuples as arrays)."""
        # The instance dict holds exactly the validated fields, in declaration order.
        return _ENCODE(self.__dict__)

    @classmethod
    def from_dict(cls: type[M], data: Any) -> M:
        """Build and validate a message from a decoded msgpack map."""
        name = cls.__name__
        if not isinstance(data, dict):
            raise NotMsgpack(name, f"expected a msgpack map, got {_describe(data)}")
        kwargs: dict[str, Any] = {}
        for spec in cls.__specs__:
            if spec.name in data:
                kwargs[spec.name] = data[spec.name]
            elif spec.required:
                raise MissingField(name, spec.name, "is required")
        return cls(**kwargs)

    @classmethod
    def decode(cls: type[M], data: bytes, *, max_size: int = MAX_PAYLOAD) -> M:
        """Parse and validate msgpack bytes; raises a ProtocolError subclass on bad input."""
        name = cls.__name__
        if len(data) > max_size:
            raise PayloadTooLarge(name, f"payload of {len(data)} bytes exceeds {max_size}")
        fast = cls.__fast__
        if fast is not None:
            msg = _decode_fast(cls, fast, data)
            if msg is not None:
                return msg
        return cls._decode_checked(data)

    @classmethod
    def _decode_checked(cls: type[M], data: bytes) -> M:
        """The reference decoder: every check in Python, errors naming the field."""
        name = cls.__name__
        try:
            obj = msgpack.unpackb(data, raw=False, strict_map_key=True)
        except Exception as exc:  # msgpack raises several unrelated exception types
            raise NotMsgpack(name, f"not valid msgpack ({exc.__class__.__name__}: {exc})") from None
        try:
            return cls.from_dict(obj)
        except ProtocolError:
            raise
        except TypeError as exc:  # e.g. a non-string map key
            raise NotMsgpack(name, str(exc)) from None


_ENCODE = msgspec.msgpack.Encoder().encode


def _finite(value: Any) -> bool:
    """Whether every number in a float, or a (nested) tuple of floats, is finite."""
    if isinstance(value, float):
        return value - value == 0.0
    if isinstance(value, Record):
        return all(_finite(v) for v in msgspec.structs.astuple(value))
    if isinstance(value, tuple):
        if not value:
            return True
        if isinstance(value[0], float):
            try:
                total = sum(value)
            except TypeError:
                return all(_finite(v) for v in value)
            # Finite elements can still overflow the sum to inf: then look at each.
            return total - total == 0.0 or all(_finite(v) for v in value)
        return all(_finite(v) for v in value)
    return True


def _decode_fast(cls: type[M], fast: Callable[[bytes], Any], data: bytes) -> M | None:
    """Decode with msgspec, which checks the wire types in C; then the finiteness and the
    constraints here. None hands the payload to :meth:`Message._decode_checked`, which
    names the field that is wrong: the fast path only ever accepts, so both paths accept
    exactly the same payloads (a test holds them to it)."""
    try:
        struct = fast(data)
    except Exception:  # msgspec's ValidationError, DecodeError or OverflowError
        return None
    values = msgspec.structs.astuple(struct)
    for i in cls.__float_fields__:
        if not _finite(values[i]):
            return None
    msg = object.__new__(cls)
    msg.__dict__.update(zip(cls.__field_names__, values, strict=True))
    if not cls.__unconstrained__:
        msg._check_constraints()
    return msg


def _wire_type(tp: Any) -> Any:
    """The msgspec type that accepts what the validator for ``tp`` accepts from msgpack,
    minus float32 ``bin`` arrays (those take the reference path)."""
    if tp in (float, int, str, bool) or _is_record(tp):
        return tp  # a Record is a msgspec Struct: msgspec checks it as a map
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        (inner,) = [a for a in args if a is not type(None)]
        return _wire_type(inner) | None
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple[_wire_type(args[0]), ...]  # type: ignore[misc]
        return tuple[tuple(_wire_type(a) for a in args)]  # type: ignore[misc]
    raise TypeError(f"unsupported field type {tp}")


def _has_float(tp: Any) -> bool:
    if _is_record(tp):
        return any(_has_float(t) for t in typing.get_type_hints(tp).values())
    return tp is float or any(_has_float(a) for a in typing.get_args(tp))


def _plain(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if isinstance(value, Record):
        return {k: _plain(v) for k, v in msgspec.structs.asdict(value).items()}
    return value


@typing.dataclass_transform(frozen_default=True, field_specifiers=(field,))
def message(cls: type[M]) -> type[M]:
    """Class decorator: make ``cls`` a frozen dataclass message and build its validators."""
    cls = dataclass(frozen=True)(cls)
    hints = typing.get_type_hints(cls)
    specs = []
    # dataclass() above made cls a dataclass, but typeshed types its result as plain type[M]
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        tp = hints[f.name]
        optional = typing.get_origin(tp) in (typing.Union, types.UnionType)
        has_default = f.default is not dataclasses.MISSING
        minimum, above = f.metadata.get("min"), f.metadata.get("above")
        inner = typing.get_args(tp)[0] if optional else tp
        per_element = inner == tuple[float, ...]
        if (minimum is not None or above is not None) and not (
            per_element or inner in (float, int)
        ):
            raise TypeError(
                f"{cls.__name__}.{f.name}: 'min'/'above' apply to numbers and number arrays"
            )
        specs.append(
            _Spec(
                name=f.name,
                check=_checker(tp),
                required=not optional and not has_default,
                choices=f.metadata.get("choices"),
                minimum=minimum,
                min_len=f.metadata.get("min_len"),
                above=above,
                per_element=per_element,
            )
        )
    cls.__specs__ = tuple(specs)
    cls.__constrained__ = tuple(
        s
        for s in specs
        if s.choices is not None
        or s.minimum is not None
        or s.above is not None
        or s.min_len is not None
    )
    cls.__unconstrained__ = (
        not (cls.__constrained__ or cls.__same_length__ or cls.__ordered__ or cls.__one_of__)
        and cls._check_constraints is Message._check_constraints
    )
    fields = dataclasses.fields(cls)  # type: ignore[arg-type]
    wire: list[tuple[Any, ...]] = []
    for f in fields:
        tp = _wire_type(hints[f.name])
        if f.default is not dataclasses.MISSING:
            wire.append((f.name, tp, f.default))
        else:
            wire.append((f.name, tp))
    struct = msgspec.defstruct(f"{cls.__name__}Wire", wire, kw_only=True)
    cls.__fast__ = msgspec.msgpack.Decoder(struct).decode
    cls.__field_names__ = tuple(f.name for f in fields)
    cls.__float_fields__ = tuple(i for i, f in enumerate(fields) if _has_float(hints[f.name]))
    MESSAGE_TYPES[cls.__name__] = cls
    return cls


Point = tuple[float, float]
Polygon = tuple[Point, ...]

EVENT_KINDS = (
    "reached",
    "moved",
    "skipped",
    "stalled",
    "done",
    "rejected",
    "superseded",
    "cancelled",
)


@message
class Clock(Message):
    """``sim/clock``: simulator time ``t`` [s]."""

    t: float


@message
class CmdVel(Message):
    """A motor command: forward speed ``v`` [m/s] and turn rate ``w`` [rad/s] at sim time ``t``."""

    t: float
    v: float
    w: float


@message
class Encoders(Message):
    """Cumulative wheel encoder ticks (signed integers) at sim time ``t`` [s]."""

    t: float
    left: int
    right: int


@message
class Sonar(Message):
    """One sonar ring cycle: beam ``angles`` [rad, base frame] and ``ranges`` [m].

    ``fov`` is each beam's cone width [rad]. Ranges are finite and >= 0; no echo reads
    ``range_max``.
    """

    __same_length__ = (("angles", "ranges"),)
    __ordered__ = (("range_min", "range_max"),)
    t: float
    angles: tuple[float, ...] = field(metadata={"min_len": 1})
    ranges: tuple[float, ...] = field(metadata={"min_len": 1, "min": 0.0})
    fov: float = field(metadata={"min": 0.0})
    range_min: float = field(metadata={"min": 0.0})
    range_max: float = field(metadata={"min": 0.0})


@message
class Scan(Message):
    """One laser scan: beam i points at ``angle_min + i * angle_increment`` [rad].

    Ranges [m] are finite and >= 0; no return reads ``range_max``.
    """

    __ordered__ = (("range_min", "range_max"),)
    t: float
    angle_min: float
    angle_increment: float
    range_min: float = field(metadata={"min": 0.0})
    range_max: float = field(metadata={"min": 0.0})
    ranges: tuple[float, ...] = field(metadata={"min_len": 1, "min": 0.0})


@message
class Truth(Message):
    """Ground-truth pose (map frame) and contact count; for metrics and viewers only."""

    t: float
    x: float
    y: float
    theta: float
    collisions: int = field(default=0, metadata={"min": 0})


@message
class Goal(Message):
    """A goal for the deliberative layer: a named ``place`` of the map, map-frame ``x``,
    ``y`` [m], or ``points`` [[x, y], ...] [m] to pass in order (a task of fixed points).
    ``speed`` [m/s] > 0 optionally limits the robot's speed on the way."""

    __reliable__ = True

    __one_of__ = (("place",), ("x", "y"), ("points",))
    t: float
    place: str | None = None
    x: float | None = None
    y: float | None = None
    points: tuple[Point, ...] | None = None
    speed: float | None = field(default=None, metadata={"above": 0.0})


@message
class Plan(Message):
    """A plan: map-frame ``points`` [[x, y], ...] [m], optional speed limit ``speed`` [m/s] > 0.

    ``points`` may be empty: the receiver rejects such a plan with a reason of its own.
    """

    __reliable__ = True

    t: float
    plan_id: int
    points: tuple[Point, ...]
    frame: str = field(default="map", metadata={"choices": ("map",)})
    speed: float | None = field(default=None, metadata={"above": 0.0})


@message
class Pose(Message):
    """A pose ``x``, ``y`` [m], ``theta`` [rad] in ``frame`` (``map`` on the wire)."""

    t: float
    x: float
    y: float
    theta: float
    frame: str = field(default="map", metadata={"choices": ("map", "odom")})


@message
class PoseRequest(Message):
    """Optional payload of a pose query (the query may also carry no payload)."""

    t: float = 0.0


@message
class RadicStatus(Message):
    """RADIC's goal memory: the ``active`` plan index (or None) and counts of the plan's points."""

    t: float
    plan_id: int
    active: int | None
    remaining: int = field(metadata={"min": 0})
    reached: int = field(metadata={"min": 0})
    skipped: int = field(metadata={"min": 0})


@message
class RadicEvent(Message):
    """A progress event about plan point ``index``: ``reached`` (within epsilon of it),
    ``moved`` (the point was moved clear of a sensed obstacle and the moved point was
    reached; ``x``, ``y`` [m, map frame] is that point), ``skipped`` (timed out),
    ``stalled`` (no progress towards it for a while; ``x``, ``y`` the robot's position);
    or one of the terminal kinds done, superseded, cancelled (an accepted plan's end) or
    rejected (a refused plan)."""

    __reliable__ = True

    t: float
    plan_id: int
    kind: str = field(metadata={"choices": EVENT_KINDS})
    index: int | None = None
    reason: str = ""
    x: float | None = None
    y: float | None = None


@message
class RadicMemory(Message):
    """RADIC's goal memory M in the map frame [m], for viewers: ``active`` the targets the
    active plan goals pull towards (a goal, or its carrot with floating points),
    ``blocked`` the plan goals still blocked (B_G not empty), in order, ``floating`` the
    floating points among active and blocked ones, and ``repulsors`` the avoid-past
    repulsors as (x, y, strength [1])."""

    t: float
    plan_id: int
    active: tuple[Point, ...] = ()
    blocked: tuple[Point, ...] = ()
    floating: tuple[Point, ...] = ()
    repulsors: tuple[tuple[float, float, float], ...] = ()
    frame: str = field(default="map", metadata={"choices": ("map",)})


@message
class RadicVectors(Message):
    """The potential field of RADIC's last update, in the base frame [1, robot-centric]:
    the ``reactive`` vector (default_action's, weighted), the ``goal`` vectors' sum
    (attraction and repulsors), their sum ``result``, and the free-distance ratio ``q``
    [1] that weighted the reactive one."""

    t: float
    reactive: Point
    goal: Point
    result: Point
    q: float = 1.0
    frame: str = field(default="base", metadata={"choices": ("base",)})


@message
class Obstacles(Message):
    """Obstacle ``points`` [[x, y], ...] [m] a component has sensed, in ``frame`` (``map``):
    RADIC's map-making stream (Fig. 3-C). Each message carries the points newly sensed
    since the last one (cells of ``resolution`` [m]); a deliberative layer adds them to its
    map."""

    __reliable__ = True

    t: float
    points: tuple[Point, ...]
    frame: str = field(default="map", metadata={"choices": ("map",)})
    resolution: float = field(default=0.1, metadata={"above": 0.0})


@message
class PlannerEvent(Message):
    """The planner's report on a goal: ``kind`` is planned or failed, ``reason`` says why."""

    __reliable__ = True

    t: float
    kind: str = field(metadata={"choices": ("planned", "failed")})
    plan_id: int | None = None
    reason: str = ""


@message
class Fault(Message):
    """A node's handler for ``input`` (a key) has failed ``failures`` times in a row; the
    node has sent its safe output (a producer of motor commands: a stop). ``reason`` is
    the last exception, ``component`` the node's liveliness name."""

    __reliable__ = True

    t: float
    component: str
    input: str
    failures: int = field(metadata={"min": 1})
    reason: str = ""


@message
class World(Message):
    """The world: ``bounds`` (xmin, ymin, xmax, ymax) [m] and obstacle polygons (map frame).

    ``polygons`` are the static obstacles a map may know; ``unknown`` are static obstacles that
    exist physically but are left out of the planner's map (§5.3); ``dynamic`` are the moving
    obstacles at their current poses.
    """

    t: float
    bounds: tuple[float, float, float, float]
    polygons: tuple[Polygon, ...] = ()
    unknown: tuple[Polygon, ...] = ()
    dynamic: tuple[Polygon, ...] = ()


@message
class Compass(Message):
    """RADIC's compass virtual sensor: heading ``theta`` [rad] in the map frame."""

    t: float
    theta: float


@message
class FieldStrength(Message):
    """§5.4 field detector: ``strength`` (0..1) and ``distance`` [m] to the nearest field point."""

    t: float
    strength: float
    distance: float


class Landmark(Record, frozen=True):
    """One landmark of :class:`Landmarks`: its ``id`` and centre ``x``, ``y`` [m]."""

    id: str
    x: float
    y: float


@message
class Landmarks(Message):
    """RADIC's landmark tracker (Fig. 3-E): the posts it tracks, robot-centrically.

    ``landmarks`` [{id, x, y}, ...]: each post's id (the scenario obstacle's name, or
    ``L<n>`` for one it discovered) and its centre ``x``, ``y`` [m] in ``frame`` ``base``
    (x forward, y left) of the robot at ``t``. Optional ``age`` [s], empty or one per
    landmark: sim time since the laser last saw it (a post out of view is predicted by
    odometry alone, so the older, the more it has drifted)."""

    t: float
    landmarks: tuple[Landmark, ...]
    frame: str = field(default="base", metadata={"choices": ("base",)})
    age: tuple[float, ...] = field(default=(), metadata={"min": 0.0})

    def _check_constraints(self) -> None:
        super()._check_constraints()
        if self.age and len(self.age) != len(self.landmarks):
            raise LengthMismatch(
                type(self).__name__,
                "age",
                f"empty or one per landmark ({len(self.age)} ages, "
                f"{len(self.landmarks)} landmarks)",
            )


class Step(Record, frozen=True):
    """One step of :class:`Steps`, a map with ``kind`` and the fields of that kind:

    * goto: ``x``, ``y`` [m, map frame], or a ``place`` name (the receiver resolves it;
      with both, the point is driven to and the place is its label);
    * face: ``heading`` [rad, map frame], or the point ``x``, ``y`` [m] or ``place`` to
      face;
    * wait: ``seconds`` [s of sim time] > 0;
    * seek: optional ``strength`` [1] > 0, the least field strength that ends the search.
    """

    kind: str
    place: str | None = None
    x: float | None = None
    y: float | None = None
    heading: float | None = None
    seconds: float | None = None
    strength: float | None = None


STEP_KINDS = ("goto", "face", "wait", "seek")
"""The kinds of :class:`Step`."""


@message
class Steps(Message):
    """Discrete steps for RADIC's sequencer adapter (Fig. 3-B), done in order.

    ``steps`` [{kind, ...}, ...]: see :class:`Step`. The receiver validates each step
    (the kind's fields present and no others) and rejects the whole message with a reason
    naming ``steps[i]`` and the field. ``append``: queue the steps behind those already
    given (each message keeps its ``plan_id`` and gets its own terminal event) instead of
    replacing them; no steps with ``append`` false cancels every step given. ``more``:
    more steps follow (a sequencer reading a person's lines): a referee judges the
    sequence done only after a message without it; no steps with ``append`` true is such
    an end marker, which the receiver acknowledges ``done`` at once."""

    __reliable__ = True

    t: float
    plan_id: int
    steps: tuple[Step, ...]
    append: bool = False
    more: bool = False


__all__ = [
    "MAX_PAYLOAD",
    "MESSAGE_TYPES",
    "Clock",
    "CmdVel",
    "Compass",
    "Encoders",
    "FieldStrength",
    "Landmark",
    "Landmarks",
    "Record",
    "Goal",
    "Message",
    "Obstacles",
    "Plan",
    "PlannerEvent",
    "Pose",
    "PoseRequest",
    "ProtocolError",
    "RadicEvent",
    "RadicMemory",
    "RadicStatus",
    "RadicVectors",
    "Scan",
    "STEP_KINDS",
    "Sonar",
    "Step",
    "Steps",
    "Truth",
    "World",
    "message",
]
