"""Schema-based reactive layer after Arkin's AuRA motor schemas (pure: numpy only).

The paper's reactive layer (§4.4) is "a schema-based system, similar to that proposed by
Arkin [2]": *perceptual* schemas process sensor data, *motor* schemas turn the percepts
into vectors, the vectors are summed and the sum becomes a motor command. Two behaviours
are available, obstacle avoidance and wandering [21]. This module is that layer, in the
robot's ``base`` frame (REP-103: x forward, y left, angles counter-clockwise). It knows
nothing of plans, maps or RADIC.

Perceptual schemas
------------------
* ``sonar_points``: each sonar echo (range < ``range_max``) becomes ``sonar_cone_samples``
  points on an arc across the beam's cone (a sonar does not say where in its cone the echo
  came from, so the whole arc is assumed occupied).
* ``scan_points``: each laser return (range < ``range_max``) becomes one point.
* ``sector_obstacles``: the nearest point in each of ``sectors`` equal angular sectors
  becomes one obstacle, so a wall seen by 60 laser beams counts about as much as a rock
  seen by 3 and a sonar ring and a laser give comparable fields.

Motor schemas (Arkin 1989, "Motor schema-based mobile robot navigation", IJRR 8(4);
Arkin & Balch 1997, AuRA [2])
--------------------------------------------------------------------------------
* ``avoid_obstacle``: for each obstacle at distance ``d`` from the robot's surface (range
  minus ``robot_radius``), with sphere of influence ``S``, safety margin ``M`` and gain ``G``::

      |V| = 0                      for d > S
      |V| = G * (S - d) / (S - M)  for M < d <= S
      |V| = infinity               for d <= M

  directed from the obstacle to the robot. (Arkin writes ``R``, the obstacle's radius, where
  MissionLab adds a safety margin; a point obstacle has no radius, so ``M`` plays that role.)
  Infinity is handled as the limit it is: when any obstacle lies inside the margin, the
  finite vectors vanish next to it and the output is the sum of unit vectors away from the
  obstacles inside the margin (``AVOID_INFINITE`` in ``ReactiveLayer.last``).
* ``wander`` (Arkin's *noise* schema): magnitude ``wander_gain``, a uniformly random
  heading that is held for ``wander_persistence`` cycles of the primary sensor (the laser
  when used, else the sonar), so fusing a second sensor does not shorten it. The heading
  is held in a frame fixed to the floor, estimated by integrating the layer's own turn
  commands over the sensor stamps, so that "hold a heading" means go somewhere rather
  than circle.
* ``move_ahead``: magnitude ``move_ahead_gain`` along ``move_ahead_heading`` (base frame).
  Off by default (gain 0).

From vector to command
----------------------
The sum ``V`` has heading ``phi = atan2(Vy, Vx)``: ``w = turn_gain * phi`` limited to
``max_turn_rate``, and ``v = max_speed * min(1, |V|) * max(0, cos phi)`` (a magnitude of 1
means full speed, as in MissionLab). Two guards make wandering contact-free:

* speed governor: the free distance ``f`` the robot's disc, widened by
  ``lateral_clearance``, can travel (the smaller of straight ahead and along the commanded
  arc) limits ``v <= max_speed * (f - stop_distance) / (slow_distance - stop_distance)``
  (clipped to 0..1) and ``v <= sqrt(2 * brake_decel * (f - stop_distance))`` (the base can
  still stop in time): slow down when something is close ahead, stop before it.
* no reversing: ``v >= 0`` always (the sonar ring and the laser see only the front half).
  A disc turning in place sweeps nothing, so turning away is always safe.

When the sum nearly cancels (an obstacle on each side inside the margin), the layer turns
in place towards the side with more free space instead of standing still.

Defaults
--------
MissionLab-like: the wander assemblage of MissionLab is Noise (gain, persistence) plus
AvoidObstacles (gain, sphere, safety margin), gains of order 1, a sphere of a few robot
radii, a margin of a fraction of a radius and a persistence of some seconds. The
values below follow that shape; the numbers are ours, chosen for a Pioneer-2DX-class
robot (radius about 0.25 m) at 10 Hz sensing in a 5 m x 6 m room:

====================  =======  ====================================================
field                 default  meaning [unit]
====================  =======  ====================================================
robot_radius          0.26     body radius [m] (the simulator's P2-DX default)
max_speed             0.30     forward speed limit [m/s]
max_turn_rate         1.20     turn-rate limit [rad/s]
turn_gain             2.0      turn rate per heading error [rad/s per rad]
avoid_gain            1.0      avoid-obstacle gain G [-]
avoid_sphere          0.5      sphere of influence S, from the robot's surface [m]
avoid_margin          0.15     safety margin M, from the robot's surface [m]
sectors               16       obstacle sectors over 360 degrees [-]
wander_gain           0.8      noise gain [-]
wander_persistence    40       cycles a wander heading is held [-] (4 s at 10 Hz)
move_ahead_gain       0.0      move-ahead gain (0 = off) [-]
move_ahead_heading    0.0      move-ahead direction, base frame [rad]
slow_distance         0.70     free distance ahead where slowing starts [m]
stop_distance         0.08     free distance ahead where forward motion stops [m]
brake_decel           0.10     deceleration the governor may count on [m/s^2]; a third
                               of the base's 0.3 m/s^2 per-wheel limit, since a turn
                               commanded while braking takes up to half of it
lateral_clearance     0.08     extra half-width of the corridor checked ahead [m]
sonar_cone_samples    3        points per sonar echo across its cone [-]
percept_max_age       0.35     how long one sensor's percept is fused with another's [s]
use_sonar, use_laser  true     which sensors feed the perceptual schemas
sonar_commands        false    with the laser also used, whether a sonar reading sends a
                               command of its own while the laser's latest is fresh
                               (false: it is fused into the laser's next command)
====================  =======  ====================================================
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from geometry.free_space import arc_free_distance, forward_free_distance

__all__ = [
    "AVOID_INFINITE",
    "PARAM_HELP",
    "ReactiveConfig",
    "ReactiveConfigError",
    "ReactiveLayer",
    "ScanLike",
    "SonarLike",
    "avoid_obstacle",
    "move_ahead",
    "scan_points",
    "sector_obstacles",
    "sonar_points",
    "vector_to_command",
    "Wander",
]

PARAM_HELP: dict[str, str] = {
    "robot_radius": "body radius [m]",
    "max_speed": "forward speed limit [m/s]",
    "max_turn_rate": "turn-rate limit [rad/s]",
    "turn_gain": "turn rate per heading error [rad/s per rad]",
    "avoid_gain": "avoid-obstacle gain G [-]",
    "avoid_sphere": "sphere of influence S, from the robot's surface [m]",
    "avoid_margin": "safety margin M, from the robot's surface [m]",
    "sectors": "obstacle sectors over 360 degrees [-]",
    "wander_gain": "wander (noise) gain [-]",
    "wander_persistence": "primary-sensor cycles a wander heading is held [-]",
    "move_ahead_gain": "move-ahead gain, 0 = off [-]",
    "move_ahead_heading": "move-ahead direction, base frame [rad]",
    "slow_distance": "free distance ahead where slowing starts [m]",
    "stop_distance": "free distance ahead where forward motion stops [m]",
    "brake_decel": "deceleration the speed governor may count on [m/s^2]",
    "lateral_clearance": "extra half-width of the corridor checked ahead [m]",
    "sonar_cone_samples": "points per sonar echo across its cone [-]",
    "percept_max_age": "how long one sensor's percept is fused with another's [s]",
    "use_sonar": "use the sonar ring",
    "use_laser": "use the laser",
    "sonar_commands": "with the laser also used and fresh, a sonar reading also sends a "
    "command (else it is fused into the laser's next one)",
}
"""One line per ReactiveConfig field: meaning and unit (CLI help)."""

AVOID_INFINITE = "infinite"
"""``ReactiveLayer.last['avoid_mode']`` when an obstacle is inside the safety margin."""


class ReactiveConfigError(ValueError):
    """A reactive-layer parameter is invalid; the message names the field."""


class SonarLike(Protocol):
    """Anything with the fields of ``protocol.messages.Sonar`` (angles [rad], ranges [m])."""

    t: float
    angles: Sequence[float]
    ranges: Sequence[float]
    fov: float
    range_min: float
    range_max: float


class ScanLike(Protocol):
    """Anything with the fields of ``protocol.messages.Scan``."""

    t: float
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    ranges: Sequence[float]


@dataclass(frozen=True, kw_only=True)
class ReactiveConfig:
    """Parameters of the reactive layer; see the module docstring for units and defaults."""

    robot_radius: float = 0.26
    max_speed: float = 0.30
    max_turn_rate: float = 1.20
    turn_gain: float = 2.0
    avoid_gain: float = 1.0
    avoid_sphere: float = 0.5
    avoid_margin: float = 0.15
    sectors: int = 16
    wander_gain: float = 0.8
    wander_persistence: int = 40
    move_ahead_gain: float = 0.0
    move_ahead_heading: float = 0.0
    slow_distance: float = 0.70
    stop_distance: float = 0.08
    brake_decel: float = 0.10
    lateral_clearance: float = 0.08
    sonar_cone_samples: int = 3
    percept_max_age: float = 0.35
    use_sonar: bool = True
    use_laser: bool = True
    sonar_commands: bool = False

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.type in ("bool", bool):
                if not isinstance(value, bool):
                    raise ReactiveConfigError(f"{f.name}: expected true/false, got {value!r}")
                continue
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ReactiveConfigError(f"{f.name}: expected a number, got {value!r}")
            if f.type in ("int", int) and not isinstance(value, int):
                raise ReactiveConfigError(f"{f.name}: expected an integer, got {value!r}")
            if not math.isfinite(value):
                raise ReactiveConfigError(f"{f.name}: must be finite, got {value!r}")
        positive = (
            "robot_radius",
            "max_speed",
            "max_turn_rate",
            "turn_gain",
            "avoid_sphere",
            "slow_distance",
            "percept_max_age",
            "brake_decel",
        )
        for name in positive:
            if getattr(self, name) <= 0:
                raise ReactiveConfigError(f"{name}: must be > 0, got {getattr(self, name)!r}")
        non_negative = (
            "avoid_gain",
            "avoid_margin",
            "wander_gain",
            "move_ahead_gain",
            "stop_distance",
            "lateral_clearance",
        )
        for name in non_negative:
            if getattr(self, name) < 0:
                raise ReactiveConfigError(f"{name}: must be >= 0, got {getattr(self, name)!r}")
        if self.avoid_margin >= self.avoid_sphere:
            raise ReactiveConfigError(
                f"avoid_margin: must be below avoid_sphere ({self.avoid_margin} >= "
                f"{self.avoid_sphere})"
            )
        if self.stop_distance >= self.slow_distance:
            raise ReactiveConfigError(
                f"stop_distance: must be below slow_distance ({self.stop_distance} >= "
                f"{self.slow_distance})"
            )
        for name in ("sectors", "wander_persistence", "sonar_cone_samples"):
            if getattr(self, name) < 1:
                raise ReactiveConfigError(f"{name}: must be >= 1, got {getattr(self, name)!r}")
        if not (self.use_sonar or self.use_laser):
            raise ReactiveConfigError("use_sonar/use_laser: at least one sensor must be used")

    def to_dict(self) -> dict[str, Any]:
        """All fields as a plain dict (round-trips through ``from_dict``)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ReactiveConfig:
        """Build from a mapping (e.g. a TOML table); unknown keys are an error naming them."""
        names = {f.name: f for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - set(names))
        if unknown:
            raise ReactiveConfigError(
                f"unknown parameter(s) {', '.join(unknown)}; known: {', '.join(sorted(names))}"
            )
        kwargs: dict[str, Any] = {}
        for key, value in data.items():
            ftype = names[key].type
            # TOML integers are fine where a float is expected.
            if ftype in ("float", float) and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            kwargs[key] = value
        return cls(**kwargs)


