"""Unit tests of the reactive layer's perceptual and motor schemas (plain values, no bus)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from components.reactive.schemas import (
    AVOID_INFINITE,
    ReactiveConfig,
    ReactiveConfigError,
    ReactiveLayer,
    Wander,
    avoid_obstacle,
    move_ahead,
    scan_points,
    sector_obstacles,
    sonar_points,
    vector_to_command,
)
from geometry.free_space import arc_free_distance, forward_free_distance


@dataclass(frozen=True)
class Scan:
    t: float
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    ranges: tuple[float, ...]


@dataclass(frozen=True)
class Sonar:
    t: float
    angles: tuple[float, ...]
    ranges: tuple[float, ...]
    fov: float
    range_min: float
    range_max: float


AVOID = {"robot_radius": 0.25, "sphere": 1.0, "margin": 0.15, "gain": 2.0}


def laser(t: float, ranges: list[float], rmax: float = 8.0) -> Scan:
    n = len(ranges)
    return Scan(
        t=t,
        angle_min=-math.pi / 2,
        angle_increment=math.pi / (n - 1),
        range_min=0.02,
        range_max=rmax,
        ranges=tuple(ranges),
    )


# ------------------------------------------------------------------ avoid-obstacle


def test_avoid_points_from_obstacle_to_robot_with_arkin_ramp_magnitude():
    # d = 1.0 - 0.25 = 0.75 from the surface: |V| = G (S - d)/(S - M) = 2 * 0.25 / 0.85
    vec, infinite = avoid_obstacle(np.array([[1.0, 0.0]]), **AVOID)
    assert not infinite
    assert vec[0] == pytest.approx(-2.0 * 0.25 / 0.85)
    assert vec[1] == pytest.approx(0.0)


def test_avoid_direction_is_away_from_an_oblique_obstacle():
    p = 0.8 * np.array([math.cos(0.7), math.sin(0.7)])
    vec, _ = avoid_obstacle(p[None, :], **AVOID)
    assert math.atan2(vec[1], vec[0]) == pytest.approx(0.7 - math.pi)
    assert float(np.hypot(*vec)) == pytest.approx(2.0 * (1.0 - 0.55) / 0.85)


def test_avoid_magnitude_is_linear_between_margin_and_sphere_and_zero_outside():
    mags = []
    for d in (0.16, 0.4, 0.6, 0.8, 0.99):
        vec, infinite = avoid_obstacle(np.array([[0.25 + d, 0.0]]), **AVOID)
        assert not infinite
        mags.append(float(np.hypot(*vec)))
    expected = [2.0 * (1.0 - d) / 0.85 for d in (0.16, 0.4, 0.6, 0.8, 0.99)]
    assert mags == pytest.approx(expected)
    # At the margin the magnitude equals the gain (the ramp's top).
    vec, infinite = avoid_obstacle(np.array([[0.25 + 0.15 + 1e-9, 0.0]]), **AVOID)
    assert float(np.hypot(*vec)) == pytest.approx(2.0, rel=1e-6)
    for r in (1.26, 3.0, 7.9):
        vec, infinite = avoid_obstacle(np.array([[0.0, r]]), **AVOID)
        assert not infinite and np.allclose(vec, 0.0)


def test_avoid_inside_margin_is_infinite_and_swamps_finite_obstacles():
    pts = np.array([[0.0, -0.3], [0.9, 0.0]])  # right side inside margin, ahead outside
    vec, infinite = avoid_obstacle(pts, **AVOID)
    assert infinite
    # Only the obstacle inside the margin counts: a unit vector pointing left (+y).
    assert vec == pytest.approx([0.0, 1.0])


def test_avoid_symmetric_obstacles_cancel_sideways():
    pts = np.array([[0.6, 0.4], [0.6, -0.4]])
    vec, _ = avoid_obstacle(pts, **AVOID)
    assert vec[1] == pytest.approx(0.0, abs=1e-12)
    assert vec[0] < 0


def test_avoid_without_obstacles_is_zero():
    vec, infinite = avoid_obstacle(np.zeros((0, 2)), **AVOID)
    assert not infinite and np.allclose(vec, 0.0)


# ------------------------------------------------------------------ wander, move-ahead


def test_wander_has_gain_magnitude_and_holds_heading_for_persistence_steps():
    w = Wander(gain=0.7, persistence=5, rng=np.random.default_rng(3))
    headings = []
    for _ in range(15):
        vec = w.step(0.0)
        assert float(np.hypot(*vec)) == pytest.approx(0.7)
        headings.append(math.atan2(vec[1], vec[0]))
    for block in range(3):
        chunk = headings[block * 5 : (block + 1) * 5]
        assert max(chunk) - min(chunk) == pytest.approx(0.0)
    assert headings[0] != headings[5] and headings[5] != headings[10]


def test_wander_is_reproducible_with_a_seed_and_held_in_the_floor_frame():
    a = Wander(gain=1.0, persistence=10, rng=np.random.default_rng(42))
    b = Wander(gain=1.0, persistence=10, rng=np.random.default_rng(42))
    va, vb = a.step(0.0), b.step(0.5)
    # Same floor-frame heading; the robot turned 0.5 rad, so the base-frame vector turns back.
    ang_a = math.atan2(va[1], va[0])
    ang_b = math.atan2(vb[1], vb[0])
    assert math.remainder(ang_a - ang_b - 0.5, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)


def test_move_ahead_vector():
    assert move_ahead(gain=0.4) == pytest.approx([0.4, 0.0])
    assert move_ahead(gain=1.0, heading=math.pi / 2) == pytest.approx([0.0, 1.0])


# ------------------------------------------------------------------ vector -> command


def test_vector_to_command_forward_sideways_backward():
    kw = {"max_speed": 0.3, "max_turn_rate": 1.2, "turn_gain": 2.0}
    assert vector_to_command(np.array([0.5, 0.0]), **kw) == pytest.approx((0.15, 0.0))
    # Magnitude above 1 saturates at max speed.
    assert vector_to_command(np.array([5.0, 0.0]), **kw) == pytest.approx((0.3, 0.0))
    v, w = vector_to_command(np.array([0.0, 1.0]), **kw)
    assert v == pytest.approx(0.0, abs=1e-12) and w == pytest.approx(1.2)
    v, w = vector_to_command(np.array([-1.0, -1e-3]), **kw)
    assert v == 0.0 and w == pytest.approx(-1.2)
    v, w = vector_to_command(np.array([1.0, 0.2]), **kw)
    phi = math.atan2(0.2, 1.0)
    assert w == pytest.approx(2.0 * phi)
    assert v == pytest.approx(0.3 * math.cos(phi))
    assert vector_to_command(np.zeros(2), **kw) == (0.0, 0.0)


# ------------------------------------------------------------------ perceptual schemas


def test_scan_points_drop_no_return_and_place_points_in_base_frame():
    ranges = [8.0] * 181
    ranges[90] = 2.0  # straight ahead
    ranges[180] = 1.0  # +90 deg, left
    pts = scan_points(laser(0.0, ranges))
    assert pts.shape == (2, 2)
    assert pts[0] == pytest.approx([2.0, 0.0], abs=1e-9)
    assert pts[1] == pytest.approx([0.0, 1.0], abs=1e-9)


def test_sonar_points_spread_each_echo_over_its_cone():
    r = Sonar(
        t=0.0,
        angles=(math.radians(10), math.radians(-90)),
        ranges=(1.5, 5.0),
        fov=math.radians(20),
        range_min=0.1,
        range_max=5.0,
    )
    pts = sonar_points(r, cone_samples=3)
    assert pts.shape == (3, 2)  # the -90 deg beam had no echo
    angles = sorted(math.degrees(math.atan2(y, x)) for x, y in pts)
    assert angles == pytest.approx([0.0, 10.0, 20.0], abs=1e-9)
    assert np.hypot(pts[:, 0], pts[:, 1]) == pytest.approx([1.5] * 3)


def test_sonar_echo_below_range_min_reads_as_range_min():
    r = Sonar(t=0.0, angles=(0.0,), ranges=(0.01,), fov=0.0, range_min=0.1, range_max=5.0)
    assert sonar_points(r, cone_samples=3) == pytest.approx(np.array([[0.1, 0.0]]))


def test_sector_obstacles_keep_the_nearest_point_per_sector():
    pts = np.array([[2.0, 0.0], [1.0, 0.05], [1.5, -0.05], [0.0, 3.0], [0.0, 2.5]])
    obs = sector_obstacles(pts, 8)
    assert len(obs) == 2
    assert any(np.allclose(o, [1.0, 0.05]) for o in obs)
    assert any(np.allclose(o, [0.0, 2.5]) for o in obs)


# ------------------------------------------------------------------ free distance


def test_forward_free_distance_of_a_disc():
    assert forward_free_distance(np.array([[1.0, 0.0]]), half_width=0.3) == pytest.approx(0.7)
    y = 0.2
    expect = 1.0 - math.sqrt(0.09 - y * y)
    assert forward_free_distance(np.array([[1.0, y]]), half_width=0.3) == pytest.approx(expect)
    assert forward_free_distance(np.array([[1.0, 0.5]]), half_width=0.3) == math.inf
    assert forward_free_distance(np.array([[-1.0, 0.0]]), half_width=0.3) == math.inf


def test_arc_free_distance_sees_obstacles_on_the_turning_path():
    # A point on the left, off the straight corridor but on a left arc of radius 1 m.
    p = np.array([[math.sin(0.5), 1 - math.cos(0.5)]])
    assert forward_free_distance(p, half_width=0.1) == math.inf
    free = arc_free_distance(p, half_width=0.1, curvature=1.0, horizon=1.0)
    assert 0.35 < free < 0.5
    assert arc_free_distance(p, half_width=0.1, curvature=-1.0, horizon=1.0) == 1.0


# ------------------------------------------------------------------ the layer


def test_layer_drives_forward_in_open_space_and_stamps_nothing_itself():
    layer = ReactiveLayer(config=ReactiveConfig(wander_gain=0.0, move_ahead_gain=1.0))
    v, w = layer.step(laser(1.0, [8.0] * 181))
    assert v == pytest.approx(0.3) and w == pytest.approx(0.0)
    assert layer.last["t"] == 1.0


def test_a_percept_stamped_in_the_future_is_not_fused_forever():
    layer = ReactiveLayer(config=ReactiveConfig(wander_gain=0.0, move_ahead_gain=1.0))
    glitch = Sonar(
        t=1000.0, angles=(0.17, -0.17), ranges=(0.45, 0.45), fov=0.26, range_min=0.1, range_max=5.0
    )
    layer.step(glitch)
    v, _ = layer.step(laser(1.0, [8.0] * 181))  # open space, stamped at the real time
    assert v == pytest.approx(0.3)


def test_layer_slows_for_an_obstacle_ahead_and_stops_before_it():
    cfg = ReactiveConfig(wander_gain=0.0, move_ahead_gain=1.0, avoid_gain=0.0)
    speeds = []
    for dist in (3.0, 0.9, 0.7, 0.5, 0.40, 0.36):
        layer = ReactiveLayer(config=cfg)
        ranges = [8.0] * 181
        ranges[90] = dist
        speeds.append(layer.step(laser(0.0, ranges))[0])
    assert speeds[0] == pytest.approx(0.3)
    assert all(a >= b for a, b in zip(speeds, speeds[1:], strict=False))
    assert speeds[3] < 0.3
    # free = 0.36 - (0.26 + 0.08) = 0.02 < stop_distance: no forward motion at all.
    assert speeds[-1] == 0.0


def test_layer_turns_away_from_a_wall_inside_the_margin_without_moving_forward():
    layer = ReactiveLayer(config=ReactiveConfig(move_ahead_gain=1.0))
    ranges = [8.0] * 181
    for i in range(100, 181):  # wall on the left, 0.35 m from the centre (inside margin)
        ranges[i] = min(8.0, 0.35 / max(math.sin(math.radians(i - 90)), 1e-3))
    v, w = layer.step(laser(0.0, ranges))
    assert layer.last["avoid_mode"] == AVOID_INFINITE
    assert w < 0  # turn right, away from the wall on the left
    assert v == pytest.approx(0.0, abs=1e-9)


def test_layer_never_reverses_on_random_scans():
    rng = np.random.default_rng(7)
    layer = ReactiveLayer(rng=np.random.default_rng(1))
    for k in range(300):
        ranges = rng.uniform(0.2, 8.0, 181).tolist()
        v, w = layer.step(laser(0.1 * k, ranges))
        assert 0.0 <= v <= 0.3 and abs(w) <= 1.2
        assert math.isfinite(v) and math.isfinite(w)


def test_layer_turns_in_place_when_boxed_in_head_on():
    layer = ReactiveLayer(config=ReactiveConfig(wander_gain=0.0))
    ranges = [8.0] * 181
    ranges[90] = 0.38  # dead ahead, inside the margin
    v, w = layer.step(laser(0.0, ranges))
    assert v == 0.0 and abs(w) > 0.5


def test_layer_fuses_a_recent_sonar_with_the_laser():
    cfg = ReactiveConfig(wander_gain=0.0, move_ahead_gain=1.0, avoid_gain=0.0)
    layer = ReactiveLayer(config=cfg)
    sonar = Sonar(t=0.0, angles=(0.0,), ranges=(0.36,), fov=0.0, range_min=0.1, range_max=5.0)
    layer.step(sonar)
    v, _ = layer.step(laser(0.1, [8.0] * 181))  # the laser misses it (glass?)
    assert v == 0.0
    v, _ = layer.step(laser(1.0, [8.0] * 181))  # the sonar percept is now too old
    assert v == pytest.approx(0.3)


def test_layer_respects_use_flags():
    layer = ReactiveLayer(config=ReactiveConfig(use_sonar=False))
    sonar = Sonar(t=0.0, angles=(0.0,), ranges=(1.0,), fov=0.1, range_min=0.1, range_max=5.0)
    assert not layer.accepts(sonar)
    assert layer.accepts(laser(0.0, [8.0] * 3))
    with pytest.raises(ValueError):
        layer.kind_of(object())


# ------------------------------------------------------------------ config


def test_config_round_trips_and_names_bad_fields():
    cfg = ReactiveConfig(max_speed=0.2, sectors=12, use_sonar=False)
    assert ReactiveConfig.from_dict(cfg.to_dict()) == cfg
    assert ReactiveConfig.from_dict({"max_speed": 1}).max_speed == 1.0
    with pytest.raises(ReactiveConfigError, match="max_sped"):
        ReactiveConfig.from_dict({"max_sped": 0.2})
    with pytest.raises(ReactiveConfigError, match="max_speed"):
        ReactiveConfig(max_speed=-1.0)
    with pytest.raises(ReactiveConfigError, match="avoid_margin"):
        ReactiveConfig(avoid_margin=2.0)
    with pytest.raises(ReactiveConfigError, match="sectors"):
        ReactiveConfig.from_dict({"sectors": 2.5})
    with pytest.raises(ReactiveConfigError, match="use_laser"):
        ReactiveConfig.from_dict({"use_laser": "yes"})


# ------------------------------------------------------------------ closed loop


class _Room:
    """A tiny kinematic world: a disc robot with acceleration limits, segments, ray casting."""

    def __init__(self, segments: np.ndarray) -> None:
        self.a = segments[:, 0:2]
        self.b = segments[:, 2:4]

    def cast(self, x: float, y: float, angles: np.ndarray, rmax: float) -> np.ndarray:
        d = np.column_stack((np.cos(angles), np.sin(angles)))  # (N, 2)
        e = self.b - self.a  # (M, 2)
        w = self.a - np.array([x, y])  # (M, 2)
        den = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (w[None, :, 0] * e[None, :, 1] - w[None, :, 1] * e[None, :, 0]) / den
            u = (w[None, :, 0] * d[:, None, 1] - w[None, :, 1] * d[:, None, 0]) / den
        ok = (np.abs(den) > 1e-12) & (t > 0) & (u >= 0) & (u <= 1)
        t = np.where(ok, t, np.inf)
        return np.minimum(t.min(axis=1), rmax)

    def clearance(self, x: float, y: float) -> float:
        e = self.b - self.a
        p = np.array([x, y]) - self.a
        s = np.clip((p * e).sum(1) / (e * e).sum(1), 0, 1)
        return float(np.hypot(*(p - s[:, None] * e).T).min())


def _box(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
    return [[x0, y0, x1, y0], [x1, y0, x1, y1], [x1, y1, x0, y1], [x0, y1, x0, y0]]


@pytest.mark.parametrize(
    ("sensor", "overrides"),
    [
        ("laser", {}),
        ("sonar", {}),
        # Stress: a fast, forward-pushing wander; only the governor keeps it off the rocks.
        ("laser", {"max_speed": 1.0, "wander_gain": 2.0, "move_ahead_gain": 1.0}),
    ],
)
def test_closed_loop_wander_in_a_cluttered_room_makes_no_contact(sensor, overrides):
    """120 s of wandering in a 5 m x 6 m room with rocks, 0.3 m/s^2 wheel accel, 10 Hz."""
    segs = _box(0, 0, 5, 6)
    for box in [
        (1.0, 1.2, 1.6, 1.8),
        (3.2, 1.0, 3.6, 1.5),
        (2.2, 3.0, 2.9, 3.4),
        (0.8, 4.3, 1.2, 4.9),
        (3.8, 4.0, 4.3, 4.8),
        (2.5, 5.2, 2.8, 5.5),
    ]:
        segs += _box(*box)
    room = _Room(np.array(segs, dtype=float))
    radius = 0.26
    layer = ReactiveLayer(
        config=ReactiveConfig(
            use_sonar=sensor == "sonar", use_laser=sensor == "laser", **overrides
        ),
        rng=np.random.default_rng(11),
    )
    x, y, th, v, w = 2.5, 2.2, 0.3, 0.0, 0.0
    cmd = (0.0, 0.0)
    dt, accel, half_base = 0.01, 0.3, 0.165
    min_clear = math.inf
    travelled = 0.0
    laser_angles = np.linspace(-math.pi / 2, math.pi / 2, 181)
    sonar_angles = np.radians([90, 50, 30, 10, -10, -30, -50, -90])
    fov = math.radians(20)
    for step in range(12000):
        if step % 10 == 0:
            t = step * dt
            if sensor == "laser":
                r = room.cast(x, y, th + laser_angles, 8.0)
                reading = Scan(
                    t=t,
                    angle_min=-math.pi / 2,
                    angle_increment=math.pi / 180,
                    range_min=0.02,
                    range_max=8.0,
                    ranges=tuple(r.tolist()),
                )
            else:
                cone = np.linspace(-fov / 2, fov / 2, 5)
                r = np.array([room.cast(x, y, th + a + cone, 5.0).min() for a in sonar_angles])
                reading = Sonar(
                    t=t,
                    angles=tuple(sonar_angles.tolist()),
                    ranges=tuple(r.tolist()),
                    fov=fov,
                    range_min=0.1,
                    range_max=5.0,
                )
            cmd = layer.step(reading)
        # Per-wheel acceleration limit, as the simulator's base does.
        vl_t, vr_t = cmd[0] - cmd[1] * half_base, cmd[0] + cmd[1] * half_base
        vl, vr = v - w * half_base, v + w * half_base
        vl += max(-accel * dt, min(accel * dt, vl_t - vl))
        vr += max(-accel * dt, min(accel * dt, vr_t - vr))
        v, w = (vl + vr) / 2, (vr - vl) / (2 * half_base)
        x += v * math.cos(th) * dt
        y += v * math.sin(th) * dt
        th += w * dt
        travelled += abs(v) * dt
        min_clear = min(min_clear, room.clearance(x, y) - radius)
    assert min_clear > 0.0, f"contact: clearance {min_clear:.3f} m"
    assert travelled > 8.0, f"robot barely wandered ({travelled:.2f} m)"
