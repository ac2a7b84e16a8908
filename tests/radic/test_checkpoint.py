"""RADIC's checkpoint: pure round trips, the atomic file, and a restarted node that
continues without loss (driven with plain messages, as after a kill -9)."""

from __future__ import annotations

import json
import logging
import math
import os
import re
import struct
import zlib
from dataclasses import replace
from pathlib import Path

import pytest

from protocol.messages import CmdVel, Encoders, Plan, RadicEvent, RadicStatus
from radic.checkpoint import (
    POSE_SLOT,
    Checkpoint,
    CheckpointError,
    CheckpointFile,
    GoalRecord,
    MemoryState,
    OdomRecord,
    PendingPlan,
    PlanRecord,
    dumps,
    from_dict,
    loads,
    to_dict,
    write_atomic,
)
from radic.dead_reckoning import DeadReckoning, WheelGeometry
from radic.navigation import NavConfig, NavigationRadic
from radic.node import RadicNode, build_parser, configure

R = "r1"
FP = "fingerprint-1"
# 1 count = 1 mm of wheel travel: pi * D / (n * C_e) = pi * (1/pi) / (1 * 1000)
GEOM = WheelGeometry(
    wheel_diameter_left=1 / math.pi,
    wheel_diameter_right=1 / math.pi,
    gear_ratio_left=1.0,
    gear_ratio_right=1.0,
    counts_per_rev=1000,
    wheel_base=0.5,
)
PTS = ((1.0, 0.0), (2.0, 0.0), (3.0, 0.0))


def make_node(path: Path | None, *, fp: str = FP, **nav: object) -> RadicNode:
    store = CheckpointFile(path, robot=R, fingerprint=fp) if path is not None else None
    return RadicNode(
        robot=R,
        nav_config=NavConfig(**nav),  # type: ignore[arg-type]
        geometry=GEOM,
        start_pose=(0.0, 0.0, 0.0),
        checkpoint=store,
    )


def events(out) -> list[tuple[str, int, int | None]]:
    return [(m.kind, m.plan_id, m.index) for _, m in out if isinstance(m, RadicEvent)]


def statuses(out) -> list[RadicStatus]:
    return [m for _, m in out if isinstance(m, RadicStatus)]


class World:
    """Plays the simulator (a straight drive along x; the counters keep counting while
    RADIC is down) and the reactive layer."""

    def __init__(self, base: int = 5000) -> None:
        self.t = 0.0
        self.base = base
        self.ticks = base

    @property
    def x(self) -> float:
        return (self.ticks - self.base) / 1000.0

    def encoders(self, node: RadicNode | None, dx: float = 0.1, dt: float = 0.1):
        self.t = round(self.t + dt, 9)
        self.ticks += round(dx * 1000)
        if node is None:  # RADIC is down: the counters move on unseen
            return []
        return node.on_encoders(Encoders(t=self.t, left=self.ticks, right=self.ticks))

    def command(self, node: RadicNode):
        return node.on_reactive(CmdVel(t=self.t, v=0.2, w=0.0))

    def drive_until(self, node: RadicNode, kind: str, limit: int = 100) -> list:
        seen = []
        for _ in range(limit):
            seen += events(self.encoders(node))
            seen += events(self.command(node))
            if any(e[0] == kind for e in seen):
                return seen
        raise AssertionError(f"no {kind} event: {seen}")


def start(node: RadicNode, world: World) -> list:
    return node.on_encoders(Encoders(t=world.t, left=world.ticks, right=world.ticks))


# --- pure serialization ------------------------------------------------------------


def sample() -> Checkpoint:
    plan = PlanRecord(3, ((1.0, 2.0), (3.0, 4.0), (5.0, 6.0), (7.0, 8.0)), 0.2, (0,), (1,))
    goals = (
        GoalRecord("incoming", 3, 2, 4.5, 5.5, 0.2, seg=True, sx=3.0, sy=4.0, activated_t=9.5),
        GoalRecord("plan", 3, 2, 5.0, 6.0, 0.2, moved=0.25),
        GoalRecord("outgoing2", 3, 2, 5.0, 6.0, 0.2, f=0.35, placed=False),
        GoalRecord("plan", 3, 3, 7.0, 8.0, 0.2),
    )
    memory = MemoryState(
        last_id=3,
        total=4,
        reached=1,
        skipped=1,
        plans=(plan,),
        pending=(PendingPlan(4, ((0.0, 0.0),), 0.1),),
        goals=goals,
    )
    odom = OdomRecord(12.5, 1.0, -2.0, 7.5, 2**40, -3, 4.2)
    return Checkpoint(R, FP, 12.5, odom, memory, clock=11.0, v_ref=0.3)


