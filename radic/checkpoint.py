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
checkpoint or the new one, never a torn one, even after kill -9 or a power cut. Goal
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
from collections.abc import Sequence
from dataclasses import dataclass, field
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
    "PendingPlan",
    "PlanRecord",
    "fingerprint",
    "from_dict",
    "to_dict",
]

log = logging.getLogger("radic.checkpoint")

FORMAT = "radic-checkpoint"
VERSION = 1
MAX_BYTES = 256 * 1024 * 1024
"""Largest checkpoint file read [bytes] (a 100,000-point plan is a few MB)."""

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
        "odom": None
        if o is None
        else {
            "t": o.t,
            "x": o.x,
            "y": o.y,
            "theta": o.theta,
            "left": o.left,
            "right": o.right,
            "distance": o.distance,
        },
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
    odom = None
    if r.get("odom") is not None:
        o = _Reader(r.get("odom"), "odom")
        odom = OdomRecord(
            t=o.number("t"),
            x=o.number("x"),
            y=o.number("y"),
            theta=o.number("theta"),
            left=o.integer("left"),
            right=o.integer("right"),
            distance=o.number("distance", 0.0),
        )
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


def loads(data: bytes, *, robot: str | None = None, fingerprint: str | None = None) -> Checkpoint:
    """Parse a checkpoint file's bytes (see :func:`from_dict`)."""
    try:
        obj = json.loads(data, parse_constant=_reject_constant)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CheckpointError("checkpoint", f"not valid JSON ({exc})") from None
    except RecursionError:
        raise CheckpointError("checkpoint", "nested too deeply") from None
    return from_dict(obj, robot=robot, fingerprint=fingerprint)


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

    Counters: ``writes``, ``write_errors``, ``load_errors``; ``last_error`` says why
    the last load or write failed."""

    def __init__(self, path: str | Path, *, robot: str, fingerprint: str) -> None:
        """``path`` of the file; the ``robot`` id and configuration ``fingerprint`` a
        checkpoint must carry to be used."""
        self.path = Path(path)
        self.robot = robot
        self.fingerprint = fingerprint
        self.writes = 0
        self.write_errors = 0
        self.load_errors = 0
        self.last_error = ""
        self._mem: MemoryState | None = None
        self._mem_text = ""
        self._synced: MemoryState | None = None  # the memory last written with an fsync
        self._dir_made = False

    def load(self) -> Checkpoint | None:
        """The checkpoint in the file, or None when there is none or it cannot be used
        (malformed, another robot, scenario or configuration: logged as an error naming
        the file and the field, and counted in ``load_errors``). Temporary files a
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
            return loads(data, robot=self.robot, fingerprint=self.fingerprint)
        except CheckpointError as exc:
            self.refuse(str(exc))
            return None

    def refuse(self, why: str) -> None:
        """Ignore the file's checkpoint: log ``why`` (naming the field) as an error
        naming the file, and count it in ``load_errors``."""
        self.load_errors += 1
        self.last_error = why
        log.error("checkpoint %s ignored, starting fresh: %s", self.path, why)

    def save(self, ck: Checkpoint) -> bool:
        """Write ``ck`` atomically (making the directory if need be); False (logged by the
        caller, counted here) when the file cannot be written. The memory part is
        re-encoded only when ``ck.memory`` is another object than last time.

        A write that changes the goal memory is fsynced (it survives a power cut); one
        that only moves the pose on is atomic but left to the page cache, which a killed
        process's restart reads back all the same: the pose goes out twice a sim second,
        and two fsyncs each were about a third of RADIC's own CPU."""
        if ck.memory is not self._mem:
            self._mem_text = memory_json(ck.memory)
            self._mem = ck.memory
        durable = ck.memory is not self._synced
        try:
            if not self._dir_made:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                self._dir_made = True
            write_atomic(self.path, dumps(ck, self._mem_text), fsync=durable)
        except OSError as exc:
            self.write_errors += 1
            self.last_error = f"cannot write {self.path}: {exc}"
            return False
        self._synced = ck.memory
        self.writes += 1
        return True
