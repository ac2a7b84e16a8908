"""Benchmark the two pre-existing layers' cores; prints numbers (not a test).

* A* on a 20 m x 20 m map at 0.1 m cells (200 x 200) with obstacles, inflated by the robot
  radius: random boxes, a set of long walls that force detours, and an unreachable goal
  (the search exhausts the reachable space). Target: < 50 ms per plan.
* One reactive-layer step from a 181-beam laser scan, and from an 8-beam sonar ring [us].

Run: .venv/bin/python benchmarks/bench_layers.py [--repeat N]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from components.grid import OccupancyGrid
from components.planner.astar import astar
from components.planner.core import GridPlanner, PlannerConfig
from components.reactive.schemas import ReactiveLayer


def boxes(rng: np.random.Generator, n: int) -> list[list[tuple[float, float]]]:
    out = []
    for _ in range(n):
        x, y = rng.uniform(1.0, 18.0, 2)
        w, h = rng.uniform(0.3, 2.0, 2)
        out.append([(x, y), (x + w, y), (x + w, y + h), (x, y + h)])
    return out


def walls() -> list[list[tuple[float, float]]]:
    # Alternating walls with gaps at opposite ends: a serpentine corridor.
    out = []
    for k, x in enumerate(np.arange(3.0, 18.0, 3.0)):
        y0, y1 = (0.0, 17.0) if k % 2 == 0 else (3.0, 20.0)
        out.append([(x, y0), (x + 0.2, y0), (x + 0.2, y1), (x, y1)])
    return out


def time_plans(grid: OccupancyGrid, pairs, repeat: int) -> tuple[list[float], list]:
    # Every run counts (not the best of the repeats): a plan's cost is what a user waits.
    times, results = [], []
    for s, g in pairs:
        for _ in range(repeat):
            t0 = time.perf_counter()
            res = astar(grid.occupied, s, g)
            times.append((time.perf_counter() - t0) * 1e3)
        results.append(res)
    return times, results


def free_pairs(grid: OccupancyGrid, rng: np.random.Generator, n: int, min_dist: float):
    free = np.argwhere(~grid.occupied)
    pairs = []
    while len(pairs) < n:
        (sy, sx), (gy, gx) = free[rng.choice(len(free), 2, replace=False)]
        if math.hypot(gx - sx, gy - sy) * grid.resolution >= min_dist:
            pairs.append(((int(sx), int(sy)), (int(gx), int(gy))))
    return pairs


def bench_astar(repeat: int) -> None:
    rng = np.random.default_rng(1)
    bounds = (0.0, 0.0, 20.0, 20.0)
    print("A* on 20 m x 20 m, 0.1 m cells (200 x 200), inflated by 0.26 m")
    cases = {
        "40 random boxes": boxes(rng, 40),
        "serpentine walls": walls(),
    }
    for name, polys in cases.items():
        t0 = time.perf_counter()
        grid = OccupancyGrid.from_polygons(bounds, polys, resolution=0.1, inflate=0.26)
        build = (time.perf_counter() - t0) * 1e3
        pairs = free_pairs(grid, rng, 20, 12.0)
        times, results = time_plans(grid, pairs, repeat)
        found = [r for r in results if r.found]
        expanded = statistics.median(r.expanded for r in results)
        print(
            f"  {name:18s} grid build {build:6.1f} ms | plan median {statistics.median(times):6.1f}"
            f" ms, max {max(times):6.1f} ms over {len(times)} plans ({len(pairs)} start/goal"
            f" pairs >= 12 m apart x {repeat})"
            f" ({len(found)} found, median {expanded:.0f} expansions,"
            f" {grid.occupied_fraction() * 100:.0f}% blocked)"
        )
    # Unreachable: the goal is walled in, so A* expands everything it can reach.
    polys = boxes(rng, 40) + [[(15.0, 15.0), (19.0, 15.0), (19.0, 19.0), (15.0, 19.0)]]
    grid = OccupancyGrid.from_polygons(bounds, polys, resolution=0.1, inflate=0.26)
    ring = np.array(grid.occupied)
    ring[140:200, 140] = True
    ring[140, 140:200] = True
    grid = OccupancyGrid.from_array(ring, resolution=0.1)
    free = np.argwhere(~grid.occupied[:130, :130])
    sy, sx = free[0]
    inner = np.argwhere(~grid.occupied[141:, 141:])
    gy, gx = inner[0] + 141
    goal = (int(gx), int(gy))
    times, results = time_plans(grid, [((int(sx), int(sy)), goal)], repeat)
    print(
        f"  {'unreachable goal':18s} plan {statistics.median(times):6.1f} ms median of"
        f" {len(times)} (found={results[0].found},"
        f" {results[0].expanded} expansions: the whole reachable space)"
    )
    # The full planner path (resolve, checks, snap, thin) on the random-box map.
    planner = GridPlanner(
        world=(bounds, boxes(np.random.default_rng(1), 40)),
        config=PlannerConfig(resolution=0.1, inflate=0.26),
    )
    t0 = time.perf_counter()
    res = planner.plan((0.6, 0.6), (19.4, 19.4))
    print(
        f"  GridPlanner.plan corner to corner: {(time.perf_counter() - t0) * 1e3:.1f} ms,"
        f" {len(res.cells)} cells -> {len(res.points)} points after thinning,"
        f" {res.cost:.2f} m"
    )


class _Scan:
    def __init__(self, t: float, ranges: tuple[float, ...]) -> None:
        self.t = t
        self.angle_min = -math.pi / 2
        self.angle_increment = math.pi / 180
        self.range_min = 0.02
        self.range_max = 8.0
        self.ranges = ranges


class _Sonar:
    def __init__(self, t: float, ranges: tuple[float, ...]) -> None:
        self.t = t
        self.angles = tuple(math.radians(a) for a in (90, 50, 30, 10, -10, -30, -50, -90))
        self.ranges = ranges
        self.fov = math.radians(20)
        self.range_min = 0.1
        self.range_max = 5.0


def bench_reactive(n: int) -> None:
    rng = np.random.default_rng(2)
    layer = ReactiveLayer(rng=np.random.default_rng(0))
    scans = [_Scan(0.1 * i, tuple(rng.uniform(0.3, 8.0, 181).tolist())) for i in range(n)]
    sonars = [_Sonar(0.1 * i, tuple(rng.uniform(0.3, 5.0, 8).tolist())) for i in range(n)]
    for name, readings in (("181-beam laser scan", scans), ("8-beam sonar ring", sonars)):
        layer.step(readings[0])  # warm-up
        samples = []
        for r in readings:
            t0 = time.perf_counter()
            layer.step(r)
            samples.append((time.perf_counter() - t0) * 1e6)
        samples.sort()
        print(
            f"reactive step, {name}: median {statistics.median(samples):6.1f} us,"
            f" p95 {samples[int(0.95 * len(samples))]:6.1f} us over {len(samples)} steps"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="timings per plan (all kept)")
    parser.add_argument("--steps", type=int, default=2000, help="reactive steps to time")
    args = parser.parse_args()
    bench_astar(args.repeat)
    bench_reactive(args.steps)


if __name__ == "__main__":
    main()
