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
    """Integrates cumulative encoder readings into an :class:`OdomPose` (§4.3.1).

    **Implausible readings.** A reading stamped more than ``max_rewind`` s before the
    last one (or not finite), or implying a wheel faster than ``max_wheel_speed`` [m/s]
    over the elapsed sim time
    (counted as at least ``min_dt`` and at most ``max_gap`` s, so no reading moves a
    wheel more than ``max_wheel_speed * max_gap`` m however long the gap: a stamp from
    the far future does not license a huge jump), is refused: the pose stays, and
    ``rejected`` and ``last_rejection`` say so. A one-off glitch (a counter jumping by
    2**31 and back, a spoofed stamp) is then simply skipped: the next reading is
    integrated from the last good one and nothing is lost. When the next reading agrees
    with the refused one but not with the last good one, the counters (or the clock)
    were re-based (a restarted simulator, a counter reset): the refused reading becomes
    the new reference (``reanchored`` counts it) and integration continues from there,
    the pose unchanged, so odometry never wedges on a permanent offset and the jump
    itself is never integrated. Only the one step of travel between the last good
    reading and the refused one is lost.

    **Rewinds.** A restarted simulator resumes from its own checkpoint, up to a fraction
    of a second old: its clock and its counters step back together, consistently with
    the pose it resumes. A reading stamped at most ``max_rewind`` s before the last one,
    with counts plausible for that interval, is therefore integrated like any other
    (negative increments roll the pose back along the wheels' path), so the estimate
    follows the rewound world instead of keeping the pose it had before the rewind.
    """

    def __init__(
        self,
        *,
        geometry: WheelGeometry,
        max_wheel_speed: float = 5.0,
        min_dt: float = 0.1,
        max_gap: float = 2.0,
        max_rewind: float = 1.0,
    ) -> None:
        """``geometry``: wheel diameters [m], gear ratios, counts/rev, wheel base [m].
        ``max_wheel_speed`` [m/s]: a reading implying a faster wheel is implausible
        (4x the simulated Pioneer's 1.2 m/s). ``min_dt``, ``max_gap`` [s sim time]:
        the elapsed time the plausibility bound assumes is clipped to this range (one
        control period of slack after a pause; at most 10 m of wheel travel per
        reading with the defaults). ``max_rewind`` [s sim time]: how far back a reading
        may be stamped and still be integrated (see Rewinds)."""
        self.geometry = geometry
        self.max_rewind = max_rewind
        self.max_wheel_speed = max_wheel_speed
        self.min_dt = min_dt
        self.max_gap = max_gap
        self._ref: tuple[int, int] | None = None
        self._refused: tuple[float, int, int] | None = None  # the last refused reading
        self.pose: OdomPose | None = None
        self.distance = 0.0  # total centre-point travel [m], |dU| summed
        self.rejected = 0  # readings refused as implausible (time going back, tick jumps)
        self.reanchored = 0  # times a refused reading became the reference (see the class)
        self.last_rejection = ""

    @property
    def started(self) -> bool:
        """True once the reference reading has been seen."""
        return self._ref is not None

    @property
    def ticks(self) -> tuple[int, int] | None:
        """The (left, right) cumulative counts :attr:`pose` belongs to (None before the
        first reading): the next reading is integrated relative to them."""
        return self._ref

    def resume(self, pose: OdomPose, ticks: tuple[int, int], distance: float = 0.0) -> None:
        """Continue from a saved ``pose`` and the ``ticks`` (left, right) it belongs to
        (a checkpoint): the next reading is integrated relative to those counts, not
        taken as a new reference at the origin."""
        self.pose = pose
        self._ref = (int(ticks[0]), int(ticks[1]))
        self._refused = None
        self.distance = distance

    def _implausible(self, t: float, n_l: int, n_r: int, since: float) -> str:
        """Why a reading (t [s], count increments) after one at ``since`` [s] is
        implausible, or "" when it is not."""
        dt = t - since
        if not math.isfinite(t) or dt < -self.max_rewind:
            return f"encoders at t={t:.6g} s: time went back (last good reading at {since:.6g} s)"
        dt = abs(dt)  # a rewind of the simulator: the counts must fit the interval too
        g = self.geometry
        travel = max(abs(g.c_m_left * n_l), abs(g.c_m_right * n_r))
        limit = self.max_wheel_speed * min(max(dt, self.min_dt), self.max_gap)
        if travel > limit:
            return (
                f"encoders at t={t:.6g} s: {travel:.3g} m of wheel travel in {dt:.3g} s "
                f"exceeds {self.max_wheel_speed:g} m/s (at most {limit:.3g} m)"
            )
        return ""

    def update(self, t: float, left: int, right: int) -> OdomPose:
        """Add one cumulative reading (ticks) taken at sim time ``t`` [s]; an implausible
        one is refused or re-anchors (see the class docstring)."""
        if self._ref is None or self.pose is None:
            self._ref = (left, right)
            self.pose = OdomPose(t, 0.0, 0.0, 0.0)
            return self.pose
        p = self.pose
        why = self._implausible(t, left - self._ref[0], right - self._ref[1], p.t)
        if why:
            r = self._refused
            if r is None or self._implausible(t, left - r[1], right - r[2], r[0]):
                self._refused = (t, left, right)
                self.rejected += 1
                self.last_rejection = why
                return p
            # Two readings agree with each other and not with the reference: the counters
            # or the clock were re-based. The refused one becomes the reference.
            self.reanchored += 1
            self.last_rejection = (
                f"encoders re-anchored at t={r[0]:.3f} s (counts {r[1]}, {r[2]}): "
                f"the next reading agrees with it, not with the last good one"
            )
            self._ref = (r[1], r[2])
            p = self.pose = OdomPose(r[0], p.x, p.y, p.theta)
        self._refused = None
        g = self.geometry
        du_l = g.c_m_left * (left - self._ref[0])
        du_r = g.c_m_right * (right - self._ref[1])
        self._ref = (left, right)
        step = diff_drive_step(p.x, p.y, p.theta, du_l, du_r, wheel_base=g.wheel_base)
        self.pose = OdomPose(t, step.x, step.y, step.theta)
        self.distance += abs(step.travel)
        return self.pose
