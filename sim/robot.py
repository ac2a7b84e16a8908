"""Differential-drive base with wheel encoders: a Pioneer-2DX-class robot (pure core).

The base turns a motor command (v [m/s], w [rad/s]) into left and right wheel speeds the
way a wheel-speed controlled base does, limits speed and acceleration, stops on its own
watchdog, and counts encoder ticks from the wheels' *actual* rotation. It knows nothing of
physics: :mod:`sim.world` asks it for the body velocity to apply each step and then tells it
how the body really moved (a blocked robot does not move, so its encoders do not count).

Default parameters and where they come from (all configurable through :class:`RobotParams`):

* ``wheel_diameter`` 0.195 m: the Pioneer's 7.7 in drive wheels (ActivMedia Pioneer 2 /
  Pioneer 3 operations manuals give 191-195 mm).
* ``wheel_base`` 0.33 m: the P2-DX drive-wheel track (distance between wheel contact lines).
* ``counts_per_rev`` 500 and ``gear_ratio`` 19.7: 500-count encoders on the motor shaft and a
  19.7:1 gearhead, the P2-DX drive figures quoted for the Pioneer 2 (so 9,850 counts per
  wheel revolution, c_m = pi*D/(n*C_e) = 62.2 um per count, §4.3.1). These two figures are
  carried from the Pioneer 2 documentation and were not re-measured here; the paper (§4.3.1)
  only needs C_e and n to exist, and both are parameters.
* ``radius`` 0.26 m: body radius. ARIA's parameter files for the P2-DX and P2-DXE
  (``params/p2dx.p``, ``params/p2de.p``: ``RobotRadius 250`` mm, width 425 mm, length 511 mm)
  give 0.25 m; 0.26 m matches the 26 cm sideways shift of the paper's §5.3 "tangent" obstacle.
* ``max_speed`` 1.2 m/s: per-wheel (and so forward) speed limit, well under ARIA's absolute
  firmware maximum for the P2-DXE (``MaxVelocity 2200`` mm/s); the paper runs at 0.05-0.2 m/s.
* ``max_turn_rate`` 1.745 rad/s (100 deg/s): turn-rate limit, under ARIA's absolute
  ``MaxRVelocity 500`` deg/s.
* ``max_accel`` 0.3 m/s^2: per-wheel acceleration, the ARCOS default TransAccel of 300 mm/s^2.
* ``mass`` 9 kg: the P2-DX's weight without payload (for the physics of contacts only).

Odometry error (:class:`OdometryError`, off by default) follows Borenstein and Feng's
systematic error model (UMBmark, 1996): ``wheel_diameter_ratio`` E_d = D_R/D_L with the mean
diameter kept at the nominal one, and ``wheel_base_ratio`` E_b = b_actual/b_nominal. The base's
speed controller uses the nominal geometry (as a real one does), so with error on the robot's
true motion departs from the command while its encoders keep counting what the controller
believes: dead reckoning with the nominal parameters then drifts. Non-systematic error is
random wheel slip: each wheel's travel over a step gets Gaussian noise with standard deviation
``noise * sqrt(|travel|)`` [m], the variance-grows-with-distance model of Chong and Kleeman
(1997).
"""

from __future__ import annotations

import dataclasses
import enum
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

WATCHDOG_TIMEOUT = 0.5
"""Sim time [s] without a valid command after which the base stops."""

ABSURD_FACTOR = 10.0
"""A command faster than this many times the robot's limit is rejected, not clamped."""


def _fields_from_dict(cls: type, data: dict[str, Any], what: str) -> dict[str, Any]:
    names = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise ValueError(f"{what}: unknown field(s) {', '.join(unknown)}")
    out: dict[str, Any] = {}
    for key, value in data.items():
        ftype = names[key].type
        if ftype in ("bool", bool):
            if not isinstance(value, bool):
                raise ValueError(f"{what}.{key}: expected true/false, got {value!r}")
        elif ftype in ("int", int):
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"{what}.{key}: expected an integer, got {value!r}")
        elif isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"{what}.{key}: expected a number, got {value!r}")
        elif not math.isfinite(value):
            raise ValueError(f"{what}.{key}: expected a finite number, got {value!r}")
        out[key] = float(value) if ftype in ("float", float) else value
    return out


