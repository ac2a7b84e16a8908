"""geometry.grid: world <-> cell maths, scalars and arrays."""

from __future__ import annotations

import numpy as np
import pytest

from geometry.grid import cell_to_world, world_to_cell

GRID = {"origin": (-1.0, 2.0), "resolution": 0.25}


def test_world_to_cell_values():
    assert world_to_cell(-1.0, 2.0, **GRID) == (0, 0)  # the lower-left corner is in cell 0
    assert world_to_cell(-0.76, 2.49, **GRID) == (0, 1)
    assert world_to_cell(-0.75, 2.5, **GRID) == (1, 2)  # a cell's far edge is the next cell
    assert world_to_cell(-1.01, 1.99, **GRID) == (-1, -1)  # floor, not truncation


def test_cell_to_world_is_the_centre():
    assert cell_to_world(0, 0, **GRID) == (-0.875, 2.125)
    assert cell_to_world(-1, 3, **GRID) == (-1.125, 2.875)


def test_scalar_types():
    ix, iy = world_to_cell(0.3, 2.7, **GRID)
    assert type(ix) is int and type(iy) is int
    ix, iy = world_to_cell(np.float64(0.3), np.float32(2.7), **GRID)
    assert type(ix) is int and type(iy) is int
    x, y = cell_to_world(np.int64(2), 3, **GRID)
    assert type(x) is float and type(y) is float
    assert (x, y) == (-0.375, 2.875)


def test_round_trip_scalars():
    for ix in range(-5, 12):
        for iy in range(-3, 7):
            assert world_to_cell(*cell_to_world(ix, iy, **GRID), **GRID) == (ix, iy)


def test_round_trip_arrays():
    ix, iy = np.meshgrid(np.arange(-4, 9), np.arange(-2, 6))
    x, y = cell_to_world(ix, iy, **GRID)
    assert x.shape == ix.shape and x.dtype == float
    jx, jy = world_to_cell(x, y, **GRID)
    assert jx.dtype == np.int64 and jy.dtype == np.int64
    assert np.array_equal(jx, ix) and np.array_equal(jy, iy)


def test_arrays_agree_with_scalars():
    rng = np.random.default_rng(3)
    xs, ys = rng.uniform(-3.0, 3.0, 200), rng.uniform(0.0, 5.0, 200)
    ix, iy = world_to_cell(xs, ys, **GRID)
    assert [tuple(map(int, c)) for c in zip(ix, iy, strict=True)] == [
        world_to_cell(float(x), float(y), **GRID) for x, y in zip(xs, ys, strict=True)
    ]


def test_lists_are_arrays():
    ix, iy = world_to_cell([-1.0, 0.0], [2.0, 3.0], **GRID)
    assert list(ix) == [0, 4] and list(iy) == [0, 4]


@pytest.mark.parametrize(
    ("x", "error"), [(float("nan"), ValueError), (float("inf"), OverflowError)]
)
def test_non_finite_is_an_error(x, error):
    with pytest.raises(error):
        world_to_cell(x, 0.0, **GRID)
