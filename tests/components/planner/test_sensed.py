"""The planner's sensed layer (Fig. 3-C): RADIC's obstacles in the map, replans round them."""

from __future__ import annotations

import math

from components.planner.core import GridPlanner, PlannerConfig
from components.planner.node import PlannerNode, build_parser, configure
from protocol.messages import Goal, Obstacles, Pose, RadicEvent

OPEN = {"bounds": (0.0, 0.0, 6.0, 3.0), "polygons": [], "places": {"goal": (5.0, 1.5)}}


def box(cx: float, cy: float, half: float, step: float = 0.05) -> list[tuple[float, float]]:
    """Points on the outline of a square box [m]."""
    n = int(2 * half / step)
    out = []
    for i in range(n + 1):
        a = -half + i * step
        out += [(cx + a, cy - half), (cx + a, cy + half), (cx - half, cy + a), (cx + half, cy + a)]
    return out


def clearance(points, obstacle) -> float:
    """Least distance [m] from the polyline's samples to the obstacle points."""
    best = math.inf
    for a, b in zip(points, points[1:], strict=False):
        for k in range(21):
            p = (a[0] + (b[0] - a[0]) * k / 20, a[1] + (b[1] - a[1]) * k / 20)
            best = min(best, min(math.dist(p, q) for q in obstacle))
    return best


def test_plans_go_round_sensed_obstacles_and_forget_them():
    planner = GridPlanner(world=OPEN, config=PlannerConfig(inflate=0.36, sensed_ttl=10.0))
    straight = planner.plan((1.0, 1.5), "goal")
    assert all(abs(y - 1.5) <= 0.05 + 1e-6 for _, y in straight.points)
    obstacle = box(3.0, 1.5, 0.2)
    assert planner.add_sensed(obstacle, 1.0) > 0
    assert planner.add_sensed(obstacle, 2.0) == 0  # nothing new
    assert planner.path_blocked((1.0, 1.5), straight.points)
    around = planner.plan((1.0, 1.5), "goal")
    assert not around.sensed_ignored
    assert clearance([(1.0, 1.5), *around.points], obstacle) >= 0.36 - 0.1
    assert not planner.path_blocked((1.0, 1.5), around.points)
    assert planner.expire(11.0) == 0  # reported at 2 s: still fresh
    cells = planner.sensed_cells
    assert cells > 0 and planner.expire(12.5) == cells
    assert planner.sensed_cells == 0 and (planner.blocked() == planner.grid.occupied).all()
    assert not planner.path_blocked((1.0, 1.5), straight.points)


def test_a_goal_the_sensed_layer_blocks_is_planned_on_the_known_map():
    planner = GridPlanner(world=OPEN, config=PlannerConfig(inflate=0.36))
    planner.add_sensed(box(5.0, 1.5, 0.1), 1.0)  # on the goal itself
    res = planner.plan((1.0, 1.5), "goal")
    assert res.sensed_ignored and res.points[-1] == (5.0, 1.5)
    # a wall of sensed cells across the whole room cuts the goal off: the same
    planner.add_sensed([(3.0, 0.05 * i) for i in range(61)], 1.0)
    assert planner.plan((1.0, 1.5), "goal").sensed_ignored
    # points outside the map and in known obstacles are left out
    assert planner.add_sensed([(-1.0, 1.0), (math.inf, 0.0)], 1.0) == 0


def node_for(*argv: str) -> PlannerNode:
    return PlannerNode(**configure(build_parser().parse_args(["--scenario", "office", *argv])))


def test_the_node_replans_when_sensed_obstacles_cross_its_plan():
    node = node_for()
    pose = Pose(t=1.0, x=1.0, y=4.0, theta=0.0)
    (_, plan), _ = node.on_goal(Goal(t=1.0, place="kitchen"), pose)
    assert plan.plan_id == 1
    # an obstacle off the plan: checked, and no replan
    assert node.on_obstacles(Obstacles(t=2.0, points=((0.3, 0.3),)))
    assert node.check_sensed(2.0, pose) == []
    # one on the plan's next leg
    a, b = plan.points[0], plan.points[1]
    mid = ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)
    assert node.on_obstacles(Obstacles(t=3.0, points=tuple(box(*mid, 0.15))))
    out = node.check_sensed(3.0, pose)
    assert [type(m).__name__ for _, m in out] == ["Plan", "PlannerEvent"]
    new = out[0][1]
    assert new.plan_id == 2 and "sensed obstacles" in out[1][1].reason
    # within the replan interval, new cells call for no check
    assert not node.on_obstacles(Obstacles(t=4.0, points=((mid[0] + 0.5, mid[1]),)))
    # a stall is answered by a replan too, once the interval has passed
    assert node.on_event(RadicEvent(t=4.5, plan_id=2, kind="stalled", index=0), pose) == []
    out = node.on_event(RadicEvent(t=6.0, plan_id=2, kind="stalled", index=0), pose)
    assert out and out[0][1].plan_id == 3 and "stalled" in out[1][1].reason
    assert node.sensed_replans == 2


def test_points_tasks_and_no_sensed_are_never_replanned_round_boxes():
    node = node_for()
    node.on_goal(Goal(t=1.0, points=((2.0, 4.0), (4.0, 4.0))), None)
    assert not node.on_obstacles(Obstacles(t=2.0, points=tuple(box(3.0, 4.0, 0.15))))
    assert node.on_event(RadicEvent(t=30.0, plan_id=1, kind="stalled", index=0), None) == []
    off = node_for("--no-sensed")
    pose = Pose(t=1.0, x=1.0, y=4.0, theta=0.0)
    off.on_goal(Goal(t=1.0, place="kitchen"), pose)
    assert not off.on_obstacles(Obstacles(t=2.0, points=tuple(box(3.0, 4.0, 0.15))))
    assert off.planner.sensed_cells == 0