@dataclass(frozen=True)
class RobotParams:
    """Geometry and limits of a differential-drive base (defaults: Pioneer 2-DX class).

    wheel_diameter [m], wheel_base [m] (track between the wheels), counts_per_rev [counts per
    motor-shaft revolution], gear_ratio [motor revolutions per wheel revolution], max_speed
    [m/s, per wheel], max_turn_rate [rad/s], max_accel [m/s^2, per wheel], radius [m, body],
    mass [kg]. Sources in the module docstring.
    """

    wheel_diameter: float = 0.195
    wheel_base: float = 0.33
    counts_per_rev: int = 500
    gear_ratio: float = 19.7
    max_speed: float = 1.2
    max_turn_rate: float = math.radians(100.0)
    max_accel: float = 0.3
    radius: float = 0.26
    mass: float = 9.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"RobotParams.{f.name}: must be a positive number, got {value!r}")

    @property
    def ticks_per_wheel_rev(self) -> float:
        """Encoder counts per wheel revolution, n * C_e."""
        return self.gear_ratio * self.counts_per_rev

    @property
    def meters_per_tick(self) -> float:
        """c_m = pi * D / (n * C_e) [m per count] (§4.3.1)."""
        return math.pi * self.wheel_diameter / self.ticks_per_wheel_rev

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form (round-trips through :meth:`from_dict`)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RobotParams:
        """Build from a dict of some or all fields; missing ones take the defaults."""
        return cls(**_fields_from_dict(cls, data, "params"))


@dataclass(frozen=True)
class OdometryError:
    """Borenstein systematic error plus random slip; applies only when ``enabled``.

    wheel_diameter_ratio E_d = D_R / D_L [-]; wheel_base_ratio E_b = b_actual / b_nominal [-];
    noise [sqrt(m)]: slip standard deviation per sqrt(metre) of wheel travel. The defaults
    are of the size Borenstein and Feng measured on uncalibrated platforms.
    """

    enabled: bool = False
    wheel_diameter_ratio: float = 1.004
    wheel_base_ratio: float = 1.015
    noise: float = 0.002

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise ValueError(f"odometry_error.enabled: expected true/false, got {self.enabled!r}")
        for name in ("wheel_diameter_ratio", "wheel_base_ratio"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.5 < value < 2.0):
                raise ValueError(f"odometry_error.{name}: must be in (0.5, 2), got {value!r}")
        if not (math.isfinite(self.noise) and self.noise >= 0):
            raise ValueError(f"odometry_error.noise: must be >= 0, got {self.noise!r}")

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form (round-trips through :meth:`from_dict`)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> OdometryError:
        """Build from a dict of some or all fields."""
        return cls(**_fields_from_dict(cls, data, "odometry_error"))


class CommandStatus(enum.Enum):
    """What the base did with a motor command."""

    ACCEPTED = "accepted"  # within limits, taken as is
    CLAMPED = "clamped"  # taken, with v and/or w clamped to the robot's limits
    REJECTED = "rejected"  # NaN, inf or absurd: ignored, the last valid command stands


@dataclass(frozen=True)
class CommandResult:
    """Outcome of :meth:`DiffDrive.command`: a status and, unless accepted, the reason."""

    status: CommandStatus
    reason: str = ""


