"""The baseline survives its own restart: it resumes from its checkpoint (pose advanced by
the encoder ticks counted since, plan at the first goal not reached)."""

from __future__ import annotations

import json
import logging
import math

import pytest

from components.baseline.node import BaselineNode, build_core, build_parser
from protocol import keys
from protocol.durable import CheckpointFile
from protocol.messages import Encoders, Plan, RadicEvent, Scan
from sim.scenario import load_scenario
from sim.simulation import Simulation

SQUARE = load_scenario("square")
ARGS = build_parser().parse_args(["--scenario", "square"])


def make_node(path) -> BaselineNode:
    core = build_core(SQUARE, "r1", ARGS)
    return BaselineNode(
        core=core, robot="r1", scenario=SQUARE, use_task=False, checkpoint=CheckpointFile(path)
    )


class Loop:
    """The simulator in-process, the node fed plain messages as the wire would bring them."""

    def __init__(self) -> None:
        self.sim = Simulation(scenario=SQUARE)
        self.truth = (0.0, 0.0, 0.0)
        self.events: list[RadicEvent] = []
        self.errors: list[float] = []

    def run(self, node: BaselineNode | None, until, t_max: float) -> None:
        """Step until ``until(self)`` or sim time ``t_max``; ``node`` None: it is down (no
        commands: the simulator's watchdog stops the robot)."""
        while self.sim.t < t_max and not until(self):
            for o in self.sim.step():
                if o.robot != "r1":
                    continue
                if o.kind == "truth":
                    self.truth = (o.data["x"], o.data["y"], o.data["theta"])
                elif node is None:
                    continue
                elif o.kind == "encoders":
                    node.on_encoders(Encoders(t=o.t, left=o.data["left"], right=o.data["right"]))
                elif o.kind == "scan":
                    d = o.data
                    scan = Scan(
                        t=o.t,
                        angle_min=d["angle_min"],
                        angle_increment=d["angle_increment"],
                        range_min=d["range_min"],
                        range_max=d["range_max"],
                        ranges=tuple(d["ranges"]),
                    )
                    for key, msg in node.on_scan(scan):
                        if key == keys.cmd_vel("r1"):
                            self.sim.command("r1", msg.v, msg.w)
                        elif key == keys.nav_events("r1"):
                            self.events.append(msg)
                        elif key == keys.baseline_pose("r1"):
                            self.errors.append(math.dist((msg.x, msg.y), self.truth[:2]))

    def reached(self, index: int) -> bool:
        return any(e.kind == "reached" and e.index == index for e in self.events)


@pytest.mark.timeout(240)
def test_a_restarted_baseline_resumes_at_the_first_goal_not_reached(tmp_path):
    path = tmp_path / "baseline-r1.ckpt"
    loop = Loop()
    first = make_node(path)
    plan = Plan(t=0.0, plan_id=7, points=SQUARE.task.points, speed=0.2)
    assert first.on_plan(plan) == []
    loop.run(first, lambda s: s.reached(1), 120.0)
    assert loop.reached(1)
    t_kill = loop.sim.t + 1.3  # on the way to point 2 (0, 1.5), checkpoint up to 0.5 s old
    loop.run(first, lambda s: s.sim.t >= t_kill, 120.0)
    saved = json.loads(path.read_text())
    assert saved["plan"]["plan_id"] == 7 and saved["plan"]["index"] == 2
    assert loop.sim.t - saved["t"] <= 0.5 + 0.11
    del first  # kill -9
    # Down for 1 s: the robot rolls on until the simulator's watchdog stops it.
    t_up = loop.sim.t + 1.0
    loop.run(None, lambda s: s.sim.t >= t_up, 120.0)
    truth_at_restart = loop.truth

    second = make_node(path)
    assert second.restored
    core = second.core
    assert core.plan_id == 7 and core.navigator.index == 2 and core.navigator.goal == (0.0, 1.5)
    assert core.plan_speed == 0.2 and core.follower.max_speed == pytest.approx(0.2)
    stale = math.dist(core.pose[:2], truth_at_restart[:2])
    # The first encoder reading advances the checkpoint pose by the ticks since then.
    enc = loop.sim.outputs_now({"encoders"})[0].data
    second.on_encoders(Encoders(t=loop.sim.t, left=enc["left"], right=enc["right"]))
    advanced = math.dist(core.pose[:2], truth_at_restart[:2])
    assert stale > 0.05 and advanced < stale / 2 and advanced < 0.1
    n_before = len(loop.events)
    loop.run(second, lambda s: any(e.kind == "done" for e in s.events), 150.0)

    assert [(e.kind, e.index, e.plan_id) for e in loop.events] == [
        ("reached", 0, 7),
        ("reached", 1, 7),
        ("reached", 2, 7),
        ("reached", 3, 7),
        ("done", None, 7),
    ]
    assert all(e.index not in (0, 1) for e in loop.events[n_before:])
    assert max(loop.errors) < 0.25  # localized throughout, across the restart
    assert math.dist(loop.truth[:2], SQUARE.task.points[-1]) < 0.4 + 0.05
    # The last checkpoint says the plan is over: a third start does nothing more.
    third = make_node(path)
    assert third.restored and not third.core.active


