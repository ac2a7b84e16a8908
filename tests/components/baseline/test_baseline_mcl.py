"""CARMEN-style Monte Carlo localization: EDT exactness, config round-trip, convergence."""

from __future__ import annotations

import math

import numpy as np
import pytest

from components.baseline.edt import distance_transform
from components.baseline.mcl import DiffDriveOdometry, MCLConfig, MonteCarloLocalizer
from components.baseline.node import build_parser, prepare
from components.grid import OccupancyGrid
from geometry.angles import wrap_angle
from sim.simulation import Simulation

RES = 0.05


def office_grid() -> OccupancyGrid:
    """A 10 x 8 m office: outer walls, two rooms off a corridor, doors, a desk and a pillar."""
    t = 0.1
    walls = [
        ((0, 0), (10, 0), (10, t), (0, t)),
        ((0, 8 - t), (10, 8 - t), (10, 8), (0, 8)),
        ((0, 0), (t, 0), (t, 8), (0, 8)),
        ((10 - t, 0), (10, 0), (10, 8), (10 - t, 8)),
        # corridor wall at y = 5 with two doors (x 2-3 and 6.5-7.5)
        ((0, 5), (2, 5), (2, 5 + t), (0, 5 + t)),
        ((3, 5), (6.5, 5), (6.5, 5 + t), (3, 5 + t)),
        ((7.5, 5), (10, 5), (10, 5 + t), (7.5, 5 + t)),
        # wall between the two rooms at x = 5
        ((5, 5), (5 + t, 5), (5 + t, 8), (5, 8)),
        # desk and pillar in the corridor/open area
        ((3.0, 1.5), (4.2, 1.5), (4.2, 2.1), (3.0, 2.1)),
        ((7.0, 2.5), (7.4, 2.5), (7.4, 2.9), (7.0, 2.9)),
    ]
    return OccupancyGrid.from_polygons((0, 0, 10, 8), walls, resolution=RES)


def cast(occ: np.ndarray, res: float, pose, angles: np.ndarray, range_max: float) -> np.ndarray:
    """Independent ray marcher (res/2 steps) over the grid: first occupied cell per beam."""
    x, y, th = pose
    steps = np.arange(0.0, range_max, res / 2.0)
    ang = th + angles[:, None]
    px = x + steps[None, :] * np.cos(ang)
    py = y + steps[None, :] * np.sin(ang)
    ix = np.floor(px / res).astype(int)
    iy = np.floor(py / res).astype(int)
    ny, nx = occ.shape
    inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
    hit = np.where(inside, occ[np.clip(iy, 0, ny - 1), np.clip(ix, 0, nx - 1)], True)
    first = np.argmax(hit, axis=1)
    ranges = np.where(hit.any(axis=1), steps[first], range_max)
    return np.minimum(ranges, range_max)


def test_edt_matches_brute_force() -> None:
    rng = np.random.default_rng(4)
    for _ in range(10):
        ny, nx = rng.integers(2, 30, 2)
        occ = rng.random((ny, nx)) < 0.08
        occ[rng.integers(ny), rng.integers(nx)] = True
        d = distance_transform(occ, 0.1)
        oy, ox = np.nonzero(occ)
        yy, xx = np.mgrid[0:ny, 0:nx]
        brute = np.sqrt(((yy[..., None] - oy) ** 2 + (xx[..., None] - ox) ** 2).min(axis=-1)) * 0.1
        assert np.allclose(d, brute)
        capped = distance_transform(occ, 0.1, max_distance=0.35)
        assert np.allclose(capped, np.minimum(brute, 0.35))


def test_config_round_trip_and_errors() -> None:
    c = MCLConfig(num_particles=100, laser_skip=2)
    assert MCLConfig.from_dict(c.to_dict()) == c
    assert MCLConfig().num_particles == 250 and MCLConfig().laser_skip == 3
    assert MCLConfig().update_distance == pytest.approx(0.2)
    with pytest.raises(ValueError, match="bogus"):
        MCLConfig.from_dict({"bogus": 1})
    with pytest.raises(ValueError, match="num_particles"):
        MCLConfig(num_particles=0)


