"""A restarted planner restores its task from its checkpoint and sends no duplicate plan."""

from __future__ import annotations

import asyncio
import json
import logging
import os

import pytest

from components.planner.node import PlannerNode, build_parser, configure, main
from protocol import keys
from protocol.bus import Fifo, MemoryBus, MemoryNetwork
from protocol.durable import CHECKPOINT_ENV, CheckpointFile, checkpoint_file
from protocol.messages import Goal, Plan, Pose, RadicEvent, RadicStatus
from sim.scenario import load_scenario

POINTS = tuple(tuple(p) for p in load_scenario("square").task.points)


def node_for(path, *argv: str) -> PlannerNode:
    kwargs = configure(build_parser().parse_args(list(argv)))
    kwargs["checkpoint"] = CheckpointFile(path)
    return PlannerNode(**kwargs)


def status(t: float, plan_id: int, remaining: int = 0, active: int | None = None) -> RadicStatus:
    return RadicStatus(
        t=t, plan_id=plan_id, active=active, remaining=remaining, reached=0, skipped=0
    )


def test_the_checkpoint_file_comes_from_the_environment(tmp_path):
    assert checkpoint_file("planner", "r1", {}) is None
    assert checkpoint_file("planner", "r1", {CHECKPOINT_ENV: ""}) is None
    ck = checkpoint_file("planner", "r2", {CHECKPOINT_ENV: str(tmp_path)})
    assert ck is not None and ck.path == tmp_path / "planner-r2.ckpt"


def test_writes_are_atomic_json_and_leave_no_temporary_file(tmp_path):
    ck = CheckpointFile(tmp_path / "sub" / "planner-r1.ckpt")
    assert ck.load() is None
    ck.save({"a": 1})
    ck.save({"a": 2})
    assert ck.load() == {"a": 2} and json.loads(ck.path.read_text()) == {"a": 2}
    assert os.listdir(ck.path.parent) == ["planner-r1.ckpt"]
    with pytest.raises(ValueError):
        ck.save({"a": float("nan")})
    assert ck.load() == {"a": 2} and os.listdir(ck.path.parent) == ["planner-r1.ckpt"]


def test_a_restarted_planner_restores_its_points_task_and_resends_nothing(tmp_path):
    path = tmp_path / "planner-r1.ckpt"
    first = node_for(path, "--scenario", "square")
    first.on_goal(Goal(t=0.0, points=POINTS, speed=0.1), None)
    first.on_event(RadicEvent(t=2.0, plan_id=1, kind="reached", index=0), None)
    first.on_event(RadicEvent(t=4.0, plan_id=1, kind="reached", index=1), None)
    del first  # kill -9

    again = node_for(path, "--scenario", "square")
    assert again.restored and again.plan_id == 1 and again.current == 1 and not again.ended
    assert again.task_points == POINTS and again.next_point == 2 and again.task_speed == 0.1
    assert not again.needs_initial_plan()
    # RADIC still executes plan 1: no plan from the restarted planner
    for k in range(10):
        assert again.on_status(status(5.0 + 0.5 * k, 1, remaining=2, active=2)) == []
    # RADIC restarts too, without its plan: the planner resends the rest, with a larger id
    out = []
    for k in range(4):
        out += again.on_status(status(11.0 + 0.5 * k, 0))
    (_, plan), _ = out
    assert plan.plan_id == 2 and plan.points == POINTS[2:] and plan.speed == 0.1


def test_a_restarted_planner_keeps_its_place_goal_and_plan_ids(tmp_path):
    path = tmp_path / "planner-r1.ckpt"
    first = node_for(path)
    pose = Pose(t=1.0, x=1.0, y=4.0, theta=0.0)
    for _ in range(3):
        first.on_goal(Goal(t=1.0, place="kitchen"), pose)
    assert first.plan_id == 3
    again = node_for(path)
    assert again.goal == "kitchen" and again.current == 3 and again.plan_id == 3
    (_, plan), _ = again.on_goal(Goal(t=2.0, x=6.0, y=1.5), pose)
    assert plan.plan_id == 4  # larger than any issued before
    third = node_for(path)
    assert third.goal == (6.0, 1.5) and third.current == 4


def test_a_plan_done_before_the_restart_is_not_sent_again(tmp_path):
    path = tmp_path / "planner-r1.ckpt"
    first = node_for(path, "--scenario", "square")
    first.on_goal(Goal(t=0.0, points=POINTS), None)
    first.on_event(RadicEvent(t=9.0, plan_id=1, kind="done"), None)
    again = node_for(path, "--scenario", "square")
    assert again.ended
    for k in range(10):
        assert again.on_status(status(10.0 + 0.5 * k, 0)) == []


