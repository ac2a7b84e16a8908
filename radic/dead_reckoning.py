"""Dead reckoning from wheel encoder ticks, exactly the equations of §4.3.1.

Per wheel (L/R) the conversion factor from encoder counts to wheel travel is
``c_m = pi * D / (n * C_e)`` with D the wheel diameter [m], n the gear ratio between
encoder and wheel (encoder turns per wheel turn) and C_e the encoder counts per
revolution. For each reading i with count increments N_L, N_R::

    dU_L = c_mL * N_L ;  dU_R = c_mR * N_R
    dU     = (dU_R + dU_L) / 2          centre-point travel [m]
    dtheta = (dU_R - dU_L) / d          heading change [rad], d = wheel base [m]
    theta_i = sum of dtheta up to and including i
    X += dU * cos(theta_i) ;  Y += dU * sin(theta_i)

as in the paper (the heading *after* the increment is used; a midpoint rule would be
slightly more accurate on arcs, but we keep the published form). The pose is in the
``odom`` frame: the origin and x axis are the robot's pose at the first reading, which
is taken as the reference (it moves nothing). Input ticks are cumulative integers
(positive = wheel rolling forward), as on the ``encoders`` topic.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

from geometry.odometry import diff_drive_step, metres_per_count

__all__ = ["DeadReckoning", "OdomPose", "WheelGeometry"]


@dataclass(frozen=True)
class WheelGeometry:
    """Robot geometry for §4.3.1.

    wheel_diameter_left, wheel_diameter_right: D_L, D_R [m]; gear_ratio_left,
    gear_ratio_right: n_L, n_R (encoder revolutions per wheel revolution, 1);
    counts_per_rev: C_e [counts per encoder revolution]; wheel_base: d [m].
    Defaults are the simulated Pioneer 2-DX (sim.robot.RobotParams): 500-count encoders on
    the motor shaft behind a 19.7:1 gearbox, so 9,850 counts per wheel revolution.
    """

    wheel_diameter_left: float = 0.195
    wheel_diameter_right: float = 0.195
    gear_ratio_left: float = 19.7
    gear_ratio_right: float = 19.7
    counts_per_rev: float = 500.0
    wheel_base: float = 0.33

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"WheelGeometry.{f.name} must be a positive finite number")

    @property
    def c_m_left(self) -> float:
        """c_mL = pi D_L / (n_L C_e) [m per count]."""
        return metres_per_count(
            wheel_diameter=self.wheel_diameter_left,
            gear_ratio=self.gear_ratio_left,
            counts_per_rev=self.counts_per_rev,
        )

    @property
    def c_m_right(self) -> float:
        """c_mR = pi D_R / (n_R C_e) [m per count]."""
        return metres_per_count(
            wheel_diameter=self.wheel_diameter_right,
            gear_ratio=self.gear_ratio_right,
            counts_per_rev=self.counts_per_rev,
        )

    def to_dict(self) -> dict[str, float]:
        """Plain dict; round-trips through :meth:`from_dict`."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> WheelGeometry:
        """Inverse of :meth:`to_dict`."""
        return cls(**{f.name: float(d[f.name]) for f in fields(cls) if f.name in d})

    @classmethod
    def from_params(cls, params: dict[str, Any]) -> WheelGeometry:
        """From a scenario's robot params (``wheel_diameter`` [m] or the _left/_right
        pair, ``gear_ratio``, ``counts_per_rev``, ``wheel_base`` [m]); absent keys keep
        the defaults."""
        kw: dict[str, float] = {}
        for side in ("left", "right"):
            for base in ("wheel_diameter", "gear_ratio"):
                key = f"{base}_{side}"
                if key in params:
                    kw[key] = float(params[key])
                elif base in params:
                    kw[key] = float(params[base])
        for key in ("counts_per_rev", "wheel_base"):
            if key in params:
                kw[key] = float(params[key])
        return cls(**kw)


@dataclass(frozen=True, slots=True)
class OdomPose:
    """A pose in the odom frame: t [s sim time], x, y [m], theta [rad] (unwrapped
    sum of dtheta; wrap with ``geometry.angles.wrap_angle``)."""

    t: float
    x: float
    y: float
    theta: float


class DeadReckoning:
    """Integrates cumulative encoder readings into an :class:`OdomPose` (§4.3.1)."""

    def __init__(self, *, geometry: WheelGeometry, max_wheel_speed: float = 5.0) -> None:
        """``geometry``: wheel diameters [m], gear ratios, counts/rev, wheel base [m].
        ``max_wheel_speed`` [m/s]: a reading implying a faster wheel is implausible."""
        self.geometry = geometry
        self.max_wheel_speed = max_wheel_speed
        self._ref: tuple[int, int] | None = None
        self.pose: OdomPose | None = None
        self.distance = 0.0  # total centre-point travel [m], |dU| summed
        self.rejected = 0  # readings refused as implausible (time going back, tick jumps)
        self.last_rejection = ""

    @property
    def started(self) -> bool:
        """True once the reference reading has been seen."""
        return self._ref is not None

    def update(self, t: float, left: int, right: int) -> OdomPose:
        """Add one cumulative reading (ticks) taken at sim time ``t`` [s].

        A reading stamped before the last one, or implying a wheel faster than
        ``max_wheel_speed`` (a counter glitch), is refused: the pose stays, ``rejected``
        counts it and ``last_rejection`` says why.
        """
        if self._ref is None or self.pose is None:
            self._ref = (left, right)
            self.pose = OdomPose(t, 0.0, 0.0, 0.0)
            return self.pose
        g = self.geometry
        n_l = left - self._ref[0]
        n_r = right - self._ref[1]
        du_l = g.c_m_left * n_l
        du_r = g.c_m_right * n_r
        dt = t - self.pose.t
        # one control period of slack, so a first reading after a pause is not refused
        limit = self.max_wheel_speed * max(dt, 0.1)
        if dt < 0 or abs(du_l) > limit or abs(du_r) > limit:
            self.rejected += 1
            self.last_rejection = (
                f"encoders at t={t:.3f} s: time went back"
                if dt < 0
                else f"encoders at t={t:.3f} s: {max(abs(du_l), abs(du_r)):.3g} m of wheel travel "
                f"in {dt:.3f} s exceeds {self.max_wheel_speed:g} m/s"
            )
            return self.pose
        self._ref = (left, right)
        p = self.pose
        step = diff_drive_step(p.x, p.y, p.theta, du_l, du_r, wheel_base=g.wheel_base)
        self.pose = OdomPose(t, step.x, step.y, step.theta)
        self.distance += abs(step.travel)
        return self.pose
