"""The launcher referee's --json summary takes its numbers from experiments.metrics."""

from __future__ import annotations

import math
import subprocess
import sys
from types import SimpleNamespace

import pytest

import run_all
from experiments import metrics
from launcher.referee import Progress
from launcher.run import Launcher
from protocol.messages import RadicEvent, Truth
from tests.conftest import ROOT


def _progress() -> Progress:
    p = Progress(points=((1.0, 0.0), (1.0, 1.0)), plan_id=7)
    for t, x, y in [(0.0, 0.0, 0.0), (0.1, 0.0, 0.0), (0.2, 0.001, 0.0)]:
        p.on_truth(Truth(t=t, x=x, y=y, theta=0.0))  # at rest: under the motion threshold
    p.on_truth(Truth(t=0.3, x=0.5, y=0.1, theta=0.0))  # first motion
    p.on_truth(Truth(t=0.35, x=1.0, y=0.05, theta=0.0))
    p.on_event(RadicEvent(t=0.35, plan_id=7, kind="reached", index=0))
    p.on_event(RadicEvent(t=0.35, plan_id=7, kind="skipped", index=1))
    p.on_truth(Truth(t=0.4, x=1.0, y=1.0, theta=0.0))
    p.on_event(RadicEvent(t=0.4, plan_id=7, kind="done"))
    p.on_truth(Truth(t=0.5, x=1.0, y=1.5, theta=0.0))  # after done: not travelled distance
    p.estimates += [(0.3, 0.5, 0.3, 0.0), (0.45, 1.0, 1.2, 0.0)]
    p.t_sim = 0.5
    return p


def test_summary_uses_the_tested_metrics() -> None:
    p = _progress()
    s = p.summary("radic-only", {"radic": 2.345678}, None)
    # from the last sample at rest to the one before done
    counted = [(0.001, 0.0), (0.5, 0.1), (1.0, 0.05), (1.0, 1.0)]
    assert s["distance_m"] == round(metrics.path_length(counted), 3)
    expected = math.hypot(0.499, 0.1) + math.hypot(0.5, 0.05) + 0.95
    assert s["distance_m"] == round(expected, 3)
    assert p.distance == pytest.approx(metrics.path_length(counted))
    assert s["end_error_m"] == round(metrics.end_point_error([(1.0, 1.5)], (1.0, 1.0)), 4) == 0.5
    rms, mx = metrics.cross_track_error(counted, [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0)])
    assert (s["cte_rms_m"], s["cte_max_m"]) == (round(rms, 4), round(mx, 4))
    assert s["cte_max_m"] == 0.1
    assert s["truth_reached"] == 2
    truth = [(t, x, y) for t, x, y, _ in p.trajectory]
    est = [(t, x, y) for t, x, y, _ in p.estimates]
    # (0.5, 0.3) against the truth at 0.3, (1.0, 1.2) against the first one after 0.45
    assert s["loc_error_m"] == round(metrics.localization_error(est, truth), 4) == 0.25
    assert (s["reached"], s["skipped"], s["total"]) == (1, 1, 2)
    assert s["sim_time_s"] == pytest.approx(0.2)  # from the first motion (t=0.2) to done
    assert s["cpu_percent"] == {"radic": 2.35}
    assert s["ok"] is False  # a skipped point is not a completed run


def test_summary_without_motion_or_done() -> None:
    p = Progress(points=((1.0, 0.0),))
    for t in (0.0, 0.1):
        p.on_truth(Truth(t=t, x=0.0, y=0.0, theta=0.0))
    p.t_sim = 0.1
    s = p.summary("radic-only", {}, None)
    assert s["distance_m"] == 0.0 and s["sim_time_s"] == 0.0
    assert s["end_error_m"] == 1.0


def test_cpu_percent_of_each_component() -> None:
    child = SimpleNamespace(cpu_used=lambda: 1.0, label="radic")
    launcher = SimpleNamespace(
        t_ready_sim=2.0, progress=SimpleNamespace(t_sim=12.0), children=[child]
    )
    out = Launcher._cpu_percent(launcher)  # type: ignore[arg-type]
    assert out == {"radic": pytest.approx(metrics.cpu_percent(1.0, 10.0))} == {"radic": 10.0}
    launcher.t_ready_sim = None  # never got ready: no sim time to divide by
    assert Launcher._cpu_percent(launcher) == {"radic": 0.0}  # type: ignore[arg-type]


