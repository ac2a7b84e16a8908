"""A* against a plain Dijkstra, and the grid planner's plans, places and errors."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest

from components.grid import OccupancyGrid
from components.planner.astar import SQRT2, astar, octile
from components.planner.core import (
    GoalInObstacle,
    GoalOutsideMap,
    GridPlanner,
    PlanError,
    PlannerConfig,
    PlannerConfigError,
    StartBlocked,
    UnknownPlace,
    Unreachable,
    thin_cells,
)


def dijkstra(blocked: np.ndarray, start, goal, extra: np.ndarray | None = None) -> float:
    """Reference: plain Dijkstra, same moves and corner rule, no heuristic; a move into a
    cell costs its length times 1 + ``extra`` of that cell."""
    ny, nx = blocked.shape

    def free(x, y):
        return 0 <= x < nx and 0 <= y < ny and not blocked[y, x]

    dist = {start: 0.0}
    heap = [(0.0, start)]
    done = set()
    while heap:
        d, (x, y) = heapq.heappop(heap)
        if (x, y) in done:
            continue
        done.add((x, y))
        if (x, y) == goal:
            return d
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                if dx == dy == 0 or not free(x + dx, y + dy):
                    continue
                if dx and dy and not (free(x + dx, y) and free(x, y + dy)):
                    continue
                q = (x + dx, y + dy)
                mul = 1.0 if extra is None else 1.0 + extra[q[1], q[0]]
                nd = d + (SQRT2 if dx and dy else 1.0) * mul
                if nd < dist.get(q, math.inf):
                    dist[q] = nd
                    heapq.heappush(heap, (nd, q))
    return math.inf


@pytest.mark.parametrize("seed", range(20))
def test_astar_with_extra_costs_equals_the_weighted_dijkstra(seed):
    rng = np.random.default_rng(100 + seed)
    ny, nx = rng.integers(3, 25, size=2)
    blocked = rng.random((ny, nx)) < rng.uniform(0.05, 0.35)
    extra = rng.uniform(0.0, 3.0, size=(ny, nx)) * (rng.random((ny, nx)) < 0.5)
    free = np.argwhere(~blocked)
    if len(free) < 2:
        pytest.skip("degenerate grid")
    (sy, sx), (gy, gx) = free[rng.choice(len(free), 2, replace=False)]
    start, goal = (int(sx), int(sy)), (int(gx), int(gy))
    ref = dijkstra(blocked, start, goal, extra)
    res = astar(blocked, start, goal, extra)
    if math.isinf(ref):
        assert not res.found
        return
    weighted = sum(
        math.hypot(b[0] - a[0], b[1] - a[1]) * (1.0 + extra[b[1], b[0]])
        for a, b in zip(res.cells, res.cells[1:], strict=False)
    )
    assert res.cost == pytest.approx(ref) and weighted == pytest.approx(ref)


def path_cost(cells) -> float:
    return sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(cells, cells[1:], strict=False))


@pytest.mark.parametrize("seed", range(40))
def test_astar_cost_equals_dijkstra_on_random_grids(seed):
    rng = np.random.default_rng(seed)
    ny, nx = rng.integers(3, 25, size=2)
    blocked = rng.random((ny, nx)) < rng.uniform(0.1, 0.45)
    free = np.argwhere(~blocked)
    if len(free) < 2:
        pytest.skip("degenerate grid")
    (sy, sx), (gy, gx) = free[rng.choice(len(free), 2, replace=False)]
    start, goal = (int(sx), int(sy)), (int(gx), int(gy))
    ref = dijkstra(blocked, start, goal)
    res = astar(blocked, start, goal)
    if math.isinf(ref):
        assert not res.found and math.isinf(res.cost)
        return
    assert res.found
    assert res.cost == pytest.approx(ref)
    cells = res.cells
    assert cells[0] == start and cells[-1] == goal
    assert path_cost(cells) == pytest.approx(ref)
    for (ax, ay), (bx, by) in zip(cells, cells[1:], strict=False):
        assert max(abs(bx - ax), abs(by - ay)) == 1  # 8-connected steps
        assert not blocked[by, bx]
        if ax != bx and ay != by:  # no corner cutting
            assert not blocked[ay, bx] and not blocked[by, ax]


def test_astar_open_grid_cost_is_octile():
    blocked = np.zeros((30, 40), dtype=bool)
    res = astar(blocked, (1, 2), (35, 20))
    assert res.cost == pytest.approx(octile((1, 2), (35, 20)))


def test_astar_reports_unreachable_and_blocked_goal():
    blocked = np.zeros((10, 10), dtype=bool)
    blocked[:, 5] = True
    assert not astar(blocked, (1, 1), (8, 8)).found
    assert not astar(blocked, (1, 1), (5, 3)).found  # goal blocked
    assert not astar(blocked, (1, 1), (20, 3)).found  # goal outside


def test_astar_may_leave_a_blocked_start():
    blocked = np.zeros((5, 5), dtype=bool)
    blocked[2, 2] = True
    res = astar(blocked, (2, 2), (4, 4))
    assert res.found and res.cells[0] == (2, 2)


def test_thin_cells_keeps_turns_and_spacing():
    cells = [(i, 0) for i in range(6)] + [(5, j) for j in range(1, 4)]
    assert thin_cells(cells) == [(0, 0), (5, 0), (5, 3)]
    assert thin_cells(cells, max_gap=2) == [(0, 0), (2, 0), (4, 0), (5, 0), (5, 2), (5, 3)]


# ------------------------------------------------------------------ the planner

ROOM = {
    "bounds": (0.0, 0.0, 6.0, 4.0),
    "obstacles": [
        # a wall across the middle with a door (gap) near the top
        {"polygon": [(2.9, 0.0), (3.1, 0.0), (3.1, 2.8), (2.9, 2.8)], "known": True},
        # a box the map does not know (§5.3)
        {"polygon": [(1.0, 1.0), (1.6, 1.0), (1.6, 1.6), (1.0, 1.6)], "known": False},
    ],
    "places": {"kitchen": (5.0, 1.0), "door-1": (3.0, 3.4), "hall": (1.0, 3.0)},
}


def clearance(x: float, y: float) -> float:
    """Distance [m] from (x, y) to the known wall and the bounds."""
    wx = min(max(x, 2.9), 3.1)
    wy = min(max(y, 0.0), 2.8)
    wall = math.hypot(x - wx, y - wy)
    return min(wall, x, 6.0 - x, y, 4.0 - y)


def dense(points, start, step=0.02):
    pts = [start, *points]
    for a, b in zip(pts, pts[1:], strict=False):
        n = max(1, int(math.hypot(b[0] - a[0], b[1] - a[1]) / step))
        for k in range(n + 1):
            yield a[0] + (b[0] - a[0]) * k / n, a[1] + (b[1] - a[1]) * k / n


def test_planner_goes_through_the_door_and_keeps_clear_of_walls():
    planner = GridPlanner(world=ROOM, config=PlannerConfig(resolution=0.05, inflate=0.26))
    res = planner.plan((1.0, 0.5), "kitchen")
    assert res.points[-1] == (5.0, 1.0)
    assert not res.start_snapped
    # Every cell of the path is free on the inflated grid, so its centre clears by > 0.26 m.
    for ix, iy in res.cells:
        assert not planner.grid.occupied[iy, ix]
        assert clearance(*planner.grid.cell_to_world(ix, iy)) > 0.26
    # The path goes over the wall's end (y > 2.8 + 0.26) to get through the door.
    assert max(p[1] for p in res.points) > 3.06
    # The straight segments between thinned points stay clear of the wall too.
    assert min(clearance(x, y) for x, y in dense(res.points[:-1], res.start)) > 0.2
    # Its length is at least the geodesic around the wall end.
    assert res.cost >= math.hypot(2.0, 2.56) + math.hypot(2.0, 2.06) - 0.1


def test_planner_ignores_unknown_obstacles_unless_asked():
    plain = GridPlanner(world=ROOM, config=PlannerConfig(resolution=0.05))
    assert not plain.grid.occupied[plain.grid.world_to_cell(1.3, 1.3)[::-1]]
    full = GridPlanner(world=ROOM, config=PlannerConfig(resolution=0.05, include_unknown=True))
    assert full.grid.occupied[full.grid.world_to_cell(1.3, 1.3)[::-1]]


def test_planner_resolves_named_places_and_coordinates():
    planner = GridPlanner(world=ROOM)
    assert planner.resolve("door-1") == (3.0, 3.4)
    assert planner.resolve((2.0, 1.5)) == (2.0, 1.5)
    with pytest.raises(UnknownPlace, match="kitchn.*door-1, hall, kitchen"):
        planner.resolve("kitchn")
    res = planner.plan((1.0, 3.0), "door-1")
    assert res.points[-1] == (3.0, 3.4)


def test_planner_errors_are_typed_with_reasons():
    planner = GridPlanner(world=ROOM)
    with pytest.raises(GoalOutsideMap) as exc:
        planner.plan((1.0, 1.0), (7.0, 1.0))
    assert exc.value.reason == "outside_map"
    with pytest.raises(GoalInObstacle, match="inside an obstacle"):
        planner.plan((1.0, 1.0), (3.0, 1.0))
    with pytest.raises(GoalInObstacle, match="within the robot radius"):
        planner.plan((1.0, 1.0), (3.3, 1.0))
    with pytest.raises(StartBlocked, match="outside the map"):
        planner.plan((-1.0, 1.0), "kitchen")
    with pytest.raises(StartBlocked, match="no free cell"):
        GridPlanner(world=ROOM, config=PlannerConfig(start_snap=0.0)).plan((0.1, 0.1), "hall")
    closed = {
        **ROOM,
        "obstacles": [{"polygon": [(2.9, 0.0), (3.1, 0.0), (3.1, 4.0), (2.9, 4.0)], "known": True}],
    }
    with pytest.raises(Unreachable) as exc:
        GridPlanner(world=closed).plan((1.0, 1.0), "kitchen")
    assert isinstance(exc.value, PlanError) and exc.value.reason == "unreachable"


def test_planner_snaps_a_start_near_a_wall_out_of_the_inflation():
    planner = GridPlanner(world=ROOM)
    res = planner.plan((0.1, 0.1), "hall")  # within the robot radius of two walls
    assert res.start_snapped
    assert clearance(*res.start) > 0.26
    assert clearance(*res.points[0]) > 0.26


def test_plan_without_thinning_sends_every_cell_but_the_start():
    planner = GridPlanner(
        world=ROOM, config=PlannerConfig(thin=False, skip_near=0.0, clearance_weight=0.0)
    )
    res = planner.plan((1.0, 0.5), (2.0, 0.5))
    assert len(res.points) == len(res.cells) - 1
    assert res.cost == pytest.approx(1.0)


def test_plan_leaves_out_points_next_to_the_robot():
    planner = GridPlanner(
        world=ROOM, config=PlannerConfig(thin=False, skip_near=0.3, clearance_weight=0.0)
    )
    res = planner.plan((1.0, 0.5), (2.0, 0.5))
    assert all(math.dist(p, (1.0, 0.5)) >= 0.3 for p in res.points)
    assert len(res.points) == len(res.cells) - 3 and res.points[-1] == (2.0, 0.5)


def test_fixed_plan_validates_points():
    planner = GridPlanner(world=ROOM)
    assert planner.fixed_plan([(0.5, 0.5), [1, 2]]) == ((0.5, 0.5), (1.0, 2.0))
    with pytest.raises(GoalOutsideMap, match="point 1"):
        planner.fixed_plan([(0.5, 0.5), (9.0, 0.0)])
    with pytest.raises(GoalOutsideMap):
        planner.fixed_plan([])


def test_planner_config_round_trips_and_names_fields():
    cfg = PlannerConfig(resolution=0.05, speed=0.2, thin=False)
    assert PlannerConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(PlannerConfigError, match="resolution"):
        PlannerConfig(resolution=0)
    with pytest.raises(PlannerConfigError, match="speed"):
        PlannerConfig(speed=-1.0)
    with pytest.raises(PlannerConfigError, match="bogus"):
        PlannerConfig.from_dict({"bogus": 1})


def test_grid_from_plain_pair_and_world_like_object():
    class World:
        bounds = (0.0, 0.0, 2.0, 2.0)
        polygons = (((0.5, 0.5), (1.0, 0.5), (1.0, 1.0), (0.5, 1.0)),)

    a = OccupancyGrid.from_world(World(), resolution=0.1)
    b = OccupancyGrid.from_world((World.bounds, World.polygons), resolution=0.1)
    assert np.array_equal(a.occupied, b.occupied)
    assert a.occupied.sum() == 25


CORRIDOR = {
    "bounds": (0.0, 0.0, 8.0, 3.0),
    "obstacles": [
        # a box on the straight line, nearer the bottom wall: the short way round is the
        # narrow gap below it, the roomy way the wide gap above
        {"polygon": [(3.5, 0.95), (4.5, 0.95), (4.5, 1.6), (3.5, 1.6)], "known": True},
    ],
}


def _min_clearance(planner: GridPlanner, res) -> float:
    """Smallest distance [m] of the plan's cells to the inflated map's blocked cells."""
    occ = planner.grid.occupied
    bys, bxs = np.nonzero(occ)
    r = planner.config.resolution
    return min(float(np.min(np.hypot(bxs - ix, bys - iy))) * r for ix, iy in res.cells[1:-1])


def test_the_clearance_cost_keeps_plans_off_obstacles_where_there_is_room():
    def plan(weight: float):
        cfg = PlannerConfig(inflate=0.36, clearance_weight=weight)
        p = GridPlanner(world=CORRIDOR, config=cfg)
        return p, p.plan((1.0, 1.2), (7.0, 1.2))

    short_planner, short = plan(0.0)
    clear_planner, clear = plan(2.0)
    # the shortest plan grazes the inflation; the default keeps a band of free space
    assert _min_clearance(short_planner, short) <= 0.11
    assert _min_clearance(clear_planner, clear) >= 0.2
    assert clear.cost >= short.cost  # cost is still the length [m] of the plan
    assert clear.cost < 1.2 * short.cost
    # the passage is still taken when it is the only way: close the wide gap
    closed = dict(CORRIDOR)
    closed["obstacles"] = [
        *CORRIDOR["obstacles"],
        {"polygon": [(3.5, 1.6), (4.5, 1.6), (4.5, 3.0), (3.5, 3.0)], "known": True},
    ]
    p = GridPlanner(world=closed, config=PlannerConfig(inflate=0.36))
    res = p.plan((1.0, 1.2), (7.0, 1.2))
    passing = [y for x, y in res.points if 3.4 <= x <= 4.6]
    assert passing and max(passing) < 0.95  # through the gap below the box


def test_the_clearance_cost_grid_falls_off_across_the_band():
    cfg = PlannerConfig(resolution=0.1, inflate=0.0, clearance_band=0.4, clearance_weight=2.0)
    world = {"bounds": (0.0, 0.0, 2.0, 1.0), "obstacles": []}
    p = GridPlanner(world=world, config=cfg)
    occ = np.zeros((10, 20), dtype=bool)
    occ[:, 0] = True
    extra = p.clearance_cost(occ)
    assert extra is not None
    row = extra[5]
    assert row[0] == 0.0  # blocked cells pay nothing: they are never entered
    assert list(row[1:6]) == pytest.approx([2.0, 1.5, 1.0, 0.5, 0.0])
    assert np.all(row[6:] == 0.0)
    assert (
        GridPlanner(world=world, config=PlannerConfig(clearance_weight=0.0)).clearance_cost(occ)
        is None
    )
    with pytest.raises(PlannerConfigError, match="clearance_band"):
        PlannerConfig(clearance_band=-1.0)


def _polyline(start, points):
    pts = [start, *points]
    return sum(math.dist(a, b) for a, b in zip(pts, pts[1:], strict=False))


def test_smoothing_pulls_an_open_plan_straight_and_keeps_the_spacing():
    world = {"bounds": (0.0, 0.0, 8.0, 5.0), "obstacles": []}
    start, goal = (1.0, 1.0), (7.0, 3.5)
    smooth = GridPlanner(world=world, config=PlannerConfig()).plan(start, goal)
    zigzag = GridPlanner(world=world, config=PlannerConfig(smooth=False)).plan(start, goal)
    straight = math.dist(start, goal)
    assert _polyline(start, smooth.points) == pytest.approx(straight, abs=0.1)
    assert _polyline(start, zigzag.points) > straight + 0.3  # the 45-degree zig-zag
    pts = [start, *smooth.points]
    assert all(math.dist(a, b) <= 1.0 + 1e-9 for a, b in zip(pts, pts[1:], strict=False))
    # every point lies on the line (to within the start cell's offset)
    for x, y in smooth.points:
        across = abs((goal[0] - start[0]) * (y - start[1]) - (goal[1] - start[1]) * (x - start[0]))
        assert across / straight < 0.1


def test_smoothing_never_cuts_closer_to_an_obstacle_than_the_grid_path():
    cfg = PlannerConfig(inflate=0.36)
    planner = GridPlanner(world=CORRIDOR, config=cfg)
    res = planner.plan((1.0, 1.2), (7.0, 1.2))
    raw = planner.raw.occupied
    bys, bxs = np.nonzero(raw)
    ox, oy = planner.grid.cell_to_world(bxs, bys)

    def clearance_at(x, y):
        return float(np.min(np.hypot(ox - x, oy - y)))

    grid_path = [planner.grid.cell_to_world(ix, iy) for ix, iy in res.cells[1:-1]]
    worst_grid = min(clearance_at(x, y) for x, y in grid_path)
    pts = [planner.grid.cell_to_world(*res.cells[0]), *res.points]
    for (ax, ay), (bx, by) in zip(pts, pts[1:], strict=False):
        for m in range(21):
            x, y = ax + (bx - ax) * m / 20, ay + (by - ay) * m / 20
            assert clearance_at(x, y) >= worst_grid - planner.config.resolution
    assert len(res.points) < len(grid_path)


def test_smoothing_pulls_straight_a_path_that_leaves_along_the_bands_staircase_edge():
    # A* leaves the box's corner by diagonal moves through free cells whose corners touch
    # the clearance band; the straight line to the goal runs clear of the band, so the plan
    # must take it (seed 9 of the clutter worlds, where the robot followed the staircase).
    (cx, cy), (hw, hh), a = (4.136, 3.925), (1.483 / 2, 1.028 / 2), 2.327
    c, s = math.cos(a), math.sin(a)
    box = [
        (cx + c * u - s * v, cy + s * u + c * v)
        for u, v in ((-hw, -hh), (hw, -hh), (hw, hh), (-hw, hh))
    ]
    world = {"bounds": (0.0, 0.0, 11.351, 6.147), "obstacles": [{"polygon": box}]}
    start, goal = (4.45, 2.25), (9.978, 4.962)
    res = GridPlanner(world=world, config=PlannerConfig(inflate=0.36)).plan(start, goal)
    straight = math.dist(start, goal)
    for x, y in res.points:
        across = abs((goal[0] - start[0]) * (y - start[1]) - (goal[1] - start[1]) * (x - start[0]))
        assert across / straight < 0.1
    assert len(res.points) <= math.ceil(straight / PlannerConfig().max_spacing) + 1


def _box(center, size, angle):
    (cx, cy), (hw, hh) = center, (size[0] / 2, size[1] / 2)
    c, s = math.cos(angle), math.sin(angle)
    return [
        (cx + c * u - s * v, cy + s * u + c * v)
        for u, v in ((-hw, -hh), (hw, -hh), (hw, hh), (-hw, hh))
    ]


def test_smoothing_bends_where_the_shortest_chain_does_not_where_the_first_segment_ends():
    # Clutter seed 0: the grid path leaves a tilted box diagonally, then runs straight up
    # to the goal. The farthest cell seen from the start is the diagonal's end, so a greedy
    # pull kept an L there; one bend part-way along the diagonal is 0.1 m shorter.
    box = _box((6.446, 2.586), (1.186, 0.92), 2.267)
    world = {"bounds": (0.0, 0.0, 10.185, 6.079), "obstacles": [{"polygon": box}]}
    start, goal = (7.35, 1.55), (8.734, 4.888)
    planner = GridPlanner(world=world, config=PlannerConfig(inflate=0.36))
    res = planner.plan(start, goal)
    length = _polyline(start, res.points)
    # the L through the diagonal's end (8.75, 2.95) that the greedy pull kept
    assert length < math.dist(start, (8.75, 2.95)) + math.dist((8.75, 2.95), goal) - 0.1
    # and it is still no closer to the box than the clearance band allows
    occ = planner.grid.occupied
    extra = planner.clearance_cost(occ)
    pts = [start, *res.points]
    for (ax, ay), (bx, by) in zip(pts, pts[1:], strict=False):
        for m in range(41):
            ix, iy = planner.grid.world_to_cell(ax + (bx - ax) * m / 40, ay + (by - ay) * m / 40)
            assert not occ[iy, ix] and extra[iy, ix] < 0.5 * PlannerConfig().clearance_weight


def test_smoothing_is_never_longer_than_a_greedy_pull_over_the_same_cells():
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(15):
        obstacles = [
            {"polygon": _box(rng.uniform((1, 1), (9, 5)), rng.uniform(0.3, 1.2, 2), a)}
            for a in rng.uniform(0, 3, int(rng.integers(2, 7)))
        ]
        world = {"bounds": (0.0, 0.0, 10.0, 6.0), "obstacles": obstacles}
        planner = GridPlanner(world=world, config=PlannerConfig(inflate=0.36))
        try:
            res = planner.plan((0.5, 0.5), (9.5, 5.5))
        except PlanError:
            continue
        cells, occ = list(res.cells), planner.grid.occupied
        extra = planner.clearance_cost(occ)
        kept, i = [0], 0  # the greedy reference: the farthest cell seen, walking forward
        while i < len(cells) - 1:
            j = best = i + 1
            while j + 1 < len(cells):
                j += 1
                worst = max(float(extra[y, x]) for x, y in cells[i + 1 : j + 1])
                if not planner._sees(cells[i], cells[j], occ, extra, worst):
                    break
                best = j
            kept.append(best)
            i = best
        greedy = sum(math.dist(cells[a], cells[b]) for a, b in zip(kept, kept[1:], strict=False))
        pts = planner._smoothed(cells, occ, extra)
        smooth = _polyline(pts[0], pts[1:]) / planner.config.resolution
        assert pts[-1] == planner.grid.cell_to_world(*cells[-1])
        assert smooth <= greedy + 1e-6
        checked += 1
    assert checked >= 10
