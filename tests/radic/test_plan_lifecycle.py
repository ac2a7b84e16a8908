"""The plan lifecycle: every accepted plan id gets exactly one terminal event (done,
superseded or cancelled); an empty plan cancels; status stays consistent."""

from __future__ import annotations

import logging
import random
from collections import defaultdict

import pytest

from radic.dead_reckoning import WheelGeometry
from radic.navigation import NavConfig, NavEvent, NavigationRadic
from radic.node import RadicNode, build_parser, configure

GEOM = WheelGeometry(0.05, 0.05, 100, 100, 0.3)
TERMINAL = {"done", "superseded", "cancelled"}
HERE = (0.0, 0.0)  # the robot's position: reached at the next update
FAR = (5.0, 0.0)  # never reached: skipped when its timeout runs out


def _nav(append: bool, timeout: float | None = 1.0) -> NavigationRadic:
    nav = NavigationRadic(
        config=NavConfig(append_plans=append, goal_timeout=timeout, max_plan_points=5),
        geometry=GEOM,
        start_pose=(0, 0, 0),
    )
    nav.on_encoders(0.0, 0, 0)
    return nav


def _check_status(nav: NavigationRadic) -> None:
    st = nav.status()
    assert st["remaining"] >= 0
    if nav.remaining == 0 and st["remaining"]:  # a plan waiting for its first update
        assert st["reached"] == st["skipped"] == 0 and st["active"] is None
        return
    assert st["reached"] + st["skipped"] + st["remaining"] == nav.total
    if st["remaining"] == 0:
        assert st["active"] is None
        assert not [g for g in nav.core.memory if g.ordered]


@pytest.mark.parametrize("append", [False, True])
@pytest.mark.parametrize("seed", range(40))
def test_random_sequences_give_each_accepted_plan_exactly_one_terminal_event(seed, append):
    rng = random.Random(seed)
    nav = _nav(append)
    events: list[NavEvent] = []
    accepted: dict[int, int] = {}  # plan id -> number of points
    empties: set[int] = set()
    rejected: set[int] = set()
    applied: list[int] = []  # plans with points, in the order they were sent
    t = 0.0
    for plan_id in range(1, 60):
        op = rng.random()
        if op < 0.35:
            pts = [rng.choice((HERE, FAR)) for _ in range(rng.randint(1, 4))]
            ev = nav.submit_plan(t=t, plan_id=plan_id, points=pts, speed=0.2)
            accepted[plan_id] = len(pts)
            applied.append(plan_id)
        elif op < 0.45:
            ev = nav.submit_plan(t=t, plan_id=plan_id, points=[], speed=0.2)
            empties.add(plan_id)
            assert {e.kind for e in ev} <= {"cancelled"}
        elif op < 0.5:
            ev = nav.submit_plan(t=t, plan_id=plan_id, points=[HERE] * 6)
            rejected.add(plan_id)
            assert [(e.plan_id, e.kind) for e in ev] == [(plan_id, "rejected")]
        else:
            ev = []
            for _ in range(rng.randint(1, 4)):
                t += rng.choice((0.1, 0.6, 1.2))
                v, w, more = nav.on_reactive(t=t, v=0.2, w=0.1)
                ev += more
                _check_status(nav)
                if not nav.status()["remaining"]:
                    assert (v, w) == (0.2, 0.1)  # no plan: the reactive command passes
        events += ev
        _check_status(nav)
    # end: cancel whatever is left, then nothing must be pending any more
    events += nav.submit_plan(t=t, plan_id=1000, points=[])
    events += nav.on_reactive(t=t + 0.1, v=0.2, w=0.1)[2]

    by_id: dict[int, list[NavEvent]] = defaultdict(list)
    for e in events:
        by_id[e.plan_id].append(e)
    assert not (empties | {1000}) & by_id.keys()  # an empty plan gets no event itself
    for pid in rejected:
        assert [e.kind for e in by_id[pid]] == ["rejected"]
    for pid, n in accepted.items():
        kinds = [e.kind for e in by_id[pid]]
        assert sum(k in TERMINAL for k in kinds) == 1, (pid, kinds)
        assert kinds[-1] in TERMINAL  # nothing after the terminal event
        points = [e for e in by_id[pid] if e.kind in ("reached", "skipped")]
        assert [e.index for e in points] == list(range(len(points)))
        if kinds[-1] == "done":
            assert len(points) == n
        else:
            assert len(points) < n
    if append:
        # queued plans end in the order they were sent
        ends = [e.plan_id for e in events if e.kind in TERMINAL]
        assert ends == applied
    assert nav.status()["remaining"] == 0 and nav.status()["plan_id"] == 1000