def test_round_trip_of_plain_state():
    ck = sample()
    assert from_dict(json.loads(json.dumps(to_dict(ck)))) == ck
    assert loads(dumps(ck), robot=R, fingerprint=FP) == ck
    assert loads(dumps(Checkpoint(R, FP, 0.0, None))) == Checkpoint(R, FP, 0.0, None)


def test_round_trip_of_a_navigator_mid_plan_continues_identically():
    # Floating points (type 2 too), a goal timeout: the restored navigator's goal memory,
    # status and every later command and event equal the original's.
    # No stall monitor: the restored clock resumes one update later (downtime does not
    # count), so a stall due on the very step the original reports it comes 0.1 s later.
    cfg = NavConfig(floating_points=True, floating_type2=True, goal_timeout=30.0, stall_time=None)
    a = NavigationRadic(config=cfg, geometry=GEOM, start_pose=(0.5, -0.5, 0.3))
    a.on_encoders(0.0, 0, 0)
    a.submit_plan(t=0.0, plan_id=1, points=[(2.0, 0.0), (2.0, 2.0), (0.0, 0.0), (1.0, 1.0)])
    t, left, right = 0.0, 0, 0
    for _ in range(40):
        t += 0.1
        left, right = left + 25, right + 20
        a.on_encoders(t, left, right)
        a.on_reactive(t=t, v=0.2, w=0.05)
    memory = a.memory_state()
    assert memory.plans and memory.goals
    b = NavigationRadic(config=cfg, geometry=GEOM, start_pose=(0.5, -0.5, 0.3))
    assert a.odom.pose is not None and a.odom.ticks is not None
    b.odom.resume(a.odom.pose, a.odom.ticks, a.odom.distance)
    b.restore(memory, pose=a.odom.pose, clock=a.clock_now, v_ref=a.v_ref)
    assert b.memory_state() == memory
    assert b.status() == a.status()
    for _ in range(150):
        t += 0.1
        left, right = left + 20, right + 24
        assert a.on_encoders(t, left, right) == b.on_encoders(t, left, right)
        assert a.on_reactive(t=t, v=0.2, w=-0.05) == b.on_reactive(t=t, v=0.2, w=-0.05)
        assert a.status() == b.status()


# --- the file --------------------------------------------------------------------


def test_only_a_change_of_the_goal_memory_is_fsynced(tmp_path, monkeypatch):
    """The pose moves on without an fsync; a new goal memory (and a retry after a failed
    write of one) is synced; every write is whole when read back."""
    path = tmp_path / "radic-r1.ckpt"
    synced: list[int] = []
    real = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (synced.append(fd), real(fd)))
    store = CheckpointFile(path, robot=R, fingerprint=FP)
    ck = sample()
    assert store.save(ck)
    first = len(synced)
    assert first >= 1  # the first memory: synced
    moved = replace(ck, t=ck.t + 0.5)
    assert store.save(moved) and len(synced) == first  # same memory: no fsync
    loaded = store.load()
    assert loaded is not None and loaded.t == pytest.approx(ck.t + 0.5)
    changed = replace(ck, memory=replace(ck.memory, reached=2))

    def full(*args):
        raise OSError(28, "No space left on device")

    with monkeypatch.context() as m:
        m.setattr(os, "replace", full)
        assert not store.save(changed)
    assert store.save(changed) and len(synced) > first  # the retry is synced
    again = len(synced)
    assert store.save(replace(changed, t=changed.t + 0.5)) and len(synced) == again


def _moved(ck: Checkpoint, dt: float) -> Checkpoint:
    assert ck.odom is not None
    odom = replace(ck.odom, t=ck.odom.t + dt, x=ck.odom.x + dt, left=ck.odom.left + 1)
    return replace(ck, t=ck.t + dt, odom=odom, clock=(ck.clock or 0.0) + dt)


