"""The localizer's core with plain values: a rectangular room whose scans are computed
exactly, encoder ticks from a robot whose wheels are not what the odometry believes."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from components.baseline.core import map_with_walls
from components.grid import OccupancyGrid
from components.localizer.core import (
    ImplausibleReading,
    LocalizerConfig,
    LocalizerCore,
    compose,
)
from geometry.odometry import metres_per_count

ROOM = (0.0, 0.0, 5.0, 4.0)  # [m]
BOX = (0.6, 2.0, 1.2, 2.5)  # an obstacle off the middle [m]: the room has no symmetry
WHEEL: dict[str, Any] = {
    "wheel_diameter": 0.195,
    "wheel_base": 0.33,
    "counts_per_rev": 500.0,
    "gear_ratio": 19.7,
}
M_PER_TICK = metres_per_count(wheel_diameter=0.195, gear_ratio=19.7, counts_per_rev=500.0)
ANGLE_MIN, ANGLE_INC, RANGE_MAX = -math.pi / 2, math.pi / 180, 8.0
ANGLES = ANGLE_MIN + ANGLE_INC * np.arange(181)


def make_core(start=(1.0, 1.0, 0.0), start_ticks=(0, 0), **config) -> LocalizerCore:
    grid = OccupancyGrid.from_polygons(
        ROOM,
        [((BOX[0], BOX[1]), (BOX[2], BOX[1]), (BOX[2], BOX[3]), (BOX[0], BOX[3]))],
        resolution=0.05,
    )
    occ, origin = map_with_walls(grid.occupied, grid.resolution, grid.origin)
    return LocalizerCore(
        occupied=occ,
        resolution=0.05,
        origin=origin,
        start=start,
        config=LocalizerConfig(**config),
        start_ticks=start_ticks,
        **WHEEL,
    )


def scan(pose, rng: np.random.Generator | None = None) -> list[float]:
    """Exact ranges [m] from ``pose`` to the room's walls and the box (slab method)."""
    x, y, th = pose
    dx, dy = np.cos(th + ANGLES), np.sin(th + ANGLES)
    with np.errstate(divide="ignore", invalid="ignore"):
        # from inside the room: the wall each beam leaves through
        tx = np.where(dx > 0, (ROOM[2] - x) / dx, (ROOM[0] - x) / dx)
        ty = np.where(dy > 0, (ROOM[3] - y) / dy, (ROOM[1] - y) / dy)
        walls = np.fmin(np.where(tx > 0, tx, np.inf), np.where(ty > 0, ty, np.inf))
        # into the box: the latest entry before the earliest exit
        t1, t2 = (BOX[0] - x) / dx, (BOX[2] - x) / dx
        t3, t4 = (BOX[1] - y) / dy, (BOX[3] - y) / dy
        enter = np.fmax(np.fmin(t1, t2), np.fmin(t3, t4))
        leave = np.fmin(np.fmax(t1, t2), np.fmax(t3, t4))
    box = np.where((enter <= leave) & (enter > 0), enter, np.inf)
    r = np.fmin(walls, box)
    if rng is not None:
        r = r + rng.normal(0.0, 0.01, r.shape)
    return list(np.clip(r, 0.05, RANGE_MAX))


class Robot:
    """A differential drive whose true wheel base and wheel scale differ from the nominal
    ones the odometry uses (systematic odometry error), driven by (v, w) steps."""

    def __init__(self, pose, *, base_ratio: float = 1.0, scale: float = 1.0) -> None:
        self.pose = pose
        self.ticks = [0.0, 0.0]
        self.base = WHEEL["wheel_base"] * base_ratio
        self.scale = scale  # counts per metre of true travel, relative to nominal

    def step(self, v: float, w: float, dt: float) -> tuple[int, int]:
        x, y, th = self.pose
        mid = th + 0.5 * w * dt  # the heading halfway through the step
        self.pose = (x + v * dt * math.cos(mid), y + v * dt * math.sin(mid), th + w * dt)
        self.ticks[0] += (v - w * self.base / 2) * dt * self.scale / M_PER_TICK
        self.ticks[1] += (v + w * self.base / 2) * dt * self.scale / M_PER_TICK
        return round(self.ticks[0]), round(self.ticks[1])


