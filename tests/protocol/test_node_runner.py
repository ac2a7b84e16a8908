"""The node runner: dispatch, policies, failures and the safe output, queries, periodic
work, loop inputs; on the memory bus and on a real zenoh router with its dispatch thread."""

from __future__ import annotations

import asyncio
import threading

import pytest

from protocol import keys
from protocol.bus import Bus, DropOldest, Fifo, Latest, MemoryBus, MemoryNetwork, ZenohBus
from protocol.messages import CmdVel, Encoders, Fault, Goal, Pose
from protocol.node import Input, NodeSpec, Out, Output, Periodic, Queryable, Runner, Timer

R = "r1"


class Doubler:
    """Doubles every command's speed; fails on negative speeds; counts concurrency."""

    def __init__(self) -> None:
        self.seen: list[float] = []
        self.active = 0
        self.max_active = 0
        self.threads: set[str] = set()
        self.ticks: list[float] = []

    def on_cmd(self, msg: CmdVel) -> Out:
        self.active += 1
        self.max_active = max(self.max_active, self.active)
        self.threads.add(threading.current_thread().name)
        try:
            if msg.v < 0:
                raise ValueError(f"negative speed {msg.v}")
            self.seen.append(msg.t)
            return [(keys.cmd_vel(R), CmdVel(t=msg.t, v=2 * msg.v, w=msg.w))]
        finally:
            self.active -= 1

    def on_tick(self, t: float) -> Out:
        self.ticks.append(t)
        return []

    def stop(self, t: float) -> Out:
        return [(keys.cmd_vel(R), CmdVel(t=t, v=0.0, w=0.0))]


def doubler_spec(node: Doubler, policy=None, periodic=()) -> NodeSpec:
    return NodeSpec(
        name="doubler",
        robot=R,
        inputs=[Input(keys.reactive_cmd_vel(R), CmdVel, node.on_cmd, policy or Fifo())],
        outputs=[Output(keys.cmd_vel(R), CmdVel)],
        periodic=periodic,
        safe=node.stop,
        queryables=[Queryable(keys.pose(R), Pose, lambda _p: Pose(t=1.0, x=2.0, y=3.0, theta=0.0))],
    )


class Running:
    """A runner as a task on a memory network, with a probe bus on the other side."""

    def __init__(self, spec: NodeSpec) -> None:
        self.net = MemoryNetwork()
        self.bus = MemoryBus(spec.name, R, network=self.net)
        self.probe = MemoryBus("probe", R, network=self.net)
        self.runner = Runner(self.bus, spec)

    async def __aenter__(self) -> Running:
        self.task = asyncio.ensure_future(self.runner.run())
        await self.probe.wait_alive([(self.runner.spec.name, R)], timeout=5.0)
        return self

    async def __aexit__(self, *exc: object) -> None:
        self.task.cancel()
        await asyncio.gather(self.task, return_exceptions=True)


def drain(sub) -> list:
    return list(iter(sub.get_nowait, None))


async def test_inputs_are_handled_and_outputs_published_in_order():
    node = Doubler()
    async with Running(doubler_spec(node)) as r:
        out = r.probe.subscribe(keys.cmd_vel(R), CmdVel, Fifo())
        for i in range(5):
            r.probe.publish(keys.reactive_cmd_vel(R), CmdVel(t=0.1 * i, v=0.1, w=0.0))
        got = drain(out)
    assert [c.v for c in got] == [0.2] * 5
    assert [c.t for c in got] == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4])
    assert r.runner.stats()[keys.reactive_cmd_vel(R)]["received"] == 5