def test_replacing_a_plan_supersedes_it_at_the_update_that_applies_the_new_one():
    nav = _nav(append=False, timeout=None)
    assert nav.submit_plan(t=0.0, plan_id=1, points=[FAR, FAR]) == []
    nav.on_reactive(t=0.1, v=0.2, w=0.0)
    assert nav.submit_plan(t=0.2, plan_id=2, points=[FAR]) == []
    assert nav.status()["plan_id"] == 1  # still the current plan until the update
    _, _, ev = nav.on_reactive(t=0.3, v=0.2, w=0.0)
    assert [(e.plan_id, e.kind, e.reason) for e in ev] == [
        (1, "superseded", "superseded by plan 2")
    ]
    assert nav.status() == {"plan_id": 2, "active": 0, "remaining": 1, "reached": 0, "skipped": 0}


def test_append_keeps_each_plans_id_and_done():
    nav = _nav(append=True, timeout=None)
    # two plans before one update, and a third after it
    nav.submit_plan(t=0.0, plan_id=1, points=[HERE])
    nav.submit_plan(t=0.0, plan_id=2, points=[HERE, FAR])
    _, _, ev = nav.on_reactive(t=0.1, v=0.2, w=0.0)
    assert [(e.plan_id, e.kind, e.index) for e in ev] == [
        (1, "reached", 0),
        (1, "done", None),
        (2, "reached", 0),
    ]
    assert nav.submit_plan(t=0.2, plan_id=3, points=[FAR]) == []
    nav.on_reactive(t=0.3, v=0.2, w=0.0)
    st = nav.status()
    assert (st["plan_id"], st["active"], st["remaining"]) == (2, 1, 2)
    ev = nav.submit_plan(t=0.4, plan_id=4, points=[])
    assert [(e.plan_id, e.kind) for e in ev] == [(2, "cancelled"), (3, "cancelled")]


def test_empty_plan_cancels_and_reactive_commands_pass_through():
    nav = _nav(append=False, timeout=None)
    nav.submit_plan(t=0.0, plan_id=1, points=[(2.0, 1.0), FAR])
    v, w, _ = nav.on_reactive(t=0.1, v=0.3, w=0.0)
    assert (v, w) != (0.3, 0.0)  # steered towards the plan
    nav.submit_plan(t=0.15, plan_id=2, points=[FAR])  # waiting for its first update
    ev = nav.submit_plan(t=0.2, plan_id=3, points=[])
    assert [(e.plan_id, e.kind, e.reason) for e in ev] == [
        (1, "cancelled", "cancelled by plan 3"),
        (2, "cancelled", "cancelled by plan 3"),
    ]
    assert not [g for g in nav.core.memory if g.ordered]
    assert nav.status() == {
        "plan_id": 3,
        "active": None,
        "remaining": 0,
        "reached": 0,
        "skipped": 0,
    }
    assert nav.on_reactive(t=0.3, v=0.3, w=0.2) == (0.3, 0.2, [])
    # nothing to cancel: simply acknowledged, no event
    assert nav.submit_plan(t=0.4, plan_id=4, points=[]) == []
    assert nav.status()["plan_id"] == 4
    # a new plan after the cancel is pursued again
    nav.submit_plan(t=0.5, plan_id=5, points=[HERE])
    _, _, ev = nav.on_reactive(t=0.6, v=0.3, w=0.2)
    assert [(e.plan_id, e.kind) for e in ev] == [(5, "reached"), (5, "done")]


def _node() -> RadicNode:
    return RadicNode(**configure(build_parser().parse_args(["--start", "0,0,0"])))


def test_node_empty_plan_sends_cancelled_and_status():
    from protocol.messages import CmdVel, Plan

    node = _node()
    node.on_plan(Plan(t=0.0, plan_id=1, points=((3.0, 0.0),)))
    node.on_reactive(CmdVel(t=0.1, v=0.3, w=0.0))
    out = node.on_plan(Plan(t=0.2, plan_id=2, points=()))
    (k1, ev), (k2, st) = out
    assert (k1, ev.plan_id, ev.kind) == (node.k_events, 1, "cancelled")
    assert (k2, st.plan_id, st.remaining, st.active) == (node.k_status, 2, 0, None)
    (_, cmd), *_ = node.on_reactive(CmdVel(t=0.3, v=0.3, w=0.1))
    assert (cmd.v, cmd.w) == (0.3, 0.1)


def test_node_refused_plans_are_logged_rate_limited(caplog):
    node = _node()
    with caplog.at_level(logging.WARNING, logger="radic.node"):
        for _ in range(50):
            ((_, ev),) = node.on_bad_plan("robot/r1/plan", ValueError("garbage"))
            assert ev.kind == "rejected" and ev.plan_id == -1
    warnings = [r for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1 and "garbage" in warnings[0].getMessage()
