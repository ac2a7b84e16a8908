"""The planner sends its task again when RADIC comes back without a plan (radic/status)."""

from __future__ import annotations

import asyncio

import pytest

from components.planner.node import PlannerNode, build_parser, configure, main
from protocol import keys
from protocol.bus import Fifo, MemoryBus, MemoryNetwork
from protocol.messages import Goal, Plan, Pose, RadicEvent, RadicStatus
from sim.scenario import load_scenario

POINTS = tuple(tuple(p) for p in load_scenario("square").task.points)
KITCHEN = tuple(load_scenario("office").world.places["kitchen"])


def node_for(*argv: str) -> PlannerNode:
    return PlannerNode(**configure(build_parser().parse_args(list(argv))))


def status(t: float, plan_id: int, remaining: int = 0, active: int | None = None) -> RadicStatus:
    return RadicStatus(
        t=t, plan_id=plan_id, active=active, remaining=remaining, reached=0, skipped=0
    )


def restarted(node: PlannerNode, t0: float, seconds: float, period: float = 0.5) -> list:
    """Statuses of a restarted RADIC with no plan (plan id 0) from t0 for ``seconds``."""
    out = []
    n = int(round(seconds / period))
    for k in range(n + 1):
        out += node.on_status(status(t0 + k * period, 0))
    return out


def test_a_points_task_resends_the_points_not_reached_after_one_second():
    node = node_for("--scenario", "square")
    node.on_goal(Goal(t=0.0, points=POINTS, speed=0.2), None)
    assert node.on_status(status(0.5, 1, remaining=4, active=0)) == []
    node.on_event(RadicEvent(t=3.0, plan_id=1, kind="reached", index=0), None)
    node.on_event(RadicEvent(t=6.0, plan_id=1, kind="reached", index=1), None)
    assert node.on_status(status(6.5, 1, remaining=2, active=2)) == []
    # RADIC restarts: status plan 0, nothing remaining; 0.5 s is not enough
    assert node.on_status(status(7.0, 0)) == []
    assert node.on_status(status(7.5, 0)) == []
    (k_plan, plan), (_, ev) = node.on_status(status(8.0, 0))
    assert k_plan == keys.plan("r1")
    assert plan.plan_id == 2 and plan.points == POINTS[2:] and plan.speed == 0.2
    assert ev.kind == "planned" and "resend" in ev.reason and "from point 2 of 4" in ev.reason
    assert node.resends == 1
    # ...once: it stays without a plan (the resend was lost), no second resend
    assert restarted(node, 8.5, 5.0) == []
    # the navigator takes the plan; it restarts again: one more resend, from what is reached
    assert node.on_status(status(14.0, 2, remaining=2, active=0)) == []
    node.on_event(RadicEvent(t=15.0, plan_id=2, kind="reached", index=0), None)
    out = restarted(node, 16.0, 1.0)
    ((_, plan), _) = out
    assert plan.plan_id == 3 and plan.points == POINTS[3:]


def test_a_place_goal_is_planned_again_from_the_current_pose():
    node = node_for()
    node.on_goal(Goal(t=0.0, place="kitchen", speed=0.15), Pose(t=0, x=1.0, y=4.0, theta=0))
    assert node.check_status(status(1.0, 0)) is False
    assert node.check_status(status(1.5, 0)) is False
    assert node.check_status(status(2.0, 0)) is True
    assert node.replan_needs_pose()
    (_, plan), (_, ev) = node.resend(2.0, Pose(t=2.1, x=6.0, y=4.0, theta=0.0))
    assert plan.plan_id == 2 and plan.points[-1] == KITCHEN and plan.speed == 0.15
    assert plan.t == 2.1 and "resend" in ev.reason and "pose query" in ev.reason


def test_a_flickering_status_does_not_resend():
    node = node_for("--scenario", "square")
    node.on_goal(Goal(t=0.0, points=POINTS), None)
    for k in range(20):  # "no plan" never lasts a second
        t = 0.5 * k
        st = status(t, 0) if k % 2 else status(t, 1, remaining=4, active=0)
        assert node.on_status(st) == []


