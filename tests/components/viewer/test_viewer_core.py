"""The viewer's pure part: conversions, the core's state, the layout, the raw recorder and the
replay's schedule, all without zenoh."""

from __future__ import annotations

import json
import math
from pathlib import Path

import foxglove
import pytest
from foxglove.messages import LaserScan, SceneUpdate

from components.viewer import convert as cv
from components.viewer.core import (
    GOALS,
    LOG,
    PLAN,
    SCAN,
    TF,
    TOPICS,
    WORLD,
    ViewerConfig,
    ViewerCore,
)
from components.viewer.layout import LAYOUT_FILE, layout_json
from components.viewer.recorder import RawRecorder, open_mcap
from protocol import keys
from protocol.messages import (
    MESSAGE_TYPES,
    CmdVel,
    Plan,
    Pose,
    RadicEvent,
    RadicStatus,
    Scan,
    Sonar,
    Truth,
    World,
)
from protocol.replay import RawMessage, only_patterns, read_raw, schedule
from protocol.schema import json_schema, message_type, read_stamp

R = "r1"
WORLD_MSG = World(
    t=0.0,
    bounds=(-1.0, -1.0, 4.0, 3.0),
    polygons=(((1.0, 1.0), (2.0, 1.0), (2.0, 2.0)),),
    unknown=(((3.0, 0.0), (3.5, 0.0), (3.5, 0.5), (3.0, 0.5)),),
    dynamic=(),
)


def topics(out: list) -> list[str]:
    return [topic for topic, _, _ in out]


def test_every_message_class_has_a_json_schema_naming_its_required_fields() -> None:
    for name, cls in MESSAGE_TYPES.items():
        schema = json_schema(cls)
        assert schema["title"] == name and schema["type"] == "object"
        assert "t" in schema["properties"], name
        json.dumps(schema)  # plain data
    sonar = json_schema(Sonar)
    assert set(sonar["required"]) == {"t", "angles", "ranges", "fov", "range_min", "range_max"}
    assert sonar["properties"]["ranges"]["items"] == {"type": "number", "minimum": 0.0}
    plan = json_schema(Plan)
    assert plan["properties"]["frame"]["enum"] == ["map"]
    assert plan["properties"]["speed"]["anyOf"][0]["exclusiveMinimum"] == 0.0
    assert plan["properties"]["points"]["items"]["maxItems"] == 2


def test_keys_name_their_message_type_and_stamps_are_read_cheaply() -> None:
    assert message_type(keys.scan(R)) is Scan and message_type(keys.clock()).__name__ == "Clock"
    assert message_type(keys.reactive_cmd_vel("r2")) is CmdVel
    assert message_type("robot/r1/nothing") is None and message_type("other") is None
    assert read_stamp(CmdVel(t=2.5, v=0.0, w=0.0).encode()) == 2.5
    assert read_stamp(b"\xc1") is None and read_stamp(b"\x80") is None  # not msgpack; no t


def test_stamps_are_clamped_not_raised() -> None:
    assert cv.ns(1.5) == 1_500_000_000
    assert cv.ns(-3.0) == cv.ns(math.nan) == 0
    assert cv.ns(1e300) == (2**32 - 1) * 10**9
    cv.timestamp(1e300), cv.timestamp(-1.0)  # neither raises


def test_frames_compose_and_invert() -> None:
    a = (1.0, 2.0, 0.7)
    b = (0.3, -0.4, -1.2)
    x, y, th = cv.compose(cv.invert(a), cv.compose(a, b))
    assert (x, y, th) == pytest.approx(b)
    assert cv.compose(a, cv.invert(a)) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)


def test_conversions_build_well_known_messages() -> None:
    scene = cv.world_scene(WORLD_MSG, {"goal": (3.0, 2.0)})
    assert isinstance(scene, SceneUpdate) and scene.encode()
    scan = Scan(
        t=1.0, angle_min=-1.0, angle_increment=0.5, range_min=0.0, range_max=5.0, ranges=(1.0,) * 5
    )
    assert isinstance(cv.laser_scan(scan), LaserScan)
    sonar = Sonar(
        t=1.0, angles=(0.0, 1.0), ranges=(1.0, 5.0), fov=0.5, range_min=0.1, range_max=5.0
    )
    assert cv.sonar_scene(sonar).encode()
    cmd = CmdVel(t=1.0, v=0.2, w=10.0)
    assert cv.command_angle(cmd) == math.pi  # clipped
    assert cv.commands_scene(1.0, cmd, None).encode()
    ev = RadicEvent(t=2.0, plan_id=1, kind="moved", index=0, x=1.0, y=2.0)
    assert cv.event_log(ev, "radic/events").encode()


