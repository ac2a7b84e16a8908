"""Hostile but well-formed input: RADIC neither crashes nor wedges (plain messages,
and raw payloads through the node runner); plans outside the world are rejected."""

from __future__ import annotations

import asyncio
import logging
import math

import msgpack
import numpy as np
import pytest

from protocol import keys
from protocol.bus import Fifo, MemoryBus, MemoryNetwork
from protocol.errors import BadValue, NotFinite
from protocol.messages import (
    CmdVel,
    Encoders,
    Plan,
    RadicEvent,
    RadicStatus,
    Scan,
    Sonar,
)
from radic.core import Goal
from radic.dead_reckoning import DeadReckoning, WheelGeometry
from radic.navigation import (
    NAV_MAX_CLOCK_STEP,
    Decayed,
    NavConfig,
    NavigationRadic,
    NavPoint,
    NavState,
)
from radic.node import RadicNode, build_parser, configure, main

R = "r1"
GEOM = WheelGeometry(
    wheel_diameter_left=1 / math.pi,
    wheel_diameter_right=1 / math.pi,
    gear_ratio_left=1.0,
    gear_ratio_right=1.0,
    counts_per_rev=1000,
    wheel_base=0.5,
)  # 1 count = 1 mm


def make_node(argv=("--start", "0,0,0")) -> RadicNode:
    return RadicNode(**configure(build_parser().parse_args(list(argv))))


def finite_cmds(out) -> list[CmdVel]:
    cmds = [m for _, m in out if isinstance(m, CmdVel)]
    assert all(math.isfinite(c.v) and math.isfinite(c.w) for c in cmds)
    return cmds


def of(out, cls):
    return [m for _, m in out if isinstance(m, cls)]


# --- stamps going back or far ahead --------------------------------------------------


@pytest.mark.parametrize("jump", [0.0, -1e9, 1e300, -1e300])
def test_stamps_going_back_or_far_ahead_keep_the_commands_flowing(jump, caplog):
    node = RadicNode(
        robot=R,
        nav_config=NavConfig(avoid_past=True, goal_timeout=20.0, avoid_past_spacing=0.05),
        geometry=GEOM,
        start_pose=(0.0, 0.0, 0.0),
    )
    ticks = 0

    def tick(t: float, dx: float = 0.02) -> list:
        nonlocal ticks
        ticks += round(dx * 1000)
        out = node.on_encoders(Encoders(t=t, left=ticks, right=ticks))
        out += node.on_reactive(CmdVel(t=t, v=0.2, w=0.1))
        assert len(finite_cmds(out)) >= 1
        return out

    node.on_plan(Plan(t=100.0, plan_id=1, points=((3.0, 0.0), (3.0, 3.0)), speed=0.2))
    for k in range(20):  # repulsors are laid on the way
        tick(100.0 + 0.1 * k)
    assert any(g.value.kind == "repulsor" for g in node.nav.core.memory)
    with caplog.at_level(logging.WARNING):
        tick(jump)  # one spoofed stamp (or a clock that restarted)
        for k in range(20):
            tick(jump + 0.1 * (k + 1) if jump == 0.0 else 102.0 + 0.1 * k)
    # RADIC's clock never went back and moved by at most one step per update
    nav = node.nav
    assert nav.clock_now is not None and 101.9 <= nav.clock_now <= 104.0 + NAV_MAX_CLOCK_STEP
    assert nav.clock_jumps >= 1
    # the goal did not time out at the spoofed stamp, and the plan goes on
    st = nav.status()
    assert (st["plan_id"], st["skipped"], st["remaining"]) == (1, 0, 2)
    # status and sensors are periodic again on the clock the stamps follow now
    out = tick(jump + 5.0 if jump == 0.0 else 105.0)
    assert of(out, RadicStatus)
    assert "went back" in caplog.text or "jumped ahead" in caplog.text


def test_a_silent_reactive_layer_is_stopped_even_after_a_spoofed_stamp():
    node = make_node()
    node.on_encoders(Encoders(t=10.0, left=0, right=0))
    node.on_reactive(CmdVel(t=1e300, v=0.3, w=0.0))  # a stamp far ahead: no sign of life
    stops = []
    for k in range(1, 30):
        stops += of(node.on_encoders(Encoders(t=10 + 0.1 * k, left=0, right=0)), CmdVel)
    assert stops and all((c.v, c.w) == (0.0, 0.0) for c in stops)
    assert 4 <= len(stops) <= 7  # one per silence timeout (0.5 s), not one per reading


