"""The CARMEN-style baseline as one pure event-driven core: localizer + navigator + follower.

CARMEN is a tightly coupled 3T-style stack: the navigator plans on the localizer's pose
and the robot module follows the navigator's path. :class:`BaselineCore` wires the three
cores the same way and is driven by plain values, so that a node (``node.py``) only has to
decode messages, call it and publish what it returns, and tests can drive it with a list
of events:

* :meth:`on_encoders` integrates the wheel ticks into the odometry pose;
* :meth:`on_scan` runs, on each laser scan (10 Hz): the localizer step (motion update,
  and the laser + resampling once the robot moved ``localize_update_distance``), the
  navigator's map update and replan (at most ``navigator_replan_frequency``), the goal
  check, and the follower's P-D command with its laser collision stop; it returns the
  velocity command, the pose estimate and any progress events;
* :meth:`set_plan` starts a new list of goals (a plan's points, or one goal);
  :meth:`cancel` drops them (the robot stops);
* :meth:`resume_pose` and :meth:`resume_plan` restore what a checkpoint kept (a
  restarted process): the pose estimate with the encoder ticks it belongs to, advanced by
  the ticks counted since, and the goals from the first one not reached.

Units: metres, seconds, radians; poses in the map frame. No clock, no network.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from components.baseline.mcl import DiffDriveOdometry, MCLConfig, MonteCarloLocalizer
from components.baseline.navigator import (
    ConventionalPlanner,
    NavEvent,
    Navigator,
    NavigatorConfig,
    RobotConfig,
    TrajectoryFollower,
)

__all__ = ["BaselineCore", "BaselineOutput", "map_with_walls"]


def map_with_walls(
    occupied: np.ndarray, resolution: float, origin: tuple[float, float]
) -> tuple[np.ndarray, tuple[float, float]]:
    """The map grown by one cell on every side, those cells occupied: the bounds are walls.

    The walls sit just outside the bounds, where the laser sees them (a beam ending on the
    boundary then lands in or next to a wall cell, not off the map). Returns the new
    ``[iy, ix]`` array and its origin [m].
    """
    occ = np.ones((occupied.shape[0] + 2, occupied.shape[1] + 2), dtype=bool)
    occ[1:-1, 1:-1] = np.asarray(occupied, dtype=bool)
    return occ, (origin[0] - resolution, origin[1] - resolution)


@dataclass(frozen=True)
class BaselineOutput:
    """What one scan produced: command (v [m/s], w [rad/s]), pose estimate, events."""

    t: float
    v: float
    w: float
    pose: tuple[float, float, float]
    events: tuple[NavEvent, ...] = field(default=())
    plan_id: int = 0
    replanned: bool = False
    laser_integrated: bool = False


class BaselineCore:
    """Localizer, navigator and follower of the CARMEN-style baseline.

    Args (keyword-only):
        occupied: bool array ``[iy, ix]`` of the known map (True = occupied).
        resolution: cell side [m]. origin: map-frame (x, y) [m] of cell (0, 0)'s corner.
        start: initial pose (x [m], y [m], theta [rad]), map frame.
        wheel_diameter, wheel_base [m], counts_per_rev, gear_ratio: odometry geometry.
        speed: task speed limit [m/s] (caps ``robot_max_t_vel``).
        goal_timeout: [s] of sim time before a goal is skipped, or None.
        mcl, navigator, robot: the three configs (carmen.ini defaults).
        init_std_xy [m], init_std_theta [rad]: initial particle spread around ``start``.
        seed: random seed of the localizer.
    """

    def __init__(
        self,
        *,
        occupied: np.ndarray,
        resolution: float,
        origin: tuple[float, float],
        start: tuple[float, float, float],
        wheel_diameter: float,
        wheel_base: float,
        counts_per_rev: float,
        gear_ratio: float,
        speed: float | None = None,
        goal_timeout: float | None = None,
        mcl: MCLConfig | None = None,
        navigator: NavigatorConfig | None = None,
        robot: RobotConfig | None = None,
        init_std_xy: float = 0.05,
        init_std_theta: float = 0.03,
        seed: int = 0,
    ) -> None:
        self.odometry = DiffDriveOdometry(
            wheel_diameter=wheel_diameter,
            wheel_base=wheel_base,
            counts_per_rev=counts_per_rev,
            gear_ratio=gear_ratio,
        )
        self.localizer = MonteCarloLocalizer(
            occupied=occupied, resolution=resolution, origin=origin, config=mcl, seed=seed
        )
        self.localizer.initialize(*start, std_xy=init_std_xy, std_theta=init_std_theta)
        self.planner = ConventionalPlanner(
            occupied=occupied, resolution=resolution, origin=origin, config=navigator
        )
        self.navigator = Navigator(planner=self.planner, goal_timeout=goal_timeout)
        self.robot_config = robot or RobotConfig()
        self.default_speed = speed
        self.follower = TrajectoryFollower(config=self.robot_config, max_speed=speed)
        self.plan_id = 0
        self.plan_speed: float | None = None  # the plan's own speed limit [m/s], if any
        self.have_encoders = False
        self.pose: tuple[float, float, float] = (float(start[0]), float(start[1]), float(start[2]))
        self.pose_ticks: tuple[int, int] | None = None  # the encoder ticks of ``pose``
        self.scans = 0
        self.init_std = (float(init_std_xy), float(init_std_theta))
        self._resume: tuple[tuple[float, float, float], tuple[int, int]] | None = None

    # ------------------------------------------------------------------ inputs
    def set_plan(
        self,
        t: float,
        points: Sequence[tuple[float, float]],
        *,
        plan_id: int = 0,
        speed: float | None = None,
    ) -> None:
        """Pursue ``points`` (map frame [m]) as successive goals from sim time ``t`` [s]."""
        self.plan_id = int(plan_id)
        self.plan_speed = speed
        self.navigator.set_goals(points, t)
        self._new_follower()

    def _new_follower(self) -> None:
        limit = self.plan_speed if self.plan_speed is not None else self.default_speed
        self.follower = TrajectoryFollower(config=self.robot_config, max_speed=limit)

    @property
    def active(self) -> bool:
        """Whether a plan is being pursued (set, and not every goal reached or skipped)."""
        return not self.navigator.done

    def cancel(self, t: float, plan_id: int) -> None:
        """Drop the goals (an empty plan ``plan_id`` at sim time ``t`` [s]): the robot stops."""
        self.plan_id = int(plan_id)
        self.plan_speed = None
        self.navigator.set_goals([], t)
        self._new_follower()  # no speed kept from before: the next command is a stop

    def resume_pose(
        self, pose: Sequence[float], ticks: tuple[int, int] | None, *, spread: float = 1.0
    ) -> None:
        """Restart the localizer around ``pose`` (x [m], y [m], theta [rad], map frame),
        the estimate at encoder ``ticks``; the first encoder reading then advances it by
        the ticks counted since (with ``ticks`` None, the pose is taken as it is).
        ``spread`` scales the initial particle spread."""
        x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
        std_xy, std_th = self.init_std
        self.localizer.initialize(x, y, th, std_xy=std_xy * spread, std_theta=std_th * spread)
        self.pose = (x, y, th)
        self._resume = None if ticks is None else ((x, y, th), (int(ticks[0]), int(ticks[1])))

    def resume_plan(
        self,
        t: float,
        points: Sequence[tuple[float, float]],
        *,
        plan_id: int,
        index: int,
        speed: float | None = None,
        goal_since: float | None = None,
    ) -> None:
        """Continue plan ``plan_id``'s ``points`` at ``index``, the first goal not reached
        or skipped, from sim time ``t`` [s] (``goal_since``: when that goal became current)."""
        self.plan_id = int(plan_id)
        self.plan_speed = speed
        self.navigator.resume(points, index, t, goal_since)
        self._new_follower()

    def on_encoders(self, t: float, left: int, right: int) -> None:
        """Integrate cumulative wheel ticks (sim time ``t`` [s])."""
        ticks = (int(left), int(right))
        if self._resume is not None:
            # Restarted: the checkpoint pose belongs to older ticks; bring it up to these.
            (pose, since), self._resume = self._resume, None
            moved = self.odometry.advance(pose, since, ticks)
            travel = math.dist(moved[:2], pose[:2])
            turn = abs(math.remainder(moved[2] - pose[2], math.tau))
            std_xy, std_th = self.init_std
            # Dead reckoning over the gap is uncertain in proportion to it (the MCL's a3/a1).
            self.localizer.initialize(
                *moved, std_xy=std_xy + 0.2 * travel, std_theta=std_th + 0.2 * turn
            )
            self.pose = moved
        self.odometry.update(*ticks)
        if not self.have_encoders:
            # The localizer moves by odometry *changes*: these ticks are its reference.
            self.localizer.motion_update(self.odometry.pose)
        self.have_encoders = True

    def on_scan(
        self,
        t: float,
        angle_min: float,
        angle_increment: float,
        range_max: float,
        ranges: Sequence[float],
    ) -> BaselineOutput:
        """One 10 Hz cycle on a laser scan; returns command, pose estimate and events."""
        self.scans += 1
        r = np.asarray(ranges, dtype=float)
        angles = angle_min + angle_increment * np.arange(r.size)
        integrated = False
        if self.have_encoders:
            integrated = self.localizer.update(self.odometry.pose, r, angles, range_max)
        pose = self.localizer.estimate()
        self.pose = pose
        self.pose_ticks = self.odometry.ticks
        nav = self.navigator
        events = nav.progress(t, pose)
        replanned = nav.on_scan(t, pose, r, angles, range_max)
        events += nav.progress(t, pose)
        waypoint = nav.waypoint(pose)
        goal = nav.goal
        hits = r < range_max - 1e-6
        points = np.stack([r[hits] * np.cos(angles[hits]), r[hits] * np.sin(angles[hits])], axis=1)
        goal_distance = math.dist(goal, pose[:2]) if goal is not None else 0.0
        v, w = self.follower.command(t, pose, waypoint, goal_distance, points)
        return BaselineOutput(
            t=t,
            v=v,
            w=w,
            pose=pose,
            events=tuple(events),
            plan_id=self.plan_id,
            replanned=replanned,
            laser_integrated=integrated,
        )