def test_core_draws_world_plan_goal_memory_and_frames() -> None:
    core = ViewerCore(ViewerConfig(robot=R, places={"goal": (3.0, 2.0)}))
    out = core.on_message(keys.world(), WORLD_MSG)
    assert WORLD in topics(out)
    out = core.on_message(keys.truth(R), Truth(t=0.1, x=0.5, y=0.5, theta=0.0))
    assert topics(out) == [TF]
    assert "x: 0.5, y: 0.5" in repr(out[0][1])  # map -> truth at the true pose
    assert core.start == (0.5, 0.5, 0.0)  # the first truth, with no scenario start
    plan = Plan(t=0.2, plan_id=1, points=((1.0, 0.0), (2.0, 0.0), (3.0, 1.0)))
    out = core.on_message(keys.plan(R), plan)
    assert PLAN in topics(out) and GOALS in topics(out) and LOG in topics(out)
    st = RadicStatus(t=0.3, plan_id=1, active=0, remaining=3, reached=0, skipped=0)
    assert GOALS in topics(core.on_message(keys.radic_status(R), st))
    assert core.memory.active == 0
    ev = RadicEvent(t=0.4, plan_id=1, kind="reached", index=0)
    assert GOALS in topics(core.on_message(keys.radic_events(R), ev))
    skipped = RadicEvent(t=0.5, plan_id=1, kind="skipped", index=1)
    core.on_message(keys.radic_events(R), skipped)
    assert core.memory.reached == {0} and core.memory.skipped == {1}
    # the status repeats: no new goals scene, no new log line
    st2 = RadicStatus(t=0.6, plan_id=1, active=2, remaining=1, reached=1, skipped=1)
    core.on_message(keys.radic_status(R), st2)
    assert topics(core.on_message(keys.radic_status(R), st2)) == []
    # a client subscribing gets the static scene again
    assert {WORLD, PLAN, GOALS} <= set(topics(core.refresh()))


def test_estimate_by_priority_and_truth_when_there_is_none() -> None:
    core = ViewerCore(ViewerConfig(robot=R, start=(0.0, 0.0, 0.0), estimate_grace=1.0))
    truth = core.on_message(keys.truth(R), Truth(t=0.0, x=0.0, y=0.0, theta=0.0))
    assert topics(truth).count(TF) == 1  # map -> truth only, within the grace
    out = core.on_message(keys.truth(R), Truth(t=1.5, x=0.1, y=0.0, theta=0.0))
    assert topics(out).count(TF) == 2 and LOG in topics(out)  # base follows the truth
    radic = Pose(t=1.6, x=0.1, y=0.0, theta=0.0)
    assert TF in topics(core.on_message(keys.pose(R), radic))
    base = Pose(t=1.7, x=5.0, y=5.0, theta=0.0)
    assert core.on_message(keys.baseline_pose(R), base) == []  # RADIC's is better
    assert core.stale == 1
    later = Pose(t=4.0, x=5.0, y=5.0, theta=0.0)  # RADIC silent for estimate_hold
    assert TF in topics(core.on_message(keys.baseline_pose(R), later))


def test_nothing_is_built_for_a_topic_nobody_takes() -> None:
    wanted = {TF}
    core = ViewerCore(ViewerConfig(robot=R), lambda topic: topic in wanted)
    scan = Scan(
        t=1.0, angle_min=0.0, angle_increment=0.1, range_min=0.0, range_max=1.0, ranges=(1.0,)
    )
    assert core.on_message(keys.scan(R), scan) == []
    wanted.add(SCAN)
    assert topics(core.on_message(keys.scan(R), scan)) == [SCAN]
    core.on_message(keys.plan(R), Plan(t=0.0, plan_id=4, points=((1.0, 1.0),)))
    assert core.plan_id == 4  # the state is kept for a later client


def test_shipped_layout_is_the_generated_one_and_shows_every_scene_topic() -> None:
    assert LAYOUT_FILE.read_text() == layout_json()
    text = json.dumps(json.loads(LAYOUT_FILE.read_text()))
    for topic, schema in TOPICS.items():
        if schema in ("SceneUpdate", "LaserScan"):
            assert f'"{topic}"' in text


def test_raw_recording_round_trips_through_the_mcap_reader(tmp_path: Path) -> None:
    from mcap.reader import make_reader

    path = tmp_path / "raw.mcap"
    ctx = foxglove.Context()
    writer = open_mcap(str(path), ctx)
    rec = RawRecorder(ctx)
    cmds = [CmdVel(t=0.1 * i, v=0.1, w=0.0) for i in range(5)]
    for c in cmds:
        rec.record(keys.cmd_vel(R), c.encode())
    rec.record("robot/r1/unknown/thing", b"\x01\x02")  # no stamp: the newest t
    writer.write_metadata("radic.recording", rec.summary())
    writer.close()
    assert rec.recorded[keys.cmd_vel(R)] == 5 and rec.unstamped["robot/r1/unknown/thing"] == 1
    with path.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    by_topic = {c.topic: c for c in summary.channels.values()}
    ch = by_topic[keys.cmd_vel(R)]
    assert ch.message_encoding == "msgpack" and ch.metadata["source"] == "put"
    schema = summary.schemas[ch.schema_id]
    assert schema.name == "CmdVel" and schema.encoding == "jsonschema"
    assert json.loads(schema.data)["title"] == "CmdVel"
    got = list(read_raw(path, [keys.cmd_vel(R)]))
    assert [CmdVel.decode(m.payload) for m in got] == cmds
    assert [m.t for m in got] == pytest.approx([c.t for c in cmds])
    (unknown,) = read_raw(path, ["robot/*/unknown/**"])
    assert unknown.payload == b"\x01\x02" and unknown.t == pytest.approx(0.4)


def test_replay_schedule_keeps_the_recorded_order_and_paces_by_sim_time() -> None:
    msgs = [RawMessage("a", t, b"") for t in (10.0, 10.5, 10.2, 11.0)]
    offsets = [o for o, _ in schedule(msgs, rate=2.0)]
    assert offsets == [0.0, 0.25, 0.25, 0.5]  # the late one goes at once
    with pytest.raises(ValueError):
        list(schedule(msgs, rate=0.0))
    assert only_patterns(["encoders,sim/clock", "robot/*/scan"], "r2") == [
        "robot/r2/encoders",
        "sim/clock",
        "robot/*/scan",
    ]
    assert only_patterns([], "r1") is None
