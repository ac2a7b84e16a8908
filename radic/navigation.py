"""The navigation adapter of §4 and a pure navigator built on the core.

:class:`NavigationAdapter` implements the five functions for navigation:

* ``convert_goal`` (F1): map-frame plan points -> goals held in the **odom** frame
  (the dead-reckoning origin = the robot's start pose from the scenario), expanded
  with floating points (§4.3.3) when enabled. Each gets C_G = {within(G, eps)} (eps'
  for floating points) plus {timeout(T)} when a goal timeout is configured; the
  ordered strategy (:class:`radic.core.OrderedBlocking`) gives B_Gi = {G_j | j < i}.
  With avoid-past on, it also adds a repulsor goal at the robot's position each time
  the robot has moved ``avoid_past_spacing`` from the last one.
* ``update_state``: the new pose from the separate dead-reckoning module (§4.3.1,
  :mod:`radic.dead_reckoning`), stamped with the update's sim time; S-change also
  carries the fresh range-sensor points (laser, sonar).
* ``default_action``: the intercepted reactive (v, w) -> a robot-centric vector,
  angle clip(w·horizon, ±pi), length weighted by the obstacle distance (below).
* ``update_goal``: the goal's robot-relative position; activation time (timeout);
  placement of dynamic type-2 floating points; repulsor strength decay; a goal the
  range sensors show blocked is moved clear (below).
* ``choose_action``: adds the goal's vector to the action (potential field).

**Why goals are kept in the odom frame.** §4.1 updates "the relative positions of
all plan points stored in M according to the state change": each update applies the
inverse of the incremental rigid motion (dx, dy, dtheta) to every point, so after k
updates a point's relative position is T_k^{-1}·p where T_k is the composition of
all increments, i.e. the robot's odom pose. Storing p in the odom frame and computing
T_k^{-1}·p from the current pose gives the same relative position (exactly, and
without rounding drift), but only for the goals that need it: the active goal, whose
condition and vector are evaluated. Under the lazy visit (module :mod:`radic.core`)
blocked goals are not visited; their relative positions are materialised when they
become active. An update is therefore O(active goals), independent of the plan
length. within() is evaluated against the current state (updateState runs before the
loop in Fig. 2), which is what the paper's updated relative position would give.

**choose_action: the potential field.** §4.1 leaves the combination open and suggests
scaling each vector by the inverse square of its distance. The goal's vector has a
*constant* length ``goal_gain`` = 3 along the direction to its target (the goal, or
with floating points the carrot on its segment, below): inverse-square goal distance
would make a point 3 m away (a triangle leg) nine times weaker than one 1 m away, so
wandering would dominate far from a point and the pull would blow up near it.

The inverse-square rule is applied to the reactive (obstacle) vector, whose
"distance" is the obstacle's. defaultAction turns the intercepted (v_r, w_r) into a
vector at angle a_r = clip(w_r·h, ±pi) (h = ``reactive_horizon`` 0.5 s, the inverse of
the schema rule w = turn_gain·phi with turn_gain = 2 1/s) and of length::

    L_r = reactive_gain·(1 + reactive_urgency·b·(1 - rho)) / q^2        [1]
    rho = v_r / v_ref          (v_ref: highest reactive speed so far)
    q   = clip((f - stop) / (slow - stop), guard_min_ratio, 1)
    b   = 0 if q = 1 and the goal is ahead, else 1     (see "Braking beside the way")

with f [m] the free distance the robot's disc (half-width ``guard_half_width`` 0.34 m =
body radius 0.26 + lateral clearance 0.08) has straight ahead among the range points
of S-change (laser and sonar, at most ``guard_max_age`` 0.35 s old), stop = 0.08 m,
slow = 0.7 m (where the reactive layer's governor starts braking), guard_min_ratio =
0.1; q = 1 when the active goal lies ahead and nearer than f (the obstacle is beyond
it). With f < slow, f is the larger of that and the disc's free distance straight
towards the active goal, and q = 1 when the goal is nearer than that: what the robot
faces weighs by how much it blocks the way, ahead or to the goal. Facing a box beside
the gap its plan runs through, the reactive layer's turn away then no longer dominates
the goal's pull to the gap (measured on clutter world 19, a 0.9 m gap between a box and
a wall: 216 s of backing and turning in front of it before, 47-54 s to the goal after,
in 3 runs; the 20 worlds' longest run 94.5 -> 58.0 s). With a range point within
``reactive_range`` (0.8 m, just beyond the schema
layer's 0.5 m sphere of influence from its 0.26 m body) a cruising reactive layer
weighs 1 against the goal's 3 and one that stops (rho = 0) 3. With an obstacle 0.39 m
ahead (q = 0.5) the weight is 4x that, at f <= 0.14 m 100x: the reactive layer's turn
away dominates. With nothing that near, what the reactive layer sends is its wander
alone: rho does not count and L_r falls off as (reactive_range / d)^2, d [m] the
nearest range point's distance (the inverse square of §4.1 continued), so wandering
in the open bends the path little (measured on the clutter worlds: with the weight of
1-3 there, each wander turn swung the heading by 10-15 degrees and the robot turned
3-6x as much in total as the baseline). Why the free distance and not v_r alone: RADIC
sees (v, w) only, and the schema layer sends the same (0, ±w_max) when it brakes for
an obstacle and when it turns on the spot towards a wander heading behind it;
measured, weighting by rho alone (or by a persistence filter on it) makes the robot
follow the wander in free space and stall in front of the §5.3 box. §4.4 feeds
"incoming sensor information (sonar and/or laser data)" to updateState/updateGoal, so
the node subscribes to ``scan`` and ``sonar`` (:meth:`NavigationRadic.on_ranges`).
Avoid-past repulsors add -gain·strength·(1 - r/R)·unit(repulsor) within radius R.

*Braking beside the way.* When q = 1 (the disc's way ahead, or straight to the goal,
is clear) and the active goal lies within ``turn_in_place_angle`` of the heading (the
robot drives to it, no turn on the spot), the reactive layer's slowdown does not count
(b = 0): a stopped reactive layer weighs 1, as a cruising one does. Between a box and a
wall less than a metre apart, both within the schemas' sphere, the reactive layer stops
and flips its turn (0, ±w_max) every few ticks while RADIC's way is clear; at weight 3
each flip swung the resultant some 17 degrees towards a side, and the range guard slowed
the robot to 0.12-0.17 m/s (measured on clutter world 1: 6 s of that in a 1 m passage).
With the goal off to the side or behind, the slowdown still counts: facing away from the
§5.3 box with the goal behind it, a weight of 1 let the goal turn the robot back into
the box's face on every tick. In the closed-loop tangent test at 0.05 m/s
(tests/radic/test_closed_loop_sim.py, the planner's point behind the box), b tied to q
alone found no way round in 200 s; with the goal condition the run takes 93 s, against
65 s with the slowdown always counted.

**to_cmd and the range guard (the reactive layer is the safety layer).** The resultant
R (angle psi, base frame) becomes w = clip(heading_gain·psi, ±max_turn_rate)
(heading_gain 1.5 1/s, max 1 rad/s) and v = 0 when |psi| > turn_in_place_angle (1 rad:
turn on the spot), else v = s·cos(psi), s the plan's speed limit [m/s]. A turn on the
spot towards a resultant more than ``turn_commit_angle`` (pi/2) off the heading keeps the
direction of the previous one, for the same goal (a new one starts the short way): behind
the robot, the side the resultant lies on flips
with the reactive layer's turn, and the robot swung on the spot between a box and a wall
(measured on a clutter world, for 190 s) instead of turning round. Then the
guard (:func:`guarded_cmd`) applies the reactive layer's own speed governor, with its
parameters, to RADIC's arc: for the free distance f_a [m] of the disc along the arc of
curvature w/v (and straight ahead), up to slow::

    v <= min(s, v_gov·clip((f_a - stop)/(slow - stop), 0, 1), sqrt(2·a·(f_a - stop)))

(v_gov = ``guard_max_speed`` 0.3 m/s, a = ``guard_decel`` 0.1 m/s^2), so RADIC never
drives faster towards an obstacle than the reactive layer itself would there. If that
leaves less than half of v, w is blended towards the reactive layer's w_r (which turns
away from what it avoids): w + k·(w_r - w) for k = 0.25, 0.5, 0.75, 1, taking the first
arc that runs at v/2 or more, else the fastest (possibly v = 0: turning on the spot
sweeps nothing). This avoids the local minimum in front of the box: instead of facing
it with the goal and the reactive vector balanced, the robot slides round it at the
governor's distance. When no goal contributed, the reactive command passes through
unchanged (the reactive layer governed it). ``follow_reactive_speed`` (off) would also
scale v by rho (stalls at the box and halves free-space speed, measured).

**Blocked goals.** The planner does not know the §5.3 box, and for ``goal=goal`` it
puts a point 3 cm behind it, (2.05, 0.05): every place within eps = 0.15 m of it is
within 0.18 m of the box, closer than the body radius (0.26 m), so within(eps) cannot
hold without contact (the paper, §5.3: the robot "will continue attempts to reach the
location", or a timeout skips it). updateGoal therefore moves an active goal that is
closer than ``goal_blocked`` (0.3 m) to a laser point (sonar without a laser) to the
nearest place (16 directions, 0.05 m steps, at most ``goal_max_move`` 0.6 m in all; of
equally near places the nearest to the robot) that is ``goal_clearance`` (0.45 m =
body + reactive margin + 4 cm) from every point and in sight (in the laser's field of
view, no range point near the line of sight: unseen space may be the obstacle's
inside). Its ``reached`` event then says "within (moved X m clear of an obstacle)".
The ground-truth referee of run_all (``truth_reached``, within eps of the planner's
own points) cannot count such a point.

**Progress monitoring** (§3 names it as a job of updateGoal). The active plan goal
keeps its best distance and when it was achieved; when it has come no closer by
``stall_progress`` (0.2 m) for ``stall_time`` (15 s of RADIC's clock) the navigator
emits ``stalled`` (with the robot's map-frame position), again every further
``stall_time`` while it stays so. RADIC itself changes nothing: the deliberative layer
decides (the planner plans again round what RADIC has mapped, see
:mod:`radic.mapping`); a goal timeout, when configured, still skips the point.

**Reached means reached.** A plan point's condition is within(epsilon - reach_margin)
(0.15 - 0.03 m): the pose is an estimate, and a robot that turns to the next point the
moment the estimate comes within epsilon passes the point at epsilon, so the ground
truth judges it a coin toss (on the generated clutter worlds, odometry error off,
1 point in 8 was 0.151 m away in truth at epsilon 0.15 m). A point reached after it was
moved clear of an obstacle (below) is reported as ``moved``, with the point actually
reached, never as a plain ``reached``.

**update_state from a localizer.** When a localizer runs (the node's ``--localizer``),
its map-frame fixes re-anchor dead reckoning (:meth:`NavigationRadic.on_localizer`):
the pose of S-change, the pose query and map-making are then the dead-reckoned pose
corrected by the last fix, so they follow the localizer while it is fresh and go on by
dead reckoning from its last fix when it is stale or silent.

**Floating points** (§4.3.3): eps' = 0.2 m (eps = 0.15 m), c = 0.15 m, so f(s) = 0.35 m
at 0.2 m/s; type-2 points off. "Allow the robot to stay on its planned trajectory
between plan points": with floating points on, every goal of the expanded sequence
pulls along its segment from the previous point (the robot's position for the first):
its target is the carrot :func:`carrot`, ``floating_lookahead`` L = 0.5 m ahead of the
robot's projection on the segment (the goal itself once that passes it), so a
cross-track error e turns the pull by atan(e/L) back onto the segment. Without
floating points the goal attracts as a point, as in the paper. Measured through
run_all (radic-only, triangle, 0.2 m/s, rtf 8), RMS cross-track error against the
ideal polyline [m], without -> with floating points:

==============  ==============  ==============  ==============  ==============  ==============
odometry error  seed 1          seed 2          seed 3          seed 4          seed 5
==============  ==============  ==============  ==============  ==============  ==============
off             0.081 -> 0.039  0.081 -> 0.042  0.088 -> 0.042  0.085 -> 0.043  0.080 -> 0.040
on              0.094 -> 0.085  0.096 -> 0.055  0.102 -> 0.071  0.099 -> 0.071  0.098 -> 0.064
==============  ==============  ==============  ==============  ==============  ==============

With odometry error the rest is mostly dead-reckoning drift (the truth leaves the
line the robot believes it is on), which no goal placement can remove; repeated runs
of seed 1 with floating points gave 0.064, 0.083, 0.082.

Type-2 points (our reading: along the heading at the corner) add a forward
excursion at the triangle's sharp corner; with the turn-in-place rule the robot has
no back-and-forth for them to cure, so they are available (``floating_type2``) but
off by default.

Measured through run_all (hybrid, ``goal=goal``, rtf 8, odometry error, seeds 1..3):
the §5.3 boxes are passed without contact and every plan point is reached; distance
[m] / sim time [s]: obstruct 3.51-3.56 / 73-74 at 0.05 m/s, 4.34-4.56 / 29-30 at 0.2;
tangent 3.20-3.28 / 65-66 at 0.05, 3.63-4.31 / 21-31 at 0.2 (with the scenario's own
single 3 m leg instead: obstruct 3.51 / 73 and 3.62 / 22, tangent 3.22 / 65 and
3.26 / 18). tests/radic/test_closed_loop_sim.py checks the same without processes.
"""

