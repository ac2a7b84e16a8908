"""Occupancy grid rasterised from map-frame polygons (pure: numpy only, no I/O).

Used by the planner (A* over the inflated grid) and, read-only, by the baseline
navigator for its map. All lengths are metres in the ``map`` frame (REP-103: x
forward/east, y left/north).

Layout
------
``occupied`` is a 2-D ``numpy`` bool array indexed ``occupied[iy, ix]`` (row = y, column
= x), shape ``(ny, nx)``. ``origin = (x0, y0)`` is the map-frame position of the
lower-left *corner* of cell ``(0, 0)``; cell ``(ix, iy)`` covers
``[x0 + ix*res, x0 + (ix+1)*res) x [y0 + iy*res, y0 + (iy+1)*res)`` and its centre is
``cell_to_world(ix, iy)``. Cells outside the array are outside the map; callers treat
them as blocked (``in_bounds``).

Rasterisation rule
------------------
With inflation radius ``r`` [m] a cell is occupied when

* the obstacle passes through the cell (edges are sampled at ``res/8``, and cells whose
  centre lies inside a polygon are marked), so thin walls are never lost, or
* its centre lies within ``r`` of the obstacle (exact point-to-polygon distance), i.e.
  a disc of radius ``r`` centred on the cell touches the obstacle, or
* its centre lies within ``r`` of the map bounds (the bounds are walls).

So with ``r`` = robot radius, a free cell is a place where the robot's centre can
stand without touching anything known: the configuration space of a disc robot.

Building a grid
---------------
``OccupancyGrid.from_world(world, resolution=..., inflate=..., include_unknown=False)``
accepts, without importing ``sim``:

* a scenario ``WorldSpec`` (anything with ``.bounds`` and ``.obstacles`` whose items have
  ``.polygon`` and ``.known``; obstacles with ``known=False`` are left out unless
  ``include_unknown``: the §5.3 unknown-obstacle runs),
* a ``protocol.messages.World`` (``.bounds`` and ``.polygons``; all treated as known),
* a plain ``(bounds, polygons)`` pair, or a mapping with ``"bounds"`` and either
  ``"polygons"`` or ``"obstacles"`` (items mappings with ``"polygon"``/``"known"``).

``OccupancyGrid.from_polygons(bounds, polygons, ...)`` is the plain-data entry point,
``OccupancyGrid.from_array(occupied, ...)`` wraps an existing array.

Errors: ``GridError`` (a ``ValueError``) names the offending argument.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import geometry.grid

Point = tuple[float, float]
Polygon = tuple[Point, ...]
Bounds = tuple[float, float, float, float]

__all__ = ["MAX_CELLS", "GridError", "OccupancyGrid", "dilate", "polygons_of_world"]

MAX_CELLS = 25_000_000
"""Most cells a rasterised grid may have (25 M bools is 25 MB, and the planner and the
baseline keep several arrays of that shape); a tiny resolution or huge bounds is an error."""


class GridError(ValueError):
    """Bad input to the grid (bounds, resolution, polygon); the message names the argument."""


def _check_bounds(bounds: Sequence[float]) -> Bounds:
    try:
        xmin, ymin, xmax, ymax = (float(b) for b in bounds)
    except (TypeError, ValueError) as exc:
        raise GridError(f"bounds must be (xmin, ymin, xmax, ymax) [m], got {bounds!r}") from exc
    if not all(math.isfinite(b) for b in (xmin, ymin, xmax, ymax)):
        raise GridError(f"bounds must be finite, got {bounds!r}")
    if not (xmax > xmin and ymax > ymin):
        raise GridError(f"bounds must have xmax > xmin and ymax > ymin, got {bounds!r}")
    return (xmin, ymin, xmax, ymax)


def _positive(value: Any, name: str, *, allow_zero: bool) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise GridError(f"{name} must be a number [m], got {value!r}") from exc
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        raise GridError(f"{name} must be {'>=' if allow_zero else '>'} 0 [m], got {value!r}")
    return v


def _check_polygon(poly: Iterable[Sequence[float]], index: int) -> np.ndarray:
    try:
        arr = np.asarray([(float(p[0]), float(p[1])) for p in poly], dtype=float)
    except (TypeError, ValueError, IndexError) as exc:
        raise GridError(f"polygon {index}: expected a sequence of (x, y) points [m]") from exc
    if arr.ndim != 2 or arr.shape[0] < 2:
        raise GridError(f"polygon {index}: needs at least 2 points, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise GridError(f"polygon {index}: coordinates must be finite")
    return arr


def polygons_of_world(world: Any, *, include_unknown: bool = False) -> tuple[Bounds, list]:
    """Extract ``(bounds, polygons)`` from a WorldSpec, a World message or plain data.

    See the module docstring for the accepted shapes. Obstacles marked ``known=False``
    are dropped unless ``include_unknown`` is true.
    """

    def known(item: Any) -> bool:
        flag = (
            item.get("known", True) if isinstance(item, Mapping) else getattr(item, "known", True)
        )
        return bool(flag) or include_unknown

    def poly_of(item: Any) -> Any:
        if isinstance(item, Mapping):
            if "polygon" not in item:
                raise GridError("obstacle mapping has no 'polygon' field")
            return item["polygon"]
        if hasattr(item, "polygon"):
            return item.polygon
        return item  # already a polygon

    if isinstance(world, Mapping):
        if "bounds" not in world:
            raise GridError("world mapping has no 'bounds' field")
        bounds = world["bounds"]
        if "obstacles" in world:
            polys = [poly_of(o) for o in world["obstacles"] if known(o)]
        else:
            polys = list(world.get("polygons", ()))
    elif hasattr(world, "bounds") and hasattr(world, "obstacles"):
        bounds = world.bounds
        polys = [poly_of(o) for o in world.obstacles if known(o)]
    elif hasattr(world, "bounds") and hasattr(world, "polygons"):
        bounds = world.bounds
        polys = list(world.polygons)
    elif isinstance(world, Sequence) and len(world) == 2:
        bounds, raw = world
        polys = [poly_of(o) for o in raw if known(o)]
    else:
        raise GridError(
            f"cannot read a world from {type(world).__name__}: expected a WorldSpec, a World "
            "message, a (bounds, polygons) pair or a mapping with 'bounds'"
        )
    return _check_bounds(bounds), polys


def _point_segment_dist(
    px: np.ndarray, py: np.ndarray, ax: float, ay: float, bx: float, by: float
) -> np.ndarray:
    """Distance [m] from points (px, py) to segment a-b (vectorised over points)."""
    dx, dy = bx - ax, by - ay
    len2 = dx * dx + dy * dy
    if len2 == 0.0:
        return np.hypot(px - ax, py - ay)
    t = np.clip(((px - ax) * dx + (py - ay) * dy) / len2, 0.0, 1.0)
    return np.hypot(px - (ax + t * dx), py - (ay + t * dy))


def _inside_polygon(px: np.ndarray, py: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd point-in-polygon test (vectorised over points)."""
    inside = np.zeros(px.shape, dtype=bool)
    n = poly.shape[0]
    for i in range(n):
        ax, ay = poly[i]
        bx, by = poly[(i + 1) % n]
        if ay == by:
            continue
        crosses = (ay > py) != (by > py)
        x_at = ax + (py - ay) * (bx - ax) / (by - ay)
        inside ^= crosses & (px < x_at)
    return inside


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """A boolean occupancy grid over a rectangle of the map frame.

    Args (keyword-only):
        occupied: bool array, shape (ny, nx), indexed ``[iy, ix]``; True = blocked.
        resolution: cell side [m], > 0.
        origin: map-frame (x, y) [m] of the lower-left corner of cell (0, 0).
        inflation: radius [m] the obstacles were already grown by (informative; 0 = raw).
    """

    occupied: np.ndarray
    resolution: float
    origin: Point = (0.0, 0.0)
    inflation: float = 0.0
    # Source geometry kept so that inflated() can re-rasterise exactly.
    _bounds: Bounds | None = field(default=None, repr=False)
    _polygons: tuple[np.ndarray, ...] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        occ = np.asarray(self.occupied, dtype=bool)
        if occ.ndim != 2 or occ.shape[0] < 1 or occ.shape[1] < 1:
            raise GridError(f"occupied must be a non-empty 2-D array, got shape {occ.shape}")
        if not (math.isfinite(self.resolution) and self.resolution > 0):
            raise GridError(f"resolution must be > 0 [m], got {self.resolution!r}")
        if not (math.isfinite(self.inflation) and self.inflation >= 0):
            raise GridError(f"inflation must be >= 0 [m], got {self.inflation!r}")
        occ.flags.writeable = False
        object.__setattr__(self, "occupied", occ)
        object.__setattr__(self, "resolution", float(self.resolution))
        object.__setattr__(self, "origin", (float(self.origin[0]), float(self.origin[1])))

    # ------------------------------------------------------------------ builders
    @classmethod
    def from_array(
        cls, occupied: np.ndarray, *, resolution: float, origin: Point = (0.0, 0.0)
    ) -> OccupancyGrid:
        """Wrap an existing ``[iy, ix]`` bool array (no source geometry)."""
        return cls(occupied=np.array(occupied, dtype=bool), resolution=resolution, origin=origin)

    @classmethod
    def from_polygons(
        cls,
        bounds: Sequence[float],
        polygons: Iterable[Iterable[Sequence[float]]],
        *,
        resolution: float,
        inflate: float = 0.0,
    ) -> OccupancyGrid:
        """Rasterise map-frame polygons inside ``bounds`` (walls), grown by ``inflate`` [m].

        ``bounds`` is (xmin, ymin, xmax, ymax) [m]; each polygon is a sequence of (x, y)
        [m] vertices (closed implicitly; 2 points = a thin wall segment).
        """
        b = _check_bounds(bounds)
        resolution = _positive(resolution, "resolution", allow_zero=False)
        inflate = _positive(inflate, "inflate", allow_zero=True)
        polys = tuple(_check_polygon(p, i) for i, p in enumerate(polygons))
        occ = _rasterise(b, polys, float(resolution), float(inflate))
        return cls(
            occupied=occ,
            resolution=float(resolution),
            origin=(b[0], b[1]),
            inflation=float(inflate),
            _bounds=b,
            _polygons=polys,
        )

    @classmethod
    def from_world(
        cls,
        world: Any,
        *,
        resolution: float,
        inflate: float = 0.0,
        include_unknown: bool = False,
    ) -> OccupancyGrid:
        """Grid of a scenario world (``WorldSpec``, ``World`` message or plain data).

        Obstacles with ``known=False`` are left out unless ``include_unknown``.
        """
        bounds, polys = polygons_of_world(world, include_unknown=include_unknown)
        return cls.from_polygons(bounds, polys, resolution=resolution, inflate=inflate)

    def inflated(self, radius: float) -> OccupancyGrid:
        """A copy with obstacles grown by a further ``radius`` [m].

        Grids built from polygons are re-rasterised exactly at ``inflation + radius``;
        grids from a bare array are dilated by a disc of ``radius`` measured between cell
        centres (exact to within one cell).
        """
        radius = _positive(radius, "radius", allow_zero=True)
        if self._polygons is not None and self._bounds is not None:
            total = self.inflation + radius
            occ = _rasterise(self._bounds, self._polygons, self.resolution, total)
            return OccupancyGrid(
                occupied=occ,
                resolution=self.resolution,
                origin=self.origin,
                inflation=total,
                _bounds=self._bounds,
                _polygons=self._polygons,
            )
        occ = dilate(self.occupied, radius / self.resolution)
        return OccupancyGrid(
            occupied=occ,
            resolution=self.resolution,
            origin=self.origin,
            inflation=self.inflation + radius,
        )

    # ------------------------------------------------------------------ geometry
    @property
    def shape(self) -> tuple[int, int]:
        """(ny, nx): rows (y) and columns (x)."""
        return self.occupied.shape  # type: ignore[return-value]

    @property
    def nx(self) -> int:
        """Number of columns (cells along x)."""
        return int(self.occupied.shape[1])

    @property
    def ny(self) -> int:
        """Number of rows (cells along y)."""
        return int(self.occupied.shape[0])

    @property
    def bounds(self) -> Bounds:
        """Map-frame (xmin, ymin, xmax, ymax) [m] covered by the cells."""
        x0, y0 = self.origin
        return (x0, y0, x0 + self.nx * self.resolution, y0 + self.ny * self.resolution)

    def world_to_cell(self, x: Any, y: Any) -> tuple[Any, Any]:
        """Cell (ix, iy) containing map point (x, y) [m]; ints, or int arrays for arrays.

        The result may lie outside the grid; check with ``in_bounds``.
        """
        return geometry.grid.world_to_cell(x, y, origin=self.origin, resolution=self.resolution)

    def cell_to_world(self, ix: Any, iy: Any) -> tuple[Any, Any]:
        """Map-frame centre (x, y) [m] of cell (ix, iy); floats, or arrays for arrays."""
        return geometry.grid.cell_to_world(ix, iy, origin=self.origin, resolution=self.resolution)

    def in_bounds(self, ix: Any, iy: Any) -> Any:
        """True where cell (ix, iy) is inside the array (bool, or bool array)."""
        ix = np.asarray(ix)
        iy = np.asarray(iy)
        ok = (ix >= 0) & (ix < self.nx) & (iy >= 0) & (iy < self.ny)
        return bool(ok) if ok.ndim == 0 else ok

    def is_free(self, ix: int, iy: int) -> bool:
        """True if cell (ix, iy) is inside the grid and not occupied."""
        return bool(self.in_bounds(ix, iy)) and not bool(self.occupied[iy, ix])

    def is_free_world(self, x: float, y: float) -> bool:
        """True if the cell containing map point (x, y) [m] is inside the grid and free."""
        return self.is_free(*self.world_to_cell(x, y))

    def occupied_fraction(self) -> float:
        """Fraction of cells occupied (0..1)."""
        return float(self.occupied.mean())


