"""Two non-navigation adapters on the same core (§3, §4.2, §5.4): virtual sensors.

* :class:`CompassAdapter` — a simulated compass (Fig. 3-D, §4.2): M holds one goal,
  the map's reference direction (the map x axis, "north" of this compass), converted
  by convert_goal into the odom frame. update_goal tracks its bearing relative to the
  robot as the dead-reckoned heading changes; choose_action turns that bearing into a
  heading reading. The goal has no conditions, so it never leaves M.
* :class:`FieldAdapter` — the §5.4 "field detector": M holds field-strength points
  (map frame, each with a peak strength) with no blocking (all active) and no
  conditions. update_goal computes each point's robot-relative distance;
  choose_action keeps the nearest point; the reading is the strength there,
  ``max(0, strength - falloff·distance)`` (interference grows in proportion to the
  distance from the point), and that distance.

Both take S-change = the dead-reckoning pose (:class:`radic.dead_reckoning.OdomPose`),
like the navigation adapter; both are pure.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from geometry.angles import wrap_angle
from radic.core import Goal, GoalStrategy, NoBlocking, Radic
from radic.dead_reckoning import DeadReckoning, OdomPose, WheelGeometry

__all__ = [
    "CompassAdapter",
    "CompassRadic",
    "CompassReading",
    "FieldAdapter",
    "FieldPoint",
    "FieldRadic",
    "FieldReading",
]


def _state(state: OdomPose | None, s_change: OdomPose | None) -> OdomPose:
    if s_change is not None:
        return s_change
    return state if state is not None else OdomPose(0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class CompassReading:
    """Heading theta [rad] in the map frame at sim time t [s] (None: no reference)."""

    t: float
    theta: float | None


@dataclass(eq=False, slots=True)
class _Reference:
    odom_direction: float  # reference direction in the odom frame [rad]
    map_direction: float  # the same direction in the map frame [rad]
    bearing: float = 0.0  # its bearing relative to the robot [rad]


class CompassAdapter:
    """The five functions for a dead-reckoning compass."""

    def __init__(self, *, start_theta: float) -> None:
        """``start_theta`` [rad]: the robot's heading in the map frame at the start."""
        self.start_theta = start_theta

    def convert_goal(
        self, d_goals: Sequence[float] | None, g_strat: GoalStrategy, state: Any
    ) -> list[Goal[_Reference]]:
        """Reference directions [rad, map frame] -> odom-frame goals."""
        return [
            Goal(_Reference(wrap_angle(d - self.start_theta), d), (), ordered=False)
            for d in (d_goals or ())
        ]

    def update_state(self, state: OdomPose | None, s_change: OdomPose | None) -> OdomPose:
        """The dead-reckoning pose."""
        return _state(state, s_change)

    def default_action(self, r_out: float) -> CompassReading:
        """No reading without a reference; r_out is the update's time t [s]."""
        return CompassReading(r_out, None)

    def update_goal(
        self, goal: Goal[_Reference], r_out: Any, s_change: Any, state: OdomPose
    ) -> _Reference:
        """The reference's bearing relative to the current heading."""
        ref = goal.value
        ref.bearing = wrap_angle(ref.odom_direction - state.theta)
        return ref

    def choose_action(self, goal: Goal[_Reference], action: CompassReading) -> CompassReading:
        """Heading = reference direction minus its relative bearing."""
        ref = goal.value
        return CompassReading(action.t, wrap_angle(ref.map_direction - ref.bearing))


class CompassRadic:
    """A compass virtual sensor: dead reckoning + core + :class:`CompassAdapter`."""

    def __init__(
        self,
        *,
        geometry: WheelGeometry,
        start_theta: float,
        odom: DeadReckoning | None = None,
    ) -> None:
        """``geometry`` (wheel sizes [m], counts, wheel base [m]); ``start_theta`` [rad];
        ``odom``: a dead-reckoning module to share (fed by its owner) instead of our own."""
        self.odom = odom if odom is not None else DeadReckoning(geometry=geometry)
        self.core = Radic(adapter=CompassAdapter(start_theta=start_theta))
        self._strategy = NoBlocking()
        self._pending: tuple[float, ...] | None = (0.0,)

    def on_encoders(self, t: float, left: int, right: int) -> OdomPose:
        """Feed one cumulative encoder reading (ticks) at sim time t [s]."""
        return self.odom.update(t, left, right)

    def read(self, t: float) -> CompassReading:
        """The heading at sim time t [s]."""
        d, self._pending = self._pending, None
        return self.core.update(t, self.odom.pose, d, self._strategy)