from __future__ import annotations

import functools
import math
import numbers
from collections import deque
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, fields
from typing import Any, NamedTuple

import numpy as np

from geometry.angles import wrap_angle
from geometry.free_space import FreeSpace
from radic.checkpoint import GoalRecord, MemoryState, PendingPlan, PlanRecord
from radic.core import Goal, GoalStrategy, OrderedBlocking, Radic
from radic.dead_reckoning import DeadReckoning, OdomPose, WheelGeometry
from radic.floating import floating_sequence
from radic.movers import MoverWatch

__all__ = [
    "Decayed",
    "NavAction",
    "NavConfig",
    "NavEvent",
    "NavPlan",
    "NavPoint",
    "NavSense",
    "NavigationAdapter",
    "NavigationRadic",
    "PlanRejected",
    "Timeout",
    "Within",
    "carrot",
    "clear_of",
    "free_ratio",
    "guard_cap",
    "guard_speed",
    "guarded_cmd",
    "scan_points",
    "sonar_points",
    "to_cmd",
]


NAV_MAX_GAIN = 1e6
"""Largest goal_gain, reactive_gain, reactive_urgency, avoid_past_gain [1] NavConfig
accepts (the defaults are 0.5..3): with these and guard_min_ratio >= NAV_MIN_RATIO the
action's vector lengths stay below 1e25, far from float overflow."""
NAV_MIN_RATIO = 1e-6
"""Smallest guard_min_ratio [1] NavConfig accepts (default 0.1): the reactive vector's
length divides by its square (1e-12)."""
NAV_MAX_COORD = 1e7
"""Largest plan coordinate magnitude [m] accepted even when no map is known: far beyond
any world, and small enough that frame changes and distances cannot overflow."""
NAV_MAX_CLOCK_STEP = 5.0
"""Most RADIC's clock advances between two updates [s] (see :meth:`NavigationRadic.clock`):
a stamp from the far future cannot time every goal out at once."""
NAV_MAX_REACH = 10.0
"""Largest guard_slow and goal_max_move [m] NavConfig accepts (defaults 0.7, 0.6): the
guard samples its arc every 0.02 m up to guard_slow, and clear_of searches goal_max_move
in 0.05 m steps, on every update."""

_UNITS = {
    "epsilon": "m",
    "speed": "m/s",
    "reactive_horizon": "s",
    "reactive_range": "m",
    "heading_gain": "1/s",
    "max_turn_rate": "rad/s",
    "turn_in_place_angle": "rad",
    "turn_commit_angle": "rad",
    "guard_half_width": "m",
    "guard_slow": "m",
    "guard_stop": "m",
    "guard_decel": "m/s^2",
    "guard_max_speed": "m/s",
    "guard_max_age": "s",
    "goal_blocked": "m",
    "goal_clearance": "m",
    "goal_max_move": "m",
    "floating_c": "m",
    "floating_epsilon": "m",
    "floating_lookahead": "m",
    "goal_timeout": "s",
    "avoid_past_spacing": "m",
    "avoid_past_decay": "s",
    "avoid_past_radius": "m",
    "bounds_margin": "m",
    "reach_margin": "m",
    "stall_time": "s",
    "stall_progress": "m",
    "localizer_max_age": "s",
    "localizer_max_jump": "m",
}


def _unit(name: str) -> str:
    """`` <unit>`` of NavConfig field ``name`` ("" for dimensionless ones)."""
    u = _UNITS.get(name)
    return f" {u}" if u else ""


@dataclass(frozen=True)
class NavConfig:
    """Navigation RADIC configuration. Units in brackets.

    epsilon [m]: within() radius for plan points. speed [m/s]: speed limit when a plan
    has none. goal_gain, reactive_gain [1]: attraction and reactive vector lengths.
    reactive_horizon [s]: the reactive (v, w) points at angle w·horizon.
    reactive_invert, reactive_urgency [1], reactive_range [m] or None: see
    NavigationAdapter.default_action.
    heading_gain [1/s], max_turn_rate [rad/s], turn_in_place_angle [rad],
    turn_commit_angle [rad, at most pi]: see to_cmd.
    follow_reactive_speed: scale v by the reactive layer's relative speed.
    mover_avoidance: track moving obstacles in the laser scans and push the robot out of
    their predicted sweep (:mod:`radic.movers`). Off by default: on the 7 generated clutter
    worlds with a shuttling box (seeds 0-19 and 100-119), 2-3 of 7 succeeded with it in
    two rounds and 2 of 7 without, and its successes took longer; static worlds gave it
    no false mover (0 detections in a replayed run).
    range_guard: cap v by the free distance along the commanded arc (see
    :func:`guard_speed`); guard_half_width [m] (body radius + lateral clearance),
    guard_slow, guard_stop [m], guard_decel [m/s^2], guard_max_age [s sim time] (older
    range data is not used): the reactive layer's speed-governor parameters.
    guard_min_ratio [1]: floor of q in the 1/q^2 reactive weight. goal_blocked [m]: an
    active goal closer than this to a sensed obstacle point is moved until it is
    goal_clearance [m] clear of every point (0 = off), by at most goal_max_move [m] in
    total.
    floating_points, floating_type2: §4.3.3 on/off; floating_c [m]: c in f(s);
    floating_epsilon [m]: eps' (> epsilon); floating_lookahead [m]: with floating
    points, each goal pulls towards the point this far ahead on its segment (0 =
    plain point attraction; see :func:`carrot`). goal_timeout [s sim time] or None: §4.3.2
    timeout. avoid_past: §4.3.2 repulsors on/off; avoid_past_spacing [m] between
    repulsors; avoid_past_decay [s] strength time constant (strength = exp(-age/decay));
    avoid_past_radius [m] influence; avoid_past_gain [1]; avoid_past_min_strength [1]
    below which a repulsor leaves M. append_plans: a new plan is queued behind the
    current one instead of replacing it. max_plan_points: larger plans are rejected.
    bounds_margin [m]: when the world's bounds are known, a plan with a point farther
    than this outside them is rejected.
    reach_margin [m]: a plan point's condition is within(epsilon - reach_margin), the
    margin at most half epsilon (see :attr:`reach_epsilon`).
    stall_time [s sim time] or None: progress monitoring in update_goal (§3): a ``stalled``
    event when the active plan goal has come no closer by stall_progress [m] for this
    long (None = off).
    localizer_max_age [s sim time]: a localizer fix older than this (against the update
    it would correct) is not used; localizer_max_jump [m]: a fix farther than this from
    the current estimate is taken only once the next fix agrees with it (see
    :meth:`NavigationRadic.on_localizer`).
    """

    epsilon: float = 0.15
    speed: float = 0.2
    goal_gain: float = 3.0
    reactive_gain: float = 1.0
    reactive_horizon: float = 0.5
    reactive_invert: bool = False
    reactive_urgency: float = 2.0
    reactive_range: float | None = 0.8
    heading_gain: float = 1.5
    max_turn_rate: float = 1.0
    turn_in_place_angle: float = 1.0
    turn_commit_angle: float = math.pi / 2
    follow_reactive_speed: bool = False
    range_guard: bool = True
    mover_avoidance: bool = False
    guard_half_width: float = 0.34
    guard_slow: float = 0.70
    guard_stop: float = 0.08
    guard_decel: float = 0.10
    guard_max_speed: float = 0.30
    guard_max_age: float = 0.35
    guard_min_ratio: float = 0.1
    goal_blocked: float = 0.3
    goal_clearance: float = 0.45
    goal_max_move: float = 0.6
    floating_points: bool = False
    floating_type2: bool = False
    floating_c: float = 0.15
    floating_epsilon: float = 0.2
    floating_lookahead: float = 0.5
    goal_timeout: float | None = None
    avoid_past: bool = False
    avoid_past_spacing: float = 0.3
    avoid_past_decay: float = 20.0
    avoid_past_radius: float = 0.8
    avoid_past_gain: float = 0.5
    avoid_past_min_strength: float = 0.05
    append_plans: bool = False
    max_plan_points: int = 100_000
    bounds_margin: float = 1.0
    reach_margin: float = 0.03
    stall_time: float | None = 15.0
    stall_progress: float = 0.2
    localizer_max_age: float = 1.0
    localizer_max_jump: float = 1.0

    def __post_init__(self) -> None:
        """Reject every value with which the handler would raise or compute NaN/inf (or
        grow without bound), naming the parameter and its allowed range (ValueError):

        * types: the on/off fields are bools, max_plan_points an int >= 1, goal_timeout
          a number or None, every other field a finite number >= 0;
        * epsilon > 0, speed > 0 (the speed of plans that give none: 0 would reject
          them all), floating_epsilon > epsilon, goal_timeout > 0 (or None);
        * guard_slow > guard_stop (free_ratio and guard_speed divide by their
          difference) and guard_slow <= :data:`NAV_MAX_REACH` (the guard samples the
          arc up to guard_slow every 0.02 m);
        * guard_min_ratio in [:data:`NAV_MIN_RATIO`, 1] (the reactive vector's length
          divides by its square; a floor above 1 is not a floor of q <= 1);
        * goal_gain, reactive_gain, reactive_urgency, avoid_past_gain <=
          :data:`NAV_MAX_GAIN` (vector lengths stay finite: an infinite one times a zero
          component is NaN);
        * avoid_past_decay > 0 (strength = exp(-age/decay)), avoid_past_min_strength in
          (0, 1) (at 0 a repulsor never leaves M: exp underflows to 0, never below it);
        * goal_max_move <= :data:`NAV_MAX_REACH` (clear_of searches it in 0.05 m steps).
        """
        for f in fields(self):
            v = getattr(self, f.name)
            kind = str(f.type)
            if kind == "bool":
                if not isinstance(v, bool):
                    raise ValueError(f"NavConfig.{f.name} must be true or false, got {v!r}")
                continue
            if kind == "int":
                if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < 1:
                    raise ValueError(f"NavConfig.{f.name} must be an integer >= 1, got {v!r}")
                continue
            if v is None and "None" in kind:
                continue
            if (
                isinstance(v, bool)
                or not isinstance(v, numbers.Real)
                or not math.isfinite(v)
                or v < 0
            ):
                raise ValueError(
                    f"NavConfig.{f.name} must be a finite number >= 0{_unit(f.name)}, got {v!r}"
                )
        self._check(self.epsilon > 0, "epsilon", "must be greater than 0 m")
        self._check(self.speed > 0, "speed", "must be greater than 0 m/s")
        self._check(
            self.floating_epsilon > self.epsilon,
            "floating_epsilon",
            f"must be greater than {self._show('epsilon')}",
        )
        self._check(
            self.goal_timeout is None or self.goal_timeout > 0,
            "goal_timeout",
            "must be greater than 0 s, or None (no timeout)",
        )
        self._check(
            self.reactive_range is None or self.reactive_range > 0,
            "reactive_range",
            "must be greater than 0 m, or None (the reactive vector never falls off)",
        )
        self._check(
            self.stall_time is None or self.stall_time > 0,
            "stall_time",
            "must be greater than 0 s, or None (no progress monitoring)",
        )
        self._check(
            self.guard_slow > self.guard_stop,
            "guard_slow",
            f"must be greater than {self._show('guard_stop')}",
        )
        self._check(
            self.guard_slow <= NAV_MAX_REACH,
            "guard_slow",
            f"must be at most {NAV_MAX_REACH:g} m",
        )
        self._check(
            NAV_MIN_RATIO <= self.guard_min_ratio <= 1.0,
            "guard_min_ratio",
            f"must be in [{NAV_MIN_RATIO:g}, 1] (the reactive weight divides by its square)",
        )
        for name in ("goal_gain", "reactive_gain", "reactive_urgency", "avoid_past_gain"):
            self._check(
                getattr(self, name) <= NAV_MAX_GAIN, name, f"must be at most {NAV_MAX_GAIN:g}"
            )
        self._check(self.avoid_past_decay > 0, "avoid_past_decay", "must be greater than 0 s")
        self._check(
            0.0 < self.avoid_past_min_strength < 1.0,
            "avoid_past_min_strength",
            "must be in (0, 1) (exclusive)",
        )
        self._check(
            self.goal_max_move <= NAV_MAX_REACH,
            "goal_max_move",
            f"must be at most {NAV_MAX_REACH:g} m",
        )
        self._check(
            self.turn_commit_angle <= math.pi,
            "turn_commit_angle",
            "must be at most pi rad (pi: never keep a turn's direction)",
        )

    @property
    def reach_epsilon(self) -> float:
        """The radius [m] of a plan point's within(): ``epsilon - reach_margin`` (the
        margin at most half epsilon). The pose
        is an estimate (dead reckoning, or a localizer's fix) with an error of its own, and
        a robot that leaves a point the moment the estimate comes within epsilon passes it
        at epsilon: the margin makes "reached" mean reached within epsilon in truth, not
        at its edge (measured on the generated clutter worlds, odometry error off: 1 plan
        point in 8 judged 0.151 m away in truth, at epsilon 0.15 m, without it)."""
        return self.epsilon - min(self.reach_margin, 0.5 * self.epsilon)

    def _show(self, name: str) -> str:
        """``name (value unit)``, e.g. ``guard_stop (0.08 m)``."""
        return f"{name} ({getattr(self, name):g}{_unit(name)})"

    def _check(self, ok: bool, name: str, rule: str) -> None:
        """Raise ValueError ``NavConfig.<name> (<value unit>) <rule>`` unless ``ok``."""
        if not ok:
            raise ValueError(f"NavConfig.{self._show(name)} {rule}")

    def to_dict(self) -> dict[str, Any]:
        """Plain dict; round-trips through :meth:`from_dict`."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> NavConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise ValueError naming them."""
        names = {f.name for f in fields(cls)}
        unknown = set(d) - names
        if unknown:
            raise ValueError(f"NavConfig: unknown field(s) {sorted(unknown)}")
        return cls(**d)