def drive_loop(core: LocalizerCore, robot: Robot) -> tuple[list[float], tuple[float, ...]]:
    """Drive 3 m, turn left, 2 m, turn left, 2.5 m at 10 Hz, an encoder reading and a scan
    per step; returns the position errors [m] and the odometry-only end pose (map frame)."""
    rng = np.random.default_rng(1)
    legs = [(0.3, 0.0, 3.0 / 0.3), (0.0, 0.5, math.pi / 2 / 0.5)] * 2 + [(0.3, 0.0, 2.5 / 0.3)]
    errors, t = [], 0.0
    core.on_encoders(t, *robot.step(0.0, 0.0, 0.1))
    for v, w, duration in legs:
        for _ in range(round(duration / 0.1)):
            t += 0.1
            core.on_encoders(t, *robot.step(v, w, 0.1))
            x, y, _ = core.on_scan(t, ANGLE_MIN, ANGLE_INC, RANGE_MAX, scan(robot.pose, rng))
            errors.append(math.dist((x, y), robot.pose[:2]))
    start = (1.0, 1.0, 0.0)
    return errors, compose(start, (0.0, 0.0, 0.0), core.odometry.pose)


def test_compose_moves_the_estimate_by_the_odometry_in_the_robots_frame() -> None:
    assert compose((1.0, 2.0, 0.3), (5.0, 5.0, 1.0), (5.0, 5.0, 1.0)) == pytest.approx(
        (1.0, 2.0, 0.3)
    )
    # one metre forward in odom (heading pi/2 there) is one metre along the estimate's heading
    x, y, th = compose((1.0, 2.0, 0.0), (0.0, 0.0, math.pi / 2), (0.0, 1.0, math.pi))
    assert (x, y, th) == pytest.approx((2.0, 2.0, math.pi / 2))
    assert compose((0.0, 0.0, 3.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.5))[2] == pytest.approx(
        3.5 - 2 * math.pi
    )


def test_it_tracks_the_truth_where_odometry_alone_drifts() -> None:
    core = make_core()
    robot = Robot((1.0, 1.0, 0.0), base_ratio=1.04, scale=1.03)
    errors, odometry_only = drive_loop(core, robot)
    assert math.dist(odometry_only[:2], robot.pose[:2]) > 0.25  # the drift it corrects
    assert max(errors) < 0.1, max(errors)
    assert abs(math.remainder(core.pose[2] - robot.pose[2], math.tau)) < 0.05
    # AMCL-style: the filter ran on motion only (7.5 m, pi rad), not on every scan
    assert 50 <= core.updates <= 120 < core.scans
    assert 0 < core.filter.resamples <= core.updates


def test_between_filter_runs_the_pose_is_the_estimate_carried_by_odometry() -> None:
    core = make_core(update_distance=0.5)
    robot = Robot((1.0, 1.0, 0.0))
    core.on_encoders(0.0, *robot.step(0.0, 0.0, 0.1))
    for i in range(1, 5):  # 0.4 m: short of the 0.5 m that runs the filter
        core.on_encoders(0.1 * i, *robot.step(1.0, 0.2, 0.1))
        pose = core.on_scan(0.1 * i, ANGLE_MIN, ANGLE_INC, RANGE_MAX, scan(robot.pose))
        assert pose == pytest.approx(robot.pose, abs=2e-3)
    assert core.updates == 0 and not core.needs_update()
    core.on_encoders(0.5, *robot.step(2.0, 0.0, 0.1))
    assert core.needs_update()
    core.on_scan(0.5, ANGLE_MIN, ANGLE_INC, RANGE_MAX, scan(robot.pose))
    assert core.updates == 1 and not core.needs_update()


def test_turning_in_place_runs_the_filter_by_angle() -> None:
    core = make_core(update_angle=0.2)
    robot = Robot((1.0, 1.0, 0.0))
    core.on_encoders(0.0, *robot.step(0.0, 0.0, 0.1))
    for i in range(1, 11):  # 0.5 rad/s for 1 s: 0.5 rad, two runs at 0.2 rad each
        core.on_encoders(0.1 * i, *robot.step(0.0, 0.5, 0.1))
        core.on_scan(0.1 * i, ANGLE_MIN, ANGLE_INC, RANGE_MAX, scan(robot.pose))
    assert core.updates == 2


def test_no_scan_before_the_first_encoder_reading_runs_the_filter() -> None:
    core = make_core()
    assert core.on_scan(0.0, ANGLE_MIN, ANGLE_INC, RANGE_MAX, scan((1.0, 1.0, 0.0))) == (
        1.0,
        1.0,
        0.0,
    )
    assert core.updates == 0 and core.pose_ticks is None


