"""components.grid: rasterisation, inflation, conversions, input shapes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from components import grid as grid_module
from components.grid import MAX_CELLS, GridError, OccupancyGrid, polygons_of_world

BOX = [(0.5, 0.2), (0.7, 0.2), (0.7, 0.4), (0.5, 0.4)]


def test_box_aligned_to_cells_marks_exactly_its_cells():
    g = OccupancyGrid.from_polygons((0, 0, 2, 1), [BOX], resolution=0.1)
    assert g.shape == (10, 20)
    assert sorted(map(tuple, np.argwhere(g.occupied))) == [(2, 5), (2, 6), (3, 5), (3, 6)]


def test_conversions_round_trip_and_bounds():
    g = OccupancyGrid.from_polygons((-1.0, 2.0, 3.0, 4.0), [], resolution=0.25)
    assert g.bounds == (-1.0, 2.0, 3.0, 4.0)
    assert g.world_to_cell(-1.0, 2.0) == (0, 0)
    assert g.world_to_cell(-0.76, 2.49) == (0, 1)
    assert g.cell_to_world(0, 0) == (-0.875, 2.125)
    for ix, iy in [(0, 0), (3, 5), (15, 7)]:
        assert g.world_to_cell(*g.cell_to_world(ix, iy)) == (ix, iy)
    assert g.in_bounds(15, 7) and not g.in_bounds(16, 0) and not g.in_bounds(0, -1)
    ix, iy = g.world_to_cell(np.array([0.0, 1.0]), np.array([2.1, 3.9]))
    assert ix.tolist() == [4, 8] and iy.tolist() == [0, 7]
    assert not g.is_free_world(5.0, 3.0)  # outside the map counts as blocked


def test_inflation_is_a_disc_around_the_obstacle_and_bounds_are_walls():
    r = 0.3
    g = OccupancyGrid.from_polygons((0, 0, 4, 4), [BOX], resolution=0.05, inflate=r)
    xs, ys = g.cell_to_world(*np.meshgrid(np.arange(g.nx), np.arange(g.ny)))
    dx = np.maximum(np.maximum(0.5 - xs, xs - 0.7), 0)
    dy = np.maximum(np.maximum(0.2 - ys, ys - 0.4), 0)
    d_box = np.hypot(dx, dy)
    d_wall = np.minimum.reduce([xs, 4 - xs, ys, 4 - ys])
    expected = (d_box <= r + 1e-9) | (d_wall <= r + 1e-9)
    assert np.array_equal(g.occupied, expected)
    # inflated() on the raw grid gives the same result (exact re-rasterisation).
    raw = OccupancyGrid.from_polygons((0, 0, 4, 4), [BOX], resolution=0.05)
    assert np.array_equal(raw.inflated(r).occupied, g.occupied)
    assert raw.inflated(r).inflation == pytest.approx(r)


def test_dilation_of_a_bare_array_uses_centre_distance():
    occ = np.zeros((21, 21), dtype=bool)
    occ[10, 10] = True
    g = OccupancyGrid.from_array(occ, resolution=0.1).inflated(0.3)
    iy, ix = np.nonzero(g.occupied)
    d = np.hypot(ix - 10, iy - 10)
    assert d.max() <= 3.0 + 1e-9
    assert g.occupied.sum() == sum(
        1 for i in range(-3, 4) for j in range(-3, 4) if i * i + j * j <= 9
    )


def test_thin_wall_segment_is_never_lost():
    wall = [(0.03, 0.0), (0.03, 1.0)]  # a 2-point polygon: a wall of no thickness
    g = OccupancyGrid.from_polygons((0, 0, 1, 1), [wall], resolution=0.1)
    assert g.occupied[:, 0].all() and g.occupied[:, 1:].sum() == 0
    sliver = [(0.41, 0.0), (0.44, 0.0), (0.44, 1.0), (0.41, 1.0)]
    g = OccupancyGrid.from_polygons((0, 0, 1, 1), [sliver], resolution=0.1)
    assert g.occupied[:, 4].all() and g.occupied.sum() == 10


def test_world_shapes_and_unknown_obstacles():
    class Obstacle:
        def __init__(self, polygon, known):
            self.polygon, self.known = polygon, known

    class WorldSpec:
        bounds = (0, 0, 2, 2)
        obstacles = (Obstacle(BOX, True), Obstacle([(1, 1), (1.5, 1), (1.5, 1.5)], False))

    b, polys = polygons_of_world(WorldSpec())
    assert b == (0.0, 0.0, 2.0, 2.0) and len(polys) == 1
    assert len(polygons_of_world(WorldSpec(), include_unknown=True)[1]) == 2
    mapping = {"bounds": (0, 0, 2, 2), "obstacles": [{"polygon": BOX, "known": False}]}
    assert polygons_of_world(mapping)[1] == []
    g = OccupancyGrid.from_world(WorldSpec(), resolution=0.1, include_unknown=True)
    assert g.occupied[12, 12]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"bounds": (0, 0, 0, 1), "polygons": [], "resolution": 0.1}, "bounds"),
        ({"bounds": (0, 0, 1, 1), "polygons": [], "resolution": 0.0}, "resolution"),
        ({"bounds": (0, 0, 1, 1), "polygons": [], "resolution": 0.1, "inflate": -1}, "inflate"),
        ({"bounds": (0, 0, 1, 1), "polygons": [[(0, 0)]], "resolution": 0.1}, "polygon 0"),
        (
            {"bounds": (0, 0, 1, 1), "polygons": [[(0, 0), (math.nan, 1)]], "resolution": 0.1},
            "polygon 0",
        ),
    ],
)
def test_bad_input_names_the_argument(kwargs, match):
    with pytest.raises(GridError, match=match):
        OccupancyGrid.from_polygons(**kwargs)


def test_grid_size_is_capped_naming_resolution_and_bounds(monkeypatch):
    assert MAX_CELLS == 25_000_000
    # Far past the cap, and so fine that the cell count overflows a float: no allocation.
    for res in (1e-5, 1e-300):
        with pytest.raises(GridError, match=r"resolution .* over bounds \(0\.0, 0\.0, 10\.0"):
            OccupancyGrid.from_polygons((0, 0, 10, 10), [BOX], resolution=res)
    with pytest.raises(GridError, match="cells"):
        OccupancyGrid.from_polygons((-1e300, 0, 1e300, 1), [], resolution=1.0)
    # The cap itself is allowed, one more row is not; inflated() re-rasterises under it too.
    monkeypatch.setattr(grid_module, "MAX_CELLS", 100)
    assert OccupancyGrid.from_polygons((0, 0, 10, 10), [], resolution=1.0).shape == (10, 10)
    with pytest.raises(GridError, match="more than the 100 allowed"):
        OccupancyGrid.from_polygons((0, 0, 10, 11), [], resolution=1.0)


def test_planner_and_baseline_clis_reject_an_oversized_grid_at_startup(capsys):
    from components.baseline.node import cli as baseline_cli
    from components.planner.node import cli as planner_cli

    for cli in (planner_cli, baseline_cli):
        assert cli(["--scenario", "square", "--resolution", "1e-9"]) == 2
        err = capsys.readouterr().err
        assert "error: resolution 1e-09 m over bounds" in err and "cells" in err
        assert "Traceback" not in err


def test_grid_is_read_only():
    g = OccupancyGrid.from_polygons((0, 0, 1, 1), [], resolution=0.1)
    with pytest.raises(ValueError):
        g.occupied[0, 0] = True
    with pytest.raises(GridError, match="cannot read a world"):
        OccupancyGrid.from_world(42, resolution=0.1)