# --- range points (the guard's input; its free distances are geometry.free_space) --


def scan_points(
    ranges: Sequence[float] | np.ndarray, angle_min: float, angle_increment: float, range_max: float
) -> np.ndarray:
    """Laser returns (range < ``range_max`` [m]) -> points (N, 2) [m, base frame]."""
    r = np.asarray(ranges, dtype=float)
    cos_a, sin_a = _beam_directions(angle_min, angle_increment, r.size)
    keep = np.isfinite(r) & (r < range_max)
    r = r[keep]
    out = np.empty((r.shape[0], 2))
    np.multiply(r, cos_a[keep], out=out[:, 0])
    np.multiply(r, sin_a[keep], out=out[:, 1])
    return out


@functools.lru_cache(maxsize=8)
def _beam_directions(
    angle_min: float, angle_increment: float, n: int
) -> tuple[np.ndarray, np.ndarray]:
    """(cos, sin) of the angles of a scan's ``n`` beams (read-only; a laser's geometry
    does not change between scans, so they are computed once)."""
    a = angle_min + angle_increment * np.arange(n)
    cos_a, sin_a = np.cos(a), np.sin(a)
    cos_a.flags.writeable = False
    sin_a.flags.writeable = False
    return cos_a, sin_a


def laser_fresh(t: float, laser_t: float | None, max_age: float) -> bool:
    """Whether a laser scan stamped ``laser_t`` [s] (None: none yet) still covers the sonar
    at sim time ``t`` [s]: at most ``max_age`` [s] old, and not from a clock that went back
    by more than :data:`NAV_MAX_CLOCK_STEP`. While it does, a sonar cycle adds nothing: the
    laser's beams cover the ring's field of view at finer resolution."""
    return laser_t is not None and -NAV_MAX_CLOCK_STEP <= t - laser_t <= max_age


def sonar_points(
    angles: Sequence[float] | np.ndarray,
    ranges: Sequence[float] | np.ndarray,
    fov: float,
    range_max: float,
    cone_samples: int = 3,
) -> np.ndarray:
    """Sonar echoes (range < ``range_max`` [m]) -> points (N, 2) [m, base frame], each
    spread over ``cone_samples`` points across its cone ``fov`` [rad] (a sonar does not
    say where in its cone the echo came from)."""
    a0 = np.asarray(angles, dtype=float)
    r0 = np.asarray(ranges, dtype=float)
    keep = np.isfinite(r0) & np.isfinite(a0) & (r0 < range_max)
    a0, r0 = a0[keep], r0[keep]
    offs = np.linspace(-fov / 2.0, fov / 2.0, cone_samples) if cone_samples > 1 else np.zeros(1)
    a = (a0[:, None] + offs[None, :]).ravel()
    r = np.repeat(r0, offs.size)
    return np.column_stack((r * np.cos(a), r * np.sin(a)))


# --- goal conditions ---------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Within:
    """within(G, eps): the robot is closer than eps [m] to G."""

    eps: float
    name: str = "within"

    def __call__(self, goal: Goal[Any], state: NavState) -> bool:
        """True when the goal is placed and the robot is closer than ``eps`` [m] to it."""
        p = goal.value
        if not p.placed:
            return False
        return math.hypot(p.ox - state.x, p.oy - state.y) < self.eps


@dataclass(frozen=True, slots=True)
class Timeout:
    """The goal has been active for longer than T [s of sim time] (§4.3.2)."""

    seconds: float
    name: str = "timeout"

    def __call__(self, goal: Goal[Any], state: NavState) -> bool:
        """True when the goal has been active longer than ``seconds`` of sim time."""
        a = goal.value.activated_t
        return a is not None and state.t - a > self.seconds


@dataclass(frozen=True, slots=True)
class Decayed:
    """An avoid-past repulsor's strength exp(-age/decay) fell below ``minimum``."""

    decay: float
    minimum: float
    name: str = "decayed"

    def __call__(self, goal: Goal[Any], state: NavState) -> bool:
        """True when the repulsor's strength has decayed below ``minimum``."""
        # age >= 0: a clock that went back must not overflow exp (strength stays <= 1)
        age = max(0.0, state.t - goal.value.born_t)
        return math.exp(-age / self.decay) < self.minimum


# --- values ------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class NavState:
    """currentState: t [s, RADIC's clock: :meth:`NavigationRadic.clock`], odom pose x,
    y [m], theta [rad]."""

    t: float
    x: float
    y: float
    theta: float


@dataclass(frozen=True, slots=True)
class NavSense:
    """S-change: the update's time t [s, RADIC's clock], the dead-reckoning pose (or None
    when no encoder reading arrived yet) and the fresh range-sensor obstacle points
    (N, 2) [m, base frame] of all range sensors (``points``, for the guard) and of the
    most precise one (``goal_points``: the laser when fresh, else the sonar, with its
    field of view ``goal_fov`` (min, max) [rad, base frame]), or None without range
    data."""

    t: float
    pose: OdomPose | None
    points: np.ndarray | None = None
    goal_points: np.ndarray | None = None
    goal_fov: tuple[float, float] = (-math.pi, math.pi)


@dataclass(frozen=True, slots=True)
class NavPlan:
    """D-goals: plan points in the map frame [m], its id and speed limit [m/s]."""

    plan_id: int
    points: tuple[tuple[float, float], ...]
    speed: float


@dataclass(eq=False, slots=True)
class NavPoint:
    """A goal's value. kind: "plan" | "incoming" | "outgoing" | "outgoing2" |
    "repulsor"; index: plan point index; (ox, oy) [m] odom-frame position;
    (rx, ry) [m] robot-relative position (valid for visited goals); speed [m/s];
    activated_t [s]; born_t [s] and strength [1] for repulsors; f [m] and ``placed``
    for type-2 floating points (placed on activation); moved [m] how far
    :meth:`NavigationAdapter.update_goal` moved it clear of sensed obstacles; with
    ``seg`` the goal attracts along the segment from (sx, sy) [m, odom frame] (see
    :meth:`NavigationAdapter.choose_action`)."""

    kind: str
    plan_id: int
    index: int
    ox: float
    oy: float
    speed: float
    f: float = 0.0
    placed: bool = True
    rx: float = 0.0
    ry: float = 0.0
    activated_t: float | None = None
    born_t: float = 0.0
    strength: float = 1.0
    moved: float = 0.0
    seg: bool = False
    sx: float = 0.0
    sy: float = 0.0
    srx: float = 0.0
    sry: float = 0.0
    best_d: float = math.inf
    best_t: float | None = None


class NavAction(NamedTuple):
    """The action: the intercepted (v_r [m/s], w_r [rad/s]), the robot-centric
    resultant (x, y) [1], the speed limit [m/s] of the goal that acted (None when no
    plan goal acted) and whether any goal contributed (``steered``).

    A NamedTuple rather than a frozen dataclass: chooseAction builds one per active goal
    per update, and a tuple is built several times faster."""

    v_r: float
    w_r: float
    x: float
    y: float
    speed: float | None = None
    steered: bool = False