def test_fixed_mode_restarted_sends_no_initial_plan(tmp_path):
    path = tmp_path / "planner-r1.ckpt"
    first = node_for(path, "--scenario", "square", "--fixed")
    assert first.needs_initial_plan()
    first._fixed_out(0.0)
    again = node_for(path, "--scenario", "square", "--fixed")
    assert not again.needs_initial_plan() and again.task_fixed and again.current == 1


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("{not json", "not JSON"),
        ("[1, 2]", "expected a JSON object"),
        ('{"format": "other"}', "field 'format'"),
        ("@robot", "field 'robot'"),
        ("@fingerprint", "field 'fingerprint'"),
        ("@plan_id", "field 'plan_id'"),
        ("@task.place", "field 'task.place'"),
        ("@task.points", "field 'task.points[1]'"),
        ("@points-outside", "field 'task.points'"),
        ("@current", "field 'current'"),
        ("@ended", "field 'ended'"),
    ],
)
def test_a_corrupt_checkpoint_is_named_and_ignored(tmp_path, caplog, text, needle):
    path = tmp_path / "planner-r1.ckpt"
    good = node_for(path, "--scenario", "square")
    good.on_goal(Goal(t=0.0, points=POINTS), None)
    data = json.loads(path.read_text())
    if text.startswith("@"):
        what = text[1:]
        if what == "robot":
            data["robot"] = "r7"
        elif what == "fingerprint":
            data["fingerprint"] = "0123456789abcdef"
        elif what == "plan_id":
            data["plan_id"] = "many"
        elif what == "task.place":
            data["task"] = {"place": "nowhere" * 100}
        elif what == "task.points":
            data["task"]["points"][1] = [1.0, "x"]
        elif what == "points-outside":
            data["task"]["points"][1] = [99.0, 0.0]
        elif what == "current":
            data["current"] = 5
        elif what == "ended":
            data["ended"] = "yes"
        text = json.dumps(data)
    path.write_text(text)
    with caplog.at_level(logging.ERROR, logger="components.planner"):
        node = node_for(path, "--scenario", "square")
    assert not node.restored and node.plan_id == 0 and node.current is None
    (msg,) = [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR]
    assert str(path) in msg and needle in msg and "ignoring it" in msg
    assert len(msg) < 600
    # it works on and overwrites the file with a good state
    node.on_goal(Goal(t=1.0, points=POINTS), None)
    assert node_for(path, "--scenario", "square").restored


async def test_a_restarted_process_sends_no_duplicate_plan(tmp_path, monkeypatch):
    monkeypatch.setenv(CHECKPOINT_ENV, str(tmp_path))
    net = MemoryNetwork()
    radic = MemoryBus("radic", "r1", network=net)
    radic.serve(keys.pose("r1"), lambda _payload: Pose(t=1.0, x=1.0, y=4.0, theta=0.0))
    plans = radic.subscribe(keys.plan("r1"), Plan, Fifo())

    async def run_planner():
        args = build_parser().parse_args([])
        return asyncio.ensure_future(main(MemoryBus("planner", "r1", network=net), args))

    task = await run_planner()
    try:
        await radic.wait_alive([("planner", "r1")], timeout=5)
        radic.publish(keys.goal("r1"), Goal(t=1.0, place="kitchen"))
        first = await asyncio.wait_for(plans.get(), 5)
    finally:
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)
    assert (tmp_path / "planner-r1.ckpt").exists()
    task = await run_planner()
    try:
        await radic.wait_alive([("planner", "r1")], timeout=5)
        for k in range(6):  # RADIC is executing the plan
            radic.publish(keys.radic_status("r1"), status(2.0 + 0.5 * k, first.plan_id, 3, 1))
        await asyncio.sleep(0.1)
        assert plans.pending() == 0
        for k in range(4):  # now RADIC restarts without it
            radic.publish(keys.radic_status("r1"), status(6.0 + 0.5 * k, 0))
        again = await asyncio.wait_for(plans.get(), 5)
        assert again.plan_id == first.plan_id + 1
    finally:
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)


def test_a_checkpoint_of_another_map_is_refused(tmp_path, caplog):
    path = tmp_path / "planner-r1.ckpt"
    node_for(path, "--scenario", "square").on_goal(Goal(t=0.0, points=POINTS), None)
    with caplog.at_level(logging.ERROR, logger="components.planner"):
        office = node_for(path, "--scenario", "office")
    assert not office.restored and office.task_points is None
    assert "field 'fingerprint'" in caplog.text and "another map" in caplog.text
