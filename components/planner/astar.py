"""8-connected A* on a boolean occupancy grid (pure: numpy + heapq).

Moves go to the 8 neighbouring cells; a straight move costs 1 cell, a diagonal one sqrt(2)
cells, each times ``1 + extra`` of the cell moved into when an ``extra`` cost grid is given
(a clearance cost, say: see :mod:`components.planner.core`). A diagonal move is allowed only
if both cells it cuts past are free (no squeezing between two blocked cells that touch at a
corner). The heuristic is the octile distance, which is admissible and consistent for these
costs, so the path returned is a cheapest one (the extra costs are >= 0, so the heuristic
stays admissible). Ties on f are broken towards larger g (deeper nodes first), which cuts
expansions on open maps; the tie-break term (``TIE * g`` < 1e-6 cells on any grid of up to
1000 x 1000) is smaller than the smallest difference between two distinct path costs ``a +
b*sqrt(2)``, so without extra costs it never reorders them.

Speed: the grid is padded with a ring of blocked cells, so neighbours need no bounds
checks, and flattened to Python ``bytearray``/``list`` for O(1) element access (numpy
element access from Python is slower); the heuristic is precomputed for all cells with
numpy; heap entries are 2-tuples; the eight moves are unrolled. See benchmarks/bench_layers.py.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

SQRT2 = math.sqrt(2.0)
TIE = 1e-9
"""Weight of g in the heap key's tie-break (see ``astar``)."""

Cell = tuple[int, int]

__all__ = ["SQRT2", "AStarResult", "astar", "octile"]


@dataclass(frozen=True)
class AStarResult:
    """Outcome of one search: ``cells`` from start to goal (empty if none), ``cost`` [cells]."""

    cells: tuple[Cell, ...]
    cost: float
    expanded: int

    @property
    def found(self) -> bool:
        """True if a path was found."""
        return bool(self.cells)


def octile(a: Cell, b: Cell) -> float:
    """Octile distance [cells] between cells ``a`` and ``b`` (the 8-connected free-space cost)."""
    dx, dy = abs(a[0] - b[0]), abs(a[1] - b[1])
    return max(dx, dy) + (SQRT2 - 1.0) * min(dx, dy)