def test_no_resend_when_radic_resumed_our_plan_or_it_ended():
    node = node_for("--scenario", "square")
    node.on_goal(Goal(t=0.0, points=POINTS), None)
    # a RADIC restored from its checkpoint shows our plan: nothing to do
    for k in range(10):
        assert node.on_status(status(1.0 + 0.5 * k, 1, remaining=3, active=1)) == []
    # the plan was done: no resend whatever the status says later
    node.on_event(RadicEvent(t=9.0, plan_id=1, kind="done"), None)
    assert restarted(node, 10.0, 3.0) == []


@pytest.mark.parametrize("kind", ["superseded", "cancelled", "rejected"])
def test_no_resend_for_a_plan_that_ended_otherwise(kind):
    node = node_for("--scenario", "square")
    node.on_goal(Goal(t=0.0, points=POINTS), None)
    node.on_event(RadicEvent(t=1.0, plan_id=1, kind=kind, reason="by plan 7"), None)
    assert node.ended and restarted(node, 2.0, 3.0) == []


def test_no_resend_while_radic_runs_another_plan_or_without_a_plan_of_ours():
    node = node_for("--scenario", "square")
    assert restarted(node, 0.0, 3.0) == []  # no plan issued yet
    node.on_goal(Goal(t=0.0, points=POINTS), None)
    for k in range(10):  # someone else's plan, running
        assert node.on_status(status(1.0 + 0.5 * k, 42, remaining=2, active=0)) == []
    # ...and done: ours was replaced (its event missed), so no resend either
    assert restarted(node, 6.0, 3.0) == []
    # once the navigator shows our plan again, a restart is served
    node.on_status(status(10.0, 1, remaining=4, active=0))
    assert len(restarted(node, 11.0, 1.0)) == 2


def test_a_status_showing_our_plan_finished_ends_it():
    node = node_for("--scenario", "square")
    node.on_goal(Goal(t=0.0, points=POINTS), None)
    assert node.on_status(status(30.0, 1, remaining=0)) == []
    assert node.ended and restarted(node, 31.0, 3.0) == []


def test_resend_can_be_switched_off():
    node = node_for("--scenario", "square", "--resend-after", "0")
    node.on_goal(Goal(t=0.0, points=POINTS), None)
    assert restarted(node, 1.0, 5.0) == []


def test_without_any_status_nothing_is_resent():
    node = node_for("--scenario", "square")
    node.on_goal(Goal(t=0.0, points=POINTS), None)
    for t in range(10):  # events only: a consumer that is not RADIC
        assert node.on_event(RadicEvent(t=float(t), plan_id=1, kind="reached", index=0), None) == []
    assert node.plan_id == 1


async def test_the_process_resends_to_a_restarted_radic_over_the_bus():
    net = MemoryNetwork()
    radic = MemoryBus("radic", "r1", network=net)
    radic.serve(keys.pose("r1"), lambda _payload: Pose(t=5.0, x=6.0, y=4.0, theta=0.0))
    plans = radic.subscribe(keys.plan("r1"), Plan, Fifo())
    task = asyncio.ensure_future(
        main(MemoryBus("planner", "r1", network=net), build_parser().parse_args([]))
    )
    try:
        await radic.wait_alive([("planner", "r1")], timeout=5)
        radic.publish(keys.goal("r1"), Goal(t=1.0, place="kitchen"))
        first = await asyncio.wait_for(plans.get(), 5)
        radic.publish(keys.radic_status("r1"), status(1.5, first.plan_id, 3, 0))
        for k in range(4):  # restarted: no plan for 1.5 s
            radic.publish(keys.radic_status("r1"), status(2.0 + 0.5 * k, 0))
        again = await asyncio.wait_for(plans.get(), 5)
        assert again.plan_id == first.plan_id + 1 and again.points[-1] == KITCHEN
        await asyncio.sleep(0.05)
        assert plans.pending() == 0
    finally:
        task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await task