def test_diff_drive_odometry_integrates_a_turn() -> None:
    odo = DiffDriveOdometry(wheel_diameter=0.2, wheel_base=0.4, counts_per_rev=100, gear_ratio=1)
    odo.update(0, 0)
    per_m = 100 / (math.pi * 0.2)
    # Spin in place a quarter turn: each wheel travels pi*0.4/4 m in opposite directions.
    arc = math.pi * 0.4 / 4
    x, y, th = odo.update(-round(arc * per_m), round(arc * per_m))
    assert th == pytest.approx(math.pi / 2, abs=0.01) and math.hypot(x, y) < 1e-3


def _drive(seed: int) -> tuple[float, float, float]:
    """Drive a loop through the office with biased odometry; return (mcl err, odo err, spread)."""
    grid = office_grid()
    occ = grid.occupied
    rng = np.random.default_rng(seed)
    angles = np.linspace(-math.pi / 2, math.pi / 2, 181)
    range_max = 8.0
    truth = np.array([1.0, 1.0, 0.0])
    mcl = MonteCarloLocalizer(occupied=occ, resolution=RES, origin=grid.origin, seed=seed)
    # Small initial spread around a start estimate that is itself 10 cm / 3 deg off.
    mcl.initialize(1.1, 0.92, math.radians(3), std_xy=0.1, std_theta=0.05)
    odom = np.array([0.0, 0.0, 0.0])
    dt = 0.1
    # Legs (v [m/s], w [rad/s], seconds): along the corridor, turn, up, turn, back.
    legs = [(0.3, 0.0, 18), (0.0, 0.5, math.pi), (0.3, 0.0, 8), (0.0, 0.5, math.pi), (0.3, 0.0, 14)]
    for v, w, dur in legs:
        for _ in range(int(round(dur / dt))):
            # Truth motion; odometry sees it with a 4% scale error and a heading bias.
            ds, dth = v * dt, w * dt
            truth[0] += ds * math.cos(truth[2] + dth / 2)
            truth[1] += ds * math.sin(truth[2] + dth / 2)
            truth[2] = wrap_angle(truth[2] + dth)
            ods = ds * 1.04 + rng.normal(0, 0.002)
            odth = dth * 1.03 + 0.004 * ds + rng.normal(0, 0.002)
            odom[0] += ods * math.cos(odom[2] + odth / 2)
            odom[1] += ods * math.sin(odom[2] + odth / 2)
            odom[2] = wrap_angle(odom[2] + odth)
            ranges = cast(occ, RES, truth, angles, range_max)
            ranges = np.minimum(ranges + rng.normal(0, 0.01, ranges.shape), range_max)
            mcl.update(tuple(odom), ranges, angles, range_max)
    # Dead reckoning alone from the true start (odom frame = map frame shifted to it).
    dead = np.array([1.0, 1.0]) + odom[:2]
    odo_err = float(np.hypot(*(dead - truth[:2])))
    x, y, _ = mcl.estimate()
    return float(math.hypot(x - truth[0], y - truth[1])), odo_err, mcl.spread()


@pytest.mark.parametrize("seed", [1, 2])
def test_mcl_converges_within_20cm_of_truth(seed: int) -> None:
    err, odo_err, spread = _drive(seed)
    assert err < 0.2, f"MCL error {err:.3f} m (dead reckoning {odo_err:.3f} m)"
    # The map is doing the work: odometry alone drifts well past the MCL error.
    assert odo_err > 2 * err and odo_err > 0.3
    assert spread < 0.3


def test_mcl_ignores_unmapped_obstacle_beams() -> None:
    """Beams that are outliers for (nearly) all particles are dropped, not believed."""
    grid = office_grid()
    mcl = MonteCarloLocalizer(occupied=grid.occupied, resolution=RES, origin=grid.origin, seed=0)
    mcl.initialize(1.0, 1.0, 0.0, std_xy=0.02, std_theta=0.01)
    angles = np.linspace(-math.pi / 2, math.pi / 2, 181)
    ranges = cast(grid.occupied, RES, (1.0, 1.0, 0.0), angles, 8.0)
    ranges[80:101] = 0.6  # a person standing in front, not in the map
    used = mcl.sensor_update(ranges, angles, 8.0)
    assert 0 < used < len(ranges[::3]) - 5
    x, y, _ = mcl.estimate()
    assert math.hypot(x - 1.0, y - 1.0) < 0.05


