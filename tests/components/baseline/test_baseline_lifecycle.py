"""The baseline's plan lifecycle, as RADIC's: done, superseded, cancelled, rejected."""

from __future__ import annotations

import math
from collections import Counter

import pytest

from components.baseline.node import BaselineNode, build_core, build_parser
from protocol import keys
from protocol.messages import CmdVel, Goal, Plan, RadicEvent, Scan
from sim.scenario import load_scenario

SQUARE = load_scenario("square")
TERMINAL = ("done", "superseded", "cancelled", "rejected")


def make_node() -> BaselineNode:
    core = build_core(SQUARE, "r1", build_parser().parse_args(["--scenario", "square"]))
    return BaselineNode(core=core, robot="r1", scenario=SQUARE, use_task=False)


def open_scan(t: float) -> Scan:
    """A scan of an empty room (every beam at range_max)."""
    n = 181
    return Scan(
        t=t,
        angle_min=-math.pi / 2,
        angle_increment=math.pi / (n - 1),
        range_min=0.0,
        range_max=8.0,
        ranges=(8.0,) * n,
    )


def events(out) -> list[RadicEvent]:
    return [m for k, m in out if k == keys.nav_events("r1")]


def cmds(out) -> list[CmdVel]:
    return [m for k, m in out if k == keys.cmd_vel("r1")]


def test_a_newer_plan_supersedes_the_current_one():
    node = make_node()
    assert node.on_plan(Plan(t=0.0, plan_id=1, points=((1.0, 0.0),))) == []
    (ev,) = events(node.on_plan(Plan(t=1.0, plan_id=2, points=((1.5, 1.5),), speed=0.1)))
    assert (ev.kind, ev.plan_id, ev.t) == ("superseded", 1, 1.0)
    assert "superseded by plan 2" in ev.reason
    assert node.core.plan_id == 2 and node.core.navigator.goal == (1.5, 1.5)
    assert node.core.follower.max_speed == pytest.approx(0.1)


def test_a_done_plan_is_not_superseded():
    node = make_node()
    node.on_plan(Plan(t=0.0, plan_id=1, points=((0.1, 0.0),)))  # where the robot stands
    got = events(node.on_scan(open_scan(0.1)))
    assert [(e.kind, e.index, e.plan_id) for e in got] == [("reached", 0, 1), ("done", None, 1)]
    assert node.on_plan(Plan(t=1.0, plan_id=2, points=((1.0, 0.0),))) == []


def test_an_empty_plan_cancels_the_current_one_and_stops_the_robot():
    node = make_node()
    node.on_plan(Plan(t=0.0, plan_id=1, points=((1.5, 0.0),)))
    moving = [cmds(node.on_scan(open_scan(0.1 * k)))[0] for k in range(1, 15)]
    assert max(c.v for c in moving) > 0.0 or max(abs(c.w) for c in moving) > 0.0
    out = node.on_plan(Plan(t=2.0, plan_id=2, points=()))
    (ev,) = events(out)
    assert (ev.kind, ev.plan_id) == ("cancelled", 1) and "cancelled by plan 2" in ev.reason
    assert [(c.v, c.w) for c in cmds(out)] == [(0.0, 0.0)]
    assert not node.core.active
    for k in range(5):  # it stays stopped, with no more events
        out = node.on_scan(open_scan(2.1 + 0.1 * k))
        assert [(c.v, c.w) for c in cmds(out)] == [(0.0, 0.0)] and events(out) == []
    # nothing to cancel: no event, still a stop
    out = node.on_plan(Plan(t=3.0, plan_id=3, points=()))
    assert events(out) == [] and len(cmds(out)) == 1