async def test_failures_in_a_row_send_the_safe_output_and_a_fault_then_recover():
    node = Doubler()
    async with Running(doubler_spec(node)) as r:
        out = r.probe.subscribe(keys.cmd_vel(R), CmdVel, Fifo())
        faults = r.probe.subscribe(keys.faults(R), Fault, Fifo())
        r.probe.publish(keys.reactive_cmd_vel(R), CmdVel(t=1.0, v=-1.0, w=0.0))
        r.probe.publish(keys.reactive_cmd_vel(R), CmdVel(t=1.1, v=-1.0, w=0.0))
        assert drain(out) == [] and drain(faults) == []  # under max_failures: silent
        r.probe.publish(keys.reactive_cmd_vel(R), CmdVel(t=1.2, v=-1.0, w=0.0))
        stops = drain(out)
        assert [(c.t, c.v, c.w) for c in stops] == [(1.2, 0.0, 0.0)]
        (fault,) = drain(faults)
        assert fault.component == "doubler" and fault.failures == 3
        assert fault.input == keys.reactive_cmd_vel(R) and "negative speed" in fault.reason
        r.probe.publish(keys.reactive_cmd_vel(R), CmdVel(t=1.3, v=-1.0, w=0.0))
        assert [c.v for c in drain(out)] == [0.0]  # still failing: still stopping
        assert drain(faults) == []  # one fault report per streak
        r.probe.publish(keys.reactive_cmd_vel(R), CmdVel(t=1.4, v=0.1, w=0.0))
        assert [c.v for c in drain(out)] == [0.2]  # recovered
        r.probe.publish(keys.reactive_cmd_vel(R), CmdVel(t=1.5, v=-1.0, w=0.0))
        assert drain(out) == []  # the streak starts again from zero
    assert r.runner.errors == 5 and r.runner.faults == 1


async def test_malformed_payloads_are_counted_and_answered_never_handler_failures():
    node = Doubler()
    answers: list[str] = []

    def on_invalid(key, exc) -> Out:
        answers.append(f"{key}: {exc}")
        return []

    spec = doubler_spec(node)
    spec = NodeSpec(
        name=spec.name,
        robot=R,
        inputs=[
            Input(keys.reactive_cmd_vel(R), CmdVel, node.on_cmd, Fifo(), on_invalid=on_invalid)
        ],
        outputs=spec.outputs,
        safe=spec.safe,
    )
    async with Running(spec) as r:
        for payload in (b"\xc1", b"\x80", b"\x93\x01\x02\x03"):
            r.probe.publish_raw(keys.reactive_cmd_vel(R), payload)
        r.probe.publish(keys.reactive_cmd_vel(R), CmdVel(t=0.5, v=0.1, w=0.0))
    stats = r.runner.stats()[keys.reactive_cmd_vel(R)]
    assert stats["invalid"] == 3 and stats["received"] == 1
    assert r.runner.errors == 0 and len(answers) == 3 and "CmdVel" in answers[0]
    assert node.seen == [0.5]


async def test_an_input_not_wanted_is_skipped_undecoded_and_counted():
    node = Doubler()
    want = [False]
    spec = NodeSpec(
        name="gated",
        robot=R,
        inputs=[Input(keys.reactive_cmd_vel(R), CmdVel, node.on_cmd, wanted=lambda: want[0])],
        outputs=[Output(keys.cmd_vel(R), CmdVel)],
    )
    async with Running(spec) as r:
        r.probe.publish(keys.reactive_cmd_vel(R), CmdVel(t=0.1, v=0.1, w=0.0))
        r.probe.publish_raw(keys.reactive_cmd_vel(R), b"\xc1")  # not even decoded
        want[0] = True
        r.probe.publish(keys.reactive_cmd_vel(R), CmdVel(t=0.2, v=0.1, w=0.0))
        r.probe.publish_raw(keys.reactive_cmd_vel(R), b"\xc1")
    stats = r.runner.stats()[keys.reactive_cmd_vel(R)]
    assert (stats["skipped"], stats["invalid"], stats["received"]) == (2, 1, 1)
    assert node.seen == [0.2]


def test_a_loop_input_takes_no_wanted():
    async def handler(msg, bus) -> Out:
        return []

    with pytest.raises(ValueError, match="wanted"):
        NodeSpec(
            name="x",
            robot=R,
            inputs=[Input(keys.goal(R), Goal, handler, on_loop=True, wanted=lambda: True)],
        )