def test_resume_pose_advances_by_the_ticks_counted_since():
    core = build_core(SQUARE, "r1", ARGS)
    core.resume_pose((1.0, 0.5, math.pi / 2), (1000, 1000))
    assert core.pose == (1.0, 0.5, math.pi / 2)
    m_per_tick = core.odometry.advance((0.0, 0.0, 0.0), (0, 0), (1, 1))[0]
    ticks = round(0.3 / m_per_tick)
    core.on_encoders(5.0, 1000 + ticks, 1000 + ticks)  # 0.3 m straight on, heading +y
    x, y, th = core.pose
    assert x == pytest.approx(1.0, abs=1e-9) and y == pytest.approx(0.8, abs=1e-3)
    assert th == pytest.approx(math.pi / 2)
    est = core.localizer.estimate()
    assert math.dist(est[:2], (1.0, 0.8)) < 0.05


def test_without_ticks_the_checkpoint_pose_is_taken_as_it_is():
    core = build_core(SQUARE, "r1", ARGS)
    core.resume_pose((1.0, 0.5, 0.0), None)
    core.on_encoders(1.0, 500, 700)
    assert core.pose == (1.0, 0.5, 0.0)


def test_the_scenario_task_is_not_restarted_after_a_restart(tmp_path):
    path = tmp_path / "baseline-r1.ckpt"
    core = build_core(SQUARE, "r1", ARGS)
    node = BaselineNode(core, "r1", SQUARE, use_task=True, checkpoint=CheckpointFile(path))
    node.core.set_plan(0.0, SQUARE.task.points, plan_id=0)
    node.pending_task = None
    node.core.navigator.index = 3
    node._save(10.0)
    core = build_core(SQUARE, "r1", ARGS)
    again = BaselineNode(core, "r1", SQUARE, use_task=True, checkpoint=CheckpointFile(path))
    assert again.pending_task is None and core.navigator.index == 3


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda d: d.update(format="x"), "field 'format'"),
        (lambda d: d.update(robot="r2"), "field 'robot'"),
        (lambda d: d.update(fingerprint="feed"), "field 'fingerprint'"),
        (lambda d: d.update(pose=[0.0, "a", 0.0]), "field 'pose[1]'"),
        (lambda d: d.update(pose=[90.0, 0.0, 0.0]), "field 'pose'"),
        (lambda d: d.update(ticks=[1.5, 2]), "field 'ticks[0]'"),
        (lambda d: d["plan"].update(index=9), "field 'plan.index'"),
        (lambda d: d["plan"].update(points=[[0.0, 0.0], [0.0, 99.0]]), "field 'plan.points'"),
        (lambda d: d["plan"].update(speed=-1), "field 'plan.speed'"),
        (lambda d: d.update(last_id=None), "field 'last_id'"),
    ],
)
def test_a_corrupt_checkpoint_is_named_and_ignored(tmp_path, caplog, edit, needle):
    path = tmp_path / "baseline-r1.ckpt"
    node = make_node(path)
    node.on_plan(Plan(t=0.0, plan_id=3, points=((1.0, 0.0), (1.0, 1.0)), speed=0.2))
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))
    with caplog.at_level(logging.ERROR, logger="components.baseline"):
        again = make_node(path)
    assert not again.restored and not again.core.active and again.core.plan_id == 0
    (msg,) = [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR]
    assert str(path) in msg and needle in msg and "ignoring it" in msg


def test_an_unreadable_checkpoint_is_named_and_ignored(tmp_path, caplog):
    path = tmp_path / "baseline-r1.ckpt"
    path.write_text('{"format": ')
    with caplog.at_level(logging.ERROR, logger="components.baseline"):
        node = make_node(path)
    assert not node.restored
    assert str(path) in caplog.text and "not JSON" in caplog.text


def test_the_process_keeps_its_checkpoint_where_the_launcher_says(tmp_path, monkeypatch):
    from components.baseline.node import node_from_args, prepare
    from protocol.durable import CHECKPOINT_ENV

    monkeypatch.delenv(CHECKPOINT_ENV, raising=False)
    scenario, core = prepare(ARGS)
    assert node_from_args(ARGS, scenario, core).checkpoint is None
    monkeypatch.setenv(CHECKPOINT_ENV, str(tmp_path))
    node = node_from_args(ARGS, scenario, core)
    assert node.checkpoint is not None and node.checkpoint.path == tmp_path / "baseline-r1.ckpt"
    node.on_plan(Plan(t=0.0, plan_id=1, points=((1.0, 0.0),)))
    assert (tmp_path / "baseline-r1.ckpt").exists()