def test_a_plan_with_a_point_outside_the_map_is_rejected_and_the_current_plan_stays():
    node = make_node()
    node.on_plan(Plan(t=0.0, plan_id=1, points=((1.5, 0.0), (1.5, 1.5))))
    (ev,) = events(node.on_plan(Plan(t=1.0, plan_id=2, points=((1.0, 0.0), (99.0, 0.5)))))
    assert (ev.kind, ev.plan_id) == ("rejected", 2)
    assert "point 1 (99.000, 0.500) is outside the map" in ev.reason
    assert node.core.plan_id == 1 and node.core.navigator.goal == (1.5, 0.0)
    assert node.core.active and node.bad_goals == 1


def test_goals_take_the_next_plan_id_and_follow_the_same_lifecycle():
    node = make_node()
    node.on_plan(Plan(t=0.0, plan_id=5, points=((1.0, 0.0),)))
    (ev,) = events(node.on_goal(Goal(t=1.0, points=((1.5, 0.0), (1.5, 1.5)), speed=0.05)))
    assert (ev.kind, ev.plan_id) == ("superseded", 5)
    assert node.core.plan_id == 6 and node.core.navigator.goals == [(1.5, 0.0), (1.5, 1.5)]
    assert node.core.follower.max_speed == pytest.approx(0.05)
    (ev,) = events(node.on_goal(Goal(t=2.0, x=1.0, y=1.0)))
    assert (ev.kind, ev.plan_id) == ("superseded", 6) and node.core.plan_id == 7
    # refused goals are rejected under their own id; the current plan stays
    (ev,) = events(node.on_goal(Goal(t=3.0, x=10_000.0, y=0.0)))
    assert (ev.kind, ev.plan_id) == ("rejected", 8) and "outside the map" in ev.reason
    (ev,) = events(node.on_goal(Goal(t=3.0, place="p" * 100_000)))
    assert (ev.kind, ev.plan_id) == ("rejected", 9) and "unknown place" in ev.reason
    assert "p" * 60 in ev.reason and "p" * 61 not in ev.reason and len(ev.reason) < 300
    (ev,) = events(node.on_goal(Goal(t=3.0, points=((0.0, 0.0), (0.0, 30.0)))))
    assert (ev.kind, ev.plan_id) == ("rejected", 10) and "point 1" in ev.reason
    assert node.core.plan_id == 7 and node.core.navigator.goal == (1.0, 1.0)
    # a plan after them still gets its own id from the wire
    (ev,) = events(node.on_plan(Plan(t=4.0, plan_id=2, points=((1.0, 0.0),))))
    assert (ev.kind, ev.plan_id) == ("superseded", 7)
    assert node.on_goal(Goal(t=5.0, x=0.5, y=0.5)) and node.core.plan_id == 11


def test_every_accepted_plan_gets_exactly_one_terminal_event():
    node = make_node()
    out = []
    out += node.on_plan(Plan(t=0.0, plan_id=1, points=((1.0, 0.0),)))
    out += node.on_plan(Plan(t=0.1, plan_id=2, points=((1.5, 0.0),)))  # supersedes 1
    out += node.on_goal(Goal(t=0.2, place="nowhere"))  # rejected as 3
    out += node.on_goal(Goal(t=0.3, x=1.0, y=1.0))  # 4 supersedes 2
    out += node.on_plan(Plan(t=0.4, plan_id=5, points=()))  # cancels 4
    out += node.on_plan(Plan(t=0.5, plan_id=6, points=((50.0, 0.0),)))  # rejected
    out += node.on_plan(Plan(t=0.6, plan_id=7, points=((0.1, 0.0),)))
    for k in range(3):
        out += node.on_scan(open_scan(0.7 + 0.1 * k))  # 7 done at once
    ends = Counter((e.plan_id, e.kind) for e in events(out) if e.kind in TERMINAL)
    assert ends == Counter(
        {
            (1, "superseded"): 1,
            (2, "superseded"): 1,
            (3, "rejected"): 1,
            (4, "cancelled"): 1,
            (6, "rejected"): 1,
            (7, "done"): 1,
        }
    )