async def test_an_undeclared_output_is_a_handler_failure():
    def rogue(msg: CmdVel) -> Out:
        return [(keys.plan(R), msg)]

    spec = NodeSpec(
        name="rogue",
        robot=R,
        inputs=[Input(keys.reactive_cmd_vel(R), CmdVel, rogue)],
        outputs=[Output(keys.cmd_vel(R), CmdVel)],
    )
    async with Running(spec) as r:
        r.probe.publish(keys.reactive_cmd_vel(R), CmdVel(t=0.0, v=0.1, w=0.0))
    assert r.runner.errors == 1 and r.runner.published == 0


async def test_queryables_are_answered():
    async with Running(doubler_spec(Doubler())) as r:
        pose = await r.probe.request(keys.pose(R), Pose)
    assert pose is not None and (pose.x, pose.y) == (2.0, 3.0)


async def test_periodic_work_follows_the_stamps_of_the_inputs():
    node = Doubler()
    async with Running(doubler_spec(node, periodic=[Periodic(0.5, node.on_tick)])) as r:
        for t in (0.0, 0.2, 0.4, 0.5, 0.6, 0.3, 1.2):  # 0.3 is late: no tick for it
            r.probe.publish(keys.reactive_cmd_vel(R), CmdVel(t=t, v=0.1, w=0.0))
    assert node.ticks == [0.0, 0.5, 1.2]


async def test_a_timer_paces_itself_and_finishes_the_node():
    calls: list[float] = []

    def tick(now: float):
        calls.append(now)
        if len(calls) == 5:
            return [], None
        return [(keys.cmd_vel(R), CmdVel(t=float(len(calls)), v=0.0, w=0.0))], now + 0.01

    spec = NodeSpec(
        name="ticker", robot=R, outputs=[Output(keys.cmd_vel(R), CmdVel)], timers=[Timer(tick)]
    )
    net = MemoryNetwork()
    probe = MemoryBus("probe", R, network=net)
    out = probe.subscribe(keys.cmd_vel(R), CmdVel, Fifo())
    runner = Runner(MemoryBus("ticker", R, network=net), spec)
    await asyncio.wait_for(runner.run(), 10)
    assert len(calls) == 5 and all(b - a >= 0.009 for a, b in zip(calls, calls[1:], strict=False))
    assert [c.t for c in drain(out)] == [1.0, 2.0, 3.0, 4.0]


async def test_loop_inputs_await_and_run_one_at_a_time_in_order():
    order: list[str] = []

    async def slow(msg: Encoders, bus: Bus) -> Out:
        order.append(f"start {msg.left}")
        await asyncio.sleep(0.01)
        order.append(f"end {msg.left}")
        return [(keys.cmd_vel(R), CmdVel(t=msg.t, v=0.0, w=0.0))]

    spec = NodeSpec(
        name="slow",
        robot=R,
        inputs=[Input(keys.encoders(R), Encoders, slow, Fifo(), on_loop=True)],
        outputs=[Output(keys.cmd_vel(R), CmdVel)],
    )
    async with Running(spec) as r:
        out = r.probe.subscribe(keys.cmd_vel(R), CmdVel, Fifo())
        for i in range(3):
            r.probe.publish(keys.encoders(R), Encoders(t=float(i), left=i, right=i))
        for _ in range(200):
            if out.pending() == 3:
                break
            await asyncio.sleep(0.005)
    assert order == ["start 0", "end 0", "start 1", "end 1", "start 2", "end 2"]
    assert [c.t for c in drain(out)] == [0.0, 1.0, 2.0]


def test_a_spec_refuses_a_handler_of_the_wrong_kind():
    async def coro(msg, bus):
        return []

    with pytest.raises(ValueError, match="coroutine"):
        NodeSpec(name="x", robot=R, inputs=[Input(keys.encoders(R), Encoders, coro)])
    with pytest.raises(ValueError, match="max_failures"):
        NodeSpec(name="x", robot=R, max_failures=0)


def test_both_buses_satisfy_the_bus_protocol():
    assert isinstance(MemoryBus(), Bus)
    for name in (
        "publish",
        "listen",
        "subscribe",
        "serve",
        "request",
        "ready",
        "matched",
        "wait_alive",
        "aclose",
        "remap",
        "stats",
        "publish_raw",
        "alive",
    ):
        assert callable(getattr(ZenohBus, name)), name


