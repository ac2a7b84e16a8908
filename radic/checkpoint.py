"""RADIC's checkpoint: what a restarted mediator needs to continue without loss.

A checkpoint holds

* the dead-reckoned pose (odom frame) with the cumulative encoder counts and the sim
  time it belongs to, so that the first reading after a restart is integrated relative
  to those counts (:meth:`radic.dead_reckoning.DeadReckoning.resume`);
* the goal memory: the plans between their first update and their end (id, points,
  speed limit, the indices already reached and skipped), the plans accepted but not yet
  applied, and the ordered goals still in M in their order (plan points and floating
  points, with positions moved clear of obstacles, type-2 placement and activation
  times), plus the status counters;
* RADIC's clock and the reactive layer's highest speed so far;
* a format version, the robot id and a fingerprint of the configuration (scenario,
  start pose, geometry, navigation parameters): a checkpoint of another robot,
  scenario or configuration is refused.

:func:`to_dict` / :func:`from_dict` are pure (state <-> plain dict); :func:`from_dict`
checks every field and raises :class:`CheckpointError` naming it. :class:`CheckpointFile`
stores one checkpoint as JSON, written atomically (a temporary file in the same
directory, fsync, ``os.replace``, then fsync of the directory), so a reader sees the old
checkpoint or the new one, never a torn one, even after kill -9 or a power cut. A save that
only moves the pose on (twice a sim second) does not rewrite that file: it overwrites one
of two fixed slots of a small side file, ``<file>.pose``, in place (one ``pwrite``, no
rename, no fsync), each slot checksummed and tied to the main file it extends by that
file's ``write_id``; :meth:`CheckpointFile.load` takes the newest intact slot of the
current main file, so a write torn by a power cut falls back to the other slot, and a slot
of an older main file is never used. Goal
records are positional arrays (``goal_fields`` names the columns) to keep a long plan's
checkpoint small. Repulsors (§4.3.2 avoid-past) are not kept: they decay within tens
of seconds anyway.

Exceptions::

    ValueError
    └── CheckpointError   a checkpoint is malformed or belongs elsewhere; names the field
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import math
import os
import secrets
import struct
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from protocol.durable import write_atomic

__all__ = [
    "FORMAT",
    "GOAL_FIELDS",
    "VERSION",
    "Checkpoint",
    "CheckpointError",
    "CheckpointFile",
    "GoalRecord",
    "MemoryState",
    "OdomRecord",
    "POSE_SLOT",
    "PendingPlan",
    "PlanRecord",
    "fingerprint",
    "from_dict",
    "pose_slot",
    "read_pose_slot",
    "to_dict",
]

log = logging.getLogger("radic.checkpoint")

FORMAT = "radic-checkpoint"
VERSION = 1
MAX_BYTES = 256 * 1024 * 1024
"""Largest checkpoint file read [bytes] (a 100,000-point plan is a few MB)."""
POSE_SLOT = 512
"""Size of one slot of the pose side file [bytes]; the file holds two."""
_SLOT_HEAD = struct.Struct("<4sII")  # magic, payload length [bytes], crc32 of the payload
_SLOT_MAGIC = b"RPS1"

GOAL_KINDS = ("plan", "incoming", "outgoing", "outgoing2")
GOAL_FIELDS = (
    "kind",
    "plan_id",
    "index",
    "x",
    "y",
    "speed",
    "f",
    "placed",
    "moved",
    "seg",
    "sx",
    "sy",
    "activated_t",
    "best_d",
    "best_t",
)
"""Columns of a goal record (see :class:`GoalRecord`)."""


class CheckpointError(ValueError):
    """A checkpoint cannot be used; ``field`` names the offending field."""

    def __init__(self, field: str, detail: str) -> None:
        super().__init__(f"{field}: {detail}")
        self.field = field
        self.detail = detail


# --- state ---------------------------------------------------------------------------


@dataclass(frozen=True)
class OdomRecord:
    """The dead-reckoned pose: t [s sim time], x, y [m], theta [rad] (odom frame,
    unwrapped), the cumulative encoder counts ``left``, ``right`` it belongs to and the
    total travel ``distance`` [m]."""

    t: float
    x: float
    y: float
    theta: float
    left: int
    right: int
    distance: float = 0.0


@dataclass(frozen=True)
class PlanRecord:
    """A plan between its first update and its end: map-frame ``points`` [m], speed
    limit ``speed`` [m/s], plan indices already ``reached`` and ``skipped``."""

    plan_id: int
    points: tuple[tuple[float, float], ...]
    speed: float
    reached: tuple[int, ...] = ()
    skipped: tuple[int, ...] = ()

    @property
    def left(self) -> int:
        """Points neither reached nor skipped."""
        return len(self.points) - len(self.reached) - len(self.skipped)


@dataclass(frozen=True)
class PendingPlan:
    """A plan accepted but not yet applied: map-frame ``points`` [m], ``speed`` [m/s]."""

    plan_id: int
    points: tuple[tuple[float, float], ...]
    speed: float


@dataclass(frozen=True)
class GoalRecord:
    """An ordered goal in M (see :class:`radic.navigation.NavPoint`): ``kind``, plan id
    and index, odom-frame position (x, y) [m], speed [m/s], type-2 distance f [m] and
    ``placed``, distance ``moved`` [m] clear of obstacles, the segment start (sx, sy)
    [m, odom] when ``seg``, ``activated_t`` [s, RADIC's clock] or None, and the
    progress monitor's best distance ``best_d`` [m] and its time ``best_t`` [s, RADIC's
    clock] (None: not monitored yet)."""

    kind: str
    plan_id: int
    index: int
    x: float
    y: float
    speed: float
    f: float = 0.0
    placed: bool = True
    moved: float = 0.0
    seg: bool = False
    sx: float = 0.0
    sy: float = 0.0
    activated_t: float | None = None
    best_d: float | None = None
    best_t: float | None = None


@dataclass(frozen=True)
class MemoryState:
    """The goal memory: ``last_id`` (the last plan applied), status counters ``total``,
    ``reached``, ``skipped``; ``plans`` (current, then queued), ``pending`` (accepted,
    not applied) and the ordered ``goals`` of M in M's order."""

    last_id: int = 0
    total: int = 0
    reached: int = 0
    skipped: int = 0
    plans: tuple[PlanRecord, ...] = ()
    pending: tuple[PendingPlan, ...] = ()
    goals: tuple[GoalRecord, ...] = ()

    @property
    def active_plan(self) -> int | None:
        """The plan being pursued, or None (every plan ended)."""
        return self.plans[0].plan_id if self.plans else None