def test_a_pose_only_save_writes_a_slot_in_place_and_load_takes_the_newest(tmp_path, monkeypatch):
    """The main file is replaced once; the pose saves go into the two slots of the pose
    file by pwrite, without a rename, and load returns the newest one with the memory."""
    path = tmp_path / "radic-r1.ckpt"
    store = CheckpointFile(path, robot=R, fingerprint=FP)
    ck = sample()
    assert store.save(ck)
    main = path.read_bytes()
    renames: list[object] = []
    real = os.replace
    monkeypatch.setattr(os, "replace", lambda *a: (renames.append(a), real(*a)))
    cks = [_moved(ck, 0.5 * (i + 1)) for i in range(5)]
    for c in cks:
        assert store.save(c)
    assert renames == [] and path.read_bytes() == main
    assert store.pose_path.stat().st_size == 2 * POSE_SLOT
    loaded = CheckpointFile(path, robot=R, fingerprint=FP).load()
    assert loaded is not None
    assert (loaded.t, loaded.odom, loaded.clock) == (cks[-1].t, cks[-1].odom, cks[-1].clock)
    assert loaded.memory == ck.memory
    store.close()


def test_a_torn_pose_slot_falls_back_to_the_other_and_an_old_one_is_not_used(tmp_path, caplog):
    path = tmp_path / "radic-r1.ckpt"
    store = CheckpointFile(path, robot=R, fingerprint=FP)
    ck = sample()
    a, b = _moved(ck, 0.5), _moved(ck, 1.0)
    assert store.save(ck) and store.save(a) and store.save(b)
    # b went into slot 0 (write 2); a power cut tears it: its checksum no longer matches
    raw = bytearray(store.pose_path.read_bytes())
    raw[20] ^= 0xFF
    store.pose_path.write_bytes(bytes(raw))
    loaded = CheckpointFile(path, robot=R, fingerprint=FP).load()
    assert loaded is not None and loaded.odom == a.odom and loaded.t == a.t
    # a restarted writer replaces the main file: slots of the old one no longer count
    later = CheckpointFile(path, robot=R, fingerprint=FP)
    assert later.save(replace(ck, t=ck.t + 0.25))
    loaded = later.load()
    assert loaded is not None and loaded.t == ck.t + 0.25 and loaded.odom == ck.odom
    # an intact slot with a malformed field is an error naming it; the main pose is used
    assert later.save(_moved(ck, 2.0))
    raw = bytearray(later.pose_path.read_bytes())
    body = bytes(raw[POSE_SLOT + 12 : 2 * POSE_SLOT]).rstrip(b"\0")
    bad = body.replace(b'"v_ref":', b'"v_ref":"fast","was":')
    raw[POSE_SLOT : 2 * POSE_SLOT] = (
        struct.pack("<4sII", b"RPS1", len(bad), zlib.crc32(bad)) + bad
    ).ljust(POSE_SLOT, b"\0")
    later.pose_path.write_bytes(bytes(raw))
    reader = CheckpointFile(path, robot=R, fingerprint=FP)
    with caplog.at_level(logging.ERROR, logger="radic.checkpoint"):
        loaded = reader.load()
    assert loaded is not None and loaded.t == ck.t + 0.25
    assert reader.load_errors == 1 and "pose slot 1.v_ref" in caplog.text
    later.close()
    store.close()