async def test_zenoh_dispatch_thread_handles_a_burst_from_several_threads(router: str):
    """Four threads publish 200 goals each (reliable, so zenoh drops none) as fast as they
    can: every goal is handled once, on the dispatch thread, never two at once, and each
    thread's in order."""
    seen: list[float] = []
    active = [0, 0]  # now, most at once
    threads_seen: set[str] = set()

    def on_goal(msg: Goal) -> Out:
        active[0] += 1
        active[1] = max(active)
        threads_seen.add(threading.current_thread().name)
        seen.append(msg.x)
        active[0] -= 1
        return []

    spec = NodeSpec(name="burst", robot=R, inputs=[Input(keys.goal(R), Goal, on_goal, Fifo())])
    bus = ZenohBus.open("burst", R, connect=[router])
    probe = ZenohBus.open("probe", R, connect=[router])
    task = asyncio.ensure_future(Runner(bus, spec).run())
    try:
        await probe.wait_alive([("burst", R)], timeout=30)
        for _ in range(300):  # the router must have propagated the subscription
            if probe.matched(keys.goal(R)):
                break
            await asyncio.sleep(0.01)

        def burst(k: int) -> None:
            for i in range(200):
                probe.publish(keys.goal(R), Goal(t=0.0, x=k * 1000.0 + i, y=0.0))

        workers = [threading.Thread(target=burst, args=(k,)) for k in range(4)]
        for th in workers:
            th.start()
        for th in workers:
            th.join()
        for _ in range(3000):
            if len(seen) >= 800:
                break
            await asyncio.sleep(0.01)
    finally:
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)
        await bus.aclose()
        await probe.aclose()
    assert len(seen) == 800 and active[1] == 1
    assert threads_seen == {"burst-dispatch"}
    for k in range(4):
        mine = [x for x in seen if k * 1000 <= x < (k + 1) * 1000]
        assert mine == sorted(mine) and len(mine) == 200


@pytest.mark.parametrize(
    ("policy", "handled"),
    [(Latest(), [0.0, 3.0]), (DropOldest(2), [0.0, 2.0, 3.0]), (Fifo(), [0.0, 1.0, 2.0, 3.0])],
)
async def test_the_policy_skips_what_newer_samples_superseded_while_a_handler_ran(policy, handled):
    """The first handler's outputs loop back to its own input while it still runs (the
    memory bus delivers inside publish), so three samples queue behind it."""
    seen: list[float] = []
    k = keys.reactive_cmd_vel(R)

    def handler(msg: CmdVel) -> Out:
        seen.append(msg.t)
        if msg.t == 0.0:
            return [(k, CmdVel(t=t, v=0.0, w=0.0)) for t in (1.0, 2.0, 3.0)]
        return []

    spec = NodeSpec(
        name="backlog",
        robot=R,
        inputs=[Input(k, CmdVel, handler, policy)],
        outputs=[Output(k, CmdVel)],
    )
    async with Running(spec) as r:
        r.probe.publish(k, CmdVel(t=0.0, v=0.0, w=0.0))
    assert seen == handled
    assert r.runner.stats()[k]["dropped"] == 4 - len(handled)


class Recorder:
    """Records the order in which its inputs are handled."""

    def __init__(self) -> None:
        self.order: list[tuple[str, float]] = []

    def on_enc(self, msg: Encoders) -> Out:
        self.order.append(("enc", msg.t))
        return []

    def on_cmd(self, msg: CmdVel) -> Out:
        self.order.append(("cmd", msg.t))
        return [(keys.cmd_vel(R), msg)]

    def pose(self, _payload: bytes | None) -> Pose:
        self.order.append(("query", 0.0))
        return Pose(t=0.0, x=0.0, y=0.0, theta=0.0)