class DiffDrive:
    """One differential-drive base: command handling, wheel speeds, watchdog and encoders.

    Time comes from arguments only (sim time [s]). Use: ``command(v, w, t)`` when a command
    arrives; each physics step, ``body_velocity(t, dt)`` gives the (v, w) to apply to the body,
    then ``record_motion(ds, dtheta)`` feeds back the body's actual forward travel [m] and
    heading change [rad] over that step, which drives the encoders.
    """

    def __init__(
        self,
        *,
        params: RobotParams | None = None,
        odometry_error: OdometryError | None = None,
        rng: np.random.Generator | None = None,
        watchdog: float = WATCHDOG_TIMEOUT,
    ) -> None:
        """params: geometry; odometry_error: error model (off if None); rng: slip noise source
        (seeded by the caller); watchdog [s of sim time]."""
        self.params = params or RobotParams()
        self.error = odometry_error or OdometryError()
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self.watchdog = watchdog
        p, e = self.params, self.error
        if e.enabled:
            # Borenstein: keep the mean diameter nominal, split it by E_d = D_R / D_L.
            self.d_left = p.wheel_diameter * 2.0 / (e.wheel_diameter_ratio + 1.0)
            self.d_right = (
                p.wheel_diameter * 2.0 * e.wheel_diameter_ratio / (e.wheel_diameter_ratio + 1.0)
            )
            self.b_actual = p.wheel_base * e.wheel_base_ratio
        else:
            self.d_left = self.d_right = p.wheel_diameter
            self.b_actual = p.wheel_base
        self._cmd = (0.0, 0.0)
        self._cmd_t: float | None = None
        # Wheel surface speeds as the controller believes them (nominal diameter) [m/s].
        self.u_left = 0.0
        self.u_right = 0.0
        self._ticks_left = 0.0
        self._ticks_right = 0.0
        self.rejected = 0
        self.clamped = 0
        self.watchdog_stops = 0
        self._watchdog_tripped = False

    # -- commands -----------------------------------------------------------------------
    def command(self, v: float, w: float, t: float) -> CommandResult:
        """Take a motor command v [m/s], w [rad/s] received at sim time t [s]."""
        p = self.params
        try:
            v, w = float(v), float(w)
        except (TypeError, ValueError):
            self.rejected += 1
            return CommandResult(CommandStatus.REJECTED, f"not numbers: v={v!r}, w={w!r}")
        if not (math.isfinite(v) and math.isfinite(w)):
            self.rejected += 1
            return CommandResult(CommandStatus.REJECTED, f"non-finite command v={v}, w={w}")
        if abs(v) > ABSURD_FACTOR * p.max_speed or abs(w) > ABSURD_FACTOR * p.max_turn_rate:
            self.rejected += 1
            return CommandResult(
                CommandStatus.REJECTED,
                f"absurd command v={v:.3g} m/s, w={w:.3g} rad/s (limits {p.max_speed} m/s, "
                f"{p.max_turn_rate:.3g} rad/s)",
            )
        result = CommandResult(CommandStatus.ACCEPTED)
        vc = min(max(v, -p.max_speed), p.max_speed)
        wc = min(max(w, -p.max_turn_rate), p.max_turn_rate)
        if (vc, wc) != (v, w):
            self.clamped += 1
            result = CommandResult(
                CommandStatus.CLAMPED, f"clamped v={v:.3g}->{vc:.3g}, w={w:.3g}->{wc:.3g}"
            )
        self._cmd = (vc, wc)
        self._cmd_t = t
        self._watchdog_tripped = False
        return result

    def watchdog_active(self, t: float) -> bool:
        """True when no valid command arrived within the watchdog timeout before t."""
        return self._cmd_t is None or t - self._cmd_t > self.watchdog

    def wheel_targets(self, v: float, w: float) -> tuple[float, float]:
        """Left, right wheel surface speeds [m/s] for (v, w), scaled to max_speed keeping the
        curvature (nominal geometry, as the base's controller computes them)."""
        half = 0.5 * self.params.wheel_base
        ul, ur = v - w * half, v + w * half
        peak = max(abs(ul), abs(ur))
        if peak > self.params.max_speed:
            k = self.params.max_speed / peak
            ul, ur = ul * k, ur * k
        return ul, ur

    def body_velocity(self, t: float, dt: float) -> tuple[float, float]:
        """Advance the wheel speeds by dt [s] toward the command at sim time t [s]; return the
        body's true (v [m/s], w [rad/s]) from the actual wheel geometry."""
        if self.watchdog_active(t):
            if not self._watchdog_tripped and self._cmd_t is not None:
                self.watchdog_stops += 1
            self._watchdog_tripped = True
            self._cmd = (0.0, 0.0)
        tl, tr = self.wheel_targets(*self._cmd)
        dl, dr = tl - self.u_left, tr - self.u_right
        peak = max(abs(dl), abs(dr))
        step = self.params.max_accel * dt
        if peak > step:
            # Scale both wheels' changes together so the path's curvature holds while ramping.
            k = step / peak
            dl, dr = dl * k, dr * k
        self.u_left += dl
        self.u_right += dr
        d = self.params.wheel_diameter
        al = self.u_left * self.d_left / d
        ar = self.u_right * self.d_right / d
        return 0.5 * (al + ar), (ar - al) / self.b_actual

    # -- checkpoints --------------------------------------------------------------------
    def state(self) -> dict[str, Any]:
        """What changes as the base runs, as plain data: wheel speeds [m/s], the command
        in force (v [m/s], w [rad/s]) and its sim time [s], the cumulative ticks."""
        return {
            "wheels": [self.u_left, self.u_right],
            "command": list(self._cmd),
            "command_t": self._cmd_t,
            "ticks": [self._ticks_left, self._ticks_right],
        }

    def load_state(self, state: dict[str, Any]) -> None:
        """Put back a :meth:`state` (already validated: pairs of floats, a float or None)."""
        self.u_left, self.u_right = state["wheels"]
        self._cmd = tuple(state["command"])
        self._cmd_t = state["command_t"]
        self._ticks_left, self._ticks_right = state["ticks"]
        self._watchdog_tripped = False

    # -- encoders -----------------------------------------------------------------------
    def record_motion(self, ds: float, dtheta: float) -> None:
        """Count encoder ticks for the body's actual forward travel ds [m] and heading change
        dtheta [rad] over one step."""
        half = 0.5 * self.b_actual
        sl, sr = ds - dtheta * half, ds + dtheta * half
        if self.error.enabled and self.error.noise > 0.0:
            k = self.error.noise
            sl += self._rng.normal(0.0, k * math.sqrt(abs(sl))) if sl else 0.0
            sr += self._rng.normal(0.0, k * math.sqrt(abs(sr))) if sr else 0.0
        n = self.params.ticks_per_wheel_rev
        self._ticks_left += sl / (math.pi * self.d_left) * n
        self._ticks_right += sr / (math.pi * self.d_right) * n

    @property
    def encoders(self) -> tuple[int, int]:
        """Cumulative (left, right) encoder counts: whole counts of actual wheel rotation."""
        return math.floor(self._ticks_left), math.floor(self._ticks_right)

    @property
    def commanded(self) -> tuple[float, float]:
        """The command currently in force (v [m/s], w [rad/s]) after clamping and watchdog."""
        return self._cmd