@dataclass(frozen=True, slots=True)
class FieldPoint:
    """A field-strength point: x, y [m] map frame, peak strength [1]."""

    x: float
    y: float
    strength: float = 1.0


@dataclass(frozen=True, slots=True)
class FieldReading:
    """Strength [1] and distance [m] to the nearest field point at sim time t [s]
    (distance None when M holds no point)."""

    t: float
    strength: float
    distance: float | None


@dataclass(eq=False, slots=True)
class _FieldGoal:
    ox: float
    oy: float
    strength: float
    distance: float = math.inf


class FieldAdapter:
    """The five functions for the §5.4 field detector."""

    def __init__(self, *, start_pose: tuple[float, float, float], falloff: float) -> None:
        """``start_pose`` (x [m], y [m], theta [rad]) map frame; ``falloff`` [1/m]:
        strength lost per metre from a point."""
        self.start_pose = start_pose
        self.falloff = falloff

    def convert_goal(
        self, d_goals: Sequence[FieldPoint] | None, g_strat: GoalStrategy, state: Any
    ) -> list[Goal[_FieldGoal]]:
        """Map-frame field points -> odom-frame goals with no conditions."""
        x0, y0, t0 = self.start_pose
        c, s = math.cos(t0), math.sin(t0)
        out = []
        for p in d_goals or ():
            dx, dy = p.x - x0, p.y - y0
            out.append(
                Goal(_FieldGoal(c * dx + s * dy, -s * dx + c * dy, p.strength), (), ordered=False)
            )
        return out

    def update_state(self, state: OdomPose | None, s_change: OdomPose | None) -> OdomPose:
        """The dead-reckoning pose."""
        return _state(state, s_change)

    def default_action(self, r_out: float) -> FieldReading:
        """No field point: strength 0; r_out is the update's time t [s]."""
        return FieldReading(r_out, 0.0, None)

    def update_goal(
        self, goal: Goal[_FieldGoal], r_out: Any, s_change: Any, state: OdomPose
    ) -> _FieldGoal:
        """The point's distance from the robot [m]."""
        g = goal.value
        g.distance = math.hypot(g.ox - state.x, g.oy - state.y)
        return g

    def choose_action(self, goal: Goal[_FieldGoal], action: FieldReading) -> FieldReading:
        """Keep the nearest point's strength and distance."""
        g = goal.value
        if action.distance is not None and action.distance <= g.distance:
            return action
        return FieldReading(action.t, max(0.0, g.strength - self.falloff * g.distance), g.distance)


class FieldRadic:
    """The field detector virtual sensor: dead reckoning + core + :class:`FieldAdapter`."""

    def __init__(
        self,
        *,
        geometry: WheelGeometry,
        start_pose: tuple[float, float, float],
        points: Sequence[FieldPoint],
        falloff: float = 0.5,
        odom: DeadReckoning | None = None,
    ) -> None:
        """``geometry``; ``start_pose`` map frame; ``points`` the field-strength points;
        ``falloff`` [1/m]; ``odom``: a dead-reckoning module to share."""
        self.odom = odom if odom is not None else DeadReckoning(geometry=geometry)
        self.core = Radic(adapter=FieldAdapter(start_pose=start_pose, falloff=falloff))
        self._strategy = NoBlocking()
        self._pending: tuple[FieldPoint, ...] | None = tuple(points)

    def on_encoders(self, t: float, left: int, right: int) -> OdomPose:
        """Feed one cumulative encoder reading (ticks) at sim time t [s]."""
        return self.odom.update(t, left, right)

    def read(self, t: float) -> FieldReading:
        """The field strength at sim time t [s]."""
        d, self._pending = self._pending, None
        return self.core.update(t, self.odom.pose, d, self._strategy)
