"""The bus face: policies, malformed payloads, queries and liveliness, on both buses."""

from __future__ import annotations

import asyncio

import pytest

from protocol import keys
from protocol.bus import DropOldest, Fifo, Latest, MemoryBus, MemoryNetwork, ZenohBus, key_matches
from protocol.messages import CmdVel, Goal, Plan, Pose


def cmd(t: float) -> CmdVel:
    return CmdVel(t=t, v=0.1, w=0.0)


async def test_latest_keeps_newest_and_counts_drops() -> None:
    bus = MemoryBus()
    sub = bus.subscribe(keys.cmd_vel(), CmdVel, Latest())
    for i in range(5):
        bus.publish(keys.cmd_vel(), cmd(i))
    assert (await sub.get()).t == 4.0
    assert sub.dropped == 4 and sub.received == 5
    assert sub.get_nowait() is None


async def test_drop_oldest_window() -> None:
    bus = MemoryBus()
    sub = bus.subscribe(keys.cmd_vel(), CmdVel, DropOldest(3))
    for i in range(10):
        bus.publish(keys.cmd_vel(), cmd(i))
    got = [sub.get_nowait().t for _ in range(3)]
    assert got == [7.0, 8.0, 9.0] and sub.dropped == 7


async def test_fifo_is_lossless_and_ordered() -> None:
    bus = MemoryBus()
    sub = bus.subscribe(keys.plan(), Plan, Fifo())
    for i in range(1000):
        bus.publish(keys.plan(), Plan(t=i, plan_id=i, points=((0.0, 0.0),)))
    ids = [(await sub.get()).plan_id for _ in range(1000)]
    assert ids == list(range(1000)) and sub.dropped == 0


async def test_malformed_payload_is_counted_not_raised(caplog: pytest.LogCaptureFixture) -> None:
    bus = MemoryBus()
    sub = bus.subscribe(keys.cmd_vel(), CmdVel, Fifo())
    for _ in range(20):
        bus.publish_raw(keys.cmd_vel(), b"\x93\x01\x02")  # a msgpack array, not a map
    bus.publish(keys.cmd_vel(), cmd(1.0))
    assert (await sub.get()).t == 1.0
    assert sub.invalid == 20 and bus.invalid == 20
    warnings = [r for r in caplog.records if "malformed" in r.getMessage()]
    assert 1 <= len(warnings) < 20  # rate-limited per key
    assert "CmdVel" in warnings[0].getMessage()


async def test_iterator_ends_on_close() -> None:
    bus = MemoryBus()
    sub = bus.subscribe(keys.cmd_vel(), CmdVel, Fifo())
    bus.publish(keys.cmd_vel(), cmd(1.0))

    async def drain() -> list[float]:
        return [m.t async for m in sub]

    task = asyncio.create_task(drain())
    await asyncio.sleep(0)
    await bus.aclose()
    assert await asyncio.wait_for(task, 1.0) == [1.0]


async def test_memory_request_and_liveliness() -> None:
    net = MemoryNetwork()
    server = MemoryBus("radic", network=net)
    client = MemoryBus("planner", network=net)
    server.serve(keys.pose(), lambda payload: Pose(t=1.0, x=2.0, y=3.0, theta=0.5))
    assert await client.request(keys.pose(), Pose) == Pose(t=1.0, x=2.0, y=3.0, theta=0.5)
    assert await client.request(keys.pose("other"), Pose) is None
    with pytest.raises(TimeoutError, match="radic/r1"):
        await client.wait_alive([("radic", "r1")], timeout=0.05)
    server.ready()
    await client.wait_alive([("radic", "r1")], timeout=1.0)
    await server.aclose()
    assert ("radic", "r1") not in client.alive()


def test_key_matching() -> None:
    assert key_matches("robot/*/cmd_vel", "robot/r1/cmd_vel")
    assert not key_matches("robot/*/cmd_vel", "robot/r1/reactive/cmd_vel")
    assert key_matches("@alive/**", "@alive/sim/r1")
    assert key_matches("robot/r1/**", "robot/r1/radic/status")


