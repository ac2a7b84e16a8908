"""The viewer process's plumbing without zenoh: what it subscribes to and why (the live
view's state and demand, the recorder's patterns, on-demand streams only while someone
else asks), the throttled drawing, and the worker over a MemoryBus."""

from __future__ import annotations

import argparse
from pathlib import Path

import zenoh

from components.viewer import convert as cv
from components.viewer.core import (
    COMMANDS,
    FIELD,
    MEMORY,
    SCAN,
    SONAR,
    TF,
    ViewerConfig,
    ViewerCore,
)
from components.viewer.node import Viewer, ViewerSession, state_keys
from components.viewer.recorder import record_patterns
from protocol import keys
from protocol.bus import MemoryBus, MemoryNetwork
from protocol.messages import (
    Clock,
    CmdVel,
    Compass,
    RadicMemory,
    RadicVectors,
    Scan,
    Truth,
)
from protocol.replay import read_raw
from protocol.schema import ON_DEMAND, ROBOT_TOPICS, message_type

R = "r1"
ARGS = argparse.Namespace(pose_period=0.5, world_period=0.5)


def _scan(t: float) -> Scan:
    return Scan(
        t=t, angle_min=0.0, angle_increment=0.1, range_min=0.0, range_max=1.0, ranges=(1.0,)
    )


def test_record_patterns_cover_the_contract_but_no_on_demand_key_and_never_overlap() -> None:
    patterns = [zenoh.KeyExpr(p) for p in record_patterns()]
    for leaf in ROBOT_TOPICS:
        key = zenoh.KeyExpr(keys.robot_key("r7", leaf))
        hits = [str(p) for p in patterns if p.intersects(key)]
        if leaf in ON_DEMAND:
            assert hits == [], (leaf, hits)
        else:
            assert len(hits) == 1, (leaf, hits)
    assert [str(p) for p in patterns if p.intersects(zenoh.KeyExpr(keys.clock()))] == ["sim/**"]
    for i, a in enumerate(patterns):
        assert not any(a.intersects(b) for b in patterns[i + 1 :]), a
    for leaf in ON_DEMAND:
        assert message_type(keys.robot_key(R, leaf)) is not None, leaf


def test_the_live_view_always_takes_only_the_state_and_low_rate_keys() -> None:
    held = set(state_keys(R))
    assert keys.truth(R) in held and keys.plan(R) in held and keys.radic_events(R) in held
    for key in (keys.scan(R), keys.sonar(R), keys.cmd_vel(R), keys.clock(), keys.pose(R)):
        assert key not in held, key
    assert not {keys.robot_key(R, leaf) for leaf in ON_DEMAND} & held


def test_high_rate_streams_are_drawn_at_most_once_per_sensor_period() -> None:
    config = ViewerConfig(robot=R, sensor_period=0.2, tf_period=0.1, estimate_grace=1.0)
    core = ViewerCore(config)
    drawn = []
    for i in range(20):  # 10 Hz for 2 s of sim time
        t = 0.1 * i
        if core.needed(keys.scan(R), t):
            drawn += [topic for topic, _, _ in core.on_message(keys.scan(R), _scan(t))]
    assert drawn.count(SCAN) == 10
    tfs = 0
    for i in range(40):  # truth at 20 Hz: the true pose at 10 Hz, and after the grace
        out = core.on_message(keys.truth(R), Truth(t=0.05 * i, x=0.0, y=0.0, theta=0.0))
        tfs += sum(1 for topic, _, _ in out if topic == TF)
    assert 29 <= tfs <= 31  # the estimate (base follows the truth) at 10 Hz too
    assert core.needed(keys.scan(R), 0.05)  # the clock went back (a replay): drawn again
    core.on_clock(7.0)
    assert core.t == 7.0
    cmds = [CmdVel(t=7.0 + 0.05 * i, v=0.1, w=0.0) for i in range(8)]
    drawn = [tp for c in cmds for tp, _, _ in core.on_message(keys.cmd_vel(R), c)]
    assert drawn.count(COMMANDS) == 2


def test_field_and_memory_are_drawn_from_radics_streams() -> None:
    core = ViewerCore(ViewerConfig(robot=R))
    vec = RadicVectors(t=1.0, reactive=(0.4, 0.1), goal=(0.0, 0.0), result=(0.4, 0.1))
    (field,) = [m for tp, m, _ in core.on_message(keys.radic_vectors(R), vec) if tp == FIELD]
    assert field.encode()
    mem = RadicMemory(
        t=1.0,
        plan_id=2,
        active=((1.0, 1.0),),
        blocked=((2.0, 2.0), (3.0, 2.0)),
        floating=((2.0, 2.0),),
        repulsors=((0.5, 0.5, 0.7),),
    )
    (memory,) = [m for tp, m, _ in core.on_message(keys.radic_memory(R), mem) if tp == MEMORY]
    assert memory.encode()
    assert cv.memory_scene(RadicMemory(t=0.0, plan_id=1)).encode()  # an empty memory


def test_a_client_on_a_topic_brings_its_keys_and_takes_them_away() -> None:
    net = MemoryNetwork()
    bus, radic = MemoryBus("viewer", network=net), MemoryBus("radic", network=net)
    viewer = Viewer(ViewerConfig(robot=R), port=None)
    session = ViewerSession(viewer, bus, ARGS)
    session.start()
    assert not radic.matched(keys.scan(R)) and radic.matched(keys.truth(R))
    session.clients(SONAR, 1)
    session.clients(FIELD, 1)
    assert radic.matched(keys.sonar(R)) and radic.matched(keys.radic_vectors(R))
    session.clients(FIELD, 0)
    assert not radic.matched(keys.radic_vectors(R)) and radic.matched(keys.sonar(R))
    session.feeds.close()
    viewer.close(R)


def test_the_recorder_takes_on_demand_streams_only_while_another_session_asks(
    tmp_path: Path,
) -> None:
    net = MemoryNetwork()
    bus = MemoryBus("viewer", network=net)
    radic, user = MemoryBus("radic", network=net), MemoryBus("user", network=net)
    path = tmp_path / "run.mcap"
    viewer = Viewer(ViewerConfig(robot=R), port=None, record=path)
    session = ViewerSession(viewer, bus, ARGS)
    session.start()
    viewer.start(session.queue.drain)
    k = keys.compass(R)
    session.probe()
    assert not radic.matched(k)  # recording alone does not make RADIC compute it
    undo = user.listen(k, lambda key, payload: None)
    session.probe()
    assert radic.matched(k, others=True)
    radic.publish(k, Compass(t=1.0, theta=0.5))
    radic.publish(keys.clock(), Clock(t=1.0))
    undo()
    session.probe()
    assert not radic.matched(k)  # the recorder let go with the last real subscriber
    viewer.close(R)  # the worker's last step takes what is queued
    session.feeds.close()
    got = {m.key: m for m in read_raw(path)}
    assert got[k].t == 1.0 and keys.clock() in got
