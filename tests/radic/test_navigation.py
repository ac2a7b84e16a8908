"""Navigation adapter and navigator (§4.1, §4.3) driven with plain values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from geometry.free_space import FreeSpace, arc_free_distance, forward_free_distance
from radic.core import Goal, OrderedBlocking
from radic.dead_reckoning import WheelGeometry
from radic.floating import floating_sequence, turn_angle
from radic.navigation import (
    NavAction,
    NavConfig,
    NavigationAdapter,
    NavigationRadic,
    NavPlan,
    NavState,
    carrot,
    clear_of,
    free_ratio,
    guard_cap,
    guard_speed,
    guarded_cmd,
    to_cmd,
)

GEOM = WheelGeometry(counts_per_rev=1000, gear_ratio_left=10, gear_ratio_right=10)
SQUARE = [(0.0, 0.0), (1.5, 0.0), (1.5, 1.5), (0.0, 1.5), (0.0, 0.0)]


class Unicycle:
    """A tiny kinematic unicycle producing cumulative encoder ticks."""

    def __init__(self, geom, x=0.0, y=0.0, th=0.0):
        self.g, self.x, self.y, self.th = geom, x, y, th
        self.sl = self.sr = 0.0
        self.dist = 0.0

    def step(self, v, w, dt):
        for _ in range(10):
            h = dt / 10
            self.th += w * h
            self.x += v * math.cos(self.th) * h
            self.y += v * math.sin(self.th) * h
            self.sl += (v - w * self.g.wheel_base / 2) * h
            self.sr += (v + w * self.g.wheel_base / 2) * h
            self.dist += abs(v) * h

    def ticks(self):
        return int(self.sl / self.g.c_m_left), int(self.sr / self.g.c_m_right)


def drive(nav, robot, *, t_max, dt=0.1, v_r=0.3, w_r=lambda t: 0.0, on_step=None, t0=0.0):
    events, t, max_v = [], t0, 0.0
    nav.on_encoders(t0, *robot.ticks())
    while t < t_max:
        v, w, ev = nav.on_reactive(t=t, v=v_r, w=w_r(t))
        events += ev
        if any(e.kind == "done" for e in ev):
            break  # with the plan done, the reactive command passes through
        max_v = max(max_v, v)
        if on_step:
            on_step(t, v, w)
        robot.step(v, w, dt)
        t += dt
        nav.on_encoders(t, *robot.ticks())
    return events, t, max_v


def test_config_round_trip_and_validation():
    c = NavConfig(floating_points=True, goal_timeout=12.0, avoid_past=True)
    assert NavConfig.from_dict(c.to_dict()) == c
    with pytest.raises(ValueError, match="floating_epsilon"):
        NavConfig(epsilon=0.3, floating_epsilon=0.2)
    with pytest.raises(ValueError, match="unknown"):
        NavConfig.from_dict({"epsilonn": 1})


def test_convert_goal_map_to_odom_with_start_pose_and_ordered_blocking():
    ad = NavigationAdapter(config=NavConfig(), start_pose=(2.0, 1.0, math.pi / 2))
    goals = ad.convert_goal(NavPlan(1, ((2.0, 2.0), (1.0, 1.0)), 0.2), OrderedBlocking(), None)
    (a, b) = goals
    # 1 m "north" of a robot facing north is 1 m ahead; (1,1) is 1 m to its left
    assert (a.value.ox, a.value.oy) == pytest.approx((1.0, 0.0))
    assert (b.value.ox, b.value.oy) == pytest.approx((0.0, 1.0))
    assert [c.name for c in a.conditions] == ["within"]
    assert a.conditions[0].eps == pytest.approx(0.15 - 0.03)  # epsilon - reach_margin
    # back to the map frame
    assert ad.odom_to_map(1.0, 0.0, 0.0) == pytest.approx((2.0, 2.0, math.pi / 2))
    # robot-relative position follows the state (update_goal)
    a.blocked_by = set()
    v = ad.update_goal(a, None, None, NavState(0.0, 0.5, 0.0, math.pi / 2))
    assert (v.rx, v.ry) == pytest.approx((0.0, -0.5))


def test_floating_point_placement():
    seq = floating_sequence([(0, 0), (2, 0), (2, 2)], speed=0.2, c=0.15, floating=True, type2=True)
    kinds = [(p.kind, p.index) for p in seq]
    assert kinds == [
        ("plan", 0),
        ("outgoing", 0),
        ("incoming", 1),
        ("plan", 1),
        ("outgoing", 1),
        ("incoming", 2),
        ("plan", 2),
    ]
    f = 0.15 + 0.2
    assert (seq[1].x, seq[1].y) == pytest.approx((f, 0.0))  # O_1 = P_1 + f unit(P_2-P_1)
    assert (seq[2].x, seq[2].y) == pytest.approx((2 - f, 0.0))  # I_2 = P_2 - f unit(P_2-P_1)
    assert (seq[4].x, seq[4].y) == pytest.approx((2.0, f))
    assert (seq[5].x, seq[5].y) == pytest.approx((2.0, 2 - f))
    # a 90 degree turn is not in (90, 270): no type 2; a sharp turn is
    tri = floating_sequence(
        [(0, 0), (3, 0.75), (0, 0.75), (0, 0)], speed=0.2, c=0.15, floating=True, type2=True
    )
    assert [(p.kind, p.index) for p in tri if p.kind == "outgoing2"] == [("outgoing2", 1)]
    assert math.degrees(turn_angle((1, 0), (0, 1))) == pytest.approx(90)
    # the robot's position acts as a virtual first point
    first = floating_sequence(
        [(3, 0.75), (0, 0.75)], speed=0.2, c=0.15, floating=True, type2=True, start=(0.0, 0.0)
    )
    assert [(p.kind, p.index) for p in first] == [
        ("outgoing", -1),
        ("incoming", 0),
        ("plan", 0),
        ("outgoing2", 0),
        ("outgoing", 0),
        ("incoming", 1),
        ("plan", 1),
    ]
    # short segments get no floating points
    short = floating_sequence([(0, 0), (0.5, 0)], speed=0.2, c=0.15, floating=True)
    assert [p.kind for p in short] == ["plan", "plan"]
    assert [p.kind for p in floating_sequence(SQUARE, speed=0.2, c=0.1, floating=False)] == [
        "plan"
    ] * 5


def test_type2_point_is_placed_along_heading_on_activation():
    cfg = NavConfig(floating_points=True, floating_type2=True)
    ad = NavigationAdapter(config=cfg, start_pose=(0.0, 0.0, 0.0))
    goals = ad.convert_goal(
        NavPlan(1, ((0, 0), (3, 0.75), (0, 0.75)), 0.2), OrderedBlocking(), None
    )
    o2 = next(g for g in goals if g.value.kind == "outgoing2")
    assert not o2.value.placed and not o2.conditions[0](o2, NavState(0, 3, 0.75, 0))
    o2.blocked_by = set()
    ad.update_goal(o2, None, None, NavState(5.0, 2.9, 0.7, 0.25))
    f = 0.15 + 0.2
    assert (o2.value.ox, o2.value.oy) == pytest.approx(
        (3 + f * math.cos(0.25), 0.75 + f * math.sin(0.25))
    )
    assert o2.conditions[0].eps == cfg.floating_epsilon


def test_pass_through_without_plan():
    nav = NavigationRadic(config=NavConfig(), geometry=GEOM, start_pose=(0, 0, 0))
    for v, w in [(0.3, 0.1), (0.0, -0.5), (-0.1, 0.0), (0.0, 0.0)]:
        assert nav.on_reactive(t=0.0, v=v, w=w)[:2] == (v, w)


def test_to_cmd_respects_speed_limit_and_turns_in_place():
    cfg = NavConfig()
    ahead = NavAction(0.5, 0.0, 3.0, 0.0, speed=0.2, steered=True)
    v, w = to_cmd(ahead, cfg)
    assert v == pytest.approx(0.2) and w == 0.0
    behind = NavAction(0.5, 0.0, -1.0, 0.1, speed=0.2, steered=True)
    v, w = to_cmd(behind, cfg)
    assert v == 0.0 and w == pytest.approx(cfg.max_turn_rate)
    assert to_cmd(ahead, cfg, reactive_ratio=0.25)[0] == pytest.approx(0.2)
    slow = to_cmd(ahead, NavConfig(follow_reactive_speed=True), reactive_ratio=0.25)
    assert slow[0] == pytest.approx(0.05)


def test_to_cmd_keeps_the_direction_of_a_turn_on_the_spot_towards_a_resultant_behind():
    cfg = NavConfig()
    behind_right = NavAction(0.0, -1.2, -2.0, -0.4, speed=0.2, steered=True)  # psi -2.94
    assert to_cmd(behind_right, cfg) == (0.0, -cfg.max_turn_rate)
    assert to_cmd(behind_right, cfg, turning=-1.0) == (0.0, -cfg.max_turn_rate)
    # turning left already: the resultant slipped to the right of straight back; go on left
    assert to_cmd(behind_right, cfg, turning=1.0) == (0.0, cfg.max_turn_rate)
    # less than turn_commit_angle (pi/2) off the heading: the short way, whatever came before
    side_right = NavAction(0.0, -1.2, 0.3, -1.0, speed=0.2, steered=True)  # psi -1.28
    v, w = to_cmd(side_right, cfg, turning=1.0)
    assert v == 0.0 and w < 0.0
    # pi: never keep a direction
    assert to_cmd(behind_right, NavConfig(turn_commit_angle=math.pi), turning=1.0)[1] < 0.0
    # backing away (v_r < 0): the reactive layer's manoeuvre, not a turn on the spot
    backing = behind_right._replace(v_r=-0.1)
    assert to_cmd(backing, cfg, turning=1.0)[1] < 0.0
    with pytest.raises(ValueError, match="turn_commit_angle"):
        NavConfig(turn_commit_angle=3.5)


def _turning_left_to_a_goal_behind() -> tuple[NavigationRadic, Unicycle]:
    """A navigator given a goal behind on the left at t = 0.1 s, turning left on the spot
    (asserted), and the unicycle it drives."""
    nav = NavigationRadic(config=NavConfig(), geometry=GEOM, start_pose=(0.0, 0.0, 0.0))
    robot = Unicycle(GEOM)
    nav.on_encoders(0.0, *robot.ticks())
    nav.on_reactive(t=0.0, v=0.3, w=0.0)
    nav.submit_plan(t=0.0, plan_id=1, points=[(-1.0, 0.3)], speed=0.2)
    v, w, _ = nav.on_reactive(t=0.1, v=0.0, w=0.0)
    assert v == 0.0 and w > 0.0
    return nav, robot


def test_a_kept_turn_direction_ends_with_its_goal():
    """A turn on the spot keeps its direction only for the goal it began for: the first
    turn towards the next goal takes the short way."""

    def turn_after(new_plan: bool) -> float:
        nav, robot = _turning_left_to_a_goal_behind()
        robot.step(0.0, -1.0, 0.6)  # something turned the robot right: 0.6 rad
        nav.on_encoders(0.15, *robot.ticks())
        if new_plan:  # the same place, as a new plan's point
            nav.submit_plan(t=0.15, plan_id=2, points=[(-1.0, 0.3)], speed=0.2)
        # the goal now lies behind on the right
        v, w, _ = nav.on_reactive(t=0.2, v=0.0, w=0.0)
        assert v == 0.0
        return w

    assert turn_after(new_plan=False) > 0.0  # the same goal: on round to the left
    assert turn_after(new_plan=True) < 0.0  # a new goal: the short way, right


def test_a_kept_turn_direction_survives_the_reactive_layer_backing_away():
    nav, robot = _turning_left_to_a_goal_behind()
    v, w, _ = nav.on_reactive(t=0.15, v=-0.05, w=0.0)  # the reactive layer backs off
    assert v < 0.0
    robot.step(0.0, -1.0, 0.6)  # the goal now behind on the right
    nav.on_encoders(0.2, *robot.ticks())
    v, w, _ = nav.on_reactive(t=0.25, v=0.0, w=0.0)
    assert v == 0.0 and w > 0.0  # still left


def test_a_goal_behind_is_faced_although_the_reactive_turn_flips_back_and_forth():
    """The clutter trap: between a box and a wall the reactive layer turns on the spot,
    left until the heading reaches 0.77 rad, then right until 0.25 rad, and so on (it
    flips as the obstacles' bearings change), with the goal 0.5 m behind. RADIC's
    resultant then lies behind the robot, on the side of the reactive turn: without a
    kept direction the robot swung between the two headings for ever (measured: 190 s).
    Now it turns one way until the goal is in front, and (out of the trap, where the
    reactive layer cruises) gets there."""
    cfg = NavConfig()
    goal = (-0.5, -0.15)
    nav = NavigationRadic(config=cfg, geometry=GEOM, start_pose=(0.0, 0.0, 0.5))
    robot = Unicycle(GEOM, th=0.5)
    nav.on_encoders(0.0, *robot.ticks())
    nav.on_reactive(t=0.0, v=0.3, w=0.0)  # the reactive layer's top speed so far
    nav.submit_plan(t=0.0, plan_id=1, points=[goal], speed=0.2)
    w_r, t, faced, reached = 1.2, 0.0, None, None
    while t < 30.0 and reached is None:
        t = round(t + 0.1, 9)
        trapped = math.hypot(robot.x, robot.y) < 0.1
        if robot.th > 0.77:
            w_r = -1.2
        elif robot.th < 0.25:
            w_r = 1.2
        v, w, events = nav.on_reactive(t=t, v=0.0 if trapped else 0.3, w=w_r if trapped else 0.0)
        if any(e.kind == "reached" for e in events):
            reached = t
        robot.step(v, w, 0.1)
        nav.on_encoders(t + 0.05, *robot.ticks())
        bearing = math.atan2(goal[1] - robot.y, goal[0] - robot.x) - robot.th
        if faced is None and abs(math.remainder(bearing, 2 * math.pi)) < math.pi / 2:
            faced = t
    assert faced is not None and faced < 5.0, faced
    assert reached is not None and reached < 20.0, (reached, robot.x, robot.y)


@pytest.mark.parametrize("speed", [0.2, 0.05])
def test_closed_loop_square_reached_in_order(speed):
    nav = NavigationRadic(config=NavConfig(), geometry=GEOM, start_pose=(0, 0, 0))
    robot = Unicycle(GEOM)
    nav.submit_plan(t=0.0, plan_id=7, points=SQUARE, speed=speed)
    ws = []
    events, t, max_v = drive(
        nav,
        robot,
        t_max=200.0,
        w_r=lambda t: 0.3 * math.sin(1.7 * t),
        on_step=lambda t, v, w: ws.append(w),
    )
    reached = [e.index for e in events if e.kind == "reached"]
    assert reached == [0, 1, 2, 3, 4]
    assert events[-1].kind == "done" and events[-1].plan_id == 7
    assert max_v <= speed + 1e-12
    assert math.hypot(robot.x, robot.y) < 0.15 + 0.02
    # no oscillation: perimeter 6 m, at most a few per cent longer
    assert robot.dist < 6.0 * 1.03
    assert t < 6.0 / speed * 1.25
    assert nav.status() == {
        "plan_id": 7,
        "active": None,
        "remaining": 0,
        "reached": 5,
        "skipped": 0,
    }


def cross_track(p, poly):
    """Distance [m] from point p to the polyline ``poly``."""

    def seg(a, b):
        dx, dy = b[0] - a[0], b[1] - a[1]
        n = dx * dx + dy * dy
        u = 0.0 if n == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / n))
        return math.hypot(p[0] - a[0] - u * dx, p[1] - a[1] - u * dy)

    return min(seg(poly[i], poly[i + 1]) for i in range(len(poly) - 1))


def test_closed_loop_triangle_with_floating_points():
    tri = [(0.0, 0.0), (3.0, 0.75), (0.0, 0.75), (0.0, 0.0)]
    runs = {}
    for floating in (False, True):
        cfg = NavConfig(floating_points=floating)
        nav = NavigationRadic(config=cfg, geometry=GEOM, start_pose=(0, 0, 0))
        robot = Unicycle(GEOM)
        nav.submit_plan(t=0.0, plan_id=1, points=tri, speed=0.2)
        removed, path = [], []

        def on_step(t, v, w, nav=nav, robot=robot, removed=removed, path=path):
            removed.extend(nav.core.removed)
            path.append((robot.x, robot.y))

        events, _, _ = drive(nav, robot, t_max=120.0, on_step=on_step)
        removed.extend(nav.core.removed)  # the update that reported "done"
        assert [e.index for e in events if e.kind == "reached"] == [0, 1, 2, 3]
        runs[floating] = removed, path, cfg
    # without floating points M holds the plan points only; with them, the §4.3.3
    # sequence (P_1, O_1, I_2, P_2, O_2, ..., I_n, P_n) (P_1 = the start: no I_1), each
    # goal pursued in turn and removed by its own within(): eps for plan points, the
    # looser eps' for floating points
    plain, fp = runs[False][0], runs[True][0]
    assert [(r.goal.value.kind, r.goal.value.index) for r in plain] == [
        ("plan", i) for i in range(4)
    ]
    assert [(r.goal.value.kind, r.goal.value.index) for r in fp] == [
        ("plan", 0),
        ("outgoing", 0),
        ("incoming", 1),
        ("plan", 1),
        ("outgoing", 1),
        ("incoming", 2),
        ("plan", 2),
        ("outgoing", 2),
        ("incoming", 3),
        ("plan", 3),
    ]
    cfg = runs[True][2]
    for r in fp:
        assert r.reason == "within"
        eps = cfg.reach_epsilon if r.goal.value.kind == "plan" else cfg.floating_epsilon
        assert r.condition.eps == eps
    # floating points lie on the legs, f(s) = 0.35 m from the corners
    f = cfg.floating_c + 0.2
    for r in fp:
        p = r.goal.value
        assert cross_track((p.ox, p.oy), tri) == pytest.approx(0.0, abs=1e-9)
        if p.kind != "plan":
            assert math.dist((p.ox, p.oy), tri[p.index]) == pytest.approx(f)
    # with floating points (as configured: each pulls along its leg, floating_lookahead)
    # the path keeps closer to the legs; measured RMS 0.055 -> 0.035 m
    rms = {k: math.sqrt(np.mean([cross_track(p, tri) ** 2 for p in v[1]])) for k, v in runs.items()}
    assert rms[True] < 0.8 * rms[False]


def test_start_pose_is_respected_in_closed_loop():
    start = (1.0, -2.0, 2.0)
    nav = NavigationRadic(config=NavConfig(), geometry=GEOM, start_pose=start)
    robot = Unicycle(GEOM, *start)
    nav.submit_plan(t=0.0, plan_id=1, points=[(2.0, -1.0)], speed=0.2)
    events, _, _ = drive(nav, robot, t_max=60.0)
    assert [e.kind for e in events] == ["reached", "done"]
    assert math.hypot(robot.x - 2.0, robot.y + 1.0) < 0.15
    _, x, y, th = nav.pose_map()
    assert (x, y) == pytest.approx((robot.x, robot.y), abs=0.01)
    assert math.cos(th - robot.th) == pytest.approx(1.0, abs=1e-4)


def test_goal_timeout_skips_with_event():
    nav = NavigationRadic(config=NavConfig(goal_timeout=5.0), geometry=GEOM, start_pose=(0, 0, 0))
    nav.on_encoders(0.0, 0, 0)
    nav.submit_plan(t=0.0, plan_id=3, points=[(5.0, 0.0), (-5.0, 0.0), (0.1, 0.0)], speed=0.2)
    events = []
    t = 0.0
    while t < 7.0:  # the robot does not move: point 0 times out after 5 s of sim time
        events += nav.on_reactive(t=t, v=0.3, w=0.0)[2]
        t += 0.5
    assert [(e.kind, e.index) for e in events] == [("skipped", 0)]
    assert events[0].t == pytest.approx(5.5)
    assert nav.status()["skipped"] == 1 and nav.status()["active"] == 1
    # point 1 became active at 5.5 s and times out at 10.5 s; then point 2 (0.1 m away,
    # within eps) is reached in the same update
    while t < 12.0:
        events += nav.on_reactive(t=t, v=0.3, w=0.0)[2]
        t += 0.5
    assert [(e.kind, e.index, e.t) for e in events[1:]] == [
        ("skipped", 1, 11.0),
        ("reached", 2, 11.0),
        ("done", None, 11.0),
    ]


def test_avoid_past_repulsors_decay_and_are_removed():
    cfg = NavConfig(
        avoid_past=True, avoid_past_decay=2.0, avoid_past_min_strength=0.1, avoid_past_spacing=0.2
    )
    ad = NavigationAdapter(config=cfg, start_pose=(0, 0, 0))
    ad.pursuing = True  # as while a plan is in progress
    from radic.core import Radic
    from radic.dead_reckoning import OdomPose
    from radic.navigation import NavSense

    r = Radic(adapter=ad)
    s = OrderedBlocking()
    r.update((0.3, 0.0), NavSense(0.0, OdomPose(0.0, 0.0, 0.0, 0.0)), None, s)
    r.update((0.3, 0.0), NavSense(0.1, OdomPose(0.1, 0.1, 0.0, 0.0)), None, s)
    reps = [g for g in r.memory if g.value.kind == "repulsor"]
    assert len(reps) == 1 and not reps[0].ordered
    # the repulsor behind the robot pushes it forward, with decaying strength
    a1 = r.update((0.3, 0.0), NavSense(0.5, OdomPose(0.5, 0.15, 0.0, 0.0)), None, s)
    assert reps[0].value.strength == pytest.approx(math.exp(-0.5 / 2.0))
    assert a1.steered and a1.x > 1.0
    a2 = r.update((0.3, 0.0), NavSense(3.0, OdomPose(3.0, 0.15, 0.0, 0.0)), None, s)
    assert a2.x - 1.0 < a1.x - 1.0
    # exp(-t/2) < 0.1 after 4.6 s
    r.update((0.3, 0.0), NavSense(5.0, OdomPose(5.0, 0.15, 0.0, 0.0)), None, s)
    assert reps[0] not in r.memory
    assert [rm.reason for rm in r.removed] == ["decayed"]


@pytest.mark.parametrize("append", [False, True])
def test_repulsors_never_block_plan_points(append):
    # The real core and strategy (relate + update) in closed loop with avoid-past on:
    # repulsors are laid along the way and stay in M while plan points are pursued, and
    # a second plan is related while they are there.
    cfg = NavConfig(avoid_past=True, append_plans=append)
    nav = NavigationRadic(config=cfg, geometry=GEOM, start_pose=(0, 0, 0))
    robot = Unicycle(GEOM)
    superseded = []
    before = [0]  # plan points of earlier plans counted in status()["reached"]

    def check(t, v, w):
        memory = nav.core.memory
        superseded.extend(r.goal.value.kind for r in nav.core.removed if r.condition is None)
        for g in memory:
            if g.value.kind == "repulsor":
                assert g.active and not g.ordered
            else:
                assert not any(b.value.kind == "repulsor" for b in memory.blocking_goals(g))
        # exactly one plan point is pursued: the next one not yet reached
        plan_active = [g for g in memory.active() if g.value.kind != "repulsor"]
        if nav.status()["remaining"]:
            assert len(plan_active) == 1
            p = plan_active[0].value
            assert (p.plan_id, p.index) == (nav.plan_id, nav.status()["reached"] - before[0])

    nav.submit_plan(t=0.0, plan_id=1, points=[(1.5, 0.0), (1.5, 1.5), (0.0, 1.5)], speed=0.2)
    events, t, _ = drive(nav, robot, t_max=120.0, on_step=check)
    assert [(e.kind, e.index) for e in events] == [
        ("reached", 0),
        ("reached", 1),
        ("reached", 2),
        ("done", None),
    ]
    reps = [g for g in nav.core.memory if g.value.kind == "repulsor"]
    assert len(reps) >= 10  # 4.3 m driven, one per 0.3 m, none decayed yet
    # a new plan arrives with the repulsors in M: they stay, and do not delay it
    before[0] = 3 if append else 0
    nav.submit_plan(t=t, plan_id=2, points=[(0.0, 0.0)], speed=0.2)
    v, w, _ = nav.on_reactive(t=t, v=0.3, w=0.0)
    check(t, v, w)
    assert nav.status()["active"] == 0
    assert all(g in nav.core.memory for g in reps)
    more, _, _ = drive(nav, robot, t_max=t + 60.0, on_step=check, t0=t + 0.1)
    assert [(e.plan_id, e.kind, e.index) for e in more] == [(2, "reached", 0), (2, "done", None)]
    assert superseded == []


@pytest.mark.parametrize(
    ("points", "reason"),
    [
        ([(0.0, float("nan"))], "not finite"),
        ([(0.0, 0.0)] * 11, "max_plan_points"),
        ([(0.0, float("inf"))], "not finite"),
    ],
)
def test_bad_plans_are_rejected_and_current_plan_kept(points, reason):
    nav = NavigationRadic(config=NavConfig(max_plan_points=10), geometry=GEOM, start_pose=(0, 0, 0))
    nav.on_encoders(0.0, 0, 0)
    assert nav.submit_plan(t=0.0, plan_id=1, points=[(2.0, 0.0)]) == []
    nav.on_reactive(t=0.0, v=0.2, w=0.0)
    ev = nav.submit_plan(t=1.0, plan_id=2, points=points)
    assert len(ev) == 1 and ev[0].kind == "rejected" and reason in ev[0].reason
    assert ev[0].plan_id == 2
    nav.on_reactive(t=1.1, v=0.2, w=0.0)
    assert nav.status()["plan_id"] == 1 and nav.status()["active"] == 0
    assert nav.submit_plan(t=1.0, plan_id=3, points=[(1, 1)], frame="odom")[0].kind == "rejected"


def test_new_plan_replaces_or_appends():
    for append, expect in ((False, 1), (True, 3)):
        nav = NavigationRadic(
            config=NavConfig(append_plans=append), geometry=GEOM, start_pose=(0, 0, 0)
        )
        nav.submit_plan(t=0.0, plan_id=1, points=[(2.0, 0.0), (3.0, 0.0)])
        nav.on_reactive(t=0.0, v=0.2, w=0.0)
        nav.submit_plan(t=0.1, plan_id=2, points=[(0.0, 2.0)])
        nav.on_reactive(t=0.1, v=0.2, w=0.0)
        assert nav.status()["remaining"] == expect
        first = nav.core.memory.active()[0].value
        assert first.plan_id == (1 if append else 2)


def test_two_plans_before_one_update_are_not_lost():
    # append: both plans queue; replace: the first is reported as superseded
    for append, expect in ((True, 3), (False, 1)):
        nav = NavigationRadic(
            config=NavConfig(append_plans=append), geometry=GEOM, start_pose=(0, 0, 0)
        )
        assert nav.submit_plan(t=0.0, plan_id=1, points=[(2.0, 0.0), (3.0, 0.0)]) == []
        events = nav.submit_plan(t=0.0, plan_id=2, points=[(0.0, 2.0)])
        nav.on_reactive(t=0.0, v=0.2, w=0.0)
        assert nav.status()["remaining"] == expect
        if append:
            assert events == []
        else:
            (ev,) = events
            assert ev.kind == "superseded" and ev.plan_id == 1 and "plan 2" in ev.reason


def test_update_goal_visits_only_the_active_goal_with_many_queued():
    nav = NavigationRadic(config=NavConfig(), geometry=GEOM, start_pose=(0, 0, 0))
    calls = []
    orig = nav.adapter.update_goal

    def counting(goal: Goal, *a):
        calls.append(goal)
        return orig(goal, *a)

    nav.adapter.update_goal = counting
    nav.submit_plan(t=0.0, plan_id=1, points=[(float(i), 0.0) for i in range(1, 10_001)])
    nav.on_reactive(t=0.0, v=0.2, w=0.0)
    nav.on_reactive(t=0.1, v=0.2, w=0.0)
    assert len(calls) == 2 and calls[0] is calls[1]


def wall(x, y0=-1.0, y1=1.0, step=0.02):
    """Obstacle points of a wall at x [m] (robot frame) from y0 to y1."""
    n = int(round((y1 - y0) / step)) + 1
    return np.array([(x, y0 + i * step) for i in range(n)])


def test_guard_speed_is_the_governor_on_the_commanded_arc():
    cfg = NavConfig()
    far = wall(3.0)
    assert guard_speed(0.2, 0.0, far, cfg, 0.2) == pytest.approx(0.2)
    assert guard_speed(0.2, 0.0, np.zeros((0, 2)), cfg, 0.2) == 0.2
    # the disc (half-width 0.34) stops guard_stop short of a wall 0.42 m ahead
    assert guard_speed(0.2, 0.0, wall(0.42), cfg, 0.2) == 0.0
    # 0.6 m ahead: free 0.26 m -> the linear ramp and the braking limit both bind
    v = guard_speed(0.2, 0.0, wall(0.6), cfg, 0.2)
    room = 0.26 - cfg.guard_stop
    assert v == pytest.approx(min(0.3 * room / 0.62, math.sqrt(2 * 0.1 * room)), abs=0.01)
    # a box on the left blocks a left arc but not going straight
    box = np.array([(0.5, 0.45 + 0.02 * i) for i in range(10)])
    assert guard_speed(0.2, 0.0, box, cfg, 0.2) == pytest.approx(0.2)
    assert guard_speed(0.2, 0.5, box, cfg, 0.2) < 0.15


def _guard_reference(v, w, points, cfg, speed):
    """guard_speed with the arc followed over the whole guard_slow."""
    if v <= 0.0 or len(points) == 0:
        return v
    free = forward_free_distance(points, half_width=cfg.guard_half_width)
    if abs(w) > 1e-6:
        free = min(
            free,
            arc_free_distance(
                points, half_width=cfg.guard_half_width, curvature=w / v, horizon=cfg.guard_slow
            ),
        )
    return guard_cap(v, speed, free, cfg)


@pytest.mark.parametrize("seed", range(12))
def test_guard_speed_follows_the_arc_only_as_far_as_it_can_bind(seed):
    # guard_speed stops following the arc where no cap could fall below the command,
    # and skips it when every point is out of reach: the answers are those of the
    # whole arc.
    rng = np.random.default_rng(seed)
    cfg = NavConfig(guard_max_speed=float(rng.choice([0.15, 0.3, 0.6])))
    for _ in range(40):
        n = int(rng.integers(0, 40))
        pts = rng.uniform(-1.6, 1.6, size=(n, 2))
        space = FreeSpace(pts, half_width=cfg.guard_half_width)
        v = float(rng.uniform(0.01, 0.5))
        w = float(rng.choice([0.0, rng.uniform(-1.5, 1.5)]))
        speed = float(rng.uniform(0.05, 0.5))
        want = _guard_reference(v, w, pts, cfg, speed)
        assert guard_speed(v, w, pts, cfg, speed, space=space) == pytest.approx(want, abs=1e-9)


def test_guarded_cmd_blends_towards_the_reactive_turn():
    cfg = NavConfig()
    box = np.array([(0.45, 0.3 + 0.02 * i) for i in range(15)])  # ahead on the left
    assert guard_speed(0.2, 0.5, box, cfg, 0.2) < 0.1
    v, w = guarded_cmd(0.2, 0.5, -1.0, box, cfg)  # RADIC turns left, reactive right
    assert v >= 0.1 and w == pytest.approx(-0.25)  # the first blend that runs at v/2
    assert guarded_cmd(0.2, 0.0, -1.0, wall(3.0), cfg) == (pytest.approx(0.2), 0.0)
    v, w = guarded_cmd(0.2, 0.0, 1.0, wall(0.4), cfg)  # boxed in: turn in place
    assert v == 0.0


def test_clear_of_moves_only_blocked_goals():
    box = np.array([(2.02, -0.26 + 0.02 * i) for i in range(27)])  # a box's back face
    # seen from the origin the goal lies 3 cm behind the face: it comes to our side
    assert clear_of(2.05, 0.05, box, 0.3, 0.45, 0.6) == pytest.approx((1.55, 0.05))
    # seen from behind the face (the robot at (3, 0)): straight back, 0.45 m clear
    behind = box - (3.0, 0.0)
    x, y = clear_of(2.05 - 3.0, 0.05, behind, 0.3, 0.45, 0.6)
    assert (x + 3.0, y) == pytest.approx((2.05 + 0.45, 0.05))
    # only places in the sensor's field of view count
    assert clear_of(2.05 - 3.0, 0.05, behind, 0.3, 0.45, 0.6, fov=(-0.5, 0.5)) == (2.05 - 3.0, 0.05)
    # a wall in front of a clear place hides it
    assert clear_of(
        2.05 - 3.0,
        0.05,
        behind,
        0.3,
        0.45,
        0.6,
        occluders=np.array([(-0.3, 0.02 * i) for i in range(-10, 11)]),
    ) != (x, y)
    assert clear_of(2.4, 0.0, box, 0.3, 0.45, 0.6) == (2.4, 0.0)  # 0.38 m: reachable
    assert clear_of(1.0, 1.0, np.zeros((0, 2)), 0.3, 0.45, 0.6) == (1.0, 1.0)
    assert clear_of(2.05, 0.05, box, 0.3, 0.45, 0.2) == (2.05, 0.05)  # too far: kept
    # of equally near clear positions, the one nearest to the robot (the origin)
    post = np.array([(0.0, 2.0)])
    assert clear_of(0.0, 1.9, post, 0.3, 0.45, 0.6) == pytest.approx((0.0, 1.55))


def test_carrot_pulls_back_onto_the_segment():
    # segment from (-1, 0.2) to (2, 0.2) in the robot frame: the robot is 0.2 m right
    # of it; the carrot is 0.5 m ahead of its projection
    assert carrot(-1.0, 0.2, 2.0, 0.2, 0.5) == pytest.approx((0.5, 0.2))
    assert carrot(-1.0, 0.2, 0.3, 0.2, 0.5) == (0.3, 0.2)  # beyond G: G itself
    assert carrot(1.0, 1.0, 1.0, 1.0, 0.5) == (1.0, 1.0)  # degenerate segment


def test_free_ratio_ignores_an_obstacle_beyond_the_goal():
    cfg = NavConfig()
    pts = wall(0.6)  # free 0.26 m ahead of the disc
    q = free_ratio(pts, cfg)
    assert q == pytest.approx((0.26 - 0.08) / 0.62, abs=0.01)
    assert free_ratio(pts, cfg, goal=(0.2, 0.0)) == 1.0  # goal before the obstacle
    assert free_ratio(pts, cfg, goal=(1.5, 0.0)) == q
    assert free_ratio(wall(0.3), cfg) == cfg.guard_min_ratio


def test_free_ratio_counts_the_way_to_the_goal():
    # Facing a box with an open way to the goal on the left: the box is not in the way,
    # so the reactive layer's vector keeps its normal weight and the goal turns the robot.
    cfg = NavConfig()
    box = np.array([(0.5, -0.3 + 0.02 * i) for i in range(31)])  # 0.5 m ahead, y -0.3..0.3
    blocked = free_ratio(box, cfg)
    assert blocked < 0.5
    assert free_ratio(box, cfg, goal=(0.0, 1.5)) == 1.0  # straight to it: clear
    # the goal's way half blocked: the freer of the two ways sets q
    pts = np.vstack([box, [(0.05 * i, 0.75) for i in range(-8, 9)]])  # a wall at y=0.75
    q = free_ratio(pts, cfg, goal=(0.0, 1.5))
    assert blocked < q < 1.0
    assert q == pytest.approx((0.75 - 0.34 - cfg.guard_stop) / 0.62, abs=0.01)
    # the goal behind the box: as before, the way ahead sets it
    assert free_ratio(box, cfg, goal=(1.5, 0.0)) == blocked


def test_navigator_guard_and_blocked_goal_with_range_data():
    nav = NavigationRadic(config=NavConfig(), geometry=GEOM, start_pose=(0, 0, 0))
    nav.on_encoders(0.0, 0, 0)
    nav.submit_plan(t=0.0, plan_id=1, points=[(3.0, 0.0)], speed=0.2)
    assert nav.on_reactive(t=0.1, v=0.3, w=0.0)[0] == pytest.approx(0.2)
    nav.on_ranges(0.15, "laser", wall(0.4))
    v, _, _ = nav.on_reactive(t=0.2, v=0.3, w=0.0)
    assert v == 0.0  # the guard refuses the wall
    # range data older than guard_max_age is not used
    assert nav.on_reactive(t=0.2 + nav.config.guard_max_age + 0.1, v=0.3, w=0.0)[
        0
    ] == pytest.approx(0.2)


def test_blocked_goal_is_moved_reached_and_reported():
    nav = NavigationRadic(config=NavConfig(), geometry=GEOM, start_pose=(0, 0, 0))
    robot = Unicycle(GEOM)
    nav.submit_plan(t=0.0, plan_id=1, points=[(1.0, 0.0)], speed=0.2)
    face = np.array([(1.1, -0.5 + 0.02 * i) for i in range(51)])  # map frame, x = 1.1

    def sense(t, v, w):
        c, s = math.cos(robot.th), math.sin(robot.th)
        dx, dy = face[:, 0] - robot.x, face[:, 1] - robot.y
        nav.on_ranges(t + 0.1, "laser", np.column_stack((c * dx + s * dy, -s * dx + c * dy)))

    sense(-0.1, 0, 0)
    events, _, _ = drive(nav, robot, t_max=60.0, on_step=sense)
    assert [e.kind for e in events] == ["moved", "done"]
    assert "moved" in events[0].reason
    # the event carries the point actually reached (map frame), short of the face
    assert events[0].x is not None and events[0].x < 1.1 - 0.26 - 0.1
    assert math.hypot(events[0].x - robot.x, events[0].y - robot.y) < nav.config.epsilon + 0.01
    assert nav.moved == 1 and nav.status()["reached"] == 1
    assert robot.x < 1.1 - 0.26  # never touched the face


def test_avoid_past_leaves_the_reactive_command_alone_without_a_plan():
    nav = NavigationRadic(
        config=NavConfig(avoid_past=True, avoid_past_spacing=0.05),
        geometry=GEOM,
        start_pose=(0, 0, 0),
    )
    ticks = 0
    for k in range(40):  # wander 2 m with no plan: nothing may be laid or steer
        ticks += 200
        nav.on_encoders(0.1 * k, ticks, ticks + 20 * (k % 3))
        v, w, events = nav.on_reactive(t=0.1 * k, v=0.2, w=0.3)
        assert (v, w) == (0.2, 0.3) and events == []
    assert not [g for g in nav.core.memory if g.value.kind == "repulsor"]
    # with a plan the repulsors are laid; once it is done, they no longer steer
    nav.submit_plan(t=4.0, plan_id=1, points=[nav.pose_map()[1:3]])
    events = []
    for k in range(40, 45):
        ticks += 200
        nav.on_encoders(0.1 * k, ticks, ticks)
        events += nav.on_reactive(t=0.1 * k, v=0.2, w=0.3)[2]
    assert [e.kind for e in events][-1] == "done"
    assert nav.on_reactive(t=4.6, v=0.2, w=0.3)[:2] == (0.2, 0.3)


def test_laser_fresh_covers_the_sonar_within_its_age_and_a_bounded_clock_step():
    from radic.navigation import NAV_MAX_CLOCK_STEP, laser_fresh

    assert not laser_fresh(1.0, None, 0.35)
    assert laser_fresh(1.0, 1.0, 0.35) and laser_fresh(1.34, 1.0, 0.35)
    assert not laser_fresh(1.36, 1.0, 0.35)  # stale
    assert laser_fresh(1.0, 1.0 + NAV_MAX_CLOCK_STEP, 0.35)  # a scan stamped ahead, within a step
    assert not laser_fresh(1.0, 1.1 + NAV_MAX_CLOCK_STEP, 0.35)


def _length(action) -> float:
    return math.hypot(action.x, action.y)


def test_a_slowing_reactive_layer_weighs_more_only_with_an_obstacle_in_range():
    cfg = NavConfig()
    ad = NavigationAdapter(config=cfg, start_pose=(0.0, 0.0, 0.0))
    cruising = (0.3, 1.2, 0.3, 1.0)
    stopping = (0.0, 1.2, 0.3, 1.0)
    # no range data (near absent): the slowdown counts, 1 + urgency times the cruising length
    assert _length(ad.default_action(stopping)) == pytest.approx(
        (1 + cfg.reactive_urgency) * _length(ad.default_action(cruising))
    )
    # a point within reactive_range: the same
    inside = _length(ad.default_action((*stopping, 0.5)))
    assert inside == pytest.approx((1 + cfg.reactive_urgency) * cfg.reactive_gain)
    # nothing within range: a wander turn; no urgency, and the inverse square of the distance
    assert cfg.reactive_range is not None
    far = 2.0 * cfg.reactive_range
    assert _length(ad.default_action((*stopping, far))) == pytest.approx(cfg.reactive_gain / 4)
    assert _length(ad.default_action((*cruising, far))) == pytest.approx(cfg.reactive_gain / 4)
    assert _length(ad.default_action((*stopping, math.inf))) == 0.0
    # the direction is the reactive layer's, whatever the length
    a = ad.default_action((*stopping, far))
    assert math.atan2(a.y, a.x) == pytest.approx(1.2 * cfg.reactive_horizon)
    # reactive_range None keeps the slowdown everywhere
    off = NavigationAdapter(config=NavConfig(reactive_range=None), start_pose=(0.0, 0.0, 0.0))
    assert _length(off.default_action((*stopping, far))) == pytest.approx(inside)


def test_a_stopping_reactive_layer_weighs_as_a_cruising_one_when_the_way_is_clear():
    cfg = NavConfig()
    ad = NavigationAdapter(config=cfg, start_pose=(0.0, 0.0, 0.0))
    stopping, cruising = (0.0, 1.2, 0.3, 1.0, 0.5), (0.3, 1.2, 0.3, 1.0, 0.5)
    assert _length(ad.default_action((*stopping, 0.0))) == pytest.approx(
        (1 + cfg.reactive_urgency) * cfg.reactive_gain
    )
    assert _length(ad.default_action((*stopping, 1.0))) == pytest.approx(cfg.reactive_gain)
    assert _length(ad.default_action((*cruising, 1.0))) == pytest.approx(cfg.reactive_gain)


def _passage(goal: tuple[float, float]) -> list[tuple[float, float]]:
    """RADIC's commands in a 1 m passage (walls 0.5 m either side) while the reactive
    layer stops and flips its turn, as the schema layer does there."""
    xs = np.arange(-1.0, 3.0, 0.05)
    walls = np.concatenate(
        [
            np.column_stack((xs, np.full_like(xs, 0.5))),
            np.column_stack((xs, np.full_like(xs, -0.5))),
        ]
    )
    nav = NavigationRadic(config=NavConfig(), geometry=GEOM, start_pose=(0.0, 0.0, 0.0))
    nav.on_encoders(0.0, 0, 0)
    nav.submit_plan(t=0.0, plan_id=1, points=(goal,), speed=0.2)
    nav.on_ranges(0.0, "laser", walls, (-math.pi / 2, math.pi / 2))
    nav.on_reactive(t=0.0, v=0.3, w=0.0)  # v_ref
    cmds = []
    for k in range(1, 7):
        nav.on_ranges(0.05 * k, "laser", walls, (-math.pi / 2, math.pi / 2))
        cmds.append(nav.on_reactive(t=0.05 * k, v=0.0, w=1.2 if k % 2 else -1.2)[:2])
    return cmds


def test_braking_beside_a_clear_way_neither_slows_nor_swings_the_robot():
    # goal ahead down the passage: measured before, v 0.145 m/s and w +-0.45 rad/s
    # flipping with the reactive layer's turn; now 0.198 m/s and +-0.22
    for v, w in _passage((3.0, 0.0)):
        assert v > 0.9 * 0.2 and abs(w) < 0.3
    # the goal behind, to the side: the reactive layer's stop still counts in full
    cfg = NavConfig()
    nav = NavigationRadic(config=cfg, geometry=GEOM, start_pose=(0.0, 0.0, 0.0))
    nav.on_encoders(0.0, 0, 0)
    nav.submit_plan(t=0.0, plan_id=1, points=((-1.0, -2.0),), speed=0.2)
    nav.on_ranges(0.0, "laser", np.array([[0.0, 0.55]]), (-math.pi / 2, math.pi / 2))
    nav.keep_vectors = True
    nav.on_reactive(t=0.0, v=0.3, w=0.0)
    nav.on_reactive(t=0.05, v=0.0, w=1.2)
    (rx, ry), _, _, q = nav.vectors
    assert q == 1.0
    assert math.hypot(rx, ry) == pytest.approx((1 + cfg.reactive_urgency) * cfg.reactive_gain)


def test_the_navigator_passes_the_nearest_range_point_to_the_reactive_weight():
    def turn_of(points: np.ndarray) -> float:
        nav = NavigationRadic(config=NavConfig(), geometry=GEOM, start_pose=(0.0, 0.0, 0.0))
        nav.on_encoders(0.0, 0, 0)
        nav.submit_plan(t=0.0, plan_id=1, points=((3.0, 0.0),), speed=0.2)
        nav.on_ranges(0.0, "laser", points)
        nav.on_reactive(t=0.0, v=0.3, w=0.0)  # v_ref
        _, w, _ = nav.on_reactive(t=0.05, v=0.0, w=1.2)  # the reactive layer stops and turns
        return w

    side = np.array([[0.0, -0.55]])  # a point 0.55 m to the right: within reactive_range
    far = np.array([[0.0, -2.5]])
    assert turn_of(side) > 2.0 * turn_of(far) > 0.0