def test_a_scan_with_no_echo_moves_the_particles_but_weighs_nothing() -> None:
    core = make_core()
    robot = Robot((1.0, 1.0, 0.0))
    core.on_encoders(0.0, *robot.step(0.0, 0.0, 0.1))
    core.on_encoders(0.1, *robot.step(2.0, 0.0, 0.1))  # 0.2 m
    x, _, _ = core.on_scan(0.1, ANGLE_MIN, ANGLE_INC, RANGE_MAX, [RANGE_MAX] * 181)
    assert core.updates == 1 and x == pytest.approx(1.2, abs=0.05)


def test_few_beams_and_particles_are_what_it_weighs() -> None:
    core = make_core(particles=40, beams=12)
    assert core.filter.particles.shape == (40, 3)
    robot = Robot((1.0, 1.0, 0.0))
    core.on_encoders(0.0, *robot.step(0.0, 0.0, 0.1))
    core.on_encoders(0.1, *robot.step(2.0, 0.0, 0.1))
    used = []
    original = core.filter.sensor_update

    def spy(ranges: np.ndarray, angles: np.ndarray, range_max: float) -> int:
        used.append(len(ranges))
        return original(ranges, angles, range_max)

    core.filter.sensor_update = spy  # type: ignore[method-assign]
    core.on_scan(0.1, ANGLE_MIN, ANGLE_INC, RANGE_MAX, scan(robot.pose))
    assert used == [12]


def test_resampling_waits_for_the_weights_to_degenerate() -> None:
    never = make_core(resample_ess=1e-9)
    always = make_core(resample_ess=1.0)
    for core in (never, always):
        robot = Robot((1.0, 1.0, 0.0))
        core.on_encoders(0.0, *robot.step(0.0, 0.0, 0.1))
        for i in range(1, 11):  # 0.15 m a step: a filter run each
            core.on_encoders(0.1 * i, *robot.step(1.5, 0.0, 0.1))
            core.on_scan(0.1 * i, ANGLE_MIN, ANGLE_INC, RANGE_MAX, scan(robot.pose))
    assert never.updates == always.updates == 10
    assert never.filter.resamples == 0 and always.filter.resamples == 10
    n = never.filter.weights.size
    assert 1.0 <= never.filter.effective_sample_size() < n
    assert always.filter.effective_sample_size() == pytest.approx(n)


def test_an_implausible_reading_is_refused_and_becomes_the_reference() -> None:
    core = make_core()
    robot = Robot((1.0, 1.0, 0.0))
    core.on_encoders(0.0, *robot.step(0.0, 0.0, 0.1))
    core.on_encoders(0.1, *robot.step(1.0, 0.0, 0.1))
    before = core.pose
    left, right = robot.step(1.0, 0.0, 0.1)
    with pytest.raises(ImplausibleReading, match="exceeds"):
        core.on_encoders(0.2, left + 2**31, right + 2**31)
    assert core.pose == before and core.rejected == 1
    # the counters stay re-based: the next reading is integrated from the jumped one
    left, right = robot.step(1.0, 0.0, 0.1)
    x, y, _ = core.on_encoders(0.3, left + 2**31, right + 2**31)
    assert x == pytest.approx(before[0] + 0.1, abs=1e-3) and y == pytest.approx(before[1])
    # a stamp from the far future licenses no jump either
    with pytest.raises(ImplausibleReading):
        core.on_encoders(1e300, 0, 0)
    assert core.pose == pytest.approx((x, y, 0.0)) and core.rejected == 2


def test_resume_advances_the_checkpoint_pose_by_the_ticks_since() -> None:
    core = make_core()
    core.resume((2.0, 1.0, math.pi / 2), (1000, 1000), 10.0)
    assert core.pose == (2.0, 1.0, math.pi / 2) and core.pose_ticks is None
    step = round(0.5 / M_PER_TICK)  # both wheels 0.5 m: 0.5 m ahead (+y)
    x, y, th = core.on_encoders(12.0, 1000 + step, 1000 + step)
    assert (x, y, th) == pytest.approx((2.0, 1.5, math.pi / 2), abs=1e-3)
    assert core.pose_ticks == (1000 + step, 1000 + step)