def test_atomic_write_leaves_the_old_file_on_failure(tmp_path, monkeypatch):
    path = tmp_path / "radic-r1.ckpt"
    write_atomic(path, b"old")
    assert path.read_bytes() == b"old"

    def boom(*args):
        raise OSError(28, "No space left on device")

    for name in ("fsync", "replace"):
        with monkeypatch.context() as m:
            m.setattr(os, name, boom)
            with pytest.raises(OSError):
                write_atomic(path, b"new")
            store = CheckpointFile(path, robot=R, fingerprint=FP)
            assert store.save(sample()) is False and store.write_errors == 1
            assert "No space left" in store.last_error
        assert path.read_bytes() == b"old"
        assert sorted(tmp_path.iterdir()) == [path]  # no temporary file left behind
    # a temporary file left by a writer killed mid-write is cleaned up at the next start
    stale = tmp_path / ".radic-r1.ckpt.abc123.tmp"
    stale.write_bytes(b"half")
    assert CheckpointFile(path, robot=R, fingerprint=FP).load() is None  # b"old" is no JSON
    assert not stale.exists()
    # a failing write is logged, not raised: the node keeps going
    node = make_node(path)
    monkeypatch.setattr(os, "replace", boom)
    node.on_encoders(Encoders(t=0.0, left=0, right=0))
    assert node.checkpoint is not None and node.checkpoint.write_errors == 1
    assert path.read_bytes() == b"old"


def test_the_checkpoint_directory_is_made_when_missing(tmp_path):
    path = tmp_path / "new" / "dir" / "c.ckpt"
    node = make_node(path)
    node.on_encoders(Encoders(t=0.0, left=0, right=0))
    assert CheckpointFile(path, robot=R, fingerprint=FP).load() is not None


def test_checkpoint_path_from_the_flag_or_the_environment(tmp_path, monkeypatch):
    assert configure(build_parser().parse_args([]))["checkpoint"] is None
    monkeypatch.setenv("RADIC_CHECKPOINT_DIR", str(tmp_path))
    kw = configure(build_parser().parse_args(["--robot", "r7"]))
    assert kw["checkpoint"].path == tmp_path / "radic-r7.ckpt"
    kw = configure(build_parser().parse_args(["--checkpoint", str(tmp_path / "x.json")]))
    assert kw["checkpoint"].path == tmp_path / "x.json"
    # the fingerprint follows the scenario and its overrides
    fps = {
        configure(build_parser().parse_args(argv))["checkpoint"].fingerprint
        for argv in (
            ["--scenario", "square"],
            ["--scenario", "square", "--set", "speed=0.05"],
            ["--scenario", "triangle"],
        )
    }
    assert len(fps) == 3
    same = configure(build_parser().parse_args(["--scenario", "square"]))["checkpoint"]
    assert same.fingerprint in fps


def test_pose_is_checkpointed_at_most_every_period(tmp_path):
    node = make_node(tmp_path / "c.ckpt")
    world = World()
    start(node, world)
    for _ in range(30):
        world.encoders(node)
    assert node.checkpoint is not None
    assert node.checkpoint.writes == 1 + 30 * 0.1 / 0.5  # at t = 0, 0.5, ..., 3.0
    ck = node.checkpoint.load()
    assert ck is not None and ck.odom is not None
    assert (ck.odom.left, ck.odom.right, ck.odom.t) == (world.ticks, world.ticks, world.t)
    assert ck.odom.x == pytest.approx(world.x)


# --- resuming ----------------------------------------------------------------------


def test_resume_integrates_the_ticks_since_the_checkpoint(tmp_path):
    path = tmp_path / "c.ckpt"
    node = make_node(path)
    world = World()
    start(node, world)
    for _ in range(10):
        world.encoders(node)  # to x = 1 m; the last one is checkpointed (t = 1.0)
    assert node.checkpoint is not None and node.checkpoint.load() is not None
    del node  # kill -9: no shutdown
    world.encoders(None, dx=0.3, dt=1.5)  # RADIC restarts; the counters move on
    restarted = make_node(path)
    out = world.encoders(restarted, dx=0.2)
    # the first reading is integrated relative to the checkpoint's counts
    _, x, y, th = restarted.nav.pose_map()
    assert (x, y, th) == (pytest.approx(1.5), pytest.approx(0.0), pytest.approx(0.0))
    assert x == pytest.approx(world.x)
    assert restarted.resumed is not None and statuses(out)
    # a turn after the restart: the same as a dead reckoning that never stopped
    ref = DeadReckoning(geometry=GEOM)
    ref.resume(restarted.nav.odom.pose, (world.ticks, world.ticks))  # type: ignore[arg-type]
    restarted.on_encoders(Encoders(t=world.t + 0.1, left=world.ticks, right=world.ticks + 80))
    expected = ref.update(world.t + 0.1, world.ticks, world.ticks + 80)
    assert restarted.nav.odom.pose == expected
    # a fresh RADIC would have taken the same reading as its origin
    fresh = make_node(None)
    world.encoders(fresh)
    assert fresh.nav.pose_map()[1:3] == (0.0, 0.0)


