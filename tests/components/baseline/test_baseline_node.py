"""CARMEN-style baseline against the real simulator core, and its node on a MemoryBus.

The simulator (``sim.simulation.Simulation``, pymunk physics, laser, encoders) runs
in-process; the baseline sees only what it would on the wire: encoders and scans.
Runs are bounded by sim time.
"""

from __future__ import annotations

import asyncio
import math

import pytest

from components.baseline.node import (
    BaselineNode,
    build_configs,
    build_core,
    build_parser,
    config_dict,
    main,
    task_points,
)
from protocol import keys
from protocol.bus import Fifo, Latest, MemoryBus, MemoryNetwork
from protocol.messages import CmdVel, Encoders, Plan, Pose, RadicEvent, Scan
from sim.scenario import load_scenario
from sim.simulation import Simulation


def run_core(name: str, overrides: dict[str, str] | None = None):
    """Sim + BaselineCore in one loop; returns (events, truth track, contacts, core, t)."""
    scenario = load_scenario(name, overrides or {})
    core = build_core(scenario, "r1", build_parser().parse_args(["--scenario", name]))
    sim = Simulation(scenario=scenario)
    core.set_plan(0.0, task_points(scenario))
    events, track, contacts, done = [], [], 0, False
    errors = []
    while sim.t < scenario.task.time_limit and not done:
        for o in sim.step():
            if o.robot != "r1":
                continue
            if o.kind == "encoders":
                core.on_encoders(o.t, o.data["left"], o.data["right"])
            elif o.kind == "truth":
                track.append((o.data["x"], o.data["y"]))
                contacts = o.data["collisions"]
            elif o.kind == "scan":
                d = o.data
                out = core.on_scan(
                    o.t, d["angle_min"], d["angle_increment"], d["range_max"], d["ranges"]
                )
                sim.command("r1", out.v, out.w)
                if track:
                    errors.append(math.dist(track[-1], out.pose[:2]))
                events += out.events
                done = any(e.kind.value == "done" for e in out.events)
    return events, track, contacts, core, sim.t, errors


def test_square_points_reached_in_order_with_the_simulator() -> None:
    events, track, contacts, core, t, errors = run_core("square")
    assert [(e.kind.value, e.index) for e in events] == [
        ("reached", 0),
        ("reached", 1),
        ("reached", 2),
        ("reached", 3),
        ("done", None),
    ]
    assert contacts == 0
    assert max(errors) < 0.2  # the localizer tracks the truth throughout
    dist = sum(math.dist(a, b) for a, b in zip(track[:-1], track[1:], strict=True))
    assert 4.0 < dist < 8.0 and t < 60.0


def test_obstruct_run_reaches_the_end_without_contact() -> None:
    """§5.3: the unknown box is not in the baseline's map; its laser finds it."""
    events, track, contacts, core, t, errors = run_core("obstruct")
    assert [e.kind.value for e in events] == ["reached", "done"]
    assert contacts == 0
    assert math.dist(track[-1], (3.0, 0.0)) < 0.4 + 0.05
    assert max(abs(y) for _, y in track) > 0.26 + 0.26  # went around the box
    assert core.planner.dynamic_cells().size > 0 or core.navigator.replans > 10


def test_configs_by_carmen_names() -> None:
    mcl, nav, robot = build_configs(
        [
            "navigator_goal_size=0.3",
            "localize_num_particles=100",
            "robot_collision_avoidance=off",
            "robot_width=0.4",
        ]
    )
    assert nav.goal_size == 0.3 and mcl.num_particles == 100
    assert robot.collision_avoidance is False and robot.width == 0.4 and nav.robot_width == 0.4
    names = config_dict(mcl, nav, robot)
    assert names["navigator_replan_frequency"] == 5.0 and names["localize_laser_skip"] == 3
    with pytest.raises(ValueError, match="navigator_bogus"):
        build_configs(["navigator_bogus=1"])
    with pytest.raises(ValueError, match="robot_collision_avoidance"):
        build_configs(["robot_collision_avoidance=maybe"])


def test_help_names_it_carmen_style() -> None:
    text = build_parser().format_help()
    assert "CARMEN-style" in text and "--scenario" in text and "--param" in text


async def run_node_on_bus(
    name: str, argv: list[str], plan: Plan | None = None, t_max: float = 60.0
):
    """main() on a MemoryBus with a sim loop on the other side of the bus; returns the
    events, the last pose estimate and the last true position."""
    scenario = load_scenario(name)
    net = MemoryNetwork()
    bus = MemoryBus("baseline", network=net)
    simbus = MemoryBus("sim", network=net)
    cmds = simbus.subscribe(keys.cmd_vel("r1"), CmdVel, Fifo())
    poses = simbus.subscribe(keys.baseline_pose("r1"), Pose, Latest())
    events = simbus.subscribe(keys.nav_events("r1"), RadicEvent, Fifo())
    node_task = asyncio.create_task(
        main(bus, build_parser().parse_args(["--scenario", name, *argv]))
    )
    try:
        await simbus.wait_alive([("baseline", "r1")], timeout=10.0)
        if plan is not None:
            simbus.publish(keys.plan("r1"), plan)
        sim = Simulation(scenario=scenario)
        got: list[RadicEvent] = []
        truth = (0.0, 0.0)
        while sim.t < t_max and not any(e.kind == "done" for e in got):
            for o in sim.step():
                if o.robot != "r1":
                    continue
                if o.kind == "truth":
                    truth = (o.data["x"], o.data["y"])
                elif o.kind == "encoders":
                    simbus.publish(
                        keys.encoders("r1"),
                        Encoders(t=o.t, left=o.data["left"], right=o.data["right"]),
                    )
                elif o.kind == "scan":
                    d = o.data
                    simbus.publish(
                        keys.scan("r1"),
                        Scan(
                            t=o.t,
                            angle_min=d["angle_min"],
                            angle_increment=d["angle_increment"],
                            range_min=d["range_min"],
                            range_max=d["range_max"],
                            ranges=tuple(d["ranges"]),
                        ),
                    )
                    # One command per scan, stamped with the scan's time.
                    cmd = await asyncio.wait_for(cmds.get(), timeout=10.0)
                    assert cmd.t == pytest.approx(o.t)
                    sim.command("r1", cmd.v, cmd.w)
                    while (ev := events.get_nowait()) is not None:
                        got.append(ev)
        return got, poses.get_nowait(), truth
    finally:
        node_task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await node_task
        await bus.aclose()
        await simbus.aclose()