async def test_zenoh_delivery_query_liveliness_and_bad_input(router: str) -> None:
    a = ZenohBus.open("pub", connect=[router])
    b = ZenohBus.open("sub", connect=[router])
    try:
        # Goals are reliable (congestion control BLOCK), so a loaded machine drops none;
        # cmd_vel is best effort and may lose some, which this test is not about.
        sub = b.subscribe(keys.goal(), Goal, Fifo())
        b.serve(keys.pose(), lambda payload: Pose(t=2.0, x=1.0, y=-1.0, theta=0.0))
        b.ready()
        await a.wait_alive([("sub", "r1")], timeout=20)
        a.publish_raw(keys.goal(), b"not msgpack \xc1")
        for i in range(50):
            a.publish(keys.goal(), Goal(t=float(i), x=0.0, y=0.0))
        got = [(await asyncio.wait_for(sub.get(), 20)).t for _ in range(50)]
        assert got == [float(i) for i in range(50)]
        assert sub.invalid == 1
        assert await a.request(keys.pose(), Pose, timeout=10) == Pose(
            t=2.0, x=1.0, y=-1.0, theta=0.0
        )
        assert await a.request(keys.pose("nobody"), Pose, timeout=0.3) is None
    finally:
        await b.aclose()
    # the closed session's token disappears
    loop = asyncio.get_running_loop()
    deadline = loop.time() + 20
    while ("sub", "r1") in a.alive() and loop.time() < deadline:
        await asyncio.sleep(0.01)
    assert ("sub", "r1") not in a.alive()
    await a.aclose()


async def test_remap_redirects_a_components_key() -> None:
    net = MemoryNetwork()
    reactive = MemoryBus("reactive", network=net, remaps={"cmd_vel": "reactive/cmd_vel"})
    radic = MemoryBus("radic", network=net)
    intercepted = radic.subscribe(keys.reactive_cmd_vel(), CmdVel, Fifo())
    base = radic.subscribe(keys.cmd_vel(), CmdVel, Fifo())
    reactive.publish(keys.cmd_vel(), cmd(1.0))  # the layer believes it drives the base
    assert intercepted.get_nowait() == cmd(1.0)
    assert base.get_nowait() is None
    assert reactive.remap("robot/r9/cmd_vel") == "robot/r9/reactive/cmd_vel"
    assert reactive.remap("robot/r1/scan") == "robot/r1/scan"


def test_parse_remaps_errors() -> None:
    from protocol.node import parse_remaps

    assert parse_remaps(["cmd_vel=reactive/cmd_vel"]) == {"cmd_vel": "reactive/cmd_vel"}
    for bad in ["cmd_vel", "=x", "a=", "a=*"]:
        with pytest.raises(ValueError, match="--remap"):
            parse_remaps([bad])


async def _until(predicate, timeout: float) -> bool:
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout
    while not predicate():
        if loop.time() > deadline:
            return False
        await asyncio.sleep(0.005)
    return True


async def test_zenoh_matched_follows_subscribers(router: str) -> None:
    a = ZenohBus.open("pub", connect=[router])
    b = ZenohBus.open("sub", connect=[router])
    try:
        key = keys.compass()
        assert not a.matched(key)
        sub = b.subscribe("robot/*/radic/**", CmdVel, Latest())
        assert await _until(lambda: a.matched(key), 20)
        assert not a.matched(keys.cmd_vel())
        sub.close()
        assert await _until(lambda: not a.matched(key), 20)
    finally:
        await b.aclose()
        await a.aclose()
    assert not a.matched(key)  # a closed bus matches nothing and does not raise


async def test_zenoh_handoff_from_many_threads_keeps_every_call_in_order(router: str) -> None:
    # zenoh calls back on several threads; a burst coalesces into few loop wake-ups, but
    # every call must run, on the loop, in each thread's order, even if one of them raises.
    import threading

    bus = ZenohBus.open("handoff", connect=[router])
    try:
        loop_thread = threading.get_ident()
        seen: dict[int, list[int]] = {k: [] for k in range(4)}
        wrong_thread = []

        def call(k: int, i: int) -> None:
            if threading.get_ident() != loop_thread:
                wrong_thread.append((k, i))
            if i == 7:
                raise RuntimeError("a failing hand-off must not lose the rest")
            seen[k].append(i)

        def burst(k: int) -> None:
            for i in range(300):
                bus._threadsafe(call, k, i)

        threads = [threading.Thread(target=burst, args=(k,)) for k in range(4)]
        for th in threads:
            th.start()
        for th in threads:
            th.join()
        expected = [i for i in range(300) if i != 7]
        assert await _until(lambda: all(len(v) == len(expected) for v in seen.values()), 20)
        assert all(v == expected for v in seen.values())
        assert not wrong_thread
    finally:
        await bus.aclose()


async def test_memory_matched() -> None:
    net = MemoryNetwork()
    a = MemoryBus("a", network=net)
    b = MemoryBus("b", network=net)
    assert not a.matched(keys.compass())
    sub = b.subscribe("robot/r1/radic/*", CmdVel)
    assert a.matched(keys.compass()) and not a.matched(keys.cmd_vel())
    sub.close()
    assert not a.matched(keys.compass())
