"""Differential-drive dead reckoning: one integration step from wheel travel.

For wheel travels dU_L, dU_R [m] since the last step and wheel base d [m]::

    dU     = (dU_R + dU_L) / 2          centre-point travel [m]
    dtheta = (dU_R - dU_L) / d          heading change [rad]
    theta' = theta + dtheta
    X' = X + dU cos(h) ;  Y' = Y + dU sin(h)

where the heading h of the translation is set by :class:`HeadingRule`: the heading
after the step (the published form of Kramer and Scheutz §4.3.1) or the midpoint
``theta + dtheta / 2`` (as CARMEN's odometry; second-order accurate on arcs). Headings
are returned unwrapped; wrap with :func:`geometry.angles.wrap_angle` where wanted.
"""

from __future__ import annotations

import enum
import math
from typing import NamedTuple

__all__ = ["HeadingRule", "OdometryStep", "diff_drive_step", "metres_per_count"]


class HeadingRule(enum.Enum):
    """Which heading the translation of a step is applied along."""

    AFTER = "after"  # the heading after the step (§4.3.1 as published)
    MIDPOINT = "midpoint"  # the mean of the headings before and after the step


class OdometryStep(NamedTuple):
    """The pose after one step and the step's travel."""

    x: float  # [m]
    y: float  # [m]
    theta: float  # [rad], unwrapped: the heading before plus dtheta
    travel: float  # signed centre-point travel dU [m]


def metres_per_count(*, wheel_diameter: float, gear_ratio: float, counts_per_rev: float) -> float:
    """Wheel travel per encoder count, ``pi D / (n C_e)`` [m per count].

    ``wheel_diameter`` D [m]; ``gear_ratio`` n: encoder (motor) turns per wheel turn;
    ``counts_per_rev`` C_e: encoder counts per encoder turn.
    """
    return math.pi * wheel_diameter / (gear_ratio * counts_per_rev)


def diff_drive_step(
    x: float,
    y: float,
    theta: float,
    d_left: float,
    d_right: float,
    *,
    wheel_base: float,
    rule: HeadingRule = HeadingRule.AFTER,
) -> OdometryStep:
    """Advance the pose (x [m], y [m], theta [rad]) by wheel travels ``d_left`` and
    ``d_right`` [m] (positive: rolling forward) on a base of ``wheel_base`` [m], with
    the translation along the heading ``rule`` names (see the module docstring)."""
    travel = (d_right + d_left) / 2.0
    dtheta = (d_right - d_left) / wheel_base
    after = theta + dtheta
    heading = after if rule is HeadingRule.AFTER else theta + 0.5 * dtheta
    return OdometryStep(
        x + travel * math.cos(heading), y + travel * math.sin(heading), after, travel
    )