def test_run_all_imports_the_metrics_without_matplotlib() -> None:
    code = "import sys, run_all; assert 'matplotlib' not in sys.modules, 'matplotlib imported'"
    res = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert res.returncode == 0, res.stderr


def test_the_referee_uses_each_navigators_own_tolerance() -> None:
    eps = {}
    for mode in ("radic-only", "baseline"):
        opts, scenario = run_all.resolve(
            run_all.parse_args(["--mode", mode, "--scenario", "square"])
        )
        eps[mode] = Launcher(opts=opts, scenario=scenario).progress.epsilon
    assert eps == {"radic-only": 0.15, "baseline": 0.4}


def _moved(p: Progress, dx: float) -> Progress:
    for i, x in enumerate([0.0, dx / 2, dx]):
        p.on_truth(Truth(t=0.1 * i, x=x, y=0.0, theta=0.0))
    p.t_sim = 0.3
    return p


def test_ok_needs_something_done_and_motion() -> None:
    # a goal task whose navigator never reported anything: nothing counted, not ok
    goal = _moved(Progress(has_goal=True), 1.0).summary("baseline", {}, None)
    assert goal["total"] == 0 and goal["ok"] is False
    # points all reached but the robot never moved (reports from a confused navigator)
    still = _moved(Progress(points=((1.0, 0.0),), plan_id=1), 0.0)
    still.on_event(RadicEvent(t=0.2, plan_id=1, kind="reached", index=0))
    still.on_event(RadicEvent(t=0.2, plan_id=1, kind="done"))
    assert still.summary("radic-only", {}, None)["ok"] is False
    # wandering (a launch whose referee allows it, no task) only has to move and stay clear
    assert _moved(Progress(wander=True), 1.0).summary("reactive", {}, None)["ok"] is True
    assert _moved(Progress(wander=True), 0.0).summary("reactive", {}, None)["ok"] is False
    # the same run judged by a navigation launch, with nothing to navigate: not ok
    assert _moved(Progress(), 1.0).summary("reactive", {}, None)["ok"] is False


def test_only_a_rejection_of_our_own_plan_fails_the_run() -> None:
    p = _progress()  # plan 7 seen on the plan key, reached/skipped/done: not ok (skipped)
    p.own(7)
    p.on_event(RadicEvent(t=0.41, plan_id=-1, kind="rejected", reason="malformed foreign"))
    p.on_event(RadicEvent(t=0.42, plan_id=99, kind="rejected", reason="foreign plan"))
    assert p.rejected == [] and len(p.foreign_rejected) == 2
    assert [e["plan_id"] for e in p.events[-2:]] == [-1, 99]  # recorded all the same
    assert p.summary("radic-only", {}, None)["failed"] is None
    # the launcher's own plan (or one the planner announced) rejected: the run fails
    p.on_event(RadicEvent(t=0.43, plan_id=7, kind="rejected", reason="too many points"))
    s = p.summary("radic-only", {}, None)
    assert s["ok"] is False and s["failed"] == "too many points"


def test_a_rejection_before_the_planners_announcement_still_counts() -> None:
    p = Progress(points=((1.0, 0.0),))
    p.on_event(RadicEvent(t=1.0, plan_id=3, kind="rejected", reason="frame 'odom'"))
    assert p.rejected == []
    p.own(3)  # the planner's "planned" event for plan 3 arrives after RADIC's answer
    assert p.rejected == ["frame 'odom'"] and not p.foreign_rejected


def test_superseded_plan_of_ours_is_not_a_failure_and_progress_follows_the_newest() -> None:
    p = _moved(Progress(points=((1.0, 0.0),)), 1.0)
    p.own(1)
    p.on_event(RadicEvent(t=0.2, plan_id=1, kind="reached", index=0))
    p.own(2)  # the planner replans
    assert p.plan_id == 2 and p.reached == set()
    p.on_event(RadicEvent(t=0.3, plan_id=1, kind="superseded", reason="superseded by plan 2"))
    p.on_event(RadicEvent(t=0.3, plan_id=1, kind="done"))  # an old plan's: not ours to follow
    assert not p.done and p.rejected == []
    p.on_event(RadicEvent(t=0.4, plan_id=2, kind="reached", index=0))
    p.on_event(RadicEvent(t=0.4, plan_id=2, kind="done"))
    s = p.summary("hybrid", {}, None)
    assert s["ok"] is True and s["failed"] is None and s["reached"] == 1