async def test_node_on_memory_bus_runs_the_scenario_task() -> None:
    got, pose, truth = await run_node_on_bus("square", ["--task"])
    assert [(e.kind, e.index) for e in got] == [
        ("reached", 0),
        ("reached", 1),
        ("reached", 2),
        ("reached", 3),
        ("done", None),
    ]
    assert all(e.plan_id == 0 for e in got)
    assert pose is not None and pose.frame == "map"
    assert math.dist((pose.x, pose.y), truth) < 0.2


async def test_node_follows_a_plan_message() -> None:
    """Without --task the node waits; a Plan's points become its goals, events carry its id."""
    plan = Plan(t=0.0, plan_id=7, points=((1.0, 0.5),), speed=0.2)
    got, pose, truth = await run_node_on_bus("square", [], plan=plan, t_max=30.0)
    assert [(e.kind, e.index, e.plan_id) for e in got] == [("reached", 0, 7), ("done", None, 7)]
    assert math.dist(truth, (1.0, 0.5)) < 0.4 + 0.05


def test_node_ignores_unknown_place() -> None:
    scenario = load_scenario("obstruct")
    core = build_core(scenario, "r1", build_parser().parse_args(["--scenario", "obstruct"]))
    node = BaselineNode(core=core, robot="r1", scenario=scenario, use_task=False)
    from protocol.messages import Goal

    node.on_goal(Goal(t=0.0, place="nowhere"))
    assert node.bad_goals == 1 and core.navigator.done
    node.on_goal(Goal(t=0.0, place="goal"))
    assert core.navigator.goal == (3.0, 0.0)


def test_bad_inputs_are_clear_errors_before_the_bus_opens():
    import subprocess
    import sys

    from tests.conftest import ROOT

    for argv, needle in (
        (["--init-spread-theta", "nan"], "--init-spread-theta"),
        (["--resolution", "0"], "--resolution"),
        (["--robot", "r9"], "--robot r9"),
        (["--set", "speed=fast"], "speed"),
    ):
        proc = subprocess.run(
            [sys.executable, "-m", "components.baseline", "--connect", "tcp/127.0.0.1:1", *argv],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert proc.returncode == 2, (argv, proc.stderr)
        assert needle in proc.stderr and "zenoh" not in proc.stderr, (argv, proc.stderr)


async def test_an_empty_plan_cancels_the_plan_and_a_bad_message_is_not_fatal():
    import asyncio

    from components.baseline.node import BaselineNode, node_spec, prepare
    from protocol.messages import Fault
    from protocol.node import Runner

    args = build_parser().parse_args(["--scenario", "square"])
    scenario, core = prepare(args)
    net = MemoryNetwork()
    bus = MemoryBus("baseline", network=net)
    watcher = MemoryBus("test", network=net)
    events = watcher.subscribe(keys.nav_events("r1"), RadicEvent, Fifo())
    faults = watcher.subscribe(keys.faults("r1"), Fault, Fifo())
    cmds = watcher.subscribe(keys.cmd_vel("r1"), CmdVel, Fifo())
    node = BaselineNode(core=core, robot="r1", scenario=scenario, use_task=False)
    runner = Runner(bus, node_spec(node))
    task = asyncio.ensure_future(runner.run())
    await watcher.wait_alive([("baseline", "r1")], timeout=5.0)
    try:
        watcher.publish(keys.plan("r1"), Plan(t=0.5, plan_id=3, points=((1.0, 0.0),)))
        watcher.publish(keys.plan("r1"), Plan(t=1.0, plan_id=4, points=()))
        ev = events.get_nowait()
        assert ev.kind == "cancelled" and ev.plan_id == 3 and "by plan 4" in ev.reason
        assert events.get_nowait() is None  # the empty plan itself gets no event
        assert [(c.v, c.w) for c in iter(cmds.get_nowait, None)] == [(0.0, 0.0)]  # a stop
        watcher.publish_raw(keys.plan("r1"), b"\xc1 not msgpack")
        assert runner.stats()[keys.plan("r1")]["invalid"] == 1 and runner.errors == 0

        def broken(*_args, **_kwargs):
            raise RuntimeError("boom")

        core.set_plan = broken  # type: ignore[method-assign]
        for i in range(3):
            watcher.publish(keys.plan("r1"), Plan(t=2.0 + i, plan_id=5 + i, points=((1.0, 0.0),)))
        assert runner.errors == 3
        assert [(c.v, c.w) for c in iter(cmds.get_nowait, None)] == [(0.0, 0.0)]
        fault = faults.get_nowait()
        assert fault.component == "baseline" and "boom" in fault.reason and fault.failures == 3
    finally:
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)