def deferred_spec(node: Recorder, defer: int = 3) -> NodeSpec:
    return NodeSpec(
        name="deferred",
        robot=R,
        inputs=[
            Input(keys.encoders(R), Encoders, node.on_enc, DropOldest(64), defer=defer),
            Input(keys.reactive_cmd_vel(R), CmdVel, node.on_cmd),
        ],
        outputs=[Output(keys.cmd_vel(R), CmdVel)],
        queryables=[Queryable(keys.pose(R), Pose, node.pose)],
        inline=True,
    )


def _enc(t: float) -> Encoders:
    return Encoders(t=t, left=0, right=0)


async def test_deferred_samples_wait_for_the_next_undeferred_one_and_keep_their_order():
    node = Recorder()
    async with Running(deferred_spec(node)) as r:
        r.probe.publish(keys.encoders(R), _enc(0.1))
        r.probe.publish(keys.encoders(R), _enc(0.2))
        assert node.order == []  # two of three waiting: nothing handled yet
        r.probe.publish(keys.reactive_cmd_vel(R), CmdVel(t=0.25, v=0.1, w=0.0))
        assert node.order == [("enc", 0.1), ("enc", 0.2), ("cmd", 0.25)]
        # at the limit they go on their own: the third waiting sample starts a drain
        for t in (0.3, 0.4, 0.5):
            r.probe.publish(keys.encoders(R), _enc(t))
        assert node.order[3:] == [("enc", 0.3), ("enc", 0.4), ("enc", 0.5)]
        # a query takes the waiting samples first, so its reply reflects them
        r.probe.publish(keys.encoders(R), _enc(0.6))
        assert await r.probe.request(keys.pose(R), Pose) is not None
        assert node.order[6:] == [("enc", 0.6), ("query", 0.0)]
        r.probe.publish(keys.encoders(R), _enc(0.7))
    # shutdown handles what was accepted: nothing is lost
    assert node.order[-1] == ("enc", 0.7)
    assert r.runner.stats()[keys.encoders(R)]["received"] == 7


async def test_without_defer_every_sample_is_handled_at_once():
    node = Recorder()
    async with Running(deferred_spec(node, defer=0)) as r:
        r.probe.publish(keys.encoders(R), _enc(0.1))
        assert node.order == [("enc", 0.1)]


def test_defer_must_be_a_count():
    with pytest.raises(ValueError, match="defer"):
        Input(keys.encoders(R), Encoders, Recorder().on_enc, defer=-1)

    async def handler(msg, bus) -> Out:
        return []

    with pytest.raises(ValueError, match="deferred"):
        Input(keys.goal(R), Goal, handler, on_loop=True, defer=2)


async def test_a_sample_queued_while_a_query_holds_the_lock_is_handled_when_it_returns():
    """Inline: the thread a sample arrives on finds the lock taken by a query and leaves
    the sample to the holder, which drains it after releasing (it would otherwise wait for
    the next sample)."""
    node = Recorder()
    entered, go = threading.Event(), threading.Event()

    def slow_pose(payload: bytes | None) -> Pose:
        entered.set()
        assert go.wait(5.0)
        return node.pose(payload)

    spec = NodeSpec(
        name="held",
        robot=R,
        inputs=[Input(keys.reactive_cmd_vel(R), CmdVel, node.on_cmd)],
        outputs=[Output(keys.cmd_vel(R), CmdVel)],
        queryables=[Queryable(keys.pose(R), Pose, slow_pose)],
        inline=True,
    )
    async with Running(spec) as r:
        answer = r.net.queryable(keys.pose(R))
        assert answer is not None
        asker = threading.Thread(target=answer, args=(None,))
        asker.start()
        assert entered.wait(5.0)
        r.probe.publish(keys.reactive_cmd_vel(R), CmdVel(t=0.3, v=0.1, w=0.0))
        assert node.order == []  # the query holds the lock
        go.set()
        asker.join(5.0)
        assert node.order == [("query", 0.0), ("cmd", 0.3)]