def test_resume_keeps_the_pose_when_the_ticks_belong_to_another_run() -> None:
    stale = make_core()
    stale.resume((2.0, 1.0, 0.3), (500_000, 500_000), 100.0)
    # a simulator started afresh: its clock and counters begin again
    assert stale.on_encoders(0.1, 0, 0) == pytest.approx((2.0, 1.0, 0.3))
    implausible = make_core()
    implausible.resume((2.0, 1.0, 0.3), (0, 0), 10.0)
    assert implausible.on_encoders(10.1, 10**8, 10**8) == pytest.approx((2.0, 1.0, 0.3))
    assert implausible.filter.spread() > 0.2  # less sure of it than of a fresh start


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("particles", 0, "particles"),
        ("beams", 1.5, "beams"),
        ("update_distance", -0.1, "update_distance"),
        ("update_angle", math.nan, "update_angle"),
        ("resample_ess", 0.0, "resample_ess"),
        ("max_wheel_speed", 0.0, "max_wheel_speed"),
    ],
)
def test_bad_configuration_is_a_clear_error(field: str, value: float, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        kwargs: dict[str, Any] = {field: value}
        LocalizerConfig(**kwargs)


def test_config_round_trips_and_refuses_unknown_fields() -> None:
    config = LocalizerConfig(particles=60, update_angle=0.3)
    assert LocalizerConfig.from_dict(config.to_dict()) == config
    with pytest.raises(ValueError, match="bogus"):
        LocalizerConfig.from_dict({"bogus": 1})
    mcl = config.filter_config()
    assert mcl.num_particles == 60 and mcl.laser_skip == 1
    assert math.radians(mcl.integrate_angle_deg) == pytest.approx(0.3)


def test_a_localizer_that_comes_up_late_counts_the_ticks_since_the_start() -> None:
    """The simulator's counters read (0, 0) at the start pose: a localizer whose first
    reading comes after the robot moved starts from where the odometry says it is."""
    core = make_core()
    robot = Robot((1.0, 1.0, 0.0))
    for _ in range(10):
        ticks = robot.step(0.3, 0.4, 0.1)  # 0.3 m on an arc, before the localizer is up
    x, y, th = core.on_encoders(1.0, *ticks)
    # the ticks tell the 0.4 rad turn but not the path: a little of the 0.3 m is uncertain
    assert math.dist((x, y), robot.pose[:2]) < 0.05
    assert th == pytest.approx(robot.pose[2], abs=1e-3)
    core.on_encoders(1.1, *robot.step(1.5, 0.0, 0.1))
    x, y, _ = core.on_scan(1.1, ANGLE_MIN, ANGLE_INC, RANGE_MAX, scan(robot.pose))
    assert math.dist((x, y), robot.pose[:2]) < 0.05 and core.updates == 1
    blind = make_core(start_ticks=None)  # the first reading is the start, whatever it reads
    assert blind.on_encoders(1.0, *ticks) == (1.0, 1.0, 0.0)


def test_a_resume_after_a_turn_round_spreads_wide_then_goes_back_to_few_particles() -> None:
    """Down while the robot drove 1.5 m, turned round and drove 1 m back: the ticks say
    2.5 m and pi rad, not where. The cloud is widened, with more particles, and converges."""
    robot = Robot((1.0, 1.0, 0.0), base_ratio=1.02)
    ticks = robot.step(0.0, 0.0, 0.1)
    for v, w, steps in ((0.3, 0.0, 50), (0.0, 0.5, 63), (0.3, 0.0, 33)):
        for _ in range(steps):
            ticks = robot.step(v, w, 0.1)
    core = make_core()
    core.resume((1.0, 1.0, 0.0), (0, 0), 0.0)
    t = 15.0
    guess = core.on_encoders(t, *ticks)
    assert math.dist(guess[:2], robot.pose[:2]) > 0.5  # one step over the gap is far off
    assert core.filter.weights.size > core.config.particles
    rng = np.random.default_rng(2)
    for _ in range(40):  # on, 1.2 m back towards the start
        t += 0.1
        core.on_encoders(t, *robot.step(0.3, 0.0, 0.1))
        x, y, _ = core.on_scan(t, ANGLE_MIN, ANGLE_INC, RANGE_MAX, scan(robot.pose, rng))
    assert math.dist((x, y), robot.pose[:2]) < 0.15
    assert core.filter.weights.size == core.config.particles
