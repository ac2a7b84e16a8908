"""CARMEN-style navigator: DP exactness, planning, follower, closed-loop runs."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest

from components.baseline.navigator import (
    ConventionalPlanner,
    NavEventKind,
    Navigator,
    NavigatorConfig,
    RobotConfig,
    TrajectoryFollower,
    cost_to_goal,
    extract_path,
)
from components.grid import OccupancyGrid
from components.planner.astar import astar

RES = 0.05
RADIUS = 0.26  # the simulated robot's body radius [m]


def dijkstra(cost: np.ndarray, goal: tuple[int, int]) -> np.ndarray:
    """Independent reference: heap Dijkstra from the goal; a move out of a cell costs its
    cost times 1 or sqrt(2)."""
    ny, nx = cost.shape
    dist = np.full((ny, nx), np.inf)
    gx, gy = goal
    dist[gy, gx] = 0.0
    heap = [(0.0, gx, gy)]
    while heap:
        d, x, y = heapq.heappop(heap)
        if d > dist[y, x]:
            continue
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                px, py = x + dx, y + dy
                if (dx or dy) and 0 <= px < nx and 0 <= py < ny and np.isfinite(cost[py, px]):
                    nd = d + cost[py, px] * (math.sqrt(2.0) if dx and dy else 1.0)
                    if nd < dist[py, px]:
                        dist[py, px] = nd
                        heapq.heappush(heap, (nd, px, py))
    return dist


@pytest.mark.parametrize("seed", range(12))
def test_dp_field_is_exact_shortest_path_cost(seed: int) -> None:
    rng = np.random.default_rng(seed)
    ny, nx = (int(v) for v in rng.integers(2, 28, 2))
    cost = rng.uniform(0.1, 0.5, (ny, nx))
    cost[rng.random((ny, nx)) < 0.25] = np.inf
    goal = (int(rng.integers(nx)), int(rng.integers(ny)))
    field = cost_to_goal(cost, goal)
    ref_cost = cost.copy()
    ref_cost[goal[1], goal[0]] = 1.0  # the goal is a source even if its cell is blocked
    ref = dijkstra(ref_cost, goal)
    assert np.array_equal(np.isfinite(field), np.isfinite(ref))
    fin = np.isfinite(ref)
    assert np.allclose(field[fin], ref[fin], rtol=1e-9, atol=1e-6)


def step_length(a: tuple[int, int], b: tuple[int, int]) -> float:
    """Length [cells] of one 8-connected step between neighbouring cells a and b."""
    return math.sqrt(2.0) if a[0] != b[0] and a[1] != b[1] else 1.0


def cuts_a_corner(blocked: np.ndarray, a: tuple[int, int], b: tuple[int, int]) -> bool:
    """True if the step a -> b is diagonal and passes a blocked cell at a corner.

    A* (components/planner/astar.py) refuses such a step; the DP (cost_to_goal) takes it.
    """
    return a[0] != b[0] and a[1] != b[1] and bool(blocked[a[1], b[0]] or blocked[b[1], a[0]])


def optimal_without_corner_cuts(
    field: np.ndarray, blocked: np.ndarray, start: tuple[int, int]
) -> bool:
    """True if some optimal path of the DP field from ``start`` cuts no corner.

    Searches the steps that are tight in the field (``field[a] == step + field[b]``, unit
    cell costs) and that A* would also take.
    """
    ny, nx = field.shape
    seen = {start}
    todo = [start]
    while todo:
        x, y = todo.pop()
        if field[y, x] == 0.0:
            return True
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                q = (x + dx, y + dy)
                if (
                    not (dx or dy)
                    or not (0 <= q[0] < nx and 0 <= q[1] < ny)
                    or q in seen
                    or blocked[q[1], q[0]]
                ):
                    continue
                tight = abs(field[y, x] - step_length((x, y), q) - field[q[1], q[0]]) < 1e-9
                if tight and not cuts_a_corner(blocked, (x, y), q):
                    seen.add(q)
                    todo.append(q)
    return False


# The two searches are comparable up to one difference, checked here rather than hidden:
# both are 8-connected with steps of 1 and sqrt(2) (the DP's "a move out of a cell costs
# its cost times 1 or sqrt(2)", every free cell costing 1), but A* refuses a diagonal step
# when either cell it cuts past is blocked, and the DP takes it. So the DP's graph is A*'s
# plus the corner-cutting steps, at the same step costs, and for every start:
# DP == A* exactly if some optimal DP path cuts no corner (it is then an A* path), and
# DP < A* (or A* finds no path) otherwise.
@pytest.mark.parametrize("seed", range(12))
def test_dp_field_equals_astar_cost_unless_every_optimal_path_cuts_a_corner(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    ny, nx = (int(v) for v in rng.integers(3, 24, 2))
    blocked = rng.random((ny, nx)) < 0.1
    free = np.argwhere(~blocked)  # rows of (iy, ix)
    gy, gx = (int(v) for v in free[rng.integers(len(free))])
    cost = np.where(blocked, np.inf, 1.0)
    field = cost_to_goal(cost, (gx, gy))
    picks = free[rng.choice(len(free), size=min(20, len(free)), replace=False)]
    exact = cut = 0
    for sy, sx in ((int(a), int(b)) for a, b in picks):
        res = astar(blocked, (sx, sy), (gx, gy))
        dp = float(field[sy, sx])
        if res.found:
            steps = zip(res.cells[:-1], res.cells[1:], strict=True)
            assert res.cost == pytest.approx(sum(step_length(a, b) for a, b in steps), abs=1e-9)
        if not math.isfinite(dp):
            assert not res.found  # A*'s steps are a subset of the DP's
            continue
        if optimal_without_corner_cuts(field, blocked, (sx, sy)):
            assert res.found, f"start {(sx, sy)}: A* found no path"
            assert dp == pytest.approx(res.cost, rel=0, abs=1e-9)
            exact += 1
        else:
            assert res.cost > dp + 1e-9, f"start {(sx, sy)}: A* {res.cost} vs DP {dp}"
            cut += 1
    assert exact > 0, f"no start compared exactly ({cut} cut a corner)"


def test_dp_cuts_a_blocked_corner_that_astar_goes_around() -> None:
    # One blocked cell at (1, 0): the DP steps diagonally past its corner, A* goes around.
    blocked = np.array([[False, True], [False, False]])
    field = cost_to_goal(np.where(blocked, np.inf, 1.0), (1, 1))
    assert field[0, 0] == pytest.approx(math.sqrt(2.0))
    assert astar(blocked, (0, 0), (1, 1)).cost == pytest.approx(2.0)
    # Without the blocked cell the two agree.
    open_grid = np.zeros((2, 2), dtype=bool)
    assert cost_to_goal(np.ones((2, 2)), (1, 1))[0, 0] == pytest.approx(
        astar(open_grid, (0, 0), (1, 1)).cost
    )


def test_dp_field_on_a_planner_cost_map_and_hill_climb() -> None:
    grid = OccupancyGrid.from_polygons(
        (0, 0, 3, 2), [((1.4, 0.0), (1.6, 0.0), (1.6, 1.4), (1.4, 1.4))], resolution=0.1
    )
    planner = ConventionalPlanner(
        occupied=grid.occupied,
        resolution=0.1,
        origin=grid.origin,
        config=NavigatorConfig(robot_width=0.2),
    )
    cost = planner.cost
    assert np.isinf(cost[5, 15]) and cost.min() == pytest.approx(0.1)
    goal = (25, 5)
    field = cost_to_goal(cost, goal)
    ref = dijkstra(cost, goal)
    fin = np.isfinite(ref)
    assert np.allclose(field[fin], ref[fin], atol=1e-6)
    cells = extract_path(field, cost, (5, 5))
    assert cells[0] == (5, 5) and cells[-1] == goal
    # Steepest descent follows an optimal path: its cost equals the field at the start.
    total = sum(
        cost[y, x] * (math.sqrt(2) if (x - qx) and (y - qy) else 1.0)
        for (x, y), (qx, qy) in zip(cells[:-1], cells[1:], strict=True)
    )
    assert total == pytest.approx(field[5, 5], abs=1e-6)
    assert all(np.isfinite(cost[y, x]) for x, y in cells)
    assert max(y for _, y in cells) >= 15  # it goes over the wall's free end


def test_configs_round_trip_and_carmen_defaults() -> None:
    n = NavigatorConfig()
    assert NavigatorConfig.from_dict(n.to_dict()) == n
    assert (n.goal_size, n.waypoint_tolerance, n.replan_frequency, n.map_update_radius) == (
        0.4,
        0.3,
        5.0,
        3.0,
    )
    r = RobotConfig(max_t_vel=0.2)
    assert RobotConfig.from_dict(r.to_dict()) == r
    assert RobotConfig().collision_avoidance_frequency == 10.0
    with pytest.raises(ValueError, match="nope"):
        NavigatorConfig.from_dict({"nope": 1})
    with pytest.raises(ValueError, match="goal_size"):
        NavigatorConfig(goal_size=0)


def test_plan_goes_around_an_obstacle_added_by_the_laser() -> None:
    grid = OccupancyGrid.from_polygons((-1, -2, 4.5, 2), [], resolution=RES)
    planner = ConventionalPlanner(occupied=grid.occupied, resolution=RES, origin=grid.origin)
    straight = planner.plan((0.0, 0.0, 0.0), (3.0, 0.0))
    assert len(straight) == 2  # smoothing leaves the straight line
    # A scan seeing a box face at x = 1.5, |y| <= 0.25 (unknown to the map).
    angles = np.linspace(-math.pi / 2, math.pi / 2, 181)
    ranges = np.full(181, 8.0)
    for i, a in enumerate(angles):
        if abs(a) < 0.4:
            hit = 1.5 / math.cos(a)
            if abs(hit * math.sin(a)) <= 0.25:
                ranges[i] = hit
    added = planner.update_map((0.0, 0.0, 0.0), ranges, angles, 8.0)
    assert added > 0
    around = planner.plan((0.0, 0.0, 0.0), (3.0, 0.0))
    assert len(around) > 2
    assert max(abs(y) for _, y in around) > 0.25 + RADIUS
    # Hits beyond map_update_radius are not added.
    far = ConventionalPlanner(
        occupied=grid.occupied,
        resolution=RES,
        origin=grid.origin,
        config=NavigatorConfig(map_update_radius=1.0),
    )
    assert far.update_map((0.0, 0.0, 0.0), ranges, angles, 8.0) == 0


def test_unreachable_goal_plans_to_nearest_free_point() -> None:
    box = ((2.0, -1.0), (3.0, -1.0), (3.0, 1.0), (2.0, 1.0))
    grid = OccupancyGrid.from_polygons((-1, -2, 4.5, 2), [box], resolution=RES)
    planner = ConventionalPlanner(occupied=grid.occupied, resolution=RES, origin=grid.origin)
    path = planner.plan((0.0, 0.0, 0.0), (2.3, 0.0))
    assert path and not planner.goal_accessible
    # The reachable cell nearest the goal: just outside the inflated box, in front of it.
    assert 1.6 < path[-1][0] < 2.0 and abs(path[-1][1]) < 0.1


def test_follower_collision_stop_and_turn_in_place() -> None:
    f = TrajectoryFollower(config=RobotConfig(), max_speed=0.2)
    wall = np.array([[0.26 + 0.2 - 0.02, 0.0]])  # just inside min_approach_dist
    assert f.safe_speed(wall) == 0.0
    v, w = f.command(0.0, (0.0, 0.0, 0.0), (2.0, 0.0), 2.0, wall)
    assert v == 0.0
    side = np.array([[0.5, 0.26 + 0.2 + 0.05]])  # beside the swept corridor: no stop
    assert f.safe_speed(side) == math.inf
    f.reset()
    v, w = f.command(0.0, (0.0, 0.0, 0.0), (-1.0, 0.1), 1.0, None)  # goal behind
    assert v == 0.0 and w > 0.0
    f.reset()
    for k in range(10):
        v, w = f.command(0.1 * k, (0.0, 0.0, 0.0), (2.0, 0.0), 2.0, None)
    assert v == pytest.approx(0.2) and abs(w) < 1e-9


# ----------------------------------------------------------------------- closed loop
def cast(occ: np.ndarray, origin, res: float, pose, angles: np.ndarray, rmax: float):
    x, y, th = pose
    steps = np.arange(0.0, rmax, res / 4.0)
    ang = th + angles[:, None]
    ix = np.floor((x + steps * np.cos(ang) - origin[0]) / res).astype(int)
    iy = np.floor((y + steps * np.sin(ang) - origin[1]) / res).astype(int)
    ny, nx = occ.shape
    inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
    hit = np.where(inside, occ[np.clip(iy, 0, ny - 1), np.clip(ix, 0, nx - 1)], True)
    return np.where(hit.any(axis=1), steps[np.argmax(hit, axis=1)], rmax)


def point_polygon_distance(p, poly) -> float:
    px, py = p
    best = math.inf
    for (ax, ay), (bx, by) in zip(poly, poly[1:] + poly[:1], strict=True):
        dx, dy = bx - ax, by - ay
        t = max(0.0, min(1.0, ((px - ax) * dx + (py - ay) * dy) / (dx * dx + dy * dy)))
        best = min(best, math.hypot(px - ax - t * dx, py - ay - t * dy))
    return best


def run_closed_loop(bounds, known, unknown, start, goals, *, speed=0.2, t_max=120.0):
    """Kinematic unicycle + CARMEN-style navigator/follower on true pose, laser at 10 Hz."""
    truth_grid = OccupancyGrid.from_polygons(bounds, known + unknown, resolution=RES)
    map_grid = OccupancyGrid.from_polygons(bounds, known, resolution=RES)
    planner = ConventionalPlanner(
        occupied=map_grid.occupied, resolution=RES, origin=map_grid.origin
    )
    nav = Navigator(planner=planner)
    follower = TrajectoryFollower(max_speed=speed)
    nav.set_goals(goals, 0.0)
    angles = np.linspace(-math.pi / 2, math.pi / 2, 181)
    pose = list(start)
    dt = 0.1
    t = 0.0
    events = []
    trace = [tuple(pose)]
    while t < t_max and not nav.done:
        ranges = cast(truth_grid.occupied, truth_grid.origin, RES, pose, angles, 8.0)
        nav.on_scan(t, tuple(pose), ranges, angles, 8.0)
        events += nav.progress(t, tuple(pose))
        if nav.done:
            break
        wp = nav.waypoint(tuple(pose))
        hits = ranges < 8.0
        pts = np.stack(
            [ranges[hits] * np.cos(angles[hits]), ranges[hits] * np.sin(angles[hits])], axis=1
        )
        v, w = follower.command(t, tuple(pose), wp, math.dist(nav.goal, pose[:2]), pts)
        pose[0] += v * dt * math.cos(pose[2] + w * dt / 2)
        pose[1] += v * dt * math.sin(pose[2] + w * dt / 2)
        pose[2] += w * dt
        t += dt
        trace.append(tuple(pose))
    return events, trace, t, nav


def test_closed_loop_square_points_in_order() -> None:
    goals = [(1.5, 0.0), (1.5, 1.5), (0.0, 1.5), (0.0, 0.0)]
    events, trace, t, nav = run_closed_loop((-1.5, -1.5, 3.0, 3.0), [], [], (0.0, 0.0, 0.0), goals)
    kinds = [(e.kind, e.index) for e in events]
    assert kinds == [
        (NavEventKind.REACHED, 0),
        (NavEventKind.REACHED, 1),
        (NavEventKind.REACHED, 2),
        (NavEventKind.REACHED, 3),
        (NavEventKind.DONE, None),
    ]
    for e in events[:-1]:
        assert math.dist(trace[round(e.t / 0.1)][:2], goals[e.index]) < 0.4 + 1e-9
    dist = sum(math.dist(a[:2], b[:2]) for a, b in zip(trace[:-1], trace[1:], strict=True))
    assert 4.0 < dist < 7.5 and t < 60.0
    assert nav.replans >= 5


def test_closed_loop_goes_around_unknown_box() -> None:
    """§5.3 obstruct: a 3 m straight run, an unknown box centred on it 1.5 m ahead."""
    box = [(1.5, -0.25), (2.0, -0.25), (2.0, 0.25), (1.5, 0.25)]
    events, trace, t, nav = run_closed_loop(
        (-1.0, -2.0, 4.5, 2.0), [], [box], (0.0, 0.0, 0.0), [(3.0, 0.0)]
    )
    assert [e.kind for e in events] == [NavEventKind.REACHED, NavEventKind.DONE]
    clearance = min(point_polygon_distance(p[:2], box) for p in trace)
    assert clearance > RADIUS, f"robot body entered the box (clearance {clearance:.3f} m)"
    assert max(abs(p[1]) for p in trace) > 0.25 + RADIUS  # it went around, not through
