"""The unknown-clutter world generator (experiments/worlds.py): deterministic, valid,
solvable, cluttered where the planner's route goes."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from components.grid import OccupancyGrid
from components.planner.core import GridPlanner, PlannerConfig
from experiments import worlds
from experiments.clutter import load_seeds
from sim.scenario import Scenario, box_polygon, load_scenario

SEEDS = load_seeds()
RADIUS = 0.26


def _config(full: bool) -> PlannerConfig:
    # the planner process's grid: 0.1 m cells, robot radius + 0.1 m clearance; the worlds
    # are placed on, and measured by, the shortest route (no clearance cost)
    return PlannerConfig(
        resolution=0.1, inflate=RADIUS + 0.1, include_unknown=full, clearance_weight=0.0
    )


def _point_polygon(p, poly) -> float:
    """Distance from p to a convex polygon (0 inside), by brute force on its edges."""
    n = len(poly)
    inside = all(
        (poly[(i + 1) % n][0] - poly[i][0]) * (p[1] - poly[i][1])
        - (poly[(i + 1) % n][1] - poly[i][1]) * (p[0] - poly[i][0])
        >= 0
        for i in range(n)
    )
    if inside:
        return 0.0
    best = math.inf
    for i in range(n):
        a, b = np.asarray(poly[i]), np.asarray(poly[(i + 1) % n])
        t = np.clip(np.dot(np.asarray(p) - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
        best = min(best, float(np.hypot(*(a + t * (b - a) - p))))
    return best


def _dense(line, step: float = 0.02) -> list[tuple[float, float]]:
    out = []
    for a, b in zip(line, line[1:], strict=False):
        n = max(1, math.ceil(math.dist(a, b) / step))
        out += [(a[0] + (b[0] - a[0]) * k / n, a[1] + (b[1] - a[1]) * k / n) for k in range(n)]
    return [*out, tuple(line[-1])]


def test_planner_defaults_are_the_generators() -> None:
    from components.planner.node import build_parser

    args = build_parser().parse_args([])
    assert args.resolution == worlds.PLANNER_RESOLUTION
    assert args.clearance == worlds.PLANNER_CLEARANCE
    assert pytest.approx(RADIUS + args.clearance) == worlds.PLANNER_INFLATE


def test_same_seed_same_world() -> None:
    for seed in (0, 5, 11):
        a, b = worlds.generate(seed), worlds.generate(seed)
        assert a.scenario == b.scenario and a.ideal_m == b.ideal_m and a.kind == b.kind
        assert worlds.to_toml(a.scenario) == worlds.to_toml(b.scenario)
    assert worlds.generate(0).scenario != worlds.generate(1).scenario


def test_bad_seed() -> None:
    for bad in (-1, 1.5, True, "3"):
        with pytest.raises(worlds.WorldError, match="seed"):
            worlds.generate(bad)  # type: ignore[arg-type]


def test_repo_seeds_are_twenty_and_kinds_mixed() -> None:
    assert len(SEEDS) == 20 and list(range(20)) == SEEDS  # the first 20, not cherry-picked
    kinds = [worlds.generate(s).kind for s in SEEDS]
    assert set(kinds) == set(worlds.KINDS)
    assert min(kinds.count(k) for k in worlds.KINDS) >= 5


@pytest.mark.parametrize("seed", SEEDS)
def test_repo_world_is_valid_solvable_and_cluttered(seed: int) -> None:
    w = worlds.generate(seed)
    spec = Scenario.from_dict(w.scenario, f"seed {seed}")  # the parser accepts it
    world, robot = spec.world, spec.robots[0]
    start, goal = robot.start[:2], world.places["goal"]
    assert spec.task.goal == "goal" and spec.seed == seed
    unknown = [o for o in world.obstacles if not o.known]
    assert 1 <= len(unknown) <= 4

    # the route on the known map, as the planner process plans it: 5-12 m
    known = GridPlanner(world=world, config=_config(False))
    kplan = known.plan(start, goal)
    assert 5.0 <= kplan.cost <= 12.0 + 1e-9
    route = [start, *(known.grid.cell_to_world(*c) for c in kplan.cells[1:-1]), goal]
    dense = _dense(route)
    near = [min(_point_polygon(p, o.polygon) for p in dense) for o in unknown]
    assert min(near) <= 0.3, near  # at least one box on or near the route
    assert max(near) <= 0.3, near  # in fact all of them

    # solvable on the full map, and the ideal length is its A* length
    full = GridPlanner(world=world, config=_config(True))
    fplan = full.plan(start, goal)
    assert not fplan.start_snapped
    assert fplan.cost == pytest.approx(w.ideal_m, abs=1e-3)
    assert fplan.cost >= kplan.cost - 1e-9

    # start and goal clear: free cells at the planner's inflation, and the body clear
    for p in (start, goal):
        ix, iy = full.grid.world_to_cell(*p)
        assert not full.grid.occupied[iy, ix], p
        for o in world.obstacles:
            assert _point_polygon(p, o.polygon) >= RADIUS + 0.1, (p, o.name)

    # a shuttling box: still solvable with it parked at either extreme, and it never
    # sweeps over the start or the goal
    for dyn in world.dynamic:
        for wp in dyn.waypoints:
            polys = [o.polygon for o in world.obstacles] + [box_polygon(wp, dyn.size)]
            parked = GridPlanner(world=(world.bounds, polys), config=_config(True))
            parked.plan(start, goal)
        sweep = _dense(list(dyn.waypoints))
        for p in (start, goal):
            assert min(math.dist(p, q) for q in sweep) > RADIUS + max(dyn.size)


def test_unknown_boxes_are_small_and_static_ones_do_not_overlap() -> None:
    for seed in SEEDS:
        sc = worlds.generate(seed).scenario
        for ob in sc["world"]["obstacles"]:
            if not ob["known"]:
                assert all(0.2 <= s <= 0.6 for s in ob["box"]["size"]), ob
        spec = Scenario.from_dict(sc)
        polys = [o.polygon for o in spec.world.obstacles]
        for i, a in enumerate(polys):
            for b in polys[:i]:
                assert worlds.polygon_distance(a, b) > 0.0


def test_some_world_has_a_shuttle() -> None:
    assert any(worlds.generate(s).scenario["world"].get("dynamic") for s in SEEDS)


def test_write_round_trips(tmp_path) -> None:
    w = worlds.generate(3)  # has a shuttle: every table kind is written
    assert w.scenario["world"]["dynamic"]
    path = worlds.write(w, tmp_path / "sub" / "w.toml")
    with path.open("rb") as fh:
        assert tomllib.load(fh) == w.scenario
    sc = load_scenario(path)
    assert sc.name == "clutter-3" and len(sc.world.dynamic) == 1


def test_to_toml_rejects_what_toml_cannot_hold() -> None:
    with pytest.raises(worlds.WorldError, match="x"):
        worlds.to_toml({"x": math.nan})
    with pytest.raises(worlds.WorldError, match="y"):
        worlds.to_toml({"y": object()})


def test_polygon_distance() -> None:
    a = box_polygon((0.0, 0.0), (1.0, 1.0))
    assert worlds.polygon_distance(a, box_polygon((2.0, 0.0), (1.0, 1.0))) == pytest.approx(1.0)
    assert worlds.polygon_distance(a, box_polygon((0.5, 0.5), (1.0, 1.0))) == 0.0
    assert worlds.polygon_distance(a, box_polygon((0.0, 0.0), (3.0, 0.2))) == 0.0  # a cross
    line = [(-2.0, 0.7), (2.0, 0.7)]
    assert worlds.polygon_polyline_distance(a, line) == pytest.approx(0.2)
    assert worlds.polygon_polyline_distance(a, [(-2.0, 0.0), (2.0, 0.0)]) == 0.0


def test_ideal_matches_an_independent_grid() -> None:
    # the same figure from the grid module directly, not through the generator's helpers
    from components.planner.astar import astar

    w = worlds.generate(1)
    spec = Scenario.from_dict(w.scenario)
    grid = OccupancyGrid.from_world(spec.world, resolution=0.1, include_unknown=True).inflated(0.36)
    s = grid.world_to_cell(*spec.robots[0].start[:2])
    g = grid.world_to_cell(*spec.world.places["goal"])
    res = astar(grid.occupied, s, g)
    assert res.found and res.cost * 0.1 == pytest.approx(w.ideal_m, abs=1e-3)