def test_settle_heap_freezes_what_start_up_made():
    """In a fresh interpreter (freezing this test process's heap would keep its garbage):
    the start-up objects go to the permanent generation, later ones are collected."""
    import subprocess
    import sys

    code = (
        "import gc, weakref\n"
        "from protocol.node import settle_heap\n"
        "settle_heap()\n"
        "assert gc.get_freeze_count() > 1000, gc.get_freeze_count()\n"
        "class Node:\n"
        "    pass\n"
        "a, b = Node(), Node()\n"
        "a.other, b.other = b, a\n"
        "gone = weakref.ref(a)\n"
        "del a, b\n"
        "gc.collect()\n"
        "assert gone() is None\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr


class Pausable:
    """Commands drive the drains; the encoders input pauses while ``quiet`` holds."""

    def __init__(self) -> None:
        self.quiet = True
        self.asked = 0
        self.encoders: list[float] = []

    def on_cmd(self, msg: CmdVel) -> Out:
        return []

    def on_enc(self, msg: Encoders) -> Out:
        self.encoders.append(msg.t)
        return []

    def pause(self) -> bool:
        self.asked += 1
        return self.quiet


def pausable_spec(node: Pausable, after: float = 0.5) -> NodeSpec:
    return NodeSpec(
        name="pausable",
        robot=R,
        inputs=[
            Input(keys.reactive_cmd_vel(R), CmdVel, node.on_cmd, Fifo()),
            Input(
                keys.encoders(R), Encoders, node.on_enc, Fifo(), pause=node.pause, pause_after=after
            ),
        ],
    )


async def _tick(r: Running, t: float) -> None:
    r.probe.publish(keys.reactive_cmd_vel(R), CmdVel(t=t, v=0.1, w=0.0))
    for _ in range(5):  # the (un)declaring runs on the loop
        await asyncio.sleep(0)


def _subscribed(r: Running, key: str) -> bool:
    return r.net.matched(key, exclude=r.probe)


async def test_a_paused_input_is_unsubscribed_after_pause_after_and_resumed_at_once():
    node = Pausable()
    enc = keys.encoders(R)
    async with Running(pausable_spec(node, after=0.5)) as r:
        await _tick(r, 0.0)
        await _tick(r, 0.3)
        # pause() has held for 0.3 s of sim time only: still subscribed
        assert _subscribed(r, enc) and node.asked >= 2
        r.probe.publish(enc, Encoders(t=0.3, left=0, right=0))
        await _tick(r, 0.6)
        assert not _subscribed(r, enc)
        r.probe.publish(enc, Encoders(t=0.7, left=0, right=0))  # nobody receives it
        assert r.runner.stats()[enc] | {"received": None} == {
            "received": None,
            "dropped": 0,
            "invalid": 0,
            "skipped": 0,
            "pauses": 1,
            "paused": True,
        }
        node.quiet = False
        await _tick(r, 0.8)  # the first False resumes the subscription
        assert _subscribed(r, enc)
        r.probe.publish(enc, Encoders(t=0.9, left=0, right=0))
        await _tick(r, 1.0)
        assert node.encoders == [0.3, 0.9]
        assert r.runner.stats()[enc]["paused"] is False
        assert r.runner.stats()[enc]["pauses"] == 1
    # shut down cleanly with no subscription left behind
    assert not _subscribed(r, enc)


async def test_a_pause_that_breaks_off_starts_its_wait_again():
    node = Pausable()
    enc = keys.encoders(R)
    async with Running(pausable_spec(node, after=0.5)) as r:
        for i in range(10):  # pause() flickers: True for 0.4 s, then False once
            node.quiet = i % 5 != 4
            await _tick(r, 0.1 * i)
        assert _subscribed(r, enc)
        assert r.runner.stats()[enc]["pauses"] == 0
        node.quiet = True
        for i in range(10, 17):
            await _tick(r, 0.1 * i)
        assert not _subscribed(r, enc)


async def test_a_pause_that_raises_counts_as_a_failure_and_keeps_the_subscription():
    node = Pausable()
    enc = keys.encoders(R)

    def broken() -> bool:
        raise RuntimeError("no idea")

    spec = pausable_spec(node, after=0.0)
    spec = NodeSpec(
        name=spec.name,
        robot=R,
        inputs=[spec.inputs[0], Input(enc, Encoders, node.on_enc, Fifo(), pause=broken)],
    )
    async with Running(spec) as r:
        await _tick(r, 0.0)
        await _tick(r, 2.0)
        assert _subscribed(r, enc)
        assert r.runner.errors == 2


def test_pause_is_refused_on_a_loop_input_and_pause_after_must_be_a_time():
    async def handler(msg, bus):
        return []

    with pytest.raises(ValueError, match="cannot be paused"):
        Input(keys.plan(R), Goal, handler, on_loop=True, pause=lambda: True)
    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="pause_after"):
            Input(keys.encoders(R), Encoders, lambda m: [], pause=lambda: True, pause_after=bad)