@dataclass(frozen=True, slots=True)
class NavEvent:
    """An event for the node: kind in {"reached", "moved", "skipped", "stalled", "done",
    "rejected", "superseded", "cancelled"} (the last four and done are terminal: see
    :meth:`NavigationRadic.submit_plan`). ``moved``: the plan point was moved clear of a
    sensed obstacle and reached there, (x, y) [m, map frame] the point reached;
    ``stalled``: no progress towards it (see NavConfig.stall_time), (x, y) the robot's
    position."""

    t: float
    plan_id: int
    kind: str
    index: int | None
    reason: str = ""
    x: float | None = None
    y: float | None = None


@dataclass(slots=True)
class _PlanTrack:
    """An accepted plan between its first update and its terminal event: its id, the
    number of its plan points not yet reached or skipped, its points [m, map frame] and
    speed [m/s], and the indices reached and skipped so far (for the checkpoint)."""

    plan_id: int
    left: int
    points: tuple[tuple[float, float], ...] = ()
    speed: float = 0.0
    reached: list[int] = field(default_factory=list)
    skipped: list[int] = field(default_factory=list)


class PlanRejected(ValueError):
    """A plan failed validation; the text names the reason."""


# --- the adapter -------------------------------------------------------------------


class NavigationAdapter:
    """The five functions for navigation (see the module docstring)."""

    def __init__(self, *, config: NavConfig, start_pose: tuple[float, float, float]) -> None:
        """``config``; ``start_pose`` (x [m], y [m], theta [rad]) in the map frame:
        the odom origin."""
        self.config = config
        self.start_pose = start_pose
        self._last_repulsor: tuple[float, float] | None = None
        self.changes = 0
        """Counts changes to plan goals update_goal makes (placed, moved clear): with the
        navigator's own, they tell the node when to checkpoint."""
        self.stalled: list[NavPoint] = []
        """Plan goals update_goal found stalled since the navigator last took them (see
        NavConfig.stall_time)."""
        self.pursuing = False
        """Whether a plan is in progress. Avoid-past (§4.3.2) exists to pull the robot out
        of places it keeps revisiting on the way to a goal, so repulsors are laid and act
        only then: with no plan the reactive command passes through unchanged."""

    # frames
    def map_to_odom(self, x: float, y: float) -> tuple[float, float]:
        """Map-frame point [m] -> odom frame [m]."""
        x0, y0, t0 = self.start_pose
        c, s = math.cos(t0), math.sin(t0)
        dx, dy = x - x0, y - y0
        return c * dx + s * dy, -s * dx + c * dy

    def odom_to_map(self, x: float, y: float, theta: float) -> tuple[float, float, float]:
        """Odom-frame pose -> map frame (theta wrapped)."""
        x0, y0, t0 = self.start_pose
        c, s = math.cos(t0), math.sin(t0)
        return x0 + c * x - s * y, y0 + s * x + c * y, wrap_angle(t0 + theta)

    def _conditions(self, eps: float) -> tuple[Any, ...]:
        if self.config.goal_timeout is not None:
            return (Within(eps), Timeout(self.config.goal_timeout))
        return (Within(eps),)

    def restore_goal(self, value: NavPoint) -> Goal[NavPoint]:
        """A goal for a checkpointed ``value`` with the conditions convert_goal gives
        its kind (B_G is set when the goals are chained)."""
        eps = self.config.reach_epsilon if value.kind == "plan" else self.config.floating_epsilon
        return Goal(value, self._conditions(eps))

    def convert_goal(
        self,
        d_goals: NavPlan | Sequence[NavPlan] | None,
        g_strat: GoalStrategy,
        state: NavState | None,
    ) -> list[Goal[NavPoint]]:
        """F1: plan points -> odom-frame goals with C_G; plus avoid-past repulsors.

        ``d_goals``: one plan, or several queued in order (each keeps its plan id; the
        floating points of each later one start from the previous plan's last point)."""
        cfg = self.config
        out: list[Goal[NavPoint]] = []
        plans = () if d_goals is None else (d_goals,) if isinstance(d_goals, NavPlan) else d_goals
        here = (0.0, 0.0, 0.0) if state is None else (state.x, state.y, state.theta)
        start = self.odom_to_map(*here)[:2]
        prev: tuple[float, float] | None = (here[0], here[1])
        for plan in plans:
            if not plan.points:
                continue
            plan_conds = self._conditions(cfg.reach_epsilon)
            float_conds = self._conditions(cfg.floating_epsilon)
            seq = floating_sequence(
                plan.points,
                speed=plan.speed,
                c=cfg.floating_c,
                floating=cfg.floating_points,
                type2=cfg.floating_type2,
                start=start,
            )
            start = plan.points[-1]
            for p in seq:
                ox, oy = self.map_to_odom(p.x, p.y)
                value = NavPoint(
                    p.kind,
                    plan.plan_id,
                    p.index,
                    ox,
                    oy,
                    plan.speed,
                    f=p.f,
                    placed=p.kind != "outgoing2",
                )
                if cfg.floating_points and cfg.floating_lookahead > 0.0:
                    # §4.3.3 "stay on its planned trajectory between plan points": the
                    # goal pulls along the segment from the previous point of the
                    # expanded sequence (none next to a dynamically placed type 2).
                    if prev is not None and p.kind != "outgoing2":
                        value.sx, value.sy, value.seg = prev[0], prev[1], True
                    prev = None if p.kind == "outgoing2" else (ox, oy)
                conds = plan_conds if p.kind == "plan" else float_conds
                out.append(Goal(value, conds))
        if cfg.avoid_past and state is not None and self.pursuing:
            last = self._last_repulsor
            if last is None or math.hypot(state.x - last[0], state.y - last[1]) >= (
                cfg.avoid_past_spacing
            ):
                self._last_repulsor = (state.x, state.y)
                value = NavPoint("repulsor", -1, -1, state.x, state.y, 0.0, born_t=state.t)
                out.append(
                    Goal(
                        value,
                        (Decayed(cfg.avoid_past_decay, cfg.avoid_past_min_strength),),
                        ordered=False,
                    )
                )
        return out

    def update_state(self, state: NavState | None, s_change: NavSense | None) -> NavState:
        """currentState from the dead-reckoning pose; before any reading the robot is
        at its start pose (the odom origin).

        As in §4.3.1 ("a separate dead-reckoning module in updateState that receives
        proprioceptive information"), the §4.3.1 equations run in
        :class:`radic.dead_reckoning.DeadReckoning`, fed every encoder reading as it
        arrives (10 Hz, independent of the reactive layer's rate), and S-change carries
        its pose. One module serves this adapter, the compass and the field detector, so
        all three see the same pose and the pose query is current between updates."""
        if s_change is None:
            return state if state is not None else NavState(0.0, 0.0, 0.0, 0.0)
        p = s_change.pose
        if p is None:
            if state is None:
                return NavState(s_change.t, 0.0, 0.0, 0.0)
            return NavState(s_change.t, state.x, state.y, state.theta)
        return NavState(s_change.t, p.x, p.y, p.theta)

    def default_action(self, r_out: tuple[float, ...]) -> NavAction:
        """Reactive (v [m/s], w [rad/s][, v_ref [m/s][, q [1][, near [m][, clear]]]]) ->
        robot-centric vector.

        Angle: clip(w·horizon, ±pi); with ``reactive_invert`` at least acos(v/v_ref)
        on the side of w (the inverse of the schema rule v = v_max·cos(phi): a
        reactive layer that turns while slowing wants to go further sideways). Length:
        reactive_gain·(1 + reactive_urgency·(1 - v/v_ref)) / q^2, so a reactive layer
        that slows down weighs more, and one with an obstacle close ahead far more
        (§4.1's inverse square). v_ref is the reactive layer's highest speed so far
        (absent: 1 = no slowdown information); q [1] the free-distance ratio of
        :func:`free_ratio` (absent: 1, no range data).

        ``near`` [m] is the distance of the nearest range point. Beyond
        ``reactive_range`` (None: never) nothing is close enough for the reactive
        layer's obstacle avoidance, so what it sends is its wander: its slowdown does
        not count (it is turning towards a wander heading, not braking), and the length
        falls off as (reactive_range / near)^2, §4.1's inverse square of the obstacle's
        distance continued past the range.

        ``clear`` (> 0: true) says that the way is clear and the goal ahead (q = 1 and the
        active goal within ``turn_in_place_angle`` of the heading): the slowdown does not
        count either (the module docstring, "Braking beside the way").
        """
        v, w = r_out[0], r_out[1]
        v_ref = r_out[2] if len(r_out) > 2 else 0.0
        if v == 0.0 and w == 0.0:
            return NavAction(v, w, 0.0, 0.0)
        cfg = self.config
        ratio = max(0.0, min(1.0, v / v_ref)) if v_ref > 0.0 else 1.0
        q = r_out[3] if len(r_out) > 3 else 1.0
        # (the module docstring, "Braking beside the way")
        clear = len(r_out) > 5 and r_out[5] > 0.0
        slowdown, falloff = (0.0 if clear else 1.0 - ratio), 1.0
        reach = cfg.reactive_range
        if len(r_out) > 4 and reach is not None and r_out[4] > reach:
            slowdown, falloff = 0.0, (reach / r_out[4]) ** 2
        a = max(-math.pi, min(math.pi, w * cfg.reactive_horizon))
        if cfg.reactive_invert and v >= 0.0 and w != 0.0:
            a = math.copysign(max(abs(a), math.acos(ratio)), w)
        if v < 0.0:
            a = wrap_angle(math.pi - a)  # reversing: the motion points backwards
        g = cfg.reactive_gain * falloff * (1.0 + cfg.reactive_urgency * slowdown) / (q * q)
        return NavAction(v, w, g * math.cos(a), g * math.sin(a))

    def update_goal(
        self, goal: Goal[NavPoint], r_out: Any, s_change: Any, state: NavState
    ) -> NavPoint:
        """Relative position, activation time, type-2 placement, repulsor decay."""
        p = goal.value
        if goal.active:
            if p.activated_t is None:
                p.activated_t = state.t
            if not p.placed:
                p.ox = p.ox + p.f * math.cos(state.theta)
                p.oy = p.oy + p.f * math.sin(state.theta)
                p.placed = True
                self.changes += 1
        if p.kind == "repulsor":
            age = max(0.0, state.t - p.born_t)  # see Decayed: exp must not overflow
            p.strength = math.exp(-age / self.config.avoid_past_decay)
        if p.placed:
            c, s = math.cos(state.theta), math.sin(state.theta)
            dx, dy = p.ox - state.x, p.oy - state.y
            p.rx = c * dx + s * dy
            p.ry = -s * dx + c * dy
            if goal.active and p.kind != "repulsor" and self.config.stall_time is not None:
                self._monitor(p, state.t)
            if p.seg:
                dx, dy = p.sx - state.x, p.sy - state.y
                p.srx = c * dx + s * dy
                p.sry = -s * dx + c * dy
            pts = getattr(s_change, "goal_points", None)
            cfg = self.config
            if (
                goal.active
                and p.kind != "repulsor"
                and pts is not None
                and cfg.goal_clearance > 0.0
                and p.moved < cfg.goal_max_move
            ):
                rx, ry = clear_of(
                    p.rx,
                    p.ry,
                    pts,
                    cfg.goal_blocked,
                    cfg.goal_clearance,
                    cfg.goal_max_move - p.moved,
                    fov=s_change.goal_fov,
                    occluders=s_change.points,
                )
                if (rx, ry) != (p.rx, p.ry):
                    p.moved += math.hypot(rx - p.rx, ry - p.ry)
                    p.rx, p.ry = rx, ry
                    p.ox = state.x + c * rx - s * ry
                    p.oy = state.y + s * rx + c * ry
                    self.changes += 1
        return p

    def _monitor(self, p: NavPoint, t: float) -> None:
        """Progress monitoring (§3, updateGoal): the goal is stalled when its distance has
        not dropped by ``stall_progress`` below its best for ``stall_time`` s; reported
        once per such period."""
        cfg = self.config
        d = math.hypot(p.rx, p.ry)
        if p.best_t is None or d <= p.best_d - cfg.stall_progress or t < p.best_t:
            p.best_d, p.best_t = d, t
            return
        assert cfg.stall_time is not None
        if t - p.best_t >= cfg.stall_time:
            p.best_t = t
            self.stalled.append(p)

    def choose_action(self, goal: Goal[NavPoint], action: NavAction) -> NavAction:
        """Add the goal's vector: attraction for plan/floating points, repulsion for
        avoid-past repulsors."""
        p = goal.value
        d = math.hypot(p.rx, p.ry)
        cfg = self.config
        if p.kind == "repulsor":
            if not self.pursuing or d <= 1e-9 or d >= cfg.avoid_past_radius:
                return action
            k = -cfg.avoid_past_gain * p.strength * (1.0 - d / cfg.avoid_past_radius) / d
            return NavAction(
                action.v_r, action.w_r, action.x + k * p.rx, action.y + k * p.ry, action.speed, True
            )
        if d <= 1e-9:
            return NavAction(action.v_r, action.w_r, action.x, action.y, p.speed, True)
        tx, ty = p.rx, p.ry
        if p.seg:
            tx, ty = carrot(p.srx, p.sry, p.rx, p.ry, cfg.floating_lookahead)
            d = math.hypot(tx, ty)
            if d <= 1e-9:
                tx, ty, d = p.rx, p.ry, math.hypot(p.rx, p.ry)
        k = cfg.goal_gain / d
        speed = p.speed if action.speed is None else min(action.speed, p.speed)
        return NavAction(action.v_r, action.w_r, action.x + k * tx, action.y + k * ty, speed, True)


