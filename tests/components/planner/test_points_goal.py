"""The planner serves a points goal (a task of fixed points) and refuses hostile goals."""

from __future__ import annotations

import asyncio
import logging

import pytest

from components.planner.node import PlannerNode, build_parser, configure, main
from protocol import keys
from protocol.bus import Fifo, MemoryBus, MemoryNetwork
from protocol.messages import Goal, Plan, PlannerEvent, Pose, RadicEvent
from sim.scenario import load_scenario

SQUARE = load_scenario("square")
POINTS = tuple(tuple(p) for p in SQUARE.task.points)
POSE = Pose(t=0.0, x=0.0, y=0.0, theta=0.0)


def node_for(*argv: str) -> PlannerNode:
    return PlannerNode(**configure(build_parser().parse_args(list(argv))))


def test_a_points_goal_is_sent_as_the_plan_with_its_speed():
    node = node_for("--scenario", "square")
    (k_plan, plan), (k_ev, ev) = node.on_goal(Goal(t=3.0, points=POINTS, speed=0.05), None)
    assert k_plan == keys.plan("r1") and k_ev == keys.planner_events("r1")
    assert isinstance(plan, Plan) and plan.points == POINTS and plan.speed == 0.05
    assert plan.plan_id == 1 and plan.t == 3.0
    assert ev.kind == "planned" and ev.plan_id == 1 and "points goal: 4 points" in ev.reason
    assert node.task_points == POINTS and node.goal is None and node.current == 1


def test_a_points_goal_without_a_speed_gets_the_configured_one():
    node = node_for("--scenario", "square", "--speed", "0.3")
    (_, plan), _ = node.on_goal(Goal(t=0.0, points=POINTS), None)
    assert plan.speed == 0.3
    node = node_for("--scenario", "square", "--speed", "0")  # no limit
    (_, plan), _ = node.on_goal(Goal(t=0.0, points=POINTS), None)
    assert plan.speed is None


def test_a_points_goal_in_fixed_mode_is_served_as_given():
    node = node_for("--scenario", "square", "--points", "0.5,0;1,1")
    (_, plan), _ = node.on_goal(Goal(t=0.0, points=((1.0, 0.0),)), None)
    assert plan.points == ((1.0, 0.0),)
    # ...while a place goal still gets the fixed points
    (_, plan), _ = node.on_goal(Goal(t=1.0, place="anything"), None)
    assert plan.points == ((0.5, 0.0), (1.0, 1.0))


def test_points_outside_the_map_fail_and_keep_the_current_plan():
    node = node_for("--scenario", "square")
    node.on_goal(Goal(t=0.0, points=POINTS), None)
    out = node.on_goal(Goal(t=1.0, points=((1.0, 0.0), (50.0, 0.0))), None)
    ((key, ev),) = out
    assert key == keys.planner_events("r1")
    assert ev.kind == "failed" and ev.plan_id is None
    assert ev.reason.startswith("outside_map") and "point 1 (50.0, 0.0)" in ev.reason
    assert node.current == 1 and node.task_points == POINTS and node.failures == 1
    # An empty points goal fails too, with a reason.
    ((_, ev),) = node.on_goal(Goal(t=2.0, points=()), None)
    assert ev.kind == "failed" and "no points" in ev.reason and node.current == 1


def test_replans_of_a_points_goal_send_the_points_not_reached():
    node = node_for("--scenario", "square", "--replan-on", "skipped,done", "--max-replans", "5")
    node.on_goal(Goal(t=0.0, points=POINTS, speed=0.1), None)
    assert node.on_event(RadicEvent(t=1.0, plan_id=1, kind="reached", index=0), None) == []
    (_, plan), (_, ev) = node.on_event(RadicEvent(t=2.0, plan_id=1, kind="skipped", index=1), None)
    # point 1 was skipped: it and the rest go again, under a new id, at the goal's speed
    assert plan.plan_id == 2 and plan.points == POINTS[1:] and plan.speed == 0.1
    assert "replan 1 (skipped)" in ev.reason and "from point 1 of 4" in ev.reason
    # plan 2's index 1 is the task's point 2
    node.on_event(RadicEvent(t=3.0, plan_id=2, kind="reached", index=0), None)
    node.on_event(RadicEvent(t=4.0, plan_id=2, kind="reached", index=1), None)
    assert node.next_point == 3
    (_, plan), _ = node.on_event(RadicEvent(t=5.0, plan_id=2, kind="done"), None)
    assert plan.plan_id == 3 and plan.points == POINTS[3:]
    node.on_event(RadicEvent(t=6.0, plan_id=3, kind="reached", index=0), None)
    # every point reached: done needs no replan
    assert node.on_event(RadicEvent(t=7.0, plan_id=3, kind="done"), None) == []
    assert node.ended and node.plan_id == 3


