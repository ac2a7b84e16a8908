"""Differential drive: kinematics, limits, watchdog, encoder formula, odometry error."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.robot import CommandStatus, DiffDrive, OdometryError, RobotParams
from sim.scenario import RobotSpec, WorldSpec
from sim.world import World


def open_world(start=(0.0, 0.0, 0.0), **robot_kw) -> tuple[World, object]:
    world = World(spec=WorldSpec(bounds=(-20.0, -20.0, 20.0, 20.0)))
    robot = world.add_robot(
        RobotSpec(id="r1", start=start, **robot_kw), rng=np.random.default_rng(1)
    )
    return world, robot


def drive(world: World, robot, v: float, w: float, seconds: float) -> None:
    for _ in range(int(round(seconds / world.dt))):
        robot.drive.command(v, w, world.t)
        world.step()


def test_straight_run_covers_v_times_t_within_one_percent():
    world, robot = open_world()
    v, T = 0.4, 10.0
    drive(world, robot, v, 0.0, T)
    a = robot.params.max_accel
    # Distance lost while ramping up at max_accel from standstill: v^2 / (2 a).
    expected = v * T - v * v / (2 * a)
    x, y, th = robot.pose
    assert x == pytest.approx(expected, rel=0.01)
    assert abs(y) < 1e-6 and abs(th) < 1e-9
    # Steady state: exactly the commanded speed.
    x0 = robot.pose[0]
    drive(world, robot, v, 0.0, 1.0)
    assert robot.pose[0] - x0 == pytest.approx(v * 1.0, rel=0.01)


def test_turn_in_place_turns_w_times_t_within_one_percent():
    world, robot = open_world()
    w, T = 0.5, 4.0
    drive(world, robot, 0.0, w, T)
    b, a = robot.params.wheel_base, robot.params.max_accel
    # Wheel speeds ramp to w*b/2 at max_accel: heading lost during the ramp is
    # w * t_ramp / 2 with t_ramp = (w*b/2)/a.
    t_ramp = (w * b / 2) / a
    expected = w * T - w * t_ramp / 2
    turned = robot.body.angle
    assert turned == pytest.approx(expected, rel=0.01)
    x, y, _ = robot.pose
    assert math.hypot(x, y) < 1e-6


def test_arc_keeps_curvature():
    world, robot = open_world()
    drive(world, robot, 0.3, 0.3, 25.0)  # radius 1 m circle
    x, y, _ = robot.pose
    # The robot stays on the circle of radius v/w centred at (0, 1).
    assert math.hypot(x, y - 1.0) == pytest.approx(1.0, abs=0.01)


def test_encoder_ticks_match_wheel_travel_formula():
    params = RobotParams()
    c_m = math.pi * params.wheel_diameter / (params.gear_ratio * params.counts_per_rev)
    assert params.meters_per_tick == pytest.approx(c_m)
    assert params.ticks_per_wheel_rev == pytest.approx(9850.0)
    world, robot = open_world()
    drive(world, robot, 0.3, 0.0, 6.0)
    x = robot.pose[0]
    left, right = robot.drive.encoders
    assert isinstance(left, int) and isinstance(right, int)
    assert left == right
    assert abs(left - x / c_m) <= 1.0
    # Turning in place: wheels travel +-b/2 * dtheta.
    world, robot = open_world()
    drive(world, robot, 0.0, 0.6, 3.0)
    dth = robot.body.angle
    left, right = robot.drive.encoders
    arc = 0.5 * params.wheel_base * dth
    assert abs(right - arc / c_m) <= 1.0 and abs(left + arc / c_m) <= 1.0


def test_dead_reckoning_from_ticks_recovers_the_path_without_error():
    world, robot = open_world()
    p = robot.params
    pose = np.zeros(3)
    last = robot.drive.encoders
    for k in range(2000):
        robot.drive.command(0.3, 0.4 * math.sin(0.01 * k), world.t)
        world.step()
        pose = _dr_update(pose, last, robot.drive.encoders, p)
        last = robot.drive.encoders
    x, y, th = robot.pose
    assert math.hypot(pose[0] - x, pose[1] - y) < 0.01
    assert abs(pose[2] - robot.body.angle) < 0.01


def _dr_update(pose, last, now, p: RobotParams):
    # §4.3.1 dead reckoning with the nominal parameters.
    dl = (now[0] - last[0]) * p.meters_per_tick
    dr = (now[1] - last[1]) * p.meters_per_tick
    du = 0.5 * (dl + dr)
    dth = (dr - dl) / p.wheel_base
    mid = pose[2] + 0.5 * dth
    return np.array([pose[0] + du * math.cos(mid), pose[1] + du * math.sin(mid), pose[2] + dth])


def _square_drift(odometry_error: OdometryError) -> float:
    """Drive a 4 m x 4 m square (UMBmark) by truth-pose feedback; return the final distance
    between dead reckoning and ground truth [m]."""
    world, robot = open_world(odometry_error=odometry_error)
    p = robot.params
    pose = np.zeros(3)
    last = robot.drive.encoders
    corners = [(4.0, 0.0), (4.0, 4.0), (0.0, 4.0), (0.0, 0.0)]
    for cx, cy in corners:
        for _ in range(6000):
            x, y, th = robot.pose
            dist = math.hypot(cx - x, cy - y)
            if dist < 0.05:
                break
            err = math.atan2(cy - y, cx - x) - th
            err = math.atan2(math.sin(err), math.cos(err))
            v = 0.0 if abs(err) > 0.3 else min(0.4, dist)
            robot.drive.command(v, max(-1.0, min(1.0, 2.0 * err)), world.t)
            world.step()
            pose = _dr_update(pose, last, robot.drive.encoders, p)
            last = robot.drive.encoders
    x, y, _ = robot.pose
    return math.hypot(pose[0] - x, pose[1] - y)


def test_odometry_error_makes_dead_reckoning_drift_over_a_4m_square():
    clean = _square_drift(OdometryError(enabled=False))
    drifted = _square_drift(OdometryError(enabled=True))
    assert clean < 0.02
    assert drifted > 0.1  # measurable: decimetres after 16 m
    assert drifted > 5 * clean


def test_odometry_error_is_seeded():
    a = _square_drift(
        OdometryError(enabled=True, wheel_diameter_ratio=1.0, wheel_base_ratio=1.0, noise=0.01)
    )
    b = _square_drift(
        OdometryError(enabled=True, wheel_diameter_ratio=1.0, wheel_base_ratio=1.0, noise=0.01)
    )
    assert a == b and a > 0


def test_speed_is_clamped_and_absurd_or_nan_commands_rejected():
    d = DiffDrive()
    p = d.params
    assert d.command(0.2, 0.1, 0.0).status is CommandStatus.ACCEPTED
    res = d.command(2.0, 0.0, 0.1)
    assert res.status is CommandStatus.CLAMPED and d.commanded == (p.max_speed, 0.0)
    for bad in ((math.nan, 0.0), (0.0, math.inf), (1e6, 0.0), (0.0, -1e4)):
        res = d.command(*bad, 0.2)
        assert res.status is CommandStatus.REJECTED and res.reason
    assert d.commanded == (p.max_speed, 0.0)  # the last valid command stands
    assert d.rejected == 4 and d.clamped == 1


def test_wheel_speeds_respect_max_speed_and_accel():
    d = DiffDrive()
    p = d.params
    d.command(1.0, 1.5, 0.0)
    prev = (0.0, 0.0)
    for k in range(300):
        d.body_velocity(k * 0.01, 0.01)
        assert max(abs(d.u_left), abs(d.u_right)) <= p.max_speed + 1e-12
        change = max(abs(d.u_left - prev[0]), abs(d.u_right - prev[1]))
        assert change <= p.max_accel * 0.01 + 1e-12
        prev = (d.u_left, d.u_right)
        d.command(1.0, 1.5, k * 0.01)


def test_watchdog_stops_the_robot():
    world, robot = open_world()
    drive(world, robot, 0.3, 0.0, 3.0)
    assert robot.body.velocity.length == pytest.approx(0.3, rel=0.01)
    # No more commands: after 0.5 s of sim time the base stops (decelerating at max_accel).
    t_last = world.t - world.dt
    stop_time = 0.3 / robot.params.max_accel
    moving_until = None
    while world.t < t_last + 0.5 + stop_time + 0.5:
        world.step()
        if robot.body.velocity.length > 1e-9:
            moving_until = world.t
    assert robot.drive.watchdog_stops == 1
    assert moving_until is not None
    assert t_last + 0.5 <= moving_until <= t_last + 0.5 + stop_time + 0.05
    x = robot.pose[0]
    for _ in range(100):
        world.step()
    assert robot.pose[0] == pytest.approx(x, abs=1e-9)


def test_watchdog_does_not_trip_while_commands_keep_coming():
    world, robot = open_world()
    for k in range(500):
        if k % 40 == 0:  # every 0.4 s, inside the 0.5 s watchdog
            robot.drive.command(0.3, 0.0, world.t)
        world.step()
    assert robot.drive.watchdog_stops == 0
    assert robot.body.velocity.length == pytest.approx(0.3, rel=0.01)


def test_params_round_trip_and_validation():
    p = RobotParams(radius=0.3)
    assert RobotParams.from_dict(p.to_dict()) == p
    with pytest.raises(ValueError, match="radius"):
        RobotParams(radius=-1.0)
    with pytest.raises(ValueError, match="unknown"):
        RobotParams.from_dict({"wheel_diam": 0.2})
    e = OdometryError(enabled=True, noise=0.0)
    assert OdometryError.from_dict(e.to_dict()) == e