def to_cmd(
    action: NavAction, config: NavConfig, reactive_ratio: float = 1.0, turning: float = 0.0
) -> tuple[float, float]:
    """The resultant vector -> (v [m/s], w [rad/s]) (§4.1: "the gradient of the
    resultant vector is then translated back into motor commands").

    ``reactive_ratio`` in [0, 1]: the reactive layer's speed relative to its highest.
    Unsteered actions pass the reactive command through unchanged.

    ``turning``: the sign of the previous command's turn on the spot (0: it was none, or
    it was for another goal). A turn on the spot towards a resultant more than
    ``turn_commit_angle`` off the heading keeps that direction: with the resultant behind
    the robot, left and right are about as short, and the side it lies on flips with
    small changes of the vectors (the reactive layer's turn, the goal's bearing as the
    robot turns), so the robot would swing back and forth on the spot without ever facing
    it (measured on a clutter world: 190 s of this between a box and a wall, the goal
    0.5 m behind).
    """
    if not action.steered:
        return action.v_r, action.w_r
    speed = action.speed if action.speed is not None else abs(action.v_r)
    if action.x == 0.0 and action.y == 0.0:
        return 0.0, 0.0
    psi = math.atan2(action.y, action.x)
    if (
        turning != 0.0
        and action.v_r >= 0.0
        and abs(psi) > config.turn_commit_angle
        and abs(psi) > config.turn_in_place_angle
        and (psi > 0.0) != (turning > 0.0)
    ):
        psi += math.copysign(2.0 * math.pi, turning)  # the same way round
    w = max(-config.max_turn_rate, min(config.max_turn_rate, config.heading_gain * psi))
    if action.v_r < 0.0:
        # The reactive layer is backing away from something: let it, within the limit.
        return max(action.v_r, -speed), w
    if abs(psi) > config.turn_in_place_angle:
        return 0.0, w
    k = reactive_ratio if config.follow_reactive_speed else 1.0
    v = speed * math.cos(psi) * max(0.0, min(1.0, k))
    return min(v, speed), w


def carrot(sx: float, sy: float, gx: float, gy: float, lookahead: float) -> tuple[float, float]:
    """The point [m, robot frame] the robot (at the origin) is pulled towards on the
    segment from S = (sx, sy) to G = (gx, gy): ``lookahead`` [m] beyond the robot's
    projection onto the segment, G itself once that passes G. Its bearing corrects
    a cross-track error e by atan(e / lookahead)."""
    ux, uy = gx - sx, gy - sy
    n = math.hypot(ux, uy)
    if n <= 1e-9:
        return gx, gy
    ux, uy = ux / n, uy / n
    along = max(0.0, -sx * ux - sy * uy) + lookahead
    if along >= n:
        return gx, gy
    return sx + along * ux, sy + along * uy


CLEAR_DIRECTIONS = 16
"""Directions :func:`clear_of` searches (evenly spaced over 360 degrees)."""
CLEAR_STEP = 0.05
"""Radial step [m] of the :func:`clear_of` search."""


def clear_of(
    x: float,
    y: float,
    points: np.ndarray,
    trigger: float,
    clearance: float,
    max_move: float,
    fov: tuple[float, float] = (-math.pi, math.pi),
    occluders: np.ndarray | None = None,
) -> tuple[float, float]:
    """A goal at (x, y) [m, robot frame: the robot at the origin] moved clear of
    obstacle points (N, 2) [m] when one is closer than ``trigger`` [m] (the robot's
    body could not be there): the nearest position, up to ``max_move`` [m] away (in
    steps of :data:`CLEAR_STEP` along :data:`CLEAR_DIRECTIONS` directions; of equally
    near ones the nearest to the robot), that is ``clearance`` [m] from every point
    and in sight: within the sensor's field of view ``fov`` (min, max) [rad, robot
    frame] and with no point of ``points`` or ``occluders`` (N, 2) [m] (e.g. all range
    sensors) near the line of sight before it (unseen space may be inside an
    obstacle).
    Unchanged when not blocked or when no such position exists."""
    if points.shape[0] == 0:
        return x, y
    # Fast exit when every point is clearly farther than ``trigger``: the squared
    # distances, with a margin far above their rounding, bound the exact test below.
    dx, dy = points[:, 0] - x, points[:, 1] - y
    if (dx * dx + dy * dy).min() >= (trigger * (1.0 + 1e-9)) ** 2:
        return x, y
    reach = clearance + max_move
    near = points[(np.abs(points[:, 0] - x) < reach) & (np.abs(points[:, 1] - y) < reach)]
    if near.shape[0] == 0:
        return x, y
    if float(np.hypot(near[:, 0] - x, near[:, 1] - y).min()) >= trigger:
        return x, y
    a = np.linspace(0.0, 2.0 * math.pi, CLEAR_DIRECTIONS, endpoint=False)
    occ = near if occluders is None else np.vstack((near, occluders))
    px, py = occ[:, 0], occ[:, 1]
    full_view = fov[1] - fov[0] >= 2.0 * math.pi - 1e-9
    for r in np.arange(CLEAR_STEP, max_move + 1e-9, CLEAR_STEP):
        cx, cy = x + r * np.cos(a), y + r * np.sin(a)
        d = np.hypot(cx[:, None] - near[None, :, 0], cy[:, None] - near[None, :, 1])
        clear = d.min(axis=1) >= clearance
        if not full_view:
            bearing = np.arctan2(cy, cx)
            clear &= (bearing >= fov[0]) & (bearing <= fov[1])
        # Only places in sight count: unseen space may be an obstacle's inside. A
        # point within CLEAR_STEP of the line of sight, before the candidate, hides it.
        n = np.maximum(np.hypot(cx, cy), 1e-9)[:, None]
        along = (px[None, :] * cx[:, None] + py[None, :] * cy[:, None]) / n
        across = np.abs(px[None, :] * cy[:, None] - py[None, :] * cx[:, None]) / n
        hidden = ((along > 0.0) & (along < n) & (across < CLEAR_STEP)).any(axis=1)
        ok = np.flatnonzero(clear & ~hidden)
        if ok.size:
            k = ok[int(np.argmin(np.hypot(cx[ok], cy[ok])))]
            return float(cx[k]), float(cy[k])
    return x, y


def _space(points: np.ndarray, config: NavConfig, space: FreeSpace | None) -> FreeSpace:
    """``space`` when it holds ``points`` for the guard's half-width, else a new one."""
    if (
        space is not None
        and space.points is points
        and (space.half_width == config.guard_half_width)
    ):
        return space
    return FreeSpace(points, half_width=config.guard_half_width)


def free_ratio(
    points: np.ndarray,
    config: NavConfig,
    goal: tuple[float, float] | None = None,
    *,
    space: FreeSpace | None = None,
) -> float:
    """q = clip((f - stop)/(slow - stop), guard_min_ratio, 1) [1] for the free distance
    f [m] straight ahead among ``points`` (N, 2) [m, base frame]; 1 when the active
    ``goal`` (robot-relative, [m]) lies ahead and nearer than f (the obstacle is beyond
    it, not in the way). Below ``guard_slow``, f is the larger of that and the free
    distance straight towards the goal, and q is 1 when the goal is nearer than the
    latter (the module docstring says why). ``space``: the
    :class:`~geometry.free_space.FreeSpace` of ``points`` (its results are reused), if the
    caller keeps one."""
    cfg = config
    fs = _space(points, cfg, space)
    f = fs.forward()
    if goal is not None:
        dist = math.hypot(goal[0], goal[1])
        if goal[0] > 0.0 and dist <= f:
            return 1.0
        if f < cfg.guard_slow and dist > 1e-9:
            # The way to the goal counts as well as the way ahead: facing a box beside an
            # open gap, the robot should turn to the gap, not be turned away by what it
            # faces (the range guard still keeps every arc it drives clear).
            f_goal = fs.toward(goal[0] / dist, goal[1] / dist)
            if dist <= f_goal:
                return 1.0
            f = max(f, f_goal)
    q = (f - cfg.guard_stop) / (cfg.guard_slow - cfg.guard_stop)
    return max(cfg.guard_min_ratio, min(1.0, q))


ARC_STEP = 0.02
"""Sample spacing [m] of the range guard's arcs (:meth:`~geometry.free_space.FreeSpace.arc`)."""


