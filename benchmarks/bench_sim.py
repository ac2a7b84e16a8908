"""Simulator speed: the real-time factor the core reaches stepping as fast as it can.

Runs sim.simulation.Simulation (physics + encoders + sonar ring + laser, all outputs
computed as the node would publish them, no bus) for a stretch of sim time while the robots
drive and turn, and prints the achieved real-time factor (sim seconds per wall second) for:

* 1 robot with sonar and laser on (target >= 20x),
* 10 robots in one world, sonar and laser on (target >= 2x),

plus the cost of one laser scan with the numpy caster and with pymunk segment queries.
Single process, single thread. Usage: python benchmarks/bench_sim.py [--seconds 30]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from sim.scenario import RobotSpec, Scenario, load_scenario
from sim.simulation import Simulation


def _scenario(n_robots: int) -> Scenario:
    base = load_scenario("office")
    robots = []
    for i in range(n_robots):
        # Spread the robots along the corridor (y = 4), 1 m apart.
        robots.append(RobotSpec(id=f"r{i + 1}", start=(0.8 + 1.05 * i, 4.0, 0.0)))
    return Scenario(
        name=base.name,
        path=base.path,
        world=base.world,
        robots=tuple(robots),
        task=base.task,
        seed=0,
    )


def run(n_robots: int, seconds: float) -> float:
    """Achieved real-time factor for n_robots over ``seconds`` of sim time."""
    sim = Simulation(scenario=_scenario(n_robots))
    steps = int(round(seconds / sim.world.dt))
    published = 0
    t0 = time.perf_counter()
    for k in range(steps):
        if k % 10 == 0:  # a new command every 0.1 s, as a reactive layer would send
            for i, rid in enumerate(sim.robots):
                sim.command(rid, 0.3, 0.6 * math.sin(0.5 * sim.t + i))
        published += len(sim.step())
    wall = time.perf_counter() - t0
    return seconds / wall


def scan_cost(repeats: int = 200) -> tuple[float, float]:
    """Wall time [s] of one 181-beam scan: numpy caster, pymunk segment queries."""
    sim = Simulation(scenario=_scenario(1))
    world = sim.world
    robot = world.robots["r1"]
    x, y, th = robot.pose
    angles = th + np.linspace(-math.pi / 2, math.pi / 2, 181)
    origins = np.tile([x, y], (181, 1))
    t0 = time.perf_counter()
    for _ in range(repeats):
        world.cast_rays(origins, angles, 8.0, exclude="r1", check_inside=False)
    t_np = (time.perf_counter() - t0) / repeats
    t0 = time.perf_counter()
    for _ in range(repeats):
        world.cast_rays_pymunk(origins, angles, 8.0, exclude="r1")
    t_pm = (time.perf_counter() - t0) / repeats
    return t_np, t_pm


def main() -> None:
    """Print the benchmark figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="sim time per run [s]")
    args = parser.parse_args()
    t_np, t_pm = scan_cost()
    print(
        f"one 181-beam scan: numpy caster {t_np * 1e6:.0f} us, "
        f"pymunk segment queries {t_pm * 1e6:.0f} us"
    )
    rtf1 = run(1, args.seconds)
    print(f"1 robot, sonar + laser: real-time factor {rtf1:.1f}x (target >= 20x)")
    rtf10 = run(10, args.seconds)
    print(f"10 robots, sonar + laser: real-time factor {rtf10:.1f}x (target >= 2x)")


if __name__ == "__main__":
    main()