def test_cancelled_followed_plan_is_named_when_the_run_is_not_done() -> None:
    p = _moved(Progress(points=((1.0, 0.0),)), 1.0)
    p.own(1)
    p.on_event(RadicEvent(t=0.3, plan_id=1, kind="cancelled", reason="cancelled by plan 9"))
    s = p.summary("radic-only", {}, None)
    assert s["ok"] is False and s["failed"] == "plan 1 cancelled: cancelled by plan 9"
    assert p.rejected == []  # a cancel does not stop the run by itself


def test_a_planner_failure_fails_the_run_only_before_our_plan_is_under_way() -> None:
    from protocol.messages import PlannerEvent

    early = Progress(has_goal=True)
    early.on_planner(PlannerEvent(t=1.0, kind="failed", reason="no path to 'kitchen'"))
    assert early.rejected == ["planner: no path to 'kitchen'"]
    late = Progress(has_goal=True)
    late.on_planner(PlannerEvent(t=1.0, kind="planned", plan_id=1))
    late.on_planner(PlannerEvent(t=2.0, kind="failed", reason="unknown place 'xxxx...'"))
    assert late.rejected == [] and late.planner_failures == ["unknown place 'xxxx...'"]
    assert late.ours == {1} and late.plan_id == 1


def test_a_strangers_plan_is_not_followed_unless_the_navigator_executes_it() -> None:
    from protocol.messages import Plan, RadicStatus

    p = Progress()
    p.on_plan(Plan(t=0.0, plan_id=1, points=((1.0, 0.0), (2.0, 0.0))))
    p.own(1)
    assert p.plan_id == 1 and p.points == ((1.0, 0.0), (2.0, 0.0))
    for pid in range(1000, 1200):  # a flood of plans 10 km away, all refused by RADIC
        p.on_plan(Plan(t=0.1, plan_id=pid, points=((1e4, 1e4),)))
        p.on_event(RadicEvent(t=0.1, plan_id=pid, kind="rejected", reason="outside the world"))
    assert p.plan_id == 1 and p.points == ((1.0, 0.0), (2.0, 0.0)) and not p.rejected
    assert len(p.seen) <= 64 and len(p.foreign_rejected) <= 64
    # a planner that announces nothing: followed once the navigator says it executes it
    p.on_plan(Plan(t=0.2, plan_id=5, points=((3.0, 0.0),)))
    assert p.plan_id == 1
    p.on_status(RadicStatus(t=0.3, plan_id=5, active=0, remaining=1, reached=0, skipped=0))
    assert p.plan_id == 5 and p.points == ((3.0, 0.0),)


def test_a_spoofed_clock_cannot_move_the_referees_sim_time() -> None:
    p = Progress()
    assert p.on_clock(10.0, wall=100.0, rtf=2.0)
    assert not p.on_clock(1e300, wall=100.1, rtf=2.0)  # no simulator gets there in 0.1 s
    assert not p.on_clock(-1e9, wall=100.2, rtf=2.0)
    assert p.t_sim == 10.0 and p.clock_refused == 2
    assert p.on_clock(10.75, wall=100.3, rtf=2.0)  # 0.3 s of wall at rtf 2, with slack
    assert p.on_clock(10.6, wall=100.4, rtf=2.0)  # a restarted simulator rewinds a little
    assert p.t_sim == 10.6


def test_progress_of_a_replan_reported_before_its_announcement_is_kept() -> None:
    # The navigator reaches a replanned path's first point before the planner's
    # ``planned`` event arrives: the event is held, and counted once the plan is ours.
    p = _moved(Progress(points=((1.0, 0.0),)), 1.0)
    p.own(1)
    p.on_event(RadicEvent(t=0.2, plan_id=2, kind="reached", index=0))
    p.on_event(RadicEvent(t=0.2, plan_id=7, kind="done"))  # a stranger's: held, never used
    assert p.reached == set()
    p.own(2)
    assert p.plan_id == 2 and p.reached == {0} and not p.done
    p.on_event(RadicEvent(t=0.5, plan_id=2, kind="moved", index=1, x=1.0, y=0.1))
    p.on_event(RadicEvent(t=0.5, plan_id=2, kind="done"))
    s = p.summary("hybrid", {}, None)
    assert s["reached"] == 2 and s["moved"] == 1 and p.done