def test_avoid_past_strength_never_overflows():
    # A repulsor born at t = 100 seen at t = -1e9: age is clamped, exp cannot overflow.
    decayed = Decayed(decay=20.0, minimum=0.05)
    goal = Goal(NavPoint("repulsor", -1, -1, 0.0, 0.0, 0.0, born_t=100.0), ordered=False)
    for t in (-1e9, -1e300, 100.0, 1e300):
        decayed(goal, NavState(t, 0.0, 0.0, 0.0))  # no OverflowError
    nav = NavigationRadic(config=NavConfig(avoid_past=True), geometry=GEOM, start_pose=(0, 0, 0))
    p = goal.value
    nav.adapter.update_goal(goal, None, None, NavState(-1e9, 0.0, 0.0, 0.0))
    assert p.strength == 1.0


# --- encoder jumps -------------------------------------------------------------------


def test_an_encoder_jump_of_2_31_and_back_is_refused_and_the_pose_stays_finite(caplog):
    node = make_node()
    t = 0.0
    node.on_encoders(Encoders(t=t, left=1000, right=1000))
    for k in range(5):
        t += 0.1
        node.on_encoders(Encoders(t=t, left=1000 + 10 * (k + 1), right=1000 + 10 * (k + 1)))
    before = node.nav.pose_map()
    with caplog.at_level(logging.WARNING, logger="radic.node"):
        t += 0.1
        node.on_encoders(Encoders(t=t, left=1050 + 2**31, right=1050 - 2**31))  # spike
    assert node.nav.pose_map()[1:] == before[1:]
    t += 0.1
    node.on_encoders(Encoders(t=t, left=1070, right=1070))  # ... and back: integrated
    odom = node.nav.odom
    assert odom.rejected == 1 and odom.reanchored == 0
    assert "exceeds" in caplog.text
    c = odom.geometry.c_m_left
    assert odom.pose is not None and odom.pose.x == pytest.approx(70 * c)


def test_a_permanent_counter_jump_re_anchors_instead_of_teleporting_or_wedging():
    dr = DeadReckoning(geometry=GEOM)
    dr.update(0.0, 0, 0)
    dr.update(0.1, 100, 100)  # 0.1 m
    poses = []
    t = 0.1
    base = 2**31
    for k in range(1, 6):  # the counters jumped by 2**31 and count on from there
        t += 0.1
        poses.append(dr.update(t, base + 100 * k, base + 100 * k))
    assert all(math.isfinite(p.x) and math.isfinite(p.y) for p in poses)
    assert dr.rejected == 1 and dr.reanchored == 1
    # only the jump's step is lost: 0.1 m before, then 4 steps of 0.1 m from the anchor
    assert poses[-1].x == pytest.approx(0.1 + 0.4)
    # a clock that jumped back by more than max_rewind re-anchors the same way
    dr.update(-5.0, base + 600, base + 600)
    p = dr.update(-4.9, base + 700, base + 700)
    assert p.t == -4.9 and p.x == pytest.approx(0.6) and dr.reanchored == 2
    # a rewind within max_rewind (a simulator restored from its checkpoint) is integrated
    p = dr.update(-5.15, base + 650, base + 650)
    assert p.t == -5.15 and p.x == pytest.approx(0.55) and dr.reanchored == 2


def test_a_far_future_stamp_cannot_license_a_huge_jump():
    dr = DeadReckoning(geometry=GEOM)
    dr.update(0.0, 0, 0)
    p = dr.update(1e300, 2**31, 2**31)  # "1e300 s later": still at most 10 m per reading
    assert (p.x, dr.rejected) == (0.0, 1)


# --- non-finite ranges -----------------------------------------------------------------


def _f32(values) -> bytes:
    return np.asarray(values, dtype="<f4").tobytes()


def test_nan_or_inf_in_a_float32_bin_is_refused_by_the_codec():
    scan = {
        "t": 1.0,
        "angle_min": -1.0,
        "angle_increment": 0.5,
        "range_min": 0.0,
        "range_max": 5.0,
        "ranges": _f32([1.0, float("nan"), 2.0, 3.0, 4.0]),
    }
    with pytest.raises(NotFinite, match=r"ranges\[1\]"):
        Scan.decode(msgpack.packb(scan))
    sonar = {
        "t": 1.0,
        "angles": _f32([0.0, 1.0]),
        "ranges": _f32([1.0, float("inf")]),
        "fov": 0.5,
        "range_min": 0.0,
        "range_max": 5.0,
    }
    with pytest.raises(NotFinite, match=r"ranges\[1\]"):
        Sonar.decode(msgpack.packb(sonar))
    # and what the range guard is given directly drops non-finite readings anyway
    from radic.navigation import scan_points, sonar_points

    pts = scan_points([1.0, math.nan, math.inf, 2.0], -1.0, 0.5, 5.0)
    assert pts.shape == (2, 2) and np.isfinite(pts).all()
    pts = sonar_points([0.0, math.nan, 1.0], [1.0, 1.0, math.inf], 0.3, 5.0)
    assert np.isfinite(pts).all() and pts.shape[0] == 3


