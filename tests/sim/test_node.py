"""The simulator node: on the memory bus (commands, world query, counters) and as a real
process through a zenoh router (every stream at its rate)."""

from __future__ import annotations

import asyncio
import collections
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from protocol import keys
from protocol.bus import Fifo, MemoryBus, MemoryNetwork, ZenohBus
from protocol.messages import Clock, CmdVel, Encoders, Scan, Sonar, Truth, World
from protocol.node import Runner
from sim.node import SimNode, build_parser, make_simulation, node_spec
from sim.scenario import RobotSpec, Scenario, SensorsSpec, load_scenario
from sim.simulation import Simulation
from tests.conftest import stop_process

ROOT = Path(__file__).resolve().parents[2]


def memory_node(scenario: str = "obstruct", rtf: float = 1000.0, duration: float = 2.0):
    net = MemoryNetwork()
    sim_bus = MemoryBus("sim", network=net)
    test_bus = MemoryBus("test", network=net)
    sim = Simulation(scenario=load_scenario(scenario))
    node = SimNode(sim=sim, rtf=rtf, duration=duration)
    return node, sim_bus, test_bus


async def run(node: SimNode, bus: MemoryBus) -> Runner:
    """Run the node's spec on ``bus`` until its duration has passed."""
    runner = Runner(bus, node_spec(node))
    await asyncio.wait_for(runner.run(), 60)
    return runner


async def started(node: SimNode, bus: MemoryBus, test_bus: MemoryBus) -> asyncio.Task:
    """The node running as a task, once its liveliness shows."""
    task = asyncio.ensure_future(run(node, bus))
    await test_bus.wait_alive([("sim", "r1")], timeout=5.0)
    return task


async def test_node_serves_the_world_with_known_and_unknown_obstacles():
    node, sim_bus, test_bus = memory_node("obstruct", rtf=1.0)
    task = await started(node, sim_bus, test_bus)
    assert ("sim", "r1") in test_bus.alive()
    world = await test_bus.request(keys.world(), World)
    task.cancel()
    assert world is not None
    assert world.bounds == (-1.0, -2.0, 4.0, 2.0)
    assert world.polygons == ()  # the §5.3 box is not on the planner's map...
    assert len(world.unknown) == 1  # ...but it is in the world


async def test_world_query_gives_moving_obstacles_where_they_are_now():
    node, sim_bus, test_bus = memory_node("crossing")
    before = node.world_message()
    await run(node, sim_bus)
    after = node.world_message()
    assert before is not None and after is not None and after.t == pytest.approx(2.0)
    (b,), (a,) = before.dynamic, after.dynamic
    dy = sum(p[1] for p in a) / 4 - sum(p[1] for p in b) / 4
    assert dy == pytest.approx(0.15 * 2.0, abs=1e-6)  # 0.15 m/s toward +y


async def test_node_drives_the_robot_from_cmd_vel_and_stops_on_watchdog():
    node, sim_bus, test_bus = memory_node("square", rtf=100.0)
    truths = test_bus.subscribe(keys.truth("r1"), Truth, Fifo())
    task = await started(node, sim_bus, test_bus)
    test_bus.publish(keys.cmd_vel("r1"), CmdVel(t=0.0, v=0.2, w=0.0))
    await task  # one command, then silence: the watchdog stops the robot
    last = None
    while (m := truths.get_nowait()) is not None:
        last = m
    assert last is not None and last.t == pytest.approx(2.0)
    robot = node.sim.robots["r1"]
    assert robot.drive.watchdog_stops == 1
    assert robot.body.velocity.length == pytest.approx(0.0, abs=1e-9)
    # It moved while the command stood (0.5 s, ramping at 0.3 m/s^2) and then braked.
    assert 0.03 < last.x < 0.2


async def test_node_rejects_absurd_commands_and_counts_them():
    node, _, _ = memory_node("square")
    handle = node.on_cmd_vel("r1")
    handle(CmdVel(t=0.0, v=0.2, w=0.0))
    node.step()
    handle(CmdVel(t=0.0, v=500.0, w=0.0))
    node.step()
    handle(CmdVel(t=0.0, v=1.5, w=0.0))
    node.step()
    assert node.stats()["r1"] == {"rejected": 1, "clamped": 1}
    assert node.sim.robots["r1"].drive.commanded == (1.2, 0.0)


async def test_node_publishes_each_stream_at_its_sim_rate_on_the_memory_bus():
    node, sim_bus, test_bus = memory_node("square")
    subs = {
        "clock": test_bus.subscribe(keys.clock(), Clock, Fifo()),
        "encoders": test_bus.subscribe(keys.encoders("r1"), Encoders, Fifo()),
        "sonar": test_bus.subscribe(keys.sonar("r1"), Sonar, Fifo()),
        "scan": test_bus.subscribe(keys.scan("r1"), Scan, Fifo()),
        "truth": test_bus.subscribe(keys.truth("r1"), Truth, Fifo()),
    }
    await run(node, sim_bus)
    counts = {k: s.pending() for k, s in subs.items()}
    # t = 0 is published once at start, then each rate over 2 s.
    assert counts == {"clock": 101, "encoders": 21, "sonar": 21, "scan": 21, "truth": 41}


async def test_node_paces_at_the_real_time_factor():
    node, sim_bus, _ = memory_node("square", rtf=20.0, duration=4.0)
    loop = asyncio.get_running_loop()
    t0 = loop.time()
    await run(node, sim_bus)  # 4 s of sim time at 20x: 0.2 s of wall time
    wall = loop.time() - t0
    assert 0.18 <= wall < 1.5