_EPS = 1e-9  # [m] tolerance on distance comparisons, so float noise keeps grids symmetric


def _nudge(direction: np.ndarray) -> np.ndarray:
    norm = float(np.hypot(*direction))
    return direction * (1e-7 / norm) if norm > 0 else direction


def _grid_shape(bounds: Bounds, res: float) -> tuple[int, int]:
    """(nx, ny) of a grid over ``bounds`` at ``res``; GridError naming both past MAX_CELLS."""
    xmin, ymin, xmax, ymax = bounds
    spans = ((xmax - xmin) / res, (ymax - ymin) / res)  # inf when res is near 0
    nx = ny = 0
    if all(s <= MAX_CELLS for s in spans):
        # The small epsilon keeps an exact multiple (20 m / 0.1 m) from growing a cell.
        nx, ny = (max(1, math.ceil(s - 1e-9)) for s in spans)
    if not (0 < nx * ny <= MAX_CELLS):
        raise GridError(
            f"resolution {res} m over bounds {tuple(bounds)} would need "
            f"{spans[0] * spans[1]:.3g} cells, more than the {MAX_CELLS:,} allowed "
            "(use a coarser resolution)"
        )
    return nx, ny


def _rasterise(
    bounds: Bounds, polys: tuple[np.ndarray, ...], res: float, inflate: float
) -> np.ndarray:
    xmin, ymin, xmax, ymax = bounds
    nx, ny = _grid_shape(bounds, res)
    occ = np.zeros((ny, nx), dtype=bool)
    xs = xmin + (np.arange(nx) + 0.5) * res
    ys = ymin + (np.arange(ny) + 0.5) * res

    if inflate > 0:
        # Bounds are walls: centres within `inflate` of the border are blocked.
        lim = inflate + _EPS
        occ[:, (xs - xmin <= lim) | (xmax - xs <= lim)] = True
        occ[(ys - ymin <= lim) | (ymax - ys <= lim), :] = True

    for poly in polys:
        lo = poly.min(axis=0) - inflate - res
        hi = poly.max(axis=0) + inflate + res
        i0 = max(0, int(math.floor((lo[0] - xmin) / res)))
        i1 = min(nx, int(math.ceil((hi[0] - xmin) / res)) + 1)
        j0 = max(0, int(math.floor((lo[1] - ymin) / res)))
        j1 = min(ny, int(math.ceil((hi[1] - ymin) / res)) + 1)
        if i0 < i1 and j0 < j1:
            px, py = np.meshgrid(xs[i0:i1], ys[j0:j1])
            mask = (
                _inside_polygon(px, py, poly)
                if poly.shape[0] >= 3
                else np.zeros(px.shape, dtype=bool)
            )
            if inflate > 0:
                n = poly.shape[0]
                edges = n if n >= 3 else 1
                dist = np.full(px.shape, np.inf)
                for i in range(edges):
                    a, b = poly[i], poly[(i + 1) % n]
                    dist = np.minimum(dist, _point_segment_dist(px, py, a[0], a[1], b[0], b[1]))
                mask |= dist <= inflate + _EPS
            occ[j0:j1, i0:i1] |= mask
        # Cells the outline passes through, so slivers thinner than a cell still block.
        # Samples are nudged towards the centroid so that an edge lying exactly on a
        # cell boundary marks the cell on the obstacle's side, not the one it touches.
        n = poly.shape[0]
        edges = n if n >= 3 else 1
        centroid = poly.mean(axis=0)
        for i in range(edges):
            a, b = poly[i], poly[(i + 1) % n]
            if n >= 3:
                a = a + _nudge(centroid - a)
                b = b + _nudge(centroid - b)
            steps = max(2, int(math.ceil(math.hypot(*(b - a)) / (res / 8.0))) + 1)
            t = np.linspace(0.0, 1.0, steps)
            ex = a[0] + t * (b[0] - a[0])
            ey = a[1] + t * (b[1] - a[1])
            cx = np.floor((ex - xmin) / res).astype(np.int64)
            cy = np.floor((ey - ymin) / res).astype(np.int64)
            ok = (cx >= 0) & (cx < nx) & (cy >= 0) & (cy < ny)
            occ[cy[ok], cx[ok]] = True
    return occ


def dilate(occ: np.ndarray, r_cells: float) -> np.ndarray:
    """Dilate by a disc of radius ``r_cells`` (cell-centre distance), row runs + cumsum."""
    if r_cells <= 0:
        return occ.copy()
    ny, nx = occ.shape
    r = int(math.floor(r_cells + 1e-9))
    out = occ.copy()
    # Horizontal dilation by half-width w, via a prefix sum over each row.
    cs = np.zeros((ny, nx + 1), dtype=np.int64)
    np.cumsum(occ, axis=1, out=cs[:, 1:])
    cols = np.arange(nx)
    hcache: dict[int, np.ndarray] = {}
    for dy in range(-r, r + 1):
        w = int(math.floor(math.sqrt(max(0.0, r_cells * r_cells - dy * dy)) + 1e-9))
        if w not in hcache:
            lo = np.clip(cols - w, 0, nx)
            hi = np.clip(cols + w + 1, 0, nx)
            hcache[w] = (cs[:, hi] - cs[:, lo]) > 0
        h = hcache[w]
        if dy >= 0:
            out[dy:, :] |= h[: ny - dy, :]
        else:
            out[: ny + dy, :] |= h[-dy:, :]
    return out