# ---------------------------------------------------------------- perceptual schemas


def sonar_points(reading: SonarLike, *, cone_samples: int = 3) -> np.ndarray:
    """Obstacle points (N, 2) [m], base frame, from one sonar ring cycle.

    Echoes at ``range_max`` (no echo) are dropped; ranges below ``range_min`` are read as
    ``range_min`` (something is very close). Each echo is spread over an arc of
    ``cone_samples`` points across the beam's cone ``fov`` [rad].
    """
    angles = np.asarray(reading.angles, dtype=float)
    ranges = np.asarray(reading.ranges, dtype=float)
    keep = np.isfinite(ranges) & np.isfinite(angles) & (ranges < reading.range_max)
    angles, ranges = angles[keep], np.maximum(ranges[keep], reading.range_min)
    if angles.size == 0:
        return np.zeros((0, 2))
    if cone_samples > 1 and reading.fov > 0:
        offsets = np.linspace(-reading.fov / 2.0, reading.fov / 2.0, cone_samples)
    else:
        offsets = np.zeros(1)
    a = (angles[:, None] + offsets[None, :]).ravel()
    r = np.repeat(ranges, offsets.size)
    return np.column_stack((r * np.cos(a), r * np.sin(a)))


def scan_points(reading: ScanLike) -> np.ndarray:
    """Obstacle points (N, 2) [m], base frame, from one laser scan (no-return beams dropped)."""
    ranges = np.asarray(reading.ranges, dtype=float)
    angles = reading.angle_min + reading.angle_increment * np.arange(ranges.size)
    keep = np.isfinite(ranges) & (ranges < reading.range_max)
    r = np.maximum(ranges[keep], reading.range_min)
    a = angles[keep]
    return np.column_stack((r * np.cos(a), r * np.sin(a)))


