"""Map-making (Fig. 3-C): the obstacles RADIC senses, returned to the deliberative layer.

§3 lets RADIC feed back to the deliberative layer what the reactive layer's sensors show;
Fig. 3-C is the case where that is a map. :class:`ObstacleMap` takes S-change's range
points (laser, else sonar; robot frame) with the pose they were taken at (map frame,
from :meth:`radic.navigation.NavigationRadic.pose_map`), keeps the cells of
``resolution`` [m] they fall in, and hands out, once per period, the cells seen since the
last batch that were not already sent within ``refresh`` s: new obstacles at once, and the
ones still in view again every ``refresh`` s, so a receiver that forgets cells not heard of
for a while (a box that moved away) keeps the ones that are still there.

Only points within ``max_range`` [m] count: far points carry the heading error of dead
reckoning the most, and a planner needs the obstacles near the robot's path, not the
far walls it already knows. The map holds at most ``max_cells`` cells (the oldest sent
are forgotten first), so memory stays bounded on any world.

Pure: no bus, no wall clock; times are sim-time stamps.
"""

from __future__ import annotations

import math
from collections import OrderedDict

import numpy as np

__all__ = ["MappingConfig", "ObstacleMap"]


class MappingConfig:
    """Map-making parameters: ``resolution`` [m] cell side; ``max_range`` [m] farthest
    range point used; ``refresh`` [s sim time] before a cell still in view is sent again;
    ``max_cells`` [1] cells remembered at most."""

    __slots__ = ("max_cells", "max_range", "refresh", "resolution")

    def __init__(
        self,
        *,
        resolution: float = 0.1,
        max_range: float = 3.0,
        refresh: float = 5.0,
        max_cells: int = 100_000,
    ) -> None:
        """Check and keep the parameters; ValueError names a bad one."""
        for name, value in (
            ("resolution", resolution),
            ("max_range", max_range),
            ("refresh", refresh),
        ):
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"mapping {name} must be a number, got {value!r}")
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"mapping {name} must be a positive finite number, got {value}")
        if isinstance(max_cells, bool) or not isinstance(max_cells, int) or max_cells < 1:
            raise ValueError(f"mapping max_cells must be an integer >= 1, got {max_cells!r}")
        self.resolution = float(resolution)
        self.max_range = float(max_range)
        self.refresh = float(refresh)
        self.max_cells = max_cells


class ObstacleMap:
    """The cells RADIC has seen occupied, and which of them to send next."""

    def __init__(self, config: MappingConfig | None = None) -> None:
        """An empty map with ``config`` (defaults: 0.1 m cells, 3 m range, 5 s refresh)."""
        self.config = config or MappingConfig()
        self._sent: OrderedDict[tuple[int, int], float] = OrderedDict()  # cell -> sent at [s]
        self._seen: set[tuple[int, int]] = set()  # seen since the last batch
        self.observed = 0  # range points taken
        self.sent_cells = 0  # cells handed out, counting repeats

    def observe(self, points: np.ndarray, pose: tuple[float, float, float]) -> None:
        """Range points (N, 2) [m, robot frame] seen at ``pose`` (x [m], y [m], theta
        [rad], map frame)."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        if pts.shape[0] == 0:
            return
        r = self.config.max_range
        near = pts[(pts[:, 0] * pts[:, 0] + pts[:, 1] * pts[:, 1]) <= r * r]
        if near.shape[0] == 0:
            return
        x, y, th = pose
        c, s = math.cos(th), math.sin(th)
        mx = x + c * near[:, 0] - s * near[:, 1]
        my = y + s * near[:, 0] + c * near[:, 1]
        ok = np.isfinite(mx) & np.isfinite(my)
        res = self.config.resolution
        ix = np.floor(mx[ok] / res).astype(np.int64)
        iy = np.floor(my[ok] / res).astype(np.int64)
        self.observed += int(ix.shape[0])
        self._seen.update(zip(ix.tolist(), iy.tolist(), strict=True))

    def take(self, t: float) -> list[tuple[float, float]]:
        """The batch at sim time t [s]: centres [m, map frame] of the cells seen since the
        last batch and not sent within ``refresh`` s (in a stable order)."""
        seen, self._seen = self._seen, set()
        if not seen:
            return []
        sent = self._sent
        refresh = self.config.refresh
        out: list[tuple[int, int]] = []
        for cell in sorted(seen):
            at = sent.get(cell)
            # a stamp going back (a restarted clock) counts as due: nothing is held for ever
            if at is None or not 0.0 <= t - at < refresh:
                out.append(cell)
                sent[cell] = t
                sent.move_to_end(cell)
        while len(sent) > self.config.max_cells:
            sent.popitem(last=False)
        self.sent_cells += len(out)
        res = self.config.resolution
        return [(round((i + 0.5) * res, 6), round((j + 0.5) * res, 6)) for i, j in out]

    def __len__(self) -> int:
        """Cells remembered as sent."""
        return len(self._sent)