def test_events_of_other_plans_are_not_counted():
    node = node_for("--scenario", "square")
    node.on_goal(Goal(t=0.0, points=POINTS), None)
    node.on_event(RadicEvent(t=1.0, plan_id=9, kind="reached", index=3), None)
    node.on_event(RadicEvent(t=1.0, plan_id=9, kind="done"), None)
    assert node.next_point == 0 and not node.ended
    node.on_event(RadicEvent(t=1.0, plan_id=1, kind="reached", index=10**6), None)
    assert node.next_point == len(POINTS)  # a bogus index is clamped


def test_fixed_mode_replans_still_send_every_point():
    node = node_for("--scenario", "square", "--fixed", "--replan-on", "skipped")
    node._fixed_out(0.0)
    node.on_event(RadicEvent(t=1.0, plan_id=1, kind="reached", index=0), None)
    (_, plan), (_, ev) = node.on_event(RadicEvent(t=2.0, plan_id=1, kind="skipped", index=1), None)
    assert plan.points == POINTS and plan.plan_id == 2 and ev.reason == "4 fixed points"


# ------------------------------------------------------------------ hostile goals


def test_a_100_kB_place_name_fails_with_a_short_reason_and_a_short_log(caplog):
    node = node_for()
    huge = "k" * 100_000
    with caplog.at_level(logging.INFO, logger="components.planner"):
        for i in range(5):
            ((key, ev),) = node.on_goal(Goal(t=float(i), place=huge), POSE)
            assert key == keys.planner_events("r1")
            assert ev.kind == "failed" and ev.reason.startswith("unknown_place")
            assert "k" * 60 in ev.reason and "k" * 61 not in ev.reason
            assert "100000 characters" in ev.reason and len(ev.reason) < 500
    assert node.failures == 5 and node.plan_id == 0
    warnings = [r for r in caplog.records if r.levelno >= logging.WARNING]
    assert len(warnings) == 1  # rate-limited
    assert all(len(r.getMessage()) < 1000 for r in caplog.records)
    # still serving
    (_, plan), _ = node.on_goal(Goal(t=9.0, place="kitchen"), Pose(t=9.0, x=1.0, y=4.0, theta=0))
    assert plan.plan_id == 1


def test_a_goal_10_km_away_fails_and_does_not_replace_the_plan():
    node = node_for("--replan-on", "skipped")
    pose = Pose(t=1.0, x=1.0, y=4.0, theta=0.0)
    node.on_goal(Goal(t=1.0, place="kitchen"), pose)
    assert node.current == 1
    ((_, ev),) = node.on_goal(Goal(t=2.0, x=10_000.0, y=0.0), pose)
    assert ev.kind == "failed" and ev.reason.startswith("outside_map")
    assert "(10000.000, 0.000)" in ev.reason
    assert node.goal == "kitchen" and node.current == 1 and node.plan_id == 1
    # the current task still replans to the kitchen
    (_, plan), _ = node.on_event(RadicEvent(t=3.0, plan_id=1, kind="skipped", index=0), pose)
    assert plan.plan_id == 2 and plan.points[-1] == tuple(
        load_scenario("office").world.places["kitchen"]
    )


async def test_the_process_loop_survives_hostile_goals_and_serves_a_points_goal():
    net = MemoryNetwork()
    other = MemoryBus("radic", "r1", network=net)
    other.serve(keys.pose("r1"), lambda _payload: Pose(t=1.0, x=0.0, y=0.0, theta=0.0))
    plans = other.subscribe(keys.plan("r1"), Plan, Fifo())
    events = other.subscribe(keys.planner_events("r1"), PlannerEvent, Fifo())
    args = build_parser().parse_args(["--scenario", "square"])
    task = asyncio.ensure_future(main(MemoryBus("planner", "r1", network=net), args))
    try:
        await other.wait_alive([("planner", "r1")], timeout=5)
        other.publish(keys.goal("r1"), Goal(t=1.0, place="x" * 100_000))
        other.publish(keys.goal("r1"), Goal(t=1.0, x=10_000.0, y=10_000.0))
        other.publish(keys.goal("r1"), Goal(t=2.0, points=POINTS, speed=0.2))
        for _ in range(2):
            ev = await asyncio.wait_for(events.get(), 5)
            assert ev.kind == "failed" and len(ev.reason) < 500
        plan = await asyncio.wait_for(plans.get(), 5)
        assert plan.points == POINTS and plan.speed == 0.2 and plan.plan_id == 1
        assert (await asyncio.wait_for(events.get(), 5)).kind == "planned"
    finally:
        task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await task


def test_the_clearance_flags_reach_the_planner_and_bad_ones_name_the_field():
    kwargs = configure(
        build_parser().parse_args(["--clearance-band", "0.6", "--clearance-weight", "0"])
    )
    cfg = kwargs["planner"].config
    assert (cfg.clearance_band, cfg.clearance_weight) == (0.6, 0.0)
    default = configure(build_parser().parse_args([]))["planner"].config
    assert default.clearance_weight == 2.0 and default.smooth
    assert not configure(build_parser().parse_args(["--no-smooth"]))["planner"].config.smooth
    with pytest.raises(ValueError, match="clearance_band"):
        configure(build_parser().parse_args(["--clearance-band", "nan"]))