async def test_zenoh_a_paused_subscription_is_undeclared_and_declared_again(router: str):
    """On a real router: the probe's matching status follows the pause (the router drops
    the subscription), and samples after the resume arrive."""
    node = Pausable()
    enc = keys.encoders(R)
    bus = ZenohBus.open("pausable", R, connect=[router])
    probe = ZenohBus.open("probe", R, connect=[router])
    runner = Runner(bus, pausable_spec(node, after=0.2))
    task = asyncio.ensure_future(runner.run())

    async def until(cond, what: str) -> None:
        for _ in range(3000):  # up to 30 s: the machine is shared
            if cond():
                return
            await asyncio.sleep(0.01)
        raise AssertionError(f"timed out waiting for {what}")

    try:
        await probe.wait_alive([("pausable", R)], timeout=30)
        await until(lambda: probe.matched(enc) and probe.matched(keys.reactive_cmd_vel(R)), "match")
        t = 0.0
        while runner.stats()[enc]["pauses"] == 0:
            probe.publish(keys.reactive_cmd_vel(R), CmdVel(t=t, v=0.1, w=0.0))
            t += 0.1
            await asyncio.sleep(0.01)
            assert t < 3000.0, "never paused"
        await until(lambda: not probe.matched(enc), "the router to drop the subscription")
        node.quiet = False
        probe.publish(keys.reactive_cmd_vel(R), CmdVel(t=t, v=0.1, w=0.0))
        await until(lambda: probe.matched(enc), "the subscription again")
        probe.publish(enc, Encoders(t=t, left=1, right=1))
        await until(lambda: node.encoders == [t], "the encoders after the resume")
    finally:
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)
        await bus.aclose()
        await probe.aclose()
    assert runner.stats()[enc]["paused"] is False


async def test_a_pause_overtaken_by_a_false_pause_resumes_at_once():
    """The undeclaring runs on the loop: a drain that sees pause() turn False while it is
    on its way must not leave the input paused."""
    node = Pausable()
    enc = keys.encoders(R)
    async with Running(pausable_spec(node, after=0.5)) as r:
        await _tick(r, 0.0)
        r.probe.publish(keys.reactive_cmd_vel(R), CmdVel(t=0.6, v=0.1, w=0.0))  # schedules
        node.quiet = False
        r.probe.publish(keys.reactive_cmd_vel(R), CmdVel(t=0.7, v=0.1, w=0.0))  # overtakes
        for _ in range(10):
            await asyncio.sleep(0)
        assert _subscribed(r, enc)
        r.probe.publish(enc, Encoders(t=0.8, left=0, right=0))
        assert node.encoders == [0.8]
        stats = r.runner.stats()[enc]
        assert stats["pauses"] == 1 and stats["paused"] is False


async def test_an_undeclaring_that_fails_leaves_the_input_subscribed():
    node = Pausable()
    enc = keys.encoders(R)
    async with Running(pausable_spec(node, after=0.5)) as r:
        slot = next(s for s in r.runner._slots if s.inp.key == enc)

        def broken() -> None:
            raise RuntimeError("session gone")

        real, slot.undeclare = slot.undeclare, broken
        await _tick(r, 0.0)
        await _tick(r, 0.6)
        stats = r.runner.stats()[enc]
        assert stats["paused"] is False and stats["pauses"] == 0
        assert slot.undeclare is broken  # kept: still the live subscription's undo
        r.probe.publish(enc, Encoders(t=0.7, left=0, right=0))
        assert node.encoders == [0.7]
        slot.undeclare = real  # a clean shutdown
