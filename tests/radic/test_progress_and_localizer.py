"""update_goal's progress monitor (the ``stalled`` event) and update_state from a localizer."""

from __future__ import annotations

import math

import pytest

from radic.dead_reckoning import WheelGeometry
from radic.navigation import NavConfig, NavigationRadic

GEOM = WheelGeometry()


def ticks_per_m() -> float:
    return 1.0 / GEOM.c_m_left


def test_a_goal_without_progress_is_reported_stalled_once_per_period():
    nav = NavigationRadic(
        config=NavConfig(stall_time=5.0), geometry=GEOM, start_pose=(0.0, 0.0, 0.0)
    )
    nav.on_encoders(0.0, 0, 0)
    nav.submit_plan(t=0.0, plan_id=1, points=[(3.0, 0.0)])
    stalls = []
    for k in range(1, 121):  # 12 s standing still (the encoders do not move)
        t = 0.1 * k
        nav.on_encoders(t, 0, 0)
        stalls += [e for e in nav.on_reactive(t=t, v=0.0, w=0.0)[2] if e.kind == "stalled"]
    assert [round(e.t, 1) for e in stalls] == [5.1, 10.1]
    assert stalls[0].plan_id == 1 and stalls[0].index == 0
    assert (stalls[0].x, stalls[0].y) == pytest.approx((0.0, 0.0))


def test_progress_keeps_the_monitor_quiet():
    nav = NavigationRadic(
        config=NavConfig(stall_time=5.0), geometry=GEOM, start_pose=(0.0, 0.0, 0.0)
    )
    nav.on_encoders(0.0, 0, 0)
    nav.submit_plan(t=0.0, plan_id=1, points=[(30.0, 0.0)])
    per_step = round(0.01 * ticks_per_m())  # 1 cm per 0.1 s: 0.1 m/s
    kinds = []
    for k in range(1, 201):
        t = 0.1 * k
        nav.on_encoders(t, k * per_step, k * per_step)
        kinds += [e.kind for e in nav.on_reactive(t=t, v=0.1, w=0.0)[2]]
    assert "stalled" not in kinds


def test_a_localizer_fix_reanchors_dead_reckoning_and_dead_reckoning_goes_on():
    nav = NavigationRadic(config=NavConfig(), geometry=GEOM, start_pose=(1.0, 2.0, 0.0))
    n = round(0.5 * ticks_per_m())
    nav.on_encoders(0.0, 0, 0)
    nav.on_encoders(1.0, n, n)  # dead reckoning: 0.5 m ahead, at (1.5, 2.0) in the map
    assert nav.pose_map()[1:3] == pytest.approx((1.5, 2.0), abs=1e-3)
    # the localizer says the robot was at (1.6, 2.1), facing +x, at t = 1.0
    assert nav.on_localizer(1.0, 1.6, 2.1, 0.0)
    assert nav.pose_map()[1:3] == pytest.approx((1.6, 2.1), abs=1e-3)
    nav.on_encoders(2.0, 2 * n, 2 * n)  # another 0.5 m by dead reckoning, from the fix
    assert nav.pose_map()[1:3] == pytest.approx((2.1, 2.1), abs=1e-3)
    assert nav.fixes == 1


def test_stale_unmatched_and_lone_jumping_fixes_are_refused():
    nav = NavigationRadic(config=NavConfig(), geometry=GEOM, start_pose=(0.0, 0.0, 0.0))
    assert not nav.on_localizer(0.0, 0.0, 0.0, 0.0)  # no dead reckoning yet
    for k in range(31):
        nav.on_encoders(0.1 * k, 0, 0)
    assert not nav.on_localizer(1.0, 0.0, 0.0, 0.0)  # 2 s old: stale
    assert not nav.on_localizer(9.0, 0.0, 0.0, 0.0)  # from the future
    assert not nav.on_localizer(3.0, 5.0, 0.0, 0.0)  # a 5 m jump, alone
    assert nav.pose_map()[1:3] == pytest.approx((0.0, 0.0))
    assert nav.on_localizer(3.0, 5.1, 0.0, 0.0)  # a second fix agrees: taken
    assert nav.pose_map()[1:3] == pytest.approx((5.1, 0.0))
    assert not nav.on_localizer(3.0, math.nan, 0.0, 0.0)
    assert nav.fixes_refused == 5


def test_the_memory_view_and_vectors_show_what_acts():
    nav = NavigationRadic(
        config=NavConfig(avoid_past=True, avoid_past_spacing=0.05),
        geometry=GEOM,
        start_pose=(1.0, 0.0, 0.0),
    )
    nav.keep_vectors = True
    nav.on_encoders(0.0, 0, 0)
    nav.submit_plan(t=0.0, plan_id=3, points=[(3.0, 0.0), (3.0, 2.0)])
    n = round(0.1 * ticks_per_m())
    for k in range(1, 4):
        nav.on_encoders(0.1 * k, k * n, k * n)
        nav.on_reactive(t=0.1 * k, v=0.2, w=0.0)
    active, blocked, floating, repulsors = nav.memory_view()
    assert active == [pytest.approx((3.0, 0.0))]  # map frame, the first plan point
    assert blocked == [pytest.approx((3.0, 2.0))]
    assert floating == [] and repulsors and all(0.0 < r[2] <= 1.0 for r in repulsors)
    react, goal, result, q = nav.vectors
    assert result == pytest.approx((react[0] + goal[0], react[1] + goal[1]))
    assert goal[0] > 0.0 and q == 1.0  # the goal ahead pulls forward; no range data