def test_resume_at_the_first_unreached_point_without_duplicate_reached(tmp_path):
    path = tmp_path / "c.ckpt"
    node = make_node(path)
    world = World()
    start(node, world)
    assert events(node.on_plan(Plan(t=0.0, plan_id=7, points=PTS, speed=0.2))) == []
    seen = world.drive_until(node, "reached")
    assert seen == [("reached", 7, 0)]
    # written before the event was handed out: the file already has point 0 reached
    ck = CheckpointFile(path, robot=R, fingerprint=FP).load()
    assert ck is not None and ck.memory.plans[0].reached == (0,)
    assert ck.memory.active_plan == 7
    del node  # kill -9
    for _ in range(3):
        world.encoders(None, dx=0.0)  # the simulator's watchdog stopped the robot
    restarted = make_node(path)
    out = world.encoders(restarted, dx=0.0)
    st = statuses(out)
    assert [(s.plan_id, s.active, s.reached, s.skipped, s.remaining) for s in st] == [
        (7, 1, 1, 0, 2)
    ]
    seen = world.drive_until(restarted, "done")
    assert seen == [("reached", 7, 1), ("reached", 7, 2), ("done", 7, None)]
    assert restarted.nav.status()["reached"] == 3


def test_an_accepted_plan_not_yet_applied_survives_a_restart(tmp_path):
    path = tmp_path / "c.ckpt"
    node = make_node(path)
    world = World()
    start(node, world)
    node.on_plan(Plan(t=0.0, plan_id=9, points=PTS[:2], speed=0.2))
    del node  # before any reactive command applied it
    restarted = make_node(path)
    world.encoders(restarted)
    assert world.drive_until(restarted, "done") == [
        ("reached", 9, 0),
        ("reached", 9, 1),
        ("done", 9, None),
    ]


def test_a_finished_plan_resumes_the_pose_only(tmp_path):
    path = tmp_path / "c.ckpt"
    node = make_node(path)
    world = World()
    start(node, world)
    node.on_plan(Plan(t=0.0, plan_id=5, points=((0.6, 0.0),), speed=0.2))
    assert world.drive_until(node, "done")[-1] == ("done", 5, None)
    for _ in range(5):
        world.encoders(node)
    del node
    restarted = make_node(path)
    out = world.encoders(restarted)
    assert [(s.plan_id, s.active, s.remaining, s.reached) for s in statuses(out)] == [
        (5, None, 0, 1)
    ]
    assert not list(restarted.nav.core.memory)
    assert restarted.nav.pose_map()[1] == pytest.approx(world.x)
    v, w = 0.25, 0.1  # no plan: the reactive command passes through
    out = restarted.on_reactive(CmdVel(t=world.t, v=v, w=w))
    assert [(m.v, m.w) for _, m in out if isinstance(m, CmdVel)] == [(v, w)]


def test_downtime_does_not_count_towards_a_goal_timeout(tmp_path):
    path = tmp_path / "c.ckpt"
    node = make_node(path, goal_timeout=3.0)
    world = World()
    start(node, world)
    node.on_plan(Plan(t=0.0, plan_id=2, points=((0.0, 5.0),), speed=0.2))
    for _ in range(20):  # 2 s of the goal's 3 s
        world.encoders(node, dx=0.0)
        assert events(world.command(node)) == []
    ck = CheckpointFile(path, robot=R, fingerprint=FP).load()
    assert ck is not None and ck.clock is not None
    del node
    world.encoders(None, dx=0.0, dt=60.0)  # a minute down
    restarted = make_node(path, goal_timeout=3.0)
    seen = []
    for _ in range(30):
        world.encoders(restarted, dx=0.0)
        seen.append(events(world.command(restarted)))
    # skipped once RADIC's clock, resumed from the checkpoint's, passes activation + 3 s
    first = next(i for i, e in enumerate(seen) if e)
    assert seen[first] == [("skipped", 2, 0), ("done", 2, None)]
    assert first == pytest.approx((0.1 + 3.0 - ck.clock) / 0.1, abs=1.01)


