"""Compass and field-detector adapters on the generic core."""

from __future__ import annotations

import math

import pytest

from radic.dead_reckoning import WheelGeometry
from radic.virtual_sensors import CompassRadic, FieldPoint, FieldRadic

GEOM = WheelGeometry(counts_per_rev=1000)


def ticks(dist):
    return round(dist / GEOM.c_m_left)


def test_compass_heading_from_dead_reckoning():
    c = CompassRadic(geometry=GEOM, start_theta=1.0)
    c.on_encoders(0.0, 0, 0)
    assert c.read(0.0).theta == pytest.approx(1.0)
    # turn in place by +pi/2: each wheel travels d*(pi/2)/2
    s = ticks(GEOM.wheel_base * math.pi / 4)
    c.on_encoders(1.0, -s, s)
    r = c.read(1.0)
    assert r.t == 1.0
    assert r.theta == pytest.approx(1.0 + math.pi / 2, abs=1e-3)
    c.on_encoders(2.0, -3 * s, 3 * s)  # another pi: wraps to [-pi, pi)
    assert c.read(2.0).theta == pytest.approx(1.0 + 1.5 * math.pi - 2 * math.pi, abs=1e-3)
    assert len(c.core.memory) == 1  # the reference goal never leaves M


def test_field_strength_by_distance_to_nearest_point():
    f = FieldRadic(
        geometry=GEOM,
        start_pose=(1.0, 1.0, math.pi / 2),
        points=[FieldPoint(1.0, 3.0, 1.0), FieldPoint(4.0, 1.0, 0.8)],
        falloff=0.5,
    )
    f.on_encoders(0.0, 0, 0)
    r = f.read(0.0)
    assert r.distance == pytest.approx(2.0)  # nearest: (1, 3)
    assert r.strength == pytest.approx(1.0 - 0.5 * 2.0)
    # drive 1.5 m forward (the robot faces +y in the map): now at (1, 2.5)
    n = ticks(1.5)
    f.on_encoders(1.0, n, n)
    r = f.read(1.0)
    assert r.distance == pytest.approx(0.5, abs=1e-3)
    assert r.strength == pytest.approx(0.75, abs=1e-3)


def test_field_without_points_reads_nothing():
    f = FieldRadic(geometry=GEOM, start_pose=(0, 0, 0), points=[])
    assert f.read(0.0).distance is None