def guard_speed(
    v: float,
    w: float,
    points: np.ndarray,
    config: NavConfig,
    speed: float,
    *,
    space: FreeSpace | None = None,
) -> float:
    """v [m/s] capped by the free distance f [m] of the commanded arc (v, w).

    The reactive layer's speed governor, applied to RADIC's own arc: f is the smaller
    of the distance the disc of radius ``guard_half_width`` can drive straight ahead
    and along the arc of curvature w/v (up to ``guard_slow``), among ``points`` (N, 2)
    [m, base frame]; v <= speed·clip((f - stop)/(slow - stop), 0, 1) and
    v <= sqrt(2·decel·(f - stop)). ``space``: as for :func:`free_ratio`.
    """
    if v <= 0.0 or points.shape[0] == 0:
        return v
    cfg = config
    fs = _space(points, cfg, space)
    free = fs.forward()
    if abs(w) > 1e-6 and free > 0.0:
        u = min(v, speed)
        # Beyond this free distance neither cap is below u (when u is within
        # guard_max_speed), so the arc need not be followed further: same result. (One
        # step more: the arc's answer is the sample before the first blocked one.)
        bind = cfg.guard_stop + max(
            (cfg.guard_slow - cfg.guard_stop) * min(1.0, u / cfg.guard_max_speed),
            u * u / (2.0 * cfg.guard_decel),
        )
        horizon = min(cfg.guard_slow, bind + ARC_STEP + 1e-6)
        free = min(
            free, fs.arc(curvature=w / v, horizon=horizon, step=ARC_STEP, reach=cfg.guard_slow)
        )
    return guard_cap(v, speed, free, cfg)


def guard_cap(v: float, speed: float, free: float, config: NavConfig) -> float:
    """v [m/s] capped by ``speed`` [m/s] and by the governor's ramp and braking limit for
    the free distance ``free`` [m] (see :func:`guard_speed`)."""
    cfg = config
    room = free - cfg.guard_stop
    scale = room / (cfg.guard_slow - cfg.guard_stop)
    return min(
        v,
        speed,
        cfg.guard_max_speed * max(0.0, min(1.0, scale)),
        math.sqrt(2.0 * cfg.guard_decel * max(0.0, room)),
    )


GUARD_BLEND = (0.0, 0.25, 0.5, 0.75, 1.0)
"""Fractions of the way from RADIC's turn rate to the reactive layer's that
:func:`guarded_cmd` tries, in this order."""


def guarded_cmd(
    v: float,
    w: float,
    w_r: float,
    points: np.ndarray,
    config: NavConfig,
    *,
    space: FreeSpace | None = None,
) -> tuple[float, float]:
    """The commanded (v [m/s], w [rad/s]) under the range guard.

    Tries the turn rates w + k·(w_r - w) for k in :data:`GUARD_BLEND` (from RADIC's own
    towards the reactive layer's w_r, which turns away from what it avoids) and
    returns the first whose arc the guard lets run at half of v or more; otherwise
    the one the guard lets run fastest (possibly v = 0: turning in place sweeps
    nothing). ``space``: as for :func:`free_ratio`.
    """
    best = (-1.0, 0.0, w)
    space = _space(points, config, space)
    for k in GUARD_BLEND:
        wc = w + k * (w_r - w)
        vc = guard_speed(v, wc, points, config, v, space=space)
        if vc >= 0.5 * v:
            return vc, wc
        if vc > best[0]:
            best = (vc, 0.0, wc)
    return best[0], best[2]


# --- the navigator -----------------------------------------------------------------


MOVER_POSE_MATCH = 0.02
"""Largest gap [s] between a scan's stamp and the dead-reckoned pose the mover watch sees
it from: at 1 rad/s a tick (0.1 s) late would misplace a point 2 m away by 0.2 m."""
LOCALIZER_HISTORY = 64
"""Dead-reckoned poses kept to match a localizer fix's stamp (6.4 s of 10 Hz encoders)."""
LOCALIZER_MATCH = 0.15
"""Largest gap [s] between a fix's stamp and the dead-reckoned pose it is matched with."""
LOCALIZER_AGREE = 0.3
"""Two successive fixes [m] this close to each other confirm a jump (see on_localizer)."""


def _compose(
    a: tuple[float, float, float], b: tuple[float, float, float]
) -> tuple[float, float, float]:
    """The rigid motion a ∘ b of two (x [m], y [m], theta [rad]) poses."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2]


def _invert(a: tuple[float, float, float]) -> tuple[float, float, float]:
    """The inverse of the rigid motion a (x [m], y [m], theta [rad])."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return -c * a[0] - s * a[1], s * a[0] - c * a[1], -a[2]


