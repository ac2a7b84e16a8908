"""Cell maths of a regular grid in the map frame.

Cell ``(ix, iy)`` of a grid with lower-left corner ``origin = (x0, y0)`` [m] and cell
side ``resolution`` [m] covers ``[x0 + ix*res, x0 + (ix+1)*res) x [y0 + iy*res,
y0 + (iy+1)*res)``; its centre is :func:`cell_to_world`. Indices may lie outside any
particular array: bounds are the caller's.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["cell_to_world", "world_to_cell"]


def _scalars(a: Any, b: Any) -> bool:
    return isinstance(a, int | float) and isinstance(b, int | float)


def world_to_cell(
    x: Any, y: Any, *, origin: tuple[float, float], resolution: float
) -> tuple[Any, Any]:
    """Cell (ix, iy) containing map point (x [m], y [m]): ``floor((x - x0) / res)``.

    Scalars give Python ints; arrays (or lists) give int64 arrays of their shape. A
    non-finite coordinate is a ValueError (nan) or OverflowError (inf) on the scalar
    path.
    """
    if _scalars(x, y):
        return (math.floor((x - origin[0]) / resolution), math.floor((y - origin[1]) / resolution))
    ix = np.floor((np.asarray(x, dtype=float) - origin[0]) / resolution)
    iy = np.floor((np.asarray(y, dtype=float) - origin[1]) / resolution)
    if ix.ndim == 0 and iy.ndim == 0:
        return int(ix), int(iy)
    return ix.astype(np.int64), iy.astype(np.int64)


def cell_to_world(
    ix: Any, iy: Any, *, origin: tuple[float, float], resolution: float
) -> tuple[Any, Any]:
    """Map-frame centre (x [m], y [m]) of cell (ix, iy): ``x0 + (ix + 0.5) * res``.

    Scalars (ints, numpy ints) give Python floats; arrays give float arrays.
    """
    if _scalars(ix, iy) or (np.ndim(ix) == 0 and np.ndim(iy) == 0):
        return (
            float(origin[0] + (float(ix) + 0.5) * resolution),
            float(origin[1] + (float(iy) + 0.5) * resolution),
        )
    x = origin[0] + (np.asarray(ix, dtype=float) + 0.5) * resolution
    y = origin[1] + (np.asarray(iy, dtype=float) + 0.5) * resolution
    return x, y
