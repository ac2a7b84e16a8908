"""Physics world: walls block, contacts counted, moving obstacles, ray casting."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.scenario import (
    DynamicObstacleSpec,
    ObstacleSpec,
    RobotSpec,
    WorldSpec,
    box_polygon,
    load_scenario,
)
from sim.world import World


def wall_world() -> World:
    # A 0.2 m thick wall whose near face is at x = 1.9.
    return World(
        spec=WorldSpec(
            bounds=(-5.0, -5.0, 5.0, 5.0),
            obstacles=(ObstacleSpec("wall", box_polygon((2.0, 0.0), (0.2, 2.0))),),
        )
    )


def test_wall_blocks_motion_and_the_contact_is_counted():
    world = wall_world()
    robot = world.add_robot(RobotSpec(id="r1", start=(0.0, 0.0, 0.0)))
    for _ in range(1500):
        robot.drive.command(0.4, 0.0, world.t)
        world.step()
    x, y, _ = robot.pose
    stop = 1.9 - robot.params.radius
    assert x == pytest.approx(stop, abs=0.003)  # pressed against the face, not through it
    assert robot.collisions == 1  # one contact start while pressing for seconds
    # The encoders count the real motion (stopped at the wall), not the commanded one.
    left, right = robot.drive.encoders
    assert left * robot.params.meters_per_tick == pytest.approx(x, abs=0.002)
    # Backing off and hitting again counts a second contact.
    for _ in range(300):
        robot.drive.command(-0.4, 0.0, world.t)
        world.step()
    for _ in range(600):
        robot.drive.command(0.4, 0.0, world.t)
        world.step()
    assert robot.collisions == 2


def test_robot_slides_along_a_wall_hit_at_an_angle_without_entering_it():
    world = wall_world()
    robot = world.add_robot(RobotSpec(id="r1", start=(0.0, -0.8, 0.5)))
    for _ in range(1000):
        robot.drive.command(0.4, 0.0, world.t)
        world.step()
        assert robot.pose[0] <= 1.9 - robot.params.radius + 0.003
    assert robot.pose[1] > 0.0  # slid along the face
    assert robot.collisions >= 1


def test_bounds_are_walls():
    world = World(spec=WorldSpec(bounds=(0.0, 0.0, 2.0, 2.0)))
    robot = world.add_robot(RobotSpec(id="r1", start=(1.0, 1.0, math.pi)))
    for _ in range(800):
        robot.drive.command(0.5, 0.0, world.t)
        world.step()
    assert robot.pose[0] == pytest.approx(robot.params.radius, abs=0.003)
    assert robot.collisions == 1


def test_robots_block_each_other_and_both_count_the_contact():
    world = World(spec=WorldSpec(bounds=(-5.0, -5.0, 5.0, 5.0)))
    a = world.add_robot(RobotSpec(id="a", start=(-1.0, 0.0, 0.0)))
    b = world.add_robot(RobotSpec(id="b", start=(1.0, 0.0, math.pi)))
    for _ in range(800):
        a.drive.command(0.3, 0.0, world.t)
        b.drive.command(0.3, 0.0, world.t)
        world.step()
    gap = b.pose[0] - a.pose[0]
    assert gap == pytest.approx(a.params.radius + b.params.radius, abs=0.005)
    assert a.collisions == 1 and b.collisions == 1


def test_dynamic_obstacle_moves_along_waypoints_at_its_speed():
    spec = DynamicObstacleSpec(
        name="cart",
        size=(0.4, 0.4),
        waypoints=((0.0, 0.0), (2.0, 0.0), (2.0, 1.0)),
        speed=0.5,
        loop=False,
    )
    world = World(spec=WorldSpec(bounds=(-5.0, -5.0, 5.0, 5.0), dynamic=(spec,)))
    cart = world.moving[0]
    world.run(2.0)  # 1 m along the first leg
    assert tuple(cart.body.position) == pytest.approx((1.0, 0.0), abs=1e-6)
    world.run(3.0)  # 2 m leg done at 4 s, then 0.5 m up the second leg
    assert tuple(cart.body.position) == pytest.approx((2.0, 0.5), abs=1e-6)
    world.run(5.0)  # once: stops at the last waypoint
    assert tuple(cart.body.position) == pytest.approx((2.0, 1.0), abs=1e-6)
    corners = world.dynamic_polygons()[0]
    xs, ys = [c[0] for c in corners], [c[1] for c in corners]
    assert (min(xs), max(xs), min(ys), max(ys)) == pytest.approx((1.8, 2.2, 0.8, 1.2), abs=1e-6)


def test_dynamic_obstacle_loops_and_pushes_robots():
    spec = DynamicObstacleSpec(
        name="cart", size=(0.4, 0.4), waypoints=((-2.0, 0.0), (2.0, 0.0)), speed=0.4, loop=True
    )
    world = World(spec=WorldSpec(bounds=(-5.0, -5.0, 5.0, 5.0), dynamic=(spec,)))
    cart = world.moving[0]
    world.run(15.0)  # 4 m out (10 s), then 2 m of the 4 m way back
    assert tuple(cart.body.position) == pytest.approx((0.0, 0.0), abs=1e-6)
    robot = world.add_robot(RobotSpec(id="r1", start=(-1.0, 0.0, 0.0)))
    world.run(5.0)  # the cart comes back toward -x and shoves the parked robot
    assert robot.collisions >= 1
    assert robot.pose[0] < -1.0 - 0.1


def test_rays_hit_known_obstacles_at_known_ranges():
    world = wall_world()
    robot = world.add_robot(RobotSpec(id="r1", start=(0.0, 0.0, 0.0)))
    origins = np.zeros((5, 2))
    angles = np.array([0.0, math.atan2(0.5, 1.9), math.pi / 2, math.pi, -math.pi / 2])
    got = world.cast_rays(origins, angles, 8.0, exclude="r1")
    expected = [1.9, math.hypot(1.9, 0.5), 5.0, 5.0, 5.0]
    assert got == pytest.approx(expected, abs=1e-9)
    # Beyond max range: no hit.
    assert np.isinf(world.cast_rays(origins[:1], angles[:1], 1.0, exclude="r1")).all()
    # The body is transparent only to its own rays: cast from outside, it is seen.
    other = world.cast_rays(np.array([[-2.0, 0.0]]), np.array([0.0]), 8.0)
    assert other[0] == pytest.approx(2.0 - robot.params.radius, abs=1e-9)


@pytest.mark.parametrize("name", ["office", "planet", "obstruct"])
def test_numpy_caster_agrees_with_pymunk_segment_queries(name):
    world = World.from_scenario(load_scenario(name))
    rng = np.random.default_rng(0)
    b = world.spec.bounds
    rid = next(iter(world.robots))
    origins = np.column_stack([rng.uniform(b[0], b[2], 400), rng.uniform(b[1], b[3], 400)])
    angles = rng.uniform(-math.pi, math.pi, 400)
    fast = world.cast_rays(origins, angles, 8.0, exclude=rid)
    ref = world.cast_rays_pymunk(origins, angles, 8.0, exclude=rid)
    # Origins inside an obstacle (some of the random ones) read 0 in both.
    assert 0 < (ref == 0.0).sum() < 100
    np.testing.assert_allclose(fast, ref, atol=1e-6)


def test_a_ray_starting_inside_an_obstacle_or_robot_hits_at_once():
    world = wall_world()
    world.add_robot(RobotSpec(id="r1", start=(0.0, 0.0, 0.0)))
    world.add_robot(RobotSpec(id="r2", start=(0.0, 2.0, 0.0)))
    origins = np.array([[2.0, 0.0], [0.0, 2.1], [0.0, 1.0]])
    got = world.cast_rays(origins, np.array([math.pi, 0.0, -math.pi / 2]), 8.0, exclude="r1")
    # Inside the wall; inside r2's body; from between the two robots down onto r1 (excluded:
    # transparent) and on to the bounds at y = -5.
    assert got == pytest.approx([0.0, 0.0, 6.0])


def test_world_from_scenario_has_every_robot_and_obstacle():
    sc = load_scenario("office")
    world = World.from_scenario(sc)
    assert set(world.robots) == {r.id for r in sc.robots}
    assert len(world.static_polygons()) == len(sc.world.obstacles)
    ob = World.from_scenario(load_scenario("obstruct"))
    assert ob.static_polygons(known=True) == ()
    assert len(ob.static_polygons(known=False)) == 1


def test_bad_dt_is_refused():
    with pytest.raises(ValueError, match="dt"):
        World(spec=WorldSpec(bounds=(0.0, 0.0, 1.0, 1.0)), dt=0.0)