def sector_obstacles(points: np.ndarray, sectors: int) -> np.ndarray:
    """The nearest point of each of ``sectors`` equal angular sectors (M, 2) [m]."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if pts.shape[0] == 0:
        return pts
    ang = np.arctan2(pts[:, 1], pts[:, 0])
    dist = np.hypot(pts[:, 0], pts[:, 1])
    # Sector 0 is centred on straight ahead so a head-on obstacle is not split in two.
    width = 2.0 * math.pi / sectors
    idx = np.floor((ang + width / 2.0) / width).astype(np.int64) % sectors
    order = np.lexsort((dist, idx))
    idx_sorted = idx[order]
    first = np.ones(order.size, dtype=bool)
    first[1:] = idx_sorted[1:] != idx_sorted[:-1]
    return pts[order[first]]


# ---------------------------------------------------------------- motor schemas


def avoid_obstacle(
    obstacles: np.ndarray,
    *,
    robot_radius: float,
    sphere: float,
    margin: float,
    gain: float,
) -> tuple[np.ndarray, bool]:
    """Arkin's avoid-obstacle vector summed over point obstacles (base frame).

    Args:
        obstacles: (N, 2) obstacle points [m] relative to the robot's centre.
        robot_radius: body radius [m]; distances are measured from the body's surface.
        sphere: sphere of influence S [m]; no effect beyond it.
        margin: safety margin M [m] (< S); infinite repulsion inside it.
        gain: G [-], the magnitude at the margin.

    Returns:
        ``(vector, infinite)``. If no obstacle is inside the margin, ``vector`` is the sum
        of ``G (S - d)/(S - M)`` along obstacle->robot and ``infinite`` is False. Otherwise
        ``infinite`` is True and ``vector`` is the (finite) sum of unit vectors away from
        the obstacles inside the margin: the direction of the infinite sum.
    """
    pts = np.asarray(obstacles, dtype=float).reshape(-1, 2)
    if pts.shape[0] == 0:
        return np.zeros(2), False
    rng = np.hypot(pts[:, 0], pts[:, 1])
    away = -pts / np.maximum(rng, 1e-9)[:, None]
    d = rng - robot_radius
    inside = d <= margin
    if np.any(inside):
        return away[inside].sum(axis=0), True
    mag = np.where(d <= sphere, gain * (sphere - d) / (sphere - margin), 0.0)
    return (away * mag[:, None]).sum(axis=0), False


def move_ahead(*, gain: float, heading: float = 0.0) -> np.ndarray:
    """Move-ahead vector: magnitude ``gain`` along ``heading`` [rad] (base frame)."""
    return np.array([gain * math.cos(heading), gain * math.sin(heading)])


class Wander:
    """Arkin's noise schema: a random heading of magnitude ``gain``, held ``persistence`` steps.

    The heading is kept in a floor-fixed frame whose orientation the caller tracks
    (``yaw`` [rad], integrated from turn commands); ``step`` returns the vector in the base
    frame. ``rng`` is a ``numpy.random.Generator`` (seed it for reproducible runs).
    """

    def __init__(self, *, gain: float, persistence: int, rng: np.random.Generator) -> None:
        self.gain = float(gain)
        self.persistence = int(persistence)
        self.rng = rng
        self.heading = 0.0
        self._left = 0

    def step(self, yaw: float = 0.0) -> np.ndarray:
        """Advance one update; returns the base-frame wander vector for robot yaw ``yaw``."""
        if self._left <= 0:
            self.heading = float(self.rng.uniform(-math.pi, math.pi))
            self._left = self.persistence
        self._left -= 1
        rel = self.heading - yaw
        return np.array([self.gain * math.cos(rel), self.gain * math.sin(rel)])


def vector_to_command(
    vector: np.ndarray,
    *,
    max_speed: float,
    max_turn_rate: float,
    turn_gain: float,
) -> tuple[float, float]:
    """Turn a summed schema vector into ``(v [m/s], w [rad/s])`` (no reversing)."""
    vx, vy = float(vector[0]), float(vector[1])
    mag = math.hypot(vx, vy)
    if mag < 1e-12:
        return 0.0, 0.0
    phi = math.atan2(vy, vx)
    w = max(-max_turn_rate, min(max_turn_rate, turn_gain * phi))
    v = max_speed * min(1.0, mag) * max(0.0, math.cos(phi))
    return v, w


# ---------------------------------------------------------------- the layer


class ReactiveLayer:
    """The reactive layer: ``step(reading) -> (v, w)``, a command per sensor update (see
    :meth:`commands_on` for the readings only fused, with :meth:`observe`).

    ``reading`` is a sonar cycle (``SonarLike``) or a laser scan (``ScanLike``), e.g. the
    ``protocol.messages`` types. Readings from the other sensor are fused while younger
    than ``percept_max_age`` [s] of sim time. Time comes only from the readings' ``t``.
    ``last`` holds the schema vectors of the latest step (for logging and tests).
    """

    def __init__(
        self, *, config: ReactiveConfig | None = None, rng: np.random.Generator | None = None
    ) -> None:
        self.config = config or ReactiveConfig()
        c = self.config
        self.wander = Wander(
            gain=c.wander_gain,
            persistence=c.wander_persistence,
            rng=rng if rng is not None else np.random.default_rng(0),
        )
        self._percepts: dict[str, tuple[float, np.ndarray]] = {}
        self._interval: dict[str, float] = {}  # sensor -> its last interval [s]
        self._yaw = 0.0
        self._t: float | None = None
        self._w = 0.0
        self._wander_vec: np.ndarray | None = None
        self._wander_yaw = 0.0
        self.last: dict[str, Any] = {}

    @staticmethod
    def kind_of(reading: Any) -> str:
        """``"sonar"`` or ``"laser"`` by the reading's fields; ValueError otherwise."""
        if hasattr(reading, "angles") and hasattr(reading, "fov"):
            return "sonar"
        if hasattr(reading, "angle_min") and hasattr(reading, "angle_increment"):
            return "laser"
        raise ValueError(f"not a sonar or laser reading: {type(reading).__name__}")

    def accepts(self, reading: Any) -> bool:
        """True if this layer is configured to use the reading's sensor."""
        kind = self.kind_of(reading)
        return self.config.use_sonar if kind == "sonar" else self.config.use_laser

    def commands_on(self, reading: Any) -> bool:
        """Whether ``reading`` should be answered with a command (:meth:`step`) rather
        than only fused (:meth:`observe`). With both sensors used, a sonar reading is only
        fused while the laser comes at least about as often as the sonar (its last interval
        at most 1.5 times the sonar's) and its latest reading is fresh (stamped at most
        ``percept_max_age`` before it): the simulator sends a tick's sonar and scan
        together, and a command per reading would send two per tick, the first superseded
        at once by the second, which sees both. A sonar faster than the laser, or a laser
        silent for longer, and every sonar reading commands again. ``sonar_commands``
        restores a command per reading."""
        c = self.config
        if c.sonar_commands or not (c.use_laser and c.use_sonar):
            return True
        if self.kind_of(reading) != "sonar":
            return True
        last = self._percepts.get("laser")
        if last is None or not 0.0 <= float(reading.t) - last[0] <= c.percept_max_age:
            return True
        laser_dt, sonar_dt = self._interval.get("laser"), self._interval.get("sonar")
        return laser_dt is None or sonar_dt is None or laser_dt > 1.5 * sonar_dt

    def _take(self, kind: str, t: float, pts: np.ndarray) -> None:
        """Keep a percept, and the interval since the sensor's previous one [s]."""
        prev = self._percepts.get(kind)
        if prev is not None and t > prev[0]:
            self._interval[kind] = t - prev[0]
        self._percepts[kind] = (t, pts)

    def _percept(self, kind: str, reading: Any) -> np.ndarray:
        """The reading's obstacle points (N, 2) [m, base frame]."""
        if kind == "sonar":
            return sonar_points(reading, cone_samples=self.config.sonar_cone_samples)
        return scan_points(reading)

    def observe(self, reading: Any) -> None:
        """Take a reading's percept for the next :meth:`step` to fuse, without a command."""
        kind = self.kind_of(reading)
        self._take(kind, float(reading.t), self._percept(kind, reading))

    def step(self, reading: Any) -> tuple[float, float]:
        """Process one sensor update; returns the motor command ``(v [m/s], w [rad/s])``.

        Every reading given is used; a caller that switched a sensor off in the config
        filters its readings with :meth:`accepts` (the node does).
        """
        c = self.config
        kind = self.kind_of(reading)
        t = float(reading.t)
        self._take(kind, t, self._percept(kind, reading))

        # Integrate the previous turn command over the elapsed sim time (floor frame yaw).
        if self._t is not None and t >= self._t:
            self._yaw += self._w * min(t - self._t, 1.0)
        self._t = t

        # |t - tp|: a percept stamped far in the future (a clock glitch) must not stick forever
        fused = [p for (tp, p) in self._percepts.values() if abs(t - tp) <= c.percept_max_age]
        points = np.vstack(fused) if fused else np.zeros((0, 2))

        obstacles = sector_obstacles(points, c.sectors)
        v_avoid, infinite = avoid_obstacle(
            obstacles,
            robot_radius=c.robot_radius,
            sphere=c.avoid_sphere,
            margin=c.avoid_margin,
            gain=c.avoid_gain,
        )
        # The wander schema steps once per cycle of the primary sensor (the laser when it is
        # used), so its persistence does not depend on how many sensors are fused.
        primary = "laser" if c.use_laser else "sonar"
        if kind == primary or self._wander_vec is None:
            self._wander_vec = self.wander.step(self._yaw)
            self._wander_yaw = self._yaw
        v_wander = _rotate(self._wander_vec, self._wander_yaw - self._yaw)
        v_ahead = move_ahead(gain=c.move_ahead_gain, heading=c.move_ahead_heading)
        if infinite:
            # The infinite repulsion swamps every finite vector; keep its direction only.
            norm = float(np.hypot(*v_avoid))
            total = v_avoid / norm if norm > 1e-6 else np.zeros(2)
        else:
            total = v_avoid + v_wander + v_ahead

        v, w = vector_to_command(
            total, max_speed=c.max_speed, max_turn_rate=c.max_turn_rate, turn_gain=c.turn_gain
        )
        half = c.robot_radius + c.lateral_clearance
        free = forward_free_distance(points, half_width=half)
        if v > 1e-6 and abs(w) > 1e-6:
            free = min(
                free,
                arc_free_distance(
                    points, half_width=half, curvature=w / v, horizon=c.slow_distance
                ),
            )
        room = free - c.stop_distance
        scale = room / (c.slow_distance - c.stop_distance)
        v = min(
            v,
            c.max_speed * max(0.0, min(1.0, scale)),
            math.sqrt(2.0 * c.brake_decel * max(0.0, room)),
        )
        if float(np.hypot(*total)) < 1e-6 or (infinite and v == 0.0 and abs(w) < 1e-3):
            # Cancelled field or boxed in head-on: turn in place towards more room.
            w = c.max_turn_rate * _freer_side(points)
        self._w = w
        self.last = {
            "t": t,
            "sensor": kind,
            "avoid": v_avoid,
            "avoid_mode": AVOID_INFINITE if infinite else "finite",
            "wander": v_wander,
            "move_ahead": v_ahead,
            "total": total,
            "free_ahead": free,
            "v": v,
            "w": w,
        }
        return v, w


def _rotate(vec: np.ndarray, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([c * vec[0] - s * vec[1], s * vec[0] + c * vec[1]])


def _freer_side(points: np.ndarray) -> float:
    """+1 to turn left, -1 to turn right: towards the side whose nearest point is farther."""
    pts = np.asarray(points).reshape(-1, 2)
    left = pts[pts[:, 1] > 0]
    right = pts[pts[:, 1] <= 0]
    dl = float(np.hypot(left[:, 0], left[:, 1]).min()) if left.size else math.inf
    dr = float(np.hypot(right[:, 0], right[:, 1]).min()) if right.size else math.inf
    return 1.0 if dl >= dr else -1.0