def astar(
    blocked: np.ndarray, start: Cell, goal: Cell, extra: np.ndarray | None = None
) -> AStarResult:
    """Cheapest 8-connected path over free cells of ``blocked[iy, ix]`` from start to goal.

    ``start`` and ``goal`` are ``(ix, iy)``; ``extra[iy, ix]`` (>= 0, the shape of
    ``blocked``), if given, multiplies the cost of every move into a cell by ``1 + extra``.
    The start cell may itself be blocked (the robot stands where it stands); the goal must
    be free. Returns an empty result if the goal is blocked, outside the grid or
    unreachable.

    """
    occ = np.asarray(blocked, dtype=bool)
    ny, nx = occ.shape
    sx, sy = start
    gx, gy = goal
    if not (0 <= sx < nx and 0 <= sy < ny and 0 <= gx < nx and 0 <= gy < ny):
        return AStarResult((), math.inf, 0)
    if occ[gy, gx]:
        return AStarResult((), math.inf, 0)
    if (sx, sy) == (gx, gy):
        return AStarResult(((sx, sy),), 0.0, 0)

    w = nx + 2
    pad = np.ones((ny + 2, w), dtype=bool)
    pad[1:-1, 1:-1] = occ
    s = (sy + 1) * w + (sx + 1)
    g = (gy + 1) * w + (gx + 1)
    pad.flat[s] = False  # leaving a blocked start is allowed
    free = bytearray((~pad).ravel().tobytes())
    if extra is None:
        mul = [1.0] * pad.size
    else:
        m = np.ones((ny + 2, w))
        m[1:-1, 1:-1] += np.maximum(np.asarray(extra, dtype=float), 0.0)
        mul = m.ravel().tolist()

    # Octile heuristic for every padded cell, as a plain list for fast indexing.
    ys, xs = np.divmod(np.arange(pad.size), w)
    dx = np.abs(xs - (gx + 1))
    dy = np.abs(ys - (gy + 1))
    hs = (np.maximum(dx, dy) + (SQRT2 - 1.0) * np.minimum(dx, dy)).tolist()

    inf = math.inf
    gcost = [inf] * pad.size
    parent = [-1] * pad.size
    # ``walk`` is free-and-not-yet-closed; ``free`` stays physical for the corner rule.
    # With a consistent heuristic a closed cell is final, so closing it is just clearing
    # its ``walk`` flag: one look-up per neighbour instead of two.
    walk = bytearray(free)
    gcost[s] = 0.0
    # Heap keys are f - TIE * g: ties on f go to the deeper node; TIE * g (< 1e-6 cells)
    # is far below the smallest gap between distinct path costs a + b*sqrt(2) without
    # extra costs; with them it can cost at most that much of optimality.
    tie = TIE
    heap: list[tuple[float, int]] = [(hs[s], s)]
    push, pop = heapq.heappush, heapq.heappop
    ne, nw, se, sw = w + 1, w - 1, -w + 1, -w - 1
    expanded = 0
    found = False
    # The eight moves are unrolled: this loop is the planner's whole cost.
    while heap:
        p = pop(heap)[1]
        if not walk[p]:
            continue  # a stale entry of a cell already closed
        walk[p] = 0
        expanded += 1
        if p == g:
            found = True
            break
        gp = gcost[p]
        q = p + 1
        if walk[q]:
            n = gp + 1.0 * mul[q]
            if n < gcost[q]:
                gcost[q] = n
                parent[q] = p
                push(heap, (n + hs[q] - n * tie, q))
        q = p - 1
        if walk[q]:
            n = gp + 1.0 * mul[q]
            if n < gcost[q]:
                gcost[q] = n
                parent[q] = p
                push(heap, (n + hs[q] - n * tie, q))
        q = p + w
        if walk[q]:
            n = gp + 1.0 * mul[q]
            if n < gcost[q]:
                gcost[q] = n
                parent[q] = p
                push(heap, (n + hs[q] - n * tie, q))
        q = p - w
        if walk[q]:
            n = gp + 1.0 * mul[q]
            if n < gcost[q]:
                gcost[q] = n
                parent[q] = p
                push(heap, (n + hs[q] - n * tie, q))
        east, west = free[p + 1], free[p - 1]
        if free[p + w]:
            if east:
                q = p + ne
                if walk[q]:
                    n = gp + SQRT2 * mul[q]
                    if n < gcost[q]:
                        gcost[q] = n
                        parent[q] = p
                        push(heap, (n + hs[q] - n * tie, q))
            if west:
                q = p + nw
                if walk[q]:
                    n = gp + SQRT2 * mul[q]
                    if n < gcost[q]:
                        gcost[q] = n
                        parent[q] = p
                        push(heap, (n + hs[q] - n * tie, q))
        if free[p - w]:
            if east:
                q = p + se
                if walk[q]:
                    n = gp + SQRT2 * mul[q]
                    if n < gcost[q]:
                        gcost[q] = n
                        parent[q] = p
                        push(heap, (n + hs[q] - n * tie, q))
            if west:
                q = p + sw
                if walk[q]:
                    n = gp + SQRT2 * mul[q]
                    if n < gcost[q]:
                        gcost[q] = n
                        parent[q] = p
                        push(heap, (n + hs[q] - n * tie, q))
    if not found:
        return AStarResult((), math.inf, expanded)
    path = []
    p = g
    while p != -1:
        iy, ix = divmod(p, w)
        path.append((ix - 1, iy - 1))
        p = parent[p]
    path.reverse()
    return AStarResult(tuple(path), gcost[g], expanded)
