"""Sonar ring and laser: known ranges, no echo, own body excluded, switching, rates."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sim.scenario import (
    ObstacleSpec,
    RobotSpec,
    Scenario,
    SensorsSpec,
    TaskSpec,
    WorldSpec,
    box_polygon,
    load_scenario,
)
from sim.sensors import Laser, LaserConfig, SonarConfig, SonarRing
from sim.simulation import Rates, Simulation
from sim.world import World


def corridor_world() -> World:
    # Wall faces at x = 2.0 (ahead) and y = 1.0 (left); open to the right (bounds at 10 m).
    return World(
        spec=WorldSpec(
            bounds=(-10.0, -10.0, 10.0, 10.0),
            obstacles=(
                ObstacleSpec("front", box_polygon((2.5, 0.0), (1.0, 1.0))),
                ObstacleSpec("left", box_polygon((0.0, 1.5), (1.0, 1.0))),
            ),
        )
    )


def test_laser_reads_known_ranges_and_range_max_without_echo():
    world = corridor_world()
    robot = world.add_robot(RobotSpec(id="r1", start=(0.0, 0.0, 0.0)))
    laser = Laser(config=LaserConfig(noise_std=0.0))
    ranges = laser.read(world, robot)
    c = laser.config
    assert len(ranges) == 181
    assert c.angle_min == pytest.approx(-math.pi / 2)
    assert c.angle_increment == pytest.approx(math.radians(1.0))
    assert ranges[90] == pytest.approx(2.0, abs=1e-9)  # straight ahead
    assert ranges[180] == pytest.approx(1.0, abs=1e-9)  # +90 deg: the left block's face
    assert ranges[0] == c.range_max  # -90 deg: the bounds are 10 m away, beyond 8 m
    assert all(math.isfinite(r) and c.range_min <= r <= c.range_max for r in ranges)


def test_laser_noise_is_gaussian_with_the_configured_sigma_and_seeded():
    world = corridor_world()
    robot = world.add_robot(RobotSpec(id="r1", start=(0.0, 0.0, 0.0)))
    a = Laser(config=LaserConfig(noise_std=0.02), rng=np.random.default_rng(5))
    b = Laser(config=LaserConfig(noise_std=0.02), rng=np.random.default_rng(5))
    samples = np.array([a.read(world, robot)[90] for _ in range(2000)])
    assert samples.mean() == pytest.approx(2.0, abs=0.003)
    assert samples.std() == pytest.approx(0.02, rel=0.1)
    first = Laser(config=LaserConfig(noise_std=0.02), rng=np.random.default_rng(5))
    assert first.read(world, robot) == b.read(world, robot)


def test_sonar_ring_geometry_and_known_ranges():
    world = corridor_world()
    robot = world.add_robot(RobotSpec(id="r1", start=(0.0, 0.0, 0.0)))
    ring = SonarRing(config=SonarConfig(noise_std=0.0), radius=robot.params.radius)
    c = ring.config
    assert [round(math.degrees(a)) for a in c.angles] == [90, 50, 30, 10, -10, -30, -50, -90]
    ranges = ring.read(world, robot)
    r = robot.params.radius
    lo, hi = ring.limits()
    assert (lo, hi) == (r + c.range_min, r + c.range_max)
    # +90 deg: transducer at (0, r), wall at y = 1: the nearest ray of the cone is the axis;
    # the ring reports from the robot's centre, so the range is the wall's distance, 1 m.
    assert ranges[0] == pytest.approx(1.0, abs=1e-9)
    # +-10 deg: the cone's 5 rays are at 10 +- (0, 7.5, 15) deg; the one nearest to straight
    # ahead (2.5 deg off the x axis) reaches the x = 2 face first.
    for i in (3, 4):
        mx = r * math.cos(c.angles[i])
        d = (2.0 - mx) / math.cos(math.radians(2.5))
        assert ranges[i] == pytest.approx(r + d, abs=1e-9)
    # -90 deg and -50 deg: nothing within range to the right: the reported maximum.
    assert ranges[7] == hi and ranges[6] == hi


def test_sonar_cone_sees_an_obstacle_off_axis_that_a_single_ray_misses():
    # A thin post 11.25 deg off the +30 deg beam's axis: outside a single ray's line, inside
    # the +-15 deg cone (on its 18.75 deg ray when sampled by 9 rays).
    mount = (0.26 * math.cos(math.radians(30)), 0.26 * math.sin(math.radians(30)))
    post = box_polygon(
        (
            mount[0] + 1.3 * math.cos(math.radians(18.75)),
            mount[1] + 1.3 * math.sin(math.radians(18.75)),
        ),
        (0.1, 0.1),
    )
    world = World(
        spec=WorldSpec(bounds=(-10.0, -10.0, 10.0, 10.0), obstacles=(ObstacleSpec("post", post),))
    )
    robot = world.add_robot(RobotSpec(id="r1", start=(0.0, 0.0, 0.0)))
    narrow = SonarRing(config=SonarConfig(noise_std=0.0, rays_per_beam=1), radius=0.26)
    cone = SonarRing(config=SonarConfig(noise_std=0.0, rays_per_beam=9), radius=0.26)
    assert narrow.read(world, robot)[2] == narrow.limits()[1]  # the 30 deg beam's axis
    assert cone.read(world, robot)[2] == pytest.approx(0.26 + 1.25, abs=0.01)  # cone echo


def test_sensors_exclude_the_own_body_but_see_other_robots():
    world = World(spec=WorldSpec(bounds=(-10.0, -10.0, 10.0, 10.0)))
    a = world.add_robot(RobotSpec(id="a", start=(0.0, 0.0, 0.0)))
    world.add_robot(RobotSpec(id="b", start=(1.5, 0.0, 0.0)))
    laser = Laser(config=LaserConfig(noise_std=0.0))
    ranges = laser.read(world, a)
    assert ranges[90] == pytest.approx(1.5 - 0.26, abs=1e-9)
    assert ranges[0] == laser.config.range_max  # nothing else, and never its own body


def test_sonar_clamps_very_close_obstacles_to_range_min():
    world = World(
        spec=WorldSpec(
            bounds=(-10.0, -10.0, 10.0, 10.0),
            obstacles=(ObstacleSpec("wall", box_polygon((0.26 + 0.03 + 0.5, 0.0), (1.0, 4.0))),),
        )
    )
    robot = world.add_robot(RobotSpec(id="r1", start=(0.0, 0.0, 0.0)))
    ring = SonarRing(config=SonarConfig(noise_std=0.0), radius=0.26)
    ranges = ring.read(world, robot)
    assert ranges[3] == ring.limits()[0] == pytest.approx(0.26 + ring.config.range_min)


def _one_robot(sensors: SensorsSpec) -> Scenario:
    return Scenario(
        name="t",
        path="<test>",
        world=WorldSpec(bounds=(-3.0, -3.0, 3.0, 3.0)),
        robots=(RobotSpec(id="r1", start=(0.0, 0.0, 0.0), sensors=sensors),),
        task=TaskSpec(),
    )


@pytest.mark.parametrize(
    "sonar,laser", [(True, True), (True, False), (False, True), (False, False)]
)
def test_sensors_switch_per_scenario(sonar, laser):
    sim = Simulation(scenario=_one_robot(SensorsSpec(sonar=sonar, laser=laser)))
    kinds = set()
    for _ in range(100):
        kinds |= {o.kind for o in sim.step()}
    assert ("sonar" in kinds) == sonar and ("scan" in kinds) == laser
    assert {"clock", "encoders", "truth"} <= kinds


def test_output_rates_in_sim_time():
    sim = Simulation(
        scenario=_one_robot(SensorsSpec()), rates=Rates(clock=50, encoders=50, truth=20)
    )
    counts: dict[str, int] = {}
    stamps: dict[str, list[float]] = {}
    for _ in range(300):  # 3 s
        for o in sim.step():
            counts[o.kind] = counts.get(o.kind, 0) + 1
            stamps.setdefault(o.kind, []).append(o.t)
    assert counts == {"clock": 150, "encoders": 150, "truth": 60, "sonar": 30, "scan": 30}
    assert np.diff(stamps["scan"]) == pytest.approx(0.1)
    assert stamps["truth"][-1] == pytest.approx(3.0)


def test_simulation_outputs_carry_the_message_fields():
    sim = Simulation(scenario=load_scenario("square"))
    outs = {o.kind: o for o in sim.outputs_now()}
    assert set(outs["sonar"].data) == {"angles", "ranges", "fov", "range_min", "range_max"}
    assert set(outs["scan"].data) == {
        "angle_min",
        "angle_increment",
        "range_min",
        "range_max",
        "ranges",
    }
    assert set(outs["truth"].data) == {"x", "y", "theta", "collisions"}
    assert set(outs["encoders"].data) == {"left", "right"}
    assert outs["clock"].robot is None and outs["truth"].robot == "r1"
    # Sensor configs are frozen dataclasses.
    with pytest.raises(dataclasses.FrozenInstanceError):
        sim.laser_config.beams = 3  # type: ignore[misc]