# --- refused checkpoints -------------------------------------------------------------


def _valid_file(path: Path) -> dict:
    node = make_node(path)
    world = World()
    start(node, world)
    node.on_plan(Plan(t=0.0, plan_id=7, points=PTS, speed=0.2))
    world.drive_until(node, "reached")
    return json.loads(path.read_bytes())


def _set(d: dict, dotted: str, value: object) -> dict:
    *head, last = dotted.split(".")
    for k in head:
        d = d[int(k)] if isinstance(d, list) else d[k]
    if isinstance(d, list):
        d[int(last)] = value
    else:
        d[last] = value
    return d


CORRUPT = {
    "not-json": (lambda d: b"{not json", "not valid JSON"),
    "truncated": (lambda d: json.dumps(d).encode()[:200], "not valid JSON"),
    "nan": (lambda d: re.sub(r'"v_ref": [0-9.]+', '"v_ref": NaN', json.dumps(d)).encode(), "NaN"),
    "version": (lambda d: _set(d, "version", 99) and d, "version"),
    "robot": (lambda d: _set(d, "robot", "r2") and d, "robot"),
    "fingerprint": (lambda d: _set(d, "fingerprint", "other") and d, "fingerprint"),
    "odom-field": (lambda d: _set(d, "odom.x", "far") and d, "odom.x"),
    "odom-missing": (lambda d: d["odom"].pop("left") and d, "odom.left"),
    "point-reached-twice": (
        lambda d: _set(d, "memory.plans.0.reached", [0, 1]) and d,
        "memory.goals[0].index",
    ),
    "goal-kind": (lambda d: _set(d, "memory.goals.0.0", "teleport") and d, "memory.goals[0]"),
}


@pytest.mark.parametrize("name", CORRUPT)
def test_a_corrupt_or_foreign_checkpoint_is_ignored_with_an_error(name, tmp_path, caplog):
    path = tmp_path / "c.ckpt"
    data = _valid_file(path)
    mutate, field = CORRUPT[name]
    out = mutate(data)
    path.write_bytes(out if isinstance(out, bytes) else json.dumps(out).encode())
    with caplog.at_level(logging.ERROR, logger="radic.checkpoint"):
        node = make_node(path)
    errors = [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR]
    assert len(errors) == 1 and str(path) in errors[0] and field in errors[0], errors
    assert node.checkpoint is not None and node.checkpoint.load_errors == 1
    world = World()
    world.t = 1.5
    out = start(node, world)  # fresh: the first reading is the origin, no plan
    assert node.resumed is None and node.nav.pose_map()[1:3] == (0.0, 0.0)
    assert [s.plan_id for s in statuses(out)] == [0]
    # and the file is replaced by a valid checkpoint of the fresh state
    ck = CheckpointFile(path, robot=R, fingerprint=FP).load()
    assert ck is not None and ck.memory.active_plan is None


def test_a_checkpoint_from_the_future_is_ignored(tmp_path, caplog):
    path = tmp_path / "c.ckpt"
    node = make_node(path)
    world = World()
    world.t = 100.0
    start(node, world)
    node.on_plan(Plan(t=100.0, plan_id=3, points=PTS, speed=0.2))
    world.drive_until(node, "reached")
    # a new run (or a restarted simulator) whose clock starts again at 0
    restarted = make_node(path)
    with caplog.at_level(logging.ERROR, logger="radic.checkpoint"):
        restarted.on_encoders(Encoders(t=0.1, left=0, right=0))
    msg = " ".join(r.getMessage() for r in caplog.records)
    assert str(path) in msg and "t: taken at sim time 10" in msg
    assert restarted.resumed is None and restarted.nav.status()["plan_id"] == 0


def test_check_errors_name_the_field():
    d = to_dict(sample())
    d["memory"]["plans"][0]["speed"] = -1.0
    with pytest.raises(CheckpointError) as e:
        from_dict(d)
    assert e.value.field == "memory.plans[0].speed"
    d = to_dict(sample())
    d["memory"]["total"] = 9
    with pytest.raises(CheckpointError, match="memory.total"):
        from_dict(d)
