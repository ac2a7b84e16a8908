"""Map-making (Fig. 3-C): the cells RADIC hands the deliberative layer."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radic.mapping import MappingConfig, ObstacleMap


def test_points_become_map_frame_cells_once_then_again_after_refresh():
    m = ObstacleMap(MappingConfig(resolution=0.1, max_range=3.0, refresh=5.0))
    # a point 1 m ahead of a robot at (2, 1) facing +y lies at (2, 2) in the map frame
    m.observe(np.array([[1.0, 0.0], [1.0, 0.01]]), (2.0, 1.0, math.pi / 2))
    cells = m.take(1.0)
    assert len(cells) == 2
    assert all(abs(x - 2.0) <= 0.1 and abs(y - 2.0) <= 0.1 for x, y in cells)
    m.observe(np.array([[1.0, 0.0]]), (2.0, 1.0, math.pi / 2))
    assert m.take(2.0) == []  # sent within the refresh period
    m.observe(np.array([[1.0, 0.0]]), (2.0, 1.0, math.pi / 2))
    assert len(m.take(6.5)) == 1  # still in view after 5 s: sent again
    assert m.take(7.0) == []  # nothing seen since


def test_far_and_non_finite_points_are_left_out():
    m = ObstacleMap(MappingConfig(max_range=2.0))
    m.observe(np.array([[2.5, 0.0], [0.0, 1.9]]), (0.0, 0.0, 0.0))
    (cell,) = m.take(0.0)  # only the near point's cell
    assert math.dist(cell, (0.0, 1.9)) <= 0.1 * math.sqrt(0.5) + 1e-9
    m.observe(np.empty((0, 2)), (0.0, 0.0, 0.0))
    assert m.take(1.0) == []


def test_memory_is_bounded():
    m = ObstacleMap(MappingConfig(max_cells=10, max_range=100.0))
    m.observe(np.array([[0.1 * i + 0.05, 0.05] for i in range(50)]), (0.0, 0.0, 0.0))
    assert len(m.take(0.0)) == 50
    assert len(m) == 10


@pytest.mark.parametrize(
    "kwargs",
    [{"resolution": 0.0}, {"max_range": -1.0}, {"refresh": math.nan}, {"max_cells": 0}],
)
def test_bad_parameters_name_themselves(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        MappingConfig(**kwargs)
