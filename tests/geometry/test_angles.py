"""geometry.angles: wrap_angle's convention [-pi, pi), scalars and arrays."""

from __future__ import annotations

import math

import numpy as np
import pytest

from geometry.angles import TWO_PI, wrap_angle


@pytest.mark.parametrize(
    ("a", "expect"),
    [
        (0.0, 0.0),
        (1.0, 1.0),
        (-1.0, -1.0),
        (math.pi, -math.pi),  # the upper end belongs to the lower one
        (-math.pi, -math.pi),
        (3.0 * math.pi, -math.pi),
        (-3.0 * math.pi, -math.pi),
        (TWO_PI, 0.0),
        (1.5 * math.pi, -0.5 * math.pi),
        (-1.5 * math.pi, 0.5 * math.pi),
        (10.0, 10.0 - 2.0 * TWO_PI),
    ],
)
def test_values(a, expect):
    assert wrap_angle(a) == pytest.approx(expect, abs=1e-12)


def test_just_inside_the_ends():
    above_minus_pi = math.nextafter(-math.pi, 0.0)
    assert wrap_angle(above_minus_pi) == pytest.approx(above_minus_pi)
    assert wrap_angle(-1e-300) == pytest.approx(0.0)
    # one ulp below pi, a + pi rounds to 2 pi: the result is -pi, the same direction
    # (still inside [-pi, pi)); pinned so that a change of formula shows
    assert wrap_angle(math.nextafter(math.pi, 0.0)) == -math.pi
    assert wrap_angle(np.array([math.nextafter(math.pi, 0.0)]))[0] == -math.pi


def test_range_is_half_open():
    a = np.linspace(-20.0, 20.0, 10_001)
    w = wrap_angle(a)
    assert np.all(w >= -math.pi)
    assert np.all(w < math.pi)
    # the same direction: sin and cos unchanged
    assert np.allclose(np.sin(w), np.sin(a), atol=1e-9)
    assert np.allclose(np.cos(w), np.cos(a), atol=1e-9)


def test_scalars_give_floats_and_arrays_give_arrays():
    assert type(wrap_angle(1.0)) is float
    assert type(wrap_angle(4)) is float
    assert wrap_angle(4) == pytest.approx(4.0 - TWO_PI)
    w = wrap_angle([0.0, math.pi, 4.0])
    assert isinstance(w, np.ndarray) and w.shape == (3,)
    m = wrap_angle(np.full((2, 3), 7.0))
    assert m.shape == (2, 3)
    assert np.all(m == wrap_angle(7.0))


def test_array_and_scalar_paths_agree_to_the_bit():
    rng = np.random.default_rng(1)
    a = np.concatenate((rng.uniform(-50.0, 50.0, 2000), np.arange(-8, 9) * math.pi, [0.0, -0.0]))
    as_array = wrap_angle(a)
    as_scalars = np.array([wrap_angle(float(x)) for x in a])
    assert np.array_equal(as_array, as_scalars)


def test_numpy_scalar_stays_a_float():
    w = wrap_angle(np.float64(4.0))
    assert isinstance(w, float)
    assert w == wrap_angle(4.0)


def test_non_finite_scalars_give_nan_without_a_warning():
    # pytest runs with warnings as errors: a numpy RuntimeWarning would fail here
    assert math.isnan(wrap_angle(math.inf))
    assert math.isnan(wrap_angle(math.nan))