async def test_the_node_never_sees_a_scan_with_nan_and_keeps_running():
    net = MemoryNetwork()
    world = MemoryBus("world", R, network=net)
    radic_bus = MemoryBus("radic", R, network=net)
    node = make_node()
    cmd = world.subscribe(keys.cmd_vel(R), CmdVel, Fifo())
    events = world.subscribe(keys.radic_events(R), RadicEvent, Fifo())
    task = asyncio.ensure_future(main(radic_bus, build_parser().parse_args([]), node))
    await world.wait_alive([("radic", R)], timeout=5.0)

    async def settle():
        for _ in range(5):
            await asyncio.sleep(0)

    try:
        bad = {
            "t": 1.0,
            "angle_min": -1.0,
            "angle_increment": 0.5,
            "range_min": 0.0,
            "range_max": 5.0,
            "ranges": _f32([1.0, float("nan"), 2.0]),
        }
        world.publish_raw(keys.scan(R), msgpack.packb(bad))
        # a negative speed limit: the codec refuses the plan; a rejected event says so
        world.publish_raw(
            keys.plan(R), msgpack.packb({"t": 1.0, "plan_id": 4, "points": [[1, 1]], "speed": -1})
        )
        await settle()
        assert "laser" not in node.nav._ranges
        assert radic_bus.invalid == 2
        ev = events.get_nowait()
        assert ev is not None and ev.kind == "rejected" and "speed" in ev.reason
        world.publish(keys.encoders(R), Encoders(t=1.0, left=0, right=0))
        world.publish(keys.reactive_cmd_vel(R), CmdVel(t=1.1, v=0.2, w=0.0))
        await settle()
        c = cmd.get_nowait()
        assert c is not None and (c.v, c.w) == (0.2, 0.0)
    finally:
        task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await task


def test_huge_stamps_pass_the_codec_and_negative_speeds_do_not():
    assert Encoders.decode(Encoders(t=1e300, left=0, right=0).encode()).t == 1e300
    with pytest.raises(BadValue, match="speed"):
        Plan(t=0.0, plan_id=1, points=((1.0, 1.0),), speed=-0.2)
    with pytest.raises(BadValue, match="speed"):
        Plan(t=0.0, plan_id=1, points=((1.0, 1.0),), speed=0.0)
    node = make_node()
    out = node.on_encoders(Encoders(t=1e300, left=0, right=0))
    out += node.on_reactive(CmdVel(t=1e300, v=0.1, w=0.0))
    assert finite_cmds(out)
    out = node.on_encoders(Encoders(t=1.0, left=0, right=0))  # back to the real clock
    assert of(out, RadicStatus)  # the status period re-based
    assert node.last_t == 1.0


# --- plans outside the world ---------------------------------------------------------


def test_a_plan_outside_the_worlds_bounds_is_rejected_and_the_current_plan_stays():
    node = make_node(["--scenario", "square"])  # bounds [-1.5, -2.25, 4.5, 3.75]
    assert node.nav.bounds == (-1.5, -2.25, 4.5, 3.75)
    node.on_encoders(Encoders(t=0.0, left=0, right=0))
    out = node.on_plan(Plan(t=0.0, plan_id=1, points=((2.0, 0.0), (2.0, 2.0))))
    assert of(out, RadicEvent) == []
    node.on_reactive(CmdVel(t=0.1, v=0.2, w=0.0))
    out = node.on_plan(Plan(t=0.2, plan_id=2, points=((1.0, 1.0), (10_000.0, 10_000.0))))
    (ev,) = of(out, RadicEvent)
    assert (ev.kind, ev.plan_id) == ("rejected", 2)
    assert "point 1 (10000, 10000)" in ev.reason and "bounds" in ev.reason
    out = node.on_reactive(CmdVel(t=0.3, v=0.2, w=0.0))
    assert not [e for e in of(out, RadicEvent) if e.kind == "superseded"]
    assert node.nav.status()["plan_id"] == 1 and node.nav.remaining == 2
    # within the margin (1 m) is accepted
    out = node.on_plan(Plan(t=0.4, plan_id=3, points=((5.2, 4.5), (-2.4, -3.0))))
    assert not [e for e in of(out, RadicEvent) if e.kind == "rejected"]
    out = node.on_plan(Plan(t=0.5, plan_id=4, points=((-2.6, 0.0),)))
    assert [e.kind for e in of(out, RadicEvent)] == ["rejected"]


def test_without_a_map_the_bounds_are_not_checked_but_absurd_coordinates_are():
    node = make_node()
    assert node.nav.bounds is None
    out = node.on_plan(Plan(t=0.0, plan_id=1, points=((10_000.0, 10_000.0),)))
    assert not of(out, RadicEvent)
    out = node.on_plan(Plan(t=0.0, plan_id=2, points=((1e300, 0.0),)))
    (ev,) = of(out, RadicEvent)
    assert ev.kind == "rejected" and "point 0" in ev.reason