def drive_office(seed: int) -> dict:
    """Drive the real office scenario in the simulator, localizing as the baseline node does.

    The map and localizer come from the node's own ``prepare`` (known obstacles, bounds as
    walls, 0.05 m cells, carmen.ini defaults); encoders and laser scans are the
    simulator's outputs at 10 Hz (pymunk motion with the odometry error model on, ray-cast
    laser). A test-side controller on the true pose drives east along the corridor and
    south through door-2 into office-1. Returns the final truth and estimate, the MCL
    error and, for comparison, the error of dead reckoning from the same initial guess.
    """
    args = build_parser().parse_args(
        ["--scenario", "office", "--set", "odometry_error=true", "--set", f"seed={seed}"]
    )
    scenario, core = prepare(args)
    sim = Simulation(scenario=scenario)
    spec = scenario.robots[0]
    robot = sim.robots[spec.id]
    x0, y0, th0 = spec.start
    # A small initial spread around an estimate that is itself 14 cm and 4 deg off.
    guess = (x0 + 0.1, y0 - 0.1, th0 + math.radians(4))
    core.localizer.initialize(*guess, std_xy=0.1, std_theta=0.05)
    route = [(6.0, 4.0), (6.0, 1.8)]
    k = 0
    while k < len(route) and sim.t < 60.0:
        x, y, th = robot.pose
        if math.dist((x, y), route[k]) < 0.1:
            k += 1
            continue
        err = float(wrap_angle(math.atan2(route[k][1] - y, route[k][0] - x) - th))
        sim.command(spec.id, 0.3 if abs(err) < 0.3 else 0.0, max(-0.8, min(0.8, 2.0 * err)))
        for _ in range(10):  # 0.1 s of physics steps: one encoder reading and one scan
            for out in sim.step():
                if out.kind == "encoders":
                    core.on_encoders(out.t, out.data["left"], out.data["right"])
                elif out.kind == "scan":
                    d = out.data
                    ranges = np.asarray(d["ranges"], dtype=float)
                    angles = d["angle_min"] + d["angle_increment"] * np.arange(ranges.size)
                    core.localizer.update(core.odometry.pose, ranges, angles, d["range_max"])
    truth = robot.pose
    est = core.localizer.estimate()
    return {
        "arrived": k == len(route),
        "truth": truth,
        "estimate": est,
        "error": math.dist(est[:2], truth[:2]),
        "odo_error": math.dist(dead_reckon(guess, core.odometry.pose), truth[:2]),
        "updates": core.localizer.updates,
        "contacts": robot.collisions,
    }


def dead_reckon(
    start: tuple[float, float, float], odom: tuple[float, float, float]
) -> tuple[float, float]:
    """Map-frame (x, y) [m] of an odometry pose (odom frame at the origin) from ``start``."""
    x0, y0, th0 = start
    ox, oy, _ = odom
    return (
        x0 + ox * math.cos(th0) - oy * math.sin(th0),
        y0 + ox * math.sin(th0) + oy * math.cos(th0),
    )


@pytest.mark.parametrize("seed", [0, 1])
def test_mcl_converges_within_20cm_on_the_office_scenario_map(seed: int) -> None:
    run = drive_office(seed)
    assert run["arrived"] and run["contacts"] == 0
    assert run["updates"] >= 20  # the laser was incorporated along the way
    assert run["error"] < 0.2, (
        f"MCL error {run['error']:.3f} m (dead reckoning {run['odo_error']:.3f} m)"
    )
    # The map does the work: odometry alone from the same initial guess is far worse.
    assert run["error"] < 0.5 * run["odo_error"]
    assert drive_office(seed) == run  # seeded: a second run is identical