class NavigationRadic:
    """The navigation RADIC as one pure object: dead reckoning + core + adapter,
    plan validation, events and status. The node feeds it messages' values.

    **RADIC's clock.** Goal timeouts, activation times and repulsor decay run on
    :meth:`clock`, which follows the updates' sim time exactly while it advances by
    at most :data:`NAV_MAX_CLOCK_STEP` per update, and otherwise (a stamp going back,
    or jumping far ahead: a restarted or spoofed clock) advances by 0 or that step
    instead: it never goes back (no negative ages, exp cannot overflow) and one hostile
    stamp cannot time every goal out. Events keep the updates' own stamps.
    """

    def __init__(
        self,
        *,
        config: NavConfig,
        geometry: WheelGeometry,
        start_pose: tuple[float, float, float],
        bounds: tuple[float, float, float, float] | None = None,
    ) -> None:
        """``config``; ``geometry`` (wheel sizes [m], counts, wheel base [m]);
        ``start_pose`` (x [m], y [m], theta [rad]) in the map frame; the world's
        ``bounds`` (xmin, ymin, xmax, ymax) [m, map frame] when the map is known
        (plans reaching ``config.bounds_margin`` beyond them are rejected)."""
        self.config = config
        self.bounds = bounds
        self.adapter = NavigationAdapter(config=config, start_pose=start_pose)
        self.core = Radic(adapter=self.adapter)
        self.strategy = OrderedBlocking(append=config.append_plans)
        self.odom = DeadReckoning(geometry=geometry)
        self.movers = MoverWatch() if config.mover_avoidance else None
        self._scan_wait: tuple[float, np.ndarray, float, float, float] | None = None
        self._pending: list[NavPlan] = []  # accepted, applied at the next update
        self._plans: list[_PlanTrack] = []  # applied and not ended: current, then queued
        self._last_id = 0  # the last plan (or empty plan) applied
        self.total = 0
        self.reached = 0
        self.skipped = 0
        self._v_r_max = 0.0
        self._turning = 0.0  # the sign of the last command's own turn on the spot (to_cmd)
        self._turn_goal: tuple[int, int | None] = (0, None)  # (plan, point) it began for
        self._ranges: dict[str, tuple[float, np.ndarray]] = {}
        self._fov: dict[str, tuple[float, float]] = {}
        # _fresh_points' last answer, reused while the same readings are fresh: (the
        # readings' point arrays, the answer, the FreeSpace of all fresh points)
        self._fresh_cache: tuple[tuple[np.ndarray, ...], Any, FreeSpace | None] = (
            (),
            (None, None, (-math.pi, math.pi)),
            None,
        )
        self.updates = 0
        self._changes = 0  # goal-memory changes (plans accepted/applied/ended, points done)
        self._clock_raw: float | None = None  # the last update's stamp [s]
        self._clock_base = (0.0, 0.0)  # (stamp, clock) [s]: clock = base[1] + (t - base[0])
        self._resume_clock: float | None = None  # the clock to continue from (restore)
        self.clock_jumps = 0  # updates whose stamp went back or jumped too far ahead
        self.moved = 0  # plan points reached after being moved clear (also in ``reached``)
        # The localizer's correction of dead reckoning (see on_localizer): corrected =
        # _fix ∘ raw, both in the odom frame; recent raw poses to match a fix's stamp.
        self._fix = (0.0, 0.0, 0.0)
        self._fix_t: float | None = None  # stamp of the last fix taken [s]
        self._fix_candidate: tuple[float, float, float] | None = None
        self._odom_hist: deque[OdomPose] = deque(maxlen=LOCALIZER_HISTORY)
        self.fixes = 0  # localizer fixes taken
        self.fixes_refused = 0  # too old, unmatched in time, or a jump not yet confirmed
        self.last_refusal = ""  # why the last refused fix was refused
        self.keep_vectors = False  # record the field's vectors of each update (for viewers)
        self.vectors: tuple[tuple[float, float], tuple[float, float], tuple[float, float], float]
        self.vectors = ((0.0, 0.0), (0.0, 0.0), (0.0, 0.0), 1.0)

    @property
    def changes(self) -> int:
        """A counter that moves whenever the goal memory changes (a plan accepted,
        applied, cancelled or ended, a point reached, skipped, placed or moved): the
        node checkpoints when it has moved."""
        return self._changes + self.adapter.changes

    def clock(self, t: float) -> float:
        """RADIC's clock [s] at an update stamped ``t`` [s sim time] (see the class
        docstring); call once per update."""
        last = self._clock_raw
        if last is None:
            if self._resume_clock is not None:
                self._clock_base = (t, self._resume_clock)
                self._resume_clock = None
        else:
            dt = t - last
            if not 0.0 <= dt <= NAV_MAX_CLOCK_STEP:
                self.clock_jumps += 1
                b = self._clock_base
                before = b[1] + (last - b[0])
                self._clock_base = (t, before + min(max(dt, 0.0), NAV_MAX_CLOCK_STEP))
        self._clock_raw = t
        b = self._clock_base
        return b[1] + (t - b[0])

    @property
    def v_ref(self) -> float:
        """The reactive layer's highest forward speed so far [m/s] (v_ref of
        :meth:`NavigationAdapter.default_action`)."""
        return self._v_r_max

    @property
    def clock_now(self) -> float | None:
        """RADIC's clock [s] at the last update, or None before the first."""
        if self._clock_raw is None:
            return self._resume_clock
        b = self._clock_base
        return b[1] + (self._clock_raw - b[0])

    # inputs
    def on_encoders(self, t: float, left: int, right: int) -> OdomPose:
        """Feed one cumulative encoder reading (ticks) at sim time t [s]."""
        before = self.odom.pose
        pose = self.odom.update(t, left, right)
        if pose is not before:
            hist = self._odom_hist
            if hist and pose.t < hist[-1].t:
                hist.clear()  # the clock went back: old stamps no longer match fixes
            hist.append(pose)
            wait = self._scan_wait
            if wait is not None and pose.t >= wait[0] - MOVER_POSE_MATCH:
                self._scan_wait = None
                self._watch(wait)
        return pose

    def on_localizer(self, t: float, x: float, y: float, theta: float) -> bool:
        """A localizer's map-frame pose fix (x, y [m], theta [rad]) for sim time t [s]:
        update_state uses it from now on (True), or it is refused (False, counted).

        The fix re-anchors dead reckoning: with raw the dead-reckoned pose at t (from the
        last :data:`LOCALIZER_HISTORY` readings, within :data:`LOCALIZER_MATCH` s), the
        correction C = D ∘ raw⁻¹ (D the fix in the odom frame) applies to every later
        pose, so between fixes, and once the localizer falls silent or stale, the pose
        goes on by dead reckoning from the last fix. Refused: a fix older than
        ``localizer_max_age`` against the newest encoder reading, or with no reading near
        its stamp; one farther than ``localizer_max_jump`` from the current estimate until
        a second fix agrees with it (a localizer that converged elsewhere, or a stranger's
        message: one such fix alone does not move the robot)."""
        cfg = self.config
        hist = self._odom_hist
        if not hist:
            return self._refuse("no encoder reading yet")
        if not all(math.isfinite(v) for v in (t, x, y, theta)):
            return self._refuse("not finite")
        if hist[-1].t - t > cfg.localizer_max_age:
            return self._refuse(f"{hist[-1].t - t:.2f} s old")
        raw = min(hist, key=lambda p: abs(p.t - t))
        if abs(raw.t - t) > LOCALIZER_MATCH:
            return self._refuse(f"no encoder reading within {LOCALIZER_MATCH} s of t={t:.3f} s")
        ox, oy = self.adapter.map_to_odom(x, y)
        d = (ox, oy, theta - self.adapter.start_pose[2])
        fix = _compose(d, _invert((raw.x, raw.y, raw.theta)))
        now = _compose(self._fix, (raw.x, raw.y, raw.theta))
        if math.hypot(now[0] - d[0], now[1] - d[1]) > cfg.localizer_max_jump:
            cand, self._fix_candidate = self._fix_candidate, fix
            agree = cand is not None and math.hypot(cand[0] - fix[0], cand[1] - fix[1]) <= (
                LOCALIZER_AGREE
            )
            if not agree:
                return self._refuse(
                    f"{math.hypot(now[0] - d[0], now[1] - d[1]):.2f} m from the estimate, "
                    "not yet confirmed by a second fix"
                )
        self._fix_candidate = None
        self._fix = fix
        self._fix_t = t
        self.fixes += 1
        return True

    def _refuse(self, why: str) -> bool:
        self.fixes_refused += 1
        self.last_refusal = why
        return False

    @property
    def localized(self) -> bool:
        """Whether a localizer fix has been taken (the pose is corrected)."""
        return self._fix_t is not None

    def pose(self) -> OdomPose | None:
        """The current pose in the odom frame: dead reckoning, corrected by the last
        localizer fix if any (:meth:`on_localizer`); None before any encoder reading."""
        raw = self.odom.pose
        if raw is None or self._fix_t is None:
            return raw
        x, y, th = _compose(self._fix, (raw.x, raw.y, raw.theta))
        return OdomPose(raw.t, x, y, th)

    def on_ranges(
        self,
        t: float,
        source: str,
        points: np.ndarray,
        fov: tuple[float, float] = (-math.pi, math.pi),
    ) -> None:
        """Feed obstacle points (N, 2) [m, base frame] from range sensor ``source``
        (e.g. "laser", "sonar") at sim time t [s] (S-change, exteroceptive). The
        points are copied: results derived from them are kept until new ones arrive."""
        self._ranges[source] = (t, np.array(points, dtype=float).reshape(-1, 2))
        self._fov[source] = fov

    def on_scan(
        self,
        t: float,
        ranges: Sequence[float] | np.ndarray,
        angle_min: float,
        angle_increment: float,
        range_max: float,
    ) -> None:
        """A laser scan's ranges [m] (beams from ``angle_min`` [rad] by ``angle_increment``
        [rad], base frame; ``range_max`` [m]) at sim time t [s], for the mover watch (its
        points go to :meth:`on_ranges` as well)."""
        if self.movers is None:
            return
        scan = (t, np.asarray(ranges, dtype=float), angle_min, angle_increment, range_max)
        hist = self._odom_hist
        if hist and hist[-1].t >= t - MOVER_POSE_MATCH:
            self._watch(scan)
        else:  # this tick's encoder reading is still to come: the scan waits for it
            self._scan_wait = scan

    def _watch(self, scan: tuple[float, np.ndarray, float, float, float]) -> None:
        """Give the mover watch ``scan`` with the dead-reckoned pose of its stamp (none
        within :data:`MOVER_POSE_MATCH`: the scan is not used). Raw dead reckoning, not
        the localizer-corrected pose: a fix's jump would look like motion."""
        assert self.movers is not None
        t = scan[0]
        for p in reversed(self._odom_hist):
            if abs(p.t - t) <= MOVER_POSE_MATCH:
                self.movers.observe(t, (p.x, p.y, p.theta), *scan[1:])
                return
            if p.t < t:
                return

    def forget_ranges(self, source: str) -> None:
        """Drop the points held from range sensor ``source`` (it is no longer read)."""
        self._ranges.pop(source, None)
        self._fov.pop(source, None)

    def _fresh_points(
        self, t: float
    ) -> tuple[np.ndarray | None, np.ndarray | None, tuple[float, float]]:
        """(all fresh range points, the laser's if fresh else the sonar's, the field of
        view of the latter)."""
        max_age = self.config.guard_max_age
        # A reading stamped far ahead of the update (a spoofed or restarted clock) is
        # not fresh, so it cannot stand in for the sensor forever.
        ahead = -NAV_MAX_CLOCK_STEP
        key = [p for tp, p in self._ranges.values() if ahead <= t - tp <= max_age]
        cached_key, cached, _ = self._fresh_cache
        if len(key) == len(cached_key):
            for a, b in zip(key, cached_key, strict=True):
                if a is not b:
                    break
            else:
                # The same readings (arrays are replaced, never changed, on arrival):
                # the same answer. Sources and fov change only with a reading.
                return cached
        fresh = {k: p for k, (tp, p) in self._ranges.items() if ahead <= t - tp <= max_age}
        out = self._collect_fresh(fresh)
        space = (
            None if out[0] is None else FreeSpace(out[0], half_width=self.config.guard_half_width)
        )
        self._fresh_cache = (tuple(key), out, space)
        return out

    def _collect_fresh(
        self, fresh: dict[str, np.ndarray]
    ) -> tuple[np.ndarray | None, np.ndarray | None, tuple[float, float]]:
        """:meth:`_fresh_points` for the fresh readings ``fresh`` (source -> points)."""
        if not fresh:
            return None, None, (-math.pi, math.pi)
        vals = list(fresh.values())
        every = vals[0] if len(vals) == 1 else np.vstack(vals)
        best = "laser" if "laser" in fresh else ("sonar" if "sonar" in fresh else None)
        if best is None:
            return every, every, (-math.pi, math.pi)
        return every, fresh[best], self._fov[best]

    def validate_plan(
        self, points: Sequence[Sequence[float]], speed: float | None, frame: str = "map"
    ) -> tuple[tuple[tuple[float, float], ...], float]:
        """Checked points and speed, or :class:`PlanRejected` naming the reason (a
        point not finite, beyond :data:`NAV_MAX_COORD`, or more than
        ``config.bounds_margin`` outside the world's bounds when they are known). No
        points is valid: the empty plan cancels (see :meth:`submit_plan`)."""
        if frame != "map":
            raise PlanRejected(f"frame {frame!r} is not 'map'")
        if len(points) > self.config.max_plan_points:
            raise PlanRejected(
                f"plan has {len(points)} points, more than max_plan_points="
                f"{self.config.max_plan_points}"
            )
        out = []
        for i, p in enumerate(points):
            if len(p) != 2:
                raise PlanRejected(f"point {i} does not have two coordinates")
            x, y = float(p[0]), float(p[1])
            if not (math.isfinite(x) and math.isfinite(y)):
                raise PlanRejected(f"point {i} is not finite ({x}, {y})")
            if abs(x) > NAV_MAX_COORD or abs(y) > NAV_MAX_COORD:
                raise PlanRejected(
                    f"point {i} ({x:g}, {y:g}) is more than {NAV_MAX_COORD:g} m from the origin"
                )
            if self.bounds is not None:
                x0, y0, x1, y1 = self.bounds
                m = self.config.bounds_margin
                if not (x0 - m <= x <= x1 + m and y0 - m <= y <= y1 + m):
                    raise PlanRejected(
                        f"point {i} ({x:g}, {y:g}) is outside the world's bounds "
                        f"[{x0:g}, {y0:g}, {x1:g}, {y1:g}] by more than {m:g} m"
                    )
            out.append((x, y))
        s = self.config.speed if speed is None else float(speed)
        if not (math.isfinite(s) and s > 0):
            raise PlanRejected(f"speed {s} is not a positive finite number")
        return tuple(out), s

    def submit_plan(
        self,
        *,
        t: float,
        plan_id: int,
        points: Sequence[Sequence[float]],
        speed: float | None = None,
        frame: str = "map",
    ) -> list[NavEvent]:
        """Accept a plan for the next update, or refuse it; returns the events.

        The plan lifecycle: every accepted plan id with points gets exactly one
        terminal event, ``done`` (all its points reached or skipped), ``superseded`` or
        ``cancelled``; an invalid plan gets ``rejected`` and the current plan stays.

        * A plan with points replaces the current one (``superseded`` for the current
          plan's id at the update that applies the new plan, or right away for a plan
          still waiting for its first update), or with ``append_plans`` is queued
          behind it and keeps its own id (its own ``done`` once its points are over).
        * A plan without points cancels: ``cancelled`` for the current, queued and
          waiting plans' ids, at once; the plan goals leave M and the reactive commands
          pass through, as with no plan. The empty plan itself gets no event (nor any
          when there is nothing to cancel: it is simply acknowledged); the status then
          carries its id, with nothing remaining.
        """
        try:
            pts, s = self.validate_plan(points, speed, frame)
        except PlanRejected as e:
            return [NavEvent(t, plan_id, "rejected", None, str(e))]
        if not pts:
            return self._cancel(t, plan_id)
        self._changes += 1
        events: list[NavEvent] = []
        if not self.config.append_plans:
            for old in self._pending:
                events.append(
                    NavEvent(
                        t,
                        old.plan_id,
                        "superseded",
                        None,
                        f"superseded by plan {plan_id} before it started",
                    )
                )
            self._pending = []
        self._pending.append(NavPlan(plan_id, pts, s))
        return events

    def _cancel(self, t: float, plan_id: int) -> list[NavEvent]:
        """The empty plan ``plan_id``: cancel every plan (current, queued, waiting)."""
        reason = f"cancelled by plan {plan_id}"
        ids = [p.plan_id for p in self._plans] + [p.plan_id for p in self._pending]
        events = [NavEvent(t, i, "cancelled", None, reason) for i in ids]
        self._pending = []
        self._plans = []
        self.core.memory.discard_where(lambda g: g.ordered)
        self.adapter.pursuing = False
        self._last_id = plan_id
        self.total = self.reached = self.skipped = 0
        self._changes += 1
        return events

    def _apply_pending(self, t: float) -> tuple[tuple[NavPlan, ...] | None, list[NavEvent]]:
        """The waiting plans for this update (D-goals), and ``superseded`` events for
        the plans they replace."""
        if not self._pending:
            return None, []
        plans, self._pending = tuple(self._pending), []
        self._changes += 1
        events: list[NavEvent] = []
        if not self.config.append_plans:
            reason = f"superseded by plan {plans[-1].plan_id}"
            events = [NavEvent(t, p.plan_id, "superseded", None, reason) for p in self._plans]
            self._plans = []
            self.total = self.reached = self.skipped = 0
        for p in plans:
            self._plans.append(_PlanTrack(p.plan_id, len(p.points), p.points, p.speed))
            self.total += len(p.points)
        self._last_id = plans[-1].plan_id
        return plans, events

    def _count(
        self,
        t: float,
        plan_id: int,
        kind: str,
        index: int,
        reason: str,
        xy: tuple[float | None, float | None] = (None, None),
    ) -> list[NavEvent]:
        """A plan point of ``plan_id`` ended (``kind`` reached, moved or skipped; ``xy``
        [m, map frame] the point a moved goal was reached at): its event, and ``done``
        when it was the plan's last."""
        events = [NavEvent(t, plan_id, kind, index, reason, *xy)]
        self._changes += 1
        reached = kind in ("reached", "moved")
        if kind == "moved":
            self.moved += 1
        if reached:
            self.reached += 1
        else:
            self.skipped += 1
        for k, track in enumerate(self._plans):
            if track.plan_id == plan_id:
                (track.reached if reached else track.skipped).append(index)
                track.left -= 1
                if track.left <= 0:
                    del self._plans[k]
                    events.append(NavEvent(t, plan_id, "done", None, ""))
                break
        return events

    def on_reactive(self, *, t: float, v: float, w: float) -> tuple[float, float, list[NavEvent]]:
        """One intercepted reactive command (v [m/s], w [rad/s]) at sim time t [s]:
        runs updateRADIC and returns the command to publish plus events."""
        now = self.clock(t)
        d_goals, events = self._apply_pending(t)
        if self.config.range_guard:
            pts, goal_pts, fov = self._fresh_points(t)
        else:
            pts, goal_pts, fov = None, None, (-math.pi, math.pi)
        sense = NavSense(now, self.pose(), pts, goal_pts, fov)
        self.adapter.pursuing = bool(self._plans)
        if v > self._v_r_max:
            self._v_r_max = v
        space = self._fresh_cache[2] if pts is not None else None
        if pts is None:
            r_out: tuple[float, ...] = (v, w, self._v_r_max, 1.0)
        else:
            space = _space(pts, self.config, space)
            goal = self._goal_ahead()
            q = free_ratio(pts, self.config, goal, space=space)
            clear = (
                q >= 1.0
                and goal is not None
                and abs(math.atan2(goal[1], goal[0])) <= self.config.turn_in_place_angle
            )
            r_out = (v, w, self._v_r_max, q, space.nearest(), 1.0 if clear else 0.0)
        action = self.core.update(r_out, sense, d_goals, self.strategy)
        self.updates += 1
        if (
            self.movers is not None
            and action.steered
            and (raw := self.odom.pose) is not None  # the watch's frame (see _watch)
        ):
            mx, my = self.movers.repulsion(t, (raw.x, raw.y, raw.theta))
            if mx or my:
                action = action._replace(x=action.x + mx, y=action.y + my)
        if self.keep_vectors:
            react = self.adapter.default_action(r_out)
            self.vectors = (
                (react.x, react.y),
                (action.x - react.x, action.y - react.y),
                (action.x, action.y),
                r_out[3],
            )
        for r in self.core.removed:
            p = r.goal.value
            if p.kind != "plan" or r.condition is None:
                continue
            kind = "reached" if r.condition.name == "within" else "skipped"
            reason = r.condition.name
            xy: tuple[float | None, float | None] = (None, None)
            if p.moved > 0.0:
                reason += f" (moved {p.moved:.2f} m clear of an obstacle)"
                if kind == "reached":
                    # Honest: not the planner's point, but the one actually reached.
                    kind = "moved"
                    xy = self.adapter.odom_to_map(p.ox, p.oy, 0.0)[:2]
            events += self._count(t, p.plan_id, kind, p.index, reason, xy)
        adapter = self.adapter
        if adapter.stalled:
            stalled, adapter.stalled = adapter.stalled, []
            _, x, y, _ = self.pose_map()
            for p in stalled:
                if p.kind != "repulsor" and any(tr.plan_id == p.plan_id for tr in self._plans):
                    index = p.index + 1 if p.kind in ("outgoing", "outgoing2") else p.index
                    reason = (
                        f"no progress of {self.config.stall_progress:g} m towards the goal "
                        f"for {self.config.stall_time:g} s; {math.hypot(p.rx, p.ry):.2f} m away"
                    )
                    events.append(NavEvent(t, p.plan_id, "stalled", index, reason, x, y))
        ratio = v / self._v_r_max if self._v_r_max > 0 else 1.0
        if self._turning and self._turn_goal != (self.plan_id, self.active_index()):
            self._turning = 0.0  # another goal now: its first turn takes the short way
        cmd_v, cmd_w = to_cmd(action, self.config, ratio, self._turning)
        if action.v_r >= 0.0:  # (while the reactive layer backs away, the turn stays kept)
            # an in-place turn of RADIC's own: the next one keeps its direction (to_cmd)
            turning = (
                math.copysign(1.0, cmd_w) if action.steered and cmd_v == 0.0 and cmd_w else 0.0
            )
            if turning and not self._turning:
                self._turn_goal = (self.plan_id, self.active_index())
            self._turning = turning
        if action.steered and cmd_v > 0.0 and pts is not None:
            cmd_v, cmd_w = guarded_cmd(cmd_v, cmd_w, w, pts, self.config, space=space)
        return cmd_v, cmd_w, events

    # checkpoint
    def memory_state(self) -> MemoryState:
        """The goal memory as plain records (see :mod:`radic.checkpoint`); O(goals)."""
        goals = []
        for g in self.core.memory:
            if not g.ordered:
                continue  # avoid-past repulsors are not kept
            p = g.value
            goals.append(
                GoalRecord(
                    p.kind,
                    p.plan_id,
                    p.index,
                    p.ox,
                    p.oy,
                    p.speed,
                    p.f,
                    p.placed,
                    p.moved,
                    p.seg,
                    p.sx,
                    p.sy,
                    p.activated_t,
                    None if p.best_t is None else p.best_d,
                    p.best_t,
                )
            )
        return MemoryState(
            last_id=self._last_id,
            total=self.total,
            reached=self.reached,
            skipped=self.skipped,
            plans=tuple(
                PlanRecord(tr.plan_id, tr.points, tr.speed, tuple(tr.reached), tuple(tr.skipped))
                for tr in self._plans
            ),
            pending=tuple(PendingPlan(p.plan_id, p.points, p.speed) for p in self._pending),
            goals=tuple(goals),
        )

    def restore(
        self,
        memory: MemoryState,
        *,
        pose: OdomPose | None = None,
        clock: float | None = None,
        v_ref: float = 0.0,
    ) -> None:
        """Continue from a checkpoint: the goal memory ``memory`` (its goals chained in
        their order, each with the conditions of its kind), the dead-reckoned ``pose``
        (the state convert_goal starts pending plans' floating points from), RADIC's
        ``clock`` [s] (it resumes from there: downtime does not count towards a goal's
        timeout) and the reactive layer's highest speed ``v_ref`` [m/s]. No event is
        emitted: points already reached or skipped are simply not in M."""
        self._plans = [
            _PlanTrack(p.plan_id, p.left, p.points, p.speed, list(p.reached), list(p.skipped))
            for p in memory.plans
        ]
        self._pending = [NavPlan(p.plan_id, p.points, p.speed) for p in memory.pending]
        self._last_id = memory.last_id
        self.total, self.reached, self.skipped = memory.total, memory.reached, memory.skipped
        m = self.core.memory
        m.discard_where(lambda g: True)
        goals = [
            self.adapter.restore_goal(
                NavPoint(
                    r.kind,
                    r.plan_id,
                    r.index,
                    r.x,
                    r.y,
                    r.speed,
                    f=r.f,
                    placed=r.placed,
                    activated_t=r.activated_t,
                    moved=r.moved,
                    seg=r.seg,
                    sx=r.sx,
                    sy=r.sy,
                    best_d=math.inf if r.best_d is None else r.best_d,
                    best_t=r.best_t,
                )
            )
            for r in memory.goals
        ]
        OrderedBlocking(append=True).relate(goals, m)
        m.extend(goals)
        if pose is not None:
            t0 = clock if clock is not None else pose.t
            self.core.current_state = NavState(t0, pose.x, pose.y, pose.theta)
        self._clock_raw = None
        self._clock_base = (0.0, 0.0)
        self._resume_clock = clock
        self._v_r_max = max(0.0, v_ref)
        self.adapter.pursuing = bool(self._plans)
        self._changes += 1

    # outputs
    def pose_map(self) -> tuple[float, float, float, float]:
        """(t [s], x [m], y [m], theta [rad]) in the map frame: dead reckoning, corrected
        by the localizer's last fix if any (:meth:`pose`)."""
        p = self.pose()
        if p is None:
            x0, y0, th0 = self.adapter.start_pose
            return 0.0, x0, y0, wrap_angle(th0)
        x, y, th = self.adapter.odom_to_map(p.x, p.y, p.theta)
        return p.t, x, y, th

    def memory_view(
        self,
    ) -> tuple[
        list[tuple[float, float]],
        list[tuple[float, float]],
        list[tuple[float, float]],
        list[tuple[float, float, float]],
    ]:
        """M for viewers, in the map frame [m]: (the active plan goals' targets (the
        carrot with floating points), the blocked plan goals in order, the floating
        points among both, the repulsors as (x, y, strength [1])); O(goals)."""
        ad = self.adapter
        active: list[tuple[float, float]] = []
        blocked: list[tuple[float, float]] = []
        floating: list[tuple[float, float]] = []
        repulsors: list[tuple[float, float, float]] = []
        pose = self.pose()
        for g in self.core.memory:
            p = g.value
            x, y, _ = ad.odom_to_map(p.ox, p.oy, 0.0)
            if p.kind == "repulsor":
                repulsors.append((x, y, p.strength))
                continue
            if p.kind != "plan":
                floating.append((x, y))
            if not g.active:
                blocked.append((x, y))
            elif p.seg and pose is not None and p.placed:
                c, s = math.cos(pose.theta), math.sin(pose.theta)
                tx, ty = carrot(p.srx, p.sry, p.rx, p.ry, self.config.floating_lookahead)
                ox, oy = pose.x + c * tx - s * ty, pose.y + s * tx + c * ty
                active.append(ad.odom_to_map(ox, oy, 0.0)[:2])
            else:
                active.append((x, y))
        return active, blocked, floating, repulsors

    def _goal_ahead(self) -> tuple[float, float] | None:
        """The first active plan/floating goal's robot-relative position [m] as of the
        last update, or None."""
        for g in self.core.memory.active():
            if g.ordered and g.value.placed:
                return g.value.rx, g.value.ry
        return None

    def active_index(self) -> int | None:
        """Plan index of the plan point being pursued (or led to by the active
        floating point), or None."""
        for g in self.core.memory.active():
            if g.ordered:
                p = g.value
                return p.index + 1 if p.kind in ("outgoing", "outgoing2") else p.index
        return None

    @property
    def plan_id(self) -> int:
        """The plan being pursued (the first of the queue); with none, the last plan
        applied (an empty plan's id after a cancel; 0 before any)."""
        return self._plans[0].plan_id if self._plans else self._last_id

    @property
    def remaining(self) -> int:
        """Plan points not yet reached or skipped, over the current and queued plans."""
        return sum(p.left for p in self._plans)

    def status(self) -> dict[str, Any]:
        """Fields of a radic_status message (without t): ``plan_id`` (see
        :attr:`plan_id`), ``active`` (its point being pursued), ``remaining`` (see
        :attr:`remaining`); ``reached`` and ``skipped`` count since the last
        replacement or cancel (with append_plans, over the queue). With no plan under
        way but one accepted and waiting for its first update, that plan, with all its
        points remaining."""
        if not self._plans and self._pending:
            # Accepted, waiting for its first update: shown, so that nobody takes the
            # navigator for one holding no plan (a planner would send it again).
            return {
                "plan_id": self._pending[0].plan_id,
                "active": None,
                "remaining": sum(len(p.points) for p in self._pending),
                "reached": 0,
                "skipped": 0,
            }
        return {
            "plan_id": self.plan_id,
            "active": self.active_index(),
            "remaining": self.remaining,
            "reached": self.reached,
            "skipped": self.skipped,
        }