async def test_node_reports_the_factor_it_achieves_when_it_cannot_keep_up(caplog):
    # no machine steps a million times real time
    node, sim_bus, _ = memory_node("square", rtf=1e6, duration=20.0)
    node.report_interval = 0.05
    with caplog.at_level("WARNING", logger="sim.node"):
        await run(node, sim_bus)
    assert node.achieved_rtf is not None and node.achieved_rtf < 1e5
    assert any("cannot keep up" in r.getMessage() for r in caplog.records)
    assert node.sim.t == pytest.approx(20.0)


async def test_node_runs_several_robots_each_under_its_own_id():
    base = load_scenario("square")
    robots = (
        RobotSpec(id="r1", start=(0.0, 0.0, 0.0)),
        RobotSpec(id="r2", start=(0.0, 1.5, 0.0), sensors=SensorsSpec(laser=False)),
    )
    sc = Scenario(name="two", path="<test>", world=base.world, robots=robots, task=base.task)
    net = MemoryNetwork()
    node = SimNode(sim=Simulation(scenario=sc), rtf=100.0, duration=0.4)
    sim_bus = MemoryBus("sim", network=net)
    test_bus = MemoryBus("test", network=net)
    truth = {rid: test_bus.subscribe(keys.truth(rid), Truth, Fifo()) for rid in ("r1", "r2")}
    scans = {rid: test_bus.subscribe(keys.scan(rid), Scan, Fifo()) for rid in ("r1", "r2")}
    task = await started(node, sim_bus, test_bus)
    test_bus.publish(keys.cmd_vel("r2"), CmdVel(t=0.0, v=0.3, w=0.0))
    await task
    last = {}
    for rid, sub in truth.items():
        while (m := sub.get_nowait()) is not None:
            last[rid] = m
    assert last["r1"].x == pytest.approx(0.0, abs=1e-9)  # r1 got no command
    assert last["r2"].x > 0.01 and last["r2"].y == pytest.approx(1.5)
    assert scans["r1"].pending() == 5 and scans["r2"].pending() == 0  # r2 has no laser


def test_cli_parses_overrides_and_rejects_bad_ones():
    args = build_parser().parse_args(
        ["--scenario", "square", "--set", "speed=0.05", "--set", "laser=false", "--rtf", "10"]
    )
    sim = make_simulation(args)
    assert sim.scenario.task.speed == 0.05 and "r1" not in sim.lasers
    assert args.rtf == 10.0


def test_cli_reports_a_bad_scenario_and_exits_2():
    proc = subprocess.run(
        [sys.executable, "-m", "sim", "--scenario", "square", "--set", "speed=fast"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert "square.toml" in proc.stderr and "speed" in proc.stderr


async def test_sim_process_publishes_every_stream_at_its_rate(router: str):
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sim",
            "--scenario",
            "square",
            "--rtf",
            "5",
            "--connect",
            router,
            "--log-level",
            "WARNING",
        ],
        cwd=ROOT,
        start_new_session=True,
        stderr=subprocess.PIPE,
        text=True,
    )
    bus = ZenohBus.open("simtest", "r1", connect=[router])
    try:
        types = {
            "clock": (keys.clock(), Clock),
            "encoders": (keys.encoders("r1"), Encoders),
            "sonar": (keys.sonar("r1"), Sonar),
            "scan": (keys.scan("r1"), Scan),
            "truth": (keys.truth("r1"), Truth),
        }
        subs = {k: bus.subscribe(key, t, Fifo()) for k, (key, t) in types.items()}
        await bus.wait_alive([("sim", "r1")], timeout=30.0)
        world = await bus.request(keys.world(), World, timeout=5.0)
        assert world is not None and world.bounds == (-1.5, -2.25, 4.5, 3.75)
        stamps: dict[str, list[float]] = collections.defaultdict(list)
        loop = asyncio.get_running_loop()
        deadline = loop.time() + 20.0
        t_first: float | None = None
        xs: list[float] = []
        # Drive forward and watch 4 s of sim time (0.8 s of wall time at 5x).
        while loop.time() < deadline:
            for kind, sub in subs.items():
                while (m := sub.get_nowait()) is not None:
                    stamps[kind].append(m.t)
                    if kind == "truth":
                        xs.append(m.x)
                    if kind == "clock":
                        t_first = m.t if t_first is None else t_first
            if t_first is not None and stamps["clock"] and stamps["clock"][-1] >= t_first + 4.0:
                break
            bus.publish(keys.cmd_vel("r1"), CmdVel(t=0.0, v=0.3, w=0.0))
            await asyncio.sleep(0.02)
        assert t_first is not None, "no sim/clock received"
        lo, hi = t_first + 0.5, t_first + 3.5  # a 3 s window well inside what we saw
        expected = {"clock": 50.0, "encoders": 10.0, "sonar": 10.0, "scan": 10.0, "truth": 20.0}
        for kind, hz in expected.items():
            got = np.array(sorted(t for t in stamps[kind] if lo <= t < hi))
            period = 1.0 / hz
            # Stamped on the stream's sim-time grid, and spaced by one period: the rate.
            assert got.size > 0, kind
            assert np.allclose(np.round(got / period) * period, got, atol=1e-6), kind
            assert np.median(np.diff(got)) == pytest.approx(period, abs=1e-6), kind
            # All of them arrive (zenoh may drop a few under CPU starvation: allow 10 %).
            assert 0.9 * 3.0 * hz <= got.size <= 3.0 * hz + 1, (kind, got.size)
        # The commands drove the robot along +x (about 1 m in 4 s at 0.3 m/s).
        assert max(xs) > 0.5
        assert proc.poll() is None
    finally:
        await bus.aclose()
        stop_process(proc, 10.0, signal.SIGINT, close=False)
        if proc.stderr:
            err = proc.stderr.read()
            proc.stderr.close()
    assert proc.returncode == 0, err