@dataclass(frozen=True)
class Checkpoint:
    """One checkpoint: ``robot``, configuration ``fingerprint``, sim time ``t`` [s] it
    was taken at, the pose (None before the first encoder reading), the goal memory,
    RADIC's ``clock`` [s] (None before the first update; goals' activation times are on
    it) and ``v_ref`` [m/s], the reactive layer's highest speed so far."""

    robot: str
    fingerprint: str
    t: float
    odom: OdomRecord | None
    memory: MemoryState = field(default_factory=MemoryState)
    clock: float | None = None
    v_ref: float = 0.0
    version: int = VERSION


# --- pure serialization -------------------------------------------------------------


def fingerprint(config: Any) -> str:
    """A short stable digest of a JSON-able configuration (sorted keys)."""
    text = json.dumps(config, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _points(pts: Sequence[tuple[float, float]]) -> list[list[float]]:
    return [[x, y] for x, y in pts]


def memory_to_dict(m: MemoryState) -> dict[str, Any]:
    """The ``memory`` part of :func:`to_dict`."""
    return {
        "last_id": m.last_id,
        "total": m.total,
        "reached": m.reached,
        "skipped": m.skipped,
        "plans": [
            {
                "plan_id": p.plan_id,
                "points": _points(p.points),
                "speed": p.speed,
                "reached": list(p.reached),
                "skipped": list(p.skipped),
            }
            for p in m.plans
        ],
        "pending": [
            {"plan_id": p.plan_id, "points": _points(p.points), "speed": p.speed} for p in m.pending
        ],
        "goal_fields": list(GOAL_FIELDS),
        "goals": [[getattr(g, name) for name in GOAL_FIELDS] for g in m.goals],
    }


def to_dict(ck: Checkpoint) -> dict[str, Any]:
    """The checkpoint as a plain (JSON-able) dict; :func:`from_dict` inverts it."""
    o = ck.odom
    return {
        "format": FORMAT,
        "version": ck.version,
        "robot": ck.robot,
        "fingerprint": ck.fingerprint,
        "t": ck.t,
        "clock": ck.clock,
        "v_ref": ck.v_ref,
        "odom": _odom_dict(o),
        "memory": memory_to_dict(ck.memory),
    }


class _Reader:
    """Typed access to a decoded dict; every failure names the field's path."""

    def __init__(self, data: Any, where: str) -> None:
        if not isinstance(data, dict):
            raise CheckpointError(where or "checkpoint", f"expected an object, got {_kind(data)}")
        self.data = data
        self.where = where

    def path(self, name: str) -> str:
        return f"{self.where}.{name}" if self.where else name

    def get(self, name: str) -> Any:
        if name not in self.data:
            raise CheckpointError(self.path(name), "is missing")
        return self.data[name]

    def integer(self, name: str, minimum: int | None = None) -> int:
        return _int(self.get(name), self.path(name), minimum)

    def number(self, name: str, minimum: float | None = None) -> float:
        return _float(self.get(name), self.path(name), minimum)

    def opt_number(self, name: str) -> float | None:
        v = self.get(name)
        return None if v is None else _float(v, self.path(name))

    def string(self, name: str) -> str:
        v = self.get(name)
        if not isinstance(v, str):
            raise CheckpointError(self.path(name), f"expected a string, got {_kind(v)}")
        return v

    def array(self, name: str) -> list[Any]:
        v = self.get(name)
        if not isinstance(v, list):
            raise CheckpointError(self.path(name), f"expected an array, got {_kind(v)}")
        return v


def _kind(v: Any) -> str:
    return "null" if v is None else type(v).__name__


def _int(v: Any, where: str, minimum: int | None = None) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise CheckpointError(where, f"expected an integer, got {_kind(v)}")
    if minimum is not None and v < minimum:
        raise CheckpointError(where, f"{v} is below {minimum}")
    return v


def _float(v: Any, where: str, minimum: float | None = None) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise CheckpointError(where, f"expected a number, got {_kind(v)}")
    out = float(v)
    if not math.isfinite(out):
        raise CheckpointError(where, f"must be finite, got {out}")
    if minimum is not None and out < minimum:
        raise CheckpointError(where, f"{out} is below {minimum}")
    return out


def _bool(v: Any, where: str) -> bool:
    if not isinstance(v, bool):
        raise CheckpointError(where, f"expected true or false, got {_kind(v)}")
    return v


def _read_points(r: _Reader, name: str) -> tuple[tuple[float, float], ...]:
    out = []
    for i, p in enumerate(r.array(name)):
        where = f"{r.path(name)}[{i}]"
        if not isinstance(p, list) or len(p) != 2:
            raise CheckpointError(where, "expected [x, y]")
        out.append((_float(p[0], where + "[0]"), _float(p[1], where + "[1]")))
    return tuple(out)


def _read_indices(r: _Reader, name: str, n: int) -> tuple[int, ...]:
    out = tuple(_int(v, f"{r.path(name)}[{i}]", 0) for i, v in enumerate(r.array(name)))
    for i, v in enumerate(out):
        if v >= n:
            raise CheckpointError(f"{r.path(name)}[{i}]", f"index {v} is not below {n} points")
    return out


def _read_plan(data: Any, where: str) -> PlanRecord:
    r = _Reader(data, where)
    points = _read_points(r, "points")
    plan = PlanRecord(
        plan_id=r.integer("plan_id"),
        points=points,
        speed=r.number("speed"),
        reached=_read_indices(r, "reached", len(points)),
        skipped=_read_indices(r, "skipped", len(points)),
    )
    if plan.speed <= 0:
        raise CheckpointError(r.path("speed"), f"must be greater than 0 m/s, got {plan.speed}")
    done = plan.reached + plan.skipped
    if len(set(done)) != len(done):
        raise CheckpointError(r.path("skipped"), "an index is reached or skipped twice")
    if plan.left <= 0:
        raise CheckpointError(where, "has no point left (an ended plan is not kept)")
    return plan


def _read_pending(data: Any, where: str) -> PendingPlan:
    r = _Reader(data, where)
    plan = PendingPlan(
        plan_id=r.integer("plan_id"), points=_read_points(r, "points"), speed=r.number("speed")
    )
    if plan.speed <= 0 or not plan.points:
        raise CheckpointError(where, "needs points and a speed greater than 0 m/s")
    return plan


def _read_goal(data: Any, where: str) -> GoalRecord:
    if not isinstance(data, list) or len(data) != len(GOAL_FIELDS):
        raise CheckpointError(where, f"expected an array of {len(GOAL_FIELDS)} values")
    v = dict(zip(GOAL_FIELDS, data, strict=True))
    kind = v["kind"]
    if kind not in GOAL_KINDS:
        raise CheckpointError(f"{where}.kind", f"{kind!r} is not one of {list(GOAL_KINDS)}")
    act = v["activated_t"]
    best_d, best_t = v["best_d"], v["best_t"]
    return GoalRecord(
        kind=kind,
        plan_id=_int(v["plan_id"], f"{where}.plan_id"),
        index=_int(v["index"], f"{where}.index", 0),
        x=_float(v["x"], f"{where}.x"),
        y=_float(v["y"], f"{where}.y"),
        speed=_float(v["speed"], f"{where}.speed", 0.0),
        f=_float(v["f"], f"{where}.f", 0.0),
        placed=_bool(v["placed"], f"{where}.placed"),
        moved=_float(v["moved"], f"{where}.moved", 0.0),
        seg=_bool(v["seg"], f"{where}.seg"),
        sx=_float(v["sx"], f"{where}.sx"),
        sy=_float(v["sy"], f"{where}.sy"),
        activated_t=None if act is None else _float(act, f"{where}.activated_t"),
        best_d=None if best_d is None else _float(best_d, f"{where}.best_d", 0.0),
        best_t=None if best_t is None else _float(best_t, f"{where}.best_t"),
    )


def memory_from_dict(data: Any, where: str = "memory") -> MemoryState:
    """Inverse of :func:`memory_to_dict`, checking every field and their consistency:
    each plan's remaining point count equals its plan goals in M, the counters add up,
    no plan id repeats."""
    r = _Reader(data, where)
    if r.array("goal_fields") != list(GOAL_FIELDS):
        raise CheckpointError(r.path("goal_fields"), f"expected {list(GOAL_FIELDS)}")
    plans = tuple(_read_plan(p, f"{where}.plans[{i}]") for i, p in enumerate(r.array("plans")))
    pending = tuple(
        _read_pending(p, f"{where}.pending[{i}]") for i, p in enumerate(r.array("pending"))
    )
    goals = tuple(_read_goal(g, f"{where}.goals[{i}]") for i, g in enumerate(r.array("goals")))
    m = MemoryState(
        last_id=r.integer("last_id"),
        total=r.integer("total", 0),
        reached=r.integer("reached", 0),
        skipped=r.integer("skipped", 0),
        plans=plans,
        pending=pending,
        goals=goals,
    )
    ids = [p.plan_id for p in plans]
    if len(set(ids)) != len(ids):
        raise CheckpointError(r.path("plans"), "a plan id appears twice")
    by_id = {p.plan_id: p for p in plans}
    left = dict.fromkeys(ids, 0)
    for i, g in enumerate(goals):
        plan = by_id.get(g.plan_id)
        if plan is None:
            raise CheckpointError(f"{where}.goals[{i}].plan_id", f"no plan {g.plan_id} in plans")
        if g.index >= len(plan.points):
            raise CheckpointError(f"{where}.goals[{i}].index", f"plan {g.plan_id} is shorter")
        if g.kind == "plan":
            if g.index in plan.reached or g.index in plan.skipped:
                raise CheckpointError(
                    f"{where}.goals[{i}].index", f"point {g.index} was already reached/skipped"
                )
            left[g.plan_id] += 1
    for k, p in enumerate(plans):
        if left[p.plan_id] != p.left:
            raise CheckpointError(
                f"{where}.plans[{k}]",
                f"{p.left} points left but {left[p.plan_id]} plan goals in M",
            )
    if m.reached + m.skipped + sum(p.left for p in plans) != m.total:
        raise CheckpointError(r.path("total"), "reached + skipped + remaining != total")
    return m


def from_dict(data: Any, *, robot: str | None = None, fingerprint: str | None = None) -> Checkpoint:
    """Inverse of :func:`to_dict`; :class:`CheckpointError` names the field that is
    malformed, or ``robot`` / ``fingerprint`` when given and the checkpoint's differ."""
    r = _Reader(data, "")
    if r.get("format") != FORMAT:
        raise CheckpointError("format", f"expected {FORMAT!r}, got {r.get('format')!r}")
    version = r.integer("version")
    if version != VERSION:
        raise CheckpointError("version", f"format version {version}, this RADIC reads {VERSION}")
    who = r.string("robot")
    if robot is not None and who != robot:
        raise CheckpointError("robot", f"checkpoint of robot {who!r}, not {robot!r}")
    fp = r.string("fingerprint")
    if fingerprint is not None and fp != fingerprint:
        raise CheckpointError(
            "fingerprint",
            f"taken with another scenario or configuration ({fp}, now {fingerprint})",
        )
    odom = _read_odom(r.get("odom"), "odom")
    return Checkpoint(
        robot=who,
        fingerprint=fp,
        t=r.number("t"),
        odom=odom,
        memory=memory_from_dict(r.get("memory")),
        clock=r.opt_number("clock"),
        v_ref=r.number("v_ref", 0.0),
        version=version,
    )


def _reject_constant(name: str) -> Any:
    raise CheckpointError("checkpoint", f"{name} is not a number JSON allows")


def _json(data: bytes) -> Any:
    try:
        return json.loads(data, parse_constant=_reject_constant)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CheckpointError("checkpoint", f"not valid JSON ({exc})") from None
    except RecursionError:
        raise CheckpointError("checkpoint", "nested too deeply") from None


def loads(data: bytes, *, robot: str | None = None, fingerprint: str | None = None) -> Checkpoint:
    """Parse a checkpoint file's bytes (see :func:`from_dict`)."""
    return from_dict(_json(data), robot=robot, fingerprint=fingerprint)


def _odom_dict(o: OdomRecord | None) -> dict[str, Any] | None:
    if o is None:
        return None
    return {
        "t": o.t,
        "x": o.x,
        "y": o.y,
        "theta": o.theta,
        "left": o.left,
        "right": o.right,
        "distance": o.distance,
    }


def _read_odom(data: Any, where: str) -> OdomRecord | None:
    if data is None:
        return None
    o = _Reader(data, where)
    return OdomRecord(
        t=o.number("t"),
        x=o.number("x"),
        y=o.number("y"),
        theta=o.number("theta"),
        left=o.integer("left"),
        right=o.integer("right"),
        distance=o.number("distance", 0.0),
    )


def pose_slot(ck: Checkpoint, base: str, seq: int) -> bytes:
    """One slot of the pose side file: ``ck``'s pose, clock and v_ref, extending the main
    file whose ``write_id`` is ``base``, as write number ``seq``; ValueError when it does
    not fit in :data:`POSE_SLOT` bytes."""
    body = json.dumps(
        {
            "base": base,
            "seq": seq,
            "t": ck.t,
            "clock": ck.clock,
            "v_ref": ck.v_ref,
            "odom": _odom_dict(ck.odom),
        },
        allow_nan=False,
        separators=(",", ":"),
    ).encode()
    if _SLOT_HEAD.size + len(body) > POSE_SLOT:
        raise ValueError(f"pose slot of {len(body)} bytes does not fit in {POSE_SLOT}")
    head = _SLOT_HEAD.pack(_SLOT_MAGIC, len(body), zlib.crc32(body))
    return (head + body).ljust(POSE_SLOT, b"\0")


def read_pose_slot(raw: bytes, where: str) -> tuple[str, int, dict[str, Any]] | None:
    """A slot's ``(base, seq, fields)``, None when it is empty or torn (bad checksum);
    :class:`CheckpointError` names the field of an intact slot that is malformed."""
    if len(raw) < _SLOT_HEAD.size:
        return None
    magic, n, crc = _SLOT_HEAD.unpack_from(raw)
    body = raw[_SLOT_HEAD.size : _SLOT_HEAD.size + n]
    if magic != _SLOT_MAGIC or len(body) != n or zlib.crc32(body) != crc:
        return None
    try:
        obj = json.loads(body, parse_constant=_reject_constant)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CheckpointError(where, f"not valid JSON ({exc})") from None
    r = _Reader(obj, where)
    fields = {
        "t": r.number("t"),
        "clock": r.opt_number("clock"),
        "v_ref": r.number("v_ref", 0.0),
        "odom": _read_odom(r.get("odom"), f"{where}.odom"),
    }
    return r.string("base"), r.integer("seq", 0), fields


def dumps(ck: Checkpoint, memory_text: str | None = None) -> bytes:
    """The checkpoint as JSON bytes; ``memory_text`` is the memory part already encoded
    (:func:`memory_json`), reused while the goal memory is unchanged."""
    d = to_dict(ck)
    del d["memory"]
    mem = memory_json(ck.memory) if memory_text is None else memory_text
    head = json.dumps(d, allow_nan=False, separators=(",", ":"))
    return (head[:-1] + ',"memory":' + mem + "}").encode()


def memory_json(m: MemoryState) -> str:
    """The memory part of :func:`dumps` as JSON text."""
    return json.dumps(memory_to_dict(m), allow_nan=False, separators=(",", ":"))


# --- the file (written by protocol.durable.write_atomic) -------------------------------


class CheckpointFile:
    """One robot's checkpoint file: :meth:`load` at start, :meth:`save` as things change.

    Two files: ``path``, the whole checkpoint, replaced atomically (and fsynced) whenever
    the goal memory changes, and ``path.pose`` (:attr:`pose_path`), two fixed slots
    overwritten in turn in place by the saves that only move the pose on (see the module
    docstring). Counters: ``writes`` (of either), ``write_errors``, ``load_errors``;
    ``last_error`` says why the last load or write failed."""

    def __init__(self, path: str | Path, *, robot: str, fingerprint: str) -> None:
        """``path`` of the file; the ``robot`` id and configuration ``fingerprint`` a
        checkpoint must carry to be used."""
        self.path = Path(path)
        self.pose_path = self.path.with_name(self.path.name + ".pose")
        self.robot = robot
        self.fingerprint = fingerprint
        self.writes = 0
        self.write_errors = 0
        self.load_errors = 0
        self.last_error = ""
        self._mem: MemoryState | None = None
        self._mem_text = ""
        self._synced: MemoryState | None = None  # the memory of the main file written last
        self._write_id = ""  # that main file's write_id, which pose slots extend
        self._seq = 0  # pose slots written on top of it
        self._pose_fd: int | None = None
        self._dir_made = False

    def load(self) -> Checkpoint | None:
        """The checkpoint in the file, with the pose of the newest intact slot of the pose
        file that extends it, or None when there is none or it cannot be used (malformed,
        another robot, scenario or configuration: logged as an error naming the file and
        the field, and counted in ``load_errors``; a malformed pose slot alone is logged
        and counted the same way, and the main file's own pose is used). Temporary files a
        predecessor killed mid-write left behind are removed."""
        for tmp in self.path.parent.glob(f".{self.path.name}.*.tmp"):
            with contextlib.suppress(OSError):
                tmp.unlink()
        try:
            size = self.path.stat().st_size
            if size > MAX_BYTES:
                raise CheckpointError("checkpoint", f"file of {size} bytes exceeds {MAX_BYTES}")
            data = self.path.read_bytes()
        except FileNotFoundError:
            return None
        except (OSError, CheckpointError) as exc:
            self.refuse(str(exc))
            return None
        try:
            obj = _json(data)
            ck = from_dict(obj, robot=self.robot, fingerprint=self.fingerprint)
        except CheckpointError as exc:
            self.refuse(str(exc))
            return None
        base = obj.get("write_id")
        return self._newer_pose(ck, base) if isinstance(base, str) else ck

    def _newer_pose(self, ck: Checkpoint, base: str) -> Checkpoint:
        try:
            with open(self.pose_path, "rb") as fh:
                raw = fh.read(2 * POSE_SLOT)
        except FileNotFoundError:
            return ck
        except OSError as exc:
            self._refuse_slot(f"cannot read {self.pose_path}: {exc}")
            return ck
        best: tuple[int, dict[str, Any]] | None = None
        for i in range(2):
            where = f"pose slot {i}"
            try:
                slot = read_pose_slot(raw[i * POSE_SLOT : (i + 1) * POSE_SLOT], where)
            except CheckpointError as exc:
                self._refuse_slot(str(exc))
                continue
            if slot is None or slot[0] != base:
                continue  # empty, torn, or of an older main file
            if best is None or slot[1] > best[0]:
                best = (slot[1], slot[2])
        if best is None or best[1]["t"] < ck.t:
            return ck
        f = best[1]
        return replace(ck, t=f["t"], clock=f["clock"], v_ref=f["v_ref"], odom=f["odom"])

    def _refuse_slot(self, why: str) -> None:
        self.load_errors += 1
        self.last_error = why
        log.error(
            "checkpoint pose file %s: %s; using the pose of %s", self.pose_path, why, self.path
        )

    def refuse(self, why: str) -> None:
        """Ignore the file's checkpoint: log ``why`` (naming the field) as an error
        naming the file, and count it in ``load_errors``."""
        self.load_errors += 1
        self.last_error = why
        log.error("checkpoint %s ignored, starting fresh: %s", self.path, why)

    def save(self, ck: Checkpoint) -> bool:
        """Write ``ck`` (making the directory if need be); False (logged by the caller,
        counted here) when it cannot be written. The memory part is re-encoded only when
        ``ck.memory`` is another object than last time.

        A save whose goal memory differs from the main file's replaces the main file
        atomically and fsyncs it (it survives a power cut). One that only moves the pose on
        overwrites a slot of the pose file in place, without fsync, which a killed
        process's restart reads back from the page cache all the same: the pose goes out
        twice a sim second, and a rename and two fsyncs each were about a third of RADIC's
        own CPU."""
        if ck.memory is not self._mem:
            self._mem_text = memory_json(ck.memory)
            self._mem = ck.memory
        try:
            if not self._dir_made:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                self._dir_made = True
            if ck.memory is self._synced and self._write_pose(ck):
                self.writes += 1
                return True
            write_id = secrets.token_hex(8)
            data = dumps(ck, self._mem_text)
            write_atomic(self.path, b'{"write_id":"' + write_id.encode() + b'",' + data[1:])
        except OSError as exc:
            self.write_errors += 1
            self.last_error = f"cannot write {self.path}: {exc}"
            return False
        self._synced, self._write_id, self._seq = ck.memory, write_id, 0
        self.writes += 1
        return True

    def _write_pose(self, ck: Checkpoint) -> bool:
        """Overwrite the older pose slot with ``ck``'s pose: True, or False when the slot
        cannot hold it (the caller then writes the main file). OSError raises."""
        try:
            slot = pose_slot(ck, self._write_id, self._seq + 1)
        except ValueError:
            return False
        if self._pose_fd is None:
            self._pose_fd = os.open(self.pose_path, os.O_RDWR | os.O_CREAT, 0o644)
        if os.pwrite(self._pose_fd, slot, (self._seq + 1) % 2 * POSE_SLOT) != len(slot):
            raise OSError(f"short write to {self.pose_path}")
        self._seq += 1
        return True

    def close(self) -> None:
        """Close the pose file (the process is ending; its last slot stays)."""
        if self._pose_fd is not None:
            with contextlib.suppress(OSError):
                os.close(self._pose_fd)
            self._pose_fd = None
