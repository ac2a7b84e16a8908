"""CARMEN-style Monte Carlo localization against a known occupancy map (pure numpy core).

This follows the algorithm of CARMEN's ``localize`` module (Thrun, Fox, Burgard,
Dellaert's MCL as shipped in the Carnegie Mellon Robot Navigation Toolkit):

* **Motion update** from odometry: each odometry step (``delta_t`` [m] of translation,
  ``delta_bearing`` and ``delta_theta`` [rad]) is applied to every particle with Gaussian
  noise whose standard deviation grows with the motion, with CARMEN's four coefficients
  ``localize_odom_a1..a4`` (a1 rotation from rotation, a2 rotation from translation, a3
  translation from translation, a4 translation from rotation).
* **Sensor update**: a likelihood field. The map's Euclidean distance transform is
  computed once; a beam ending ``d`` metres from the nearest occupied cell scores
  ``exp(-d²/2σ²)`` with ``σ = localize_lmap_std``, floored at ``localize_min_wall_prob``.
  Beams are subsampled (every ``localize_laser_skip``-th), max-range beams are ignored, and
  a beam that is an outlier (below ``min_wall_prob``) for more than
  ``localize_outlier_fraction`` of the particles is dropped for that scan (an unmapped
  obstacle, not evidence against the pose).
* The laser is incorporated, and the particles resampled (low-variance resampling), only
  once the robot has moved ``localize_update_distance`` [m] or turned
  ``localize_integrate_angle_deg`` since the last incorporation, as CARMEN does.
* **Estimate**: the weighted mean of the particles (circular mean for theta).

Units: metres, radians, map frame (REP-103). The core reads no clock and no network.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from components.baseline.edt import distance_transform
from geometry.angles import wrap_angle
from geometry.odometry import HeadingRule, diff_drive_step, metres_per_count

__all__ = [
    "MCLConfig",
    "MonteCarloLocalizer",
    "DiffDriveOdometry",
    "config_from_dict",
]


def config_from_dict(cls: type, data: dict[str, Any]) -> Any:
    """Build the config dataclass ``cls`` from ``data``; unknown keys are a ValueError."""
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ValueError(f"{cls.__name__}: unknown field(s) {unknown}")
    return cls(**data)


@dataclass(frozen=True)
class MCLConfig:
    """Localizer parameters; each default is carmen.ini's, named as there without ``localize_``.

    Attributes:
        num_particles: ``localize_num_particles`` 250 (CARMEN's shipped carmen.ini).
        laser_skip: ``localize_laser_skip`` 3: use every 3rd beam.
        update_distance: ``localize_update_distance`` 0.20 [m] between laser integrations.
        integrate_angle_deg: ``localize_integrate_angle_deg`` 3.0 [deg] of turning that also
            triggers a laser integration.
        odom_a1: ``localize_odom_a1`` 0.2: rotation error std per rad of rotation.
        odom_a2: ``localize_odom_a2`` 0.01: rotation error std [rad] per m of translation.
        odom_a3: ``localize_odom_a3`` 0.2: translation error std per m of translation.
        odom_a4: ``localize_odom_a4`` 0.01: translation error std [m] per rad of rotation.
        lmap_std: ``localize_lmap_std`` 0.3 [m]: std of the likelihood field.
        min_wall_prob: ``localize_min_wall_prob`` 0.25: floor of a beam's likelihood; below
            it a beam is an outlier.
        outlier_fraction: ``localize_outlier_fraction`` 0.90: a beam that is an outlier in
            more than this fraction of the particles is ignored.
        max_range: ``localize_max_range`` 50.0 [m]: beams longer than this are not used.
        laser_offset: ``robot_frontlaser_offset`` [m]: laser ahead of the base origin
            (0.0 here: the simulator's laser sits at the base origin).
    """

    num_particles: int = 250
    laser_skip: int = 3
    update_distance: float = 0.20
    integrate_angle_deg: float = 3.0
    odom_a1: float = 0.2
    odom_a2: float = 0.01
    odom_a3: float = 0.2
    odom_a4: float = 0.01
    lmap_std: float = 0.3
    min_wall_prob: float = 0.25
    outlier_fraction: float = 0.90
    max_range: float = 50.0
    laser_offset: float = 0.0

    def __post_init__(self) -> None:
        if self.num_particles < 1:
            raise ValueError(f"MCLConfig.num_particles must be >= 1, got {self.num_particles}")
        if self.laser_skip < 1:
            raise ValueError(f"MCLConfig.laser_skip must be >= 1, got {self.laser_skip}")
        if not self.lmap_std > 0:
            raise ValueError(f"MCLConfig.lmap_std must be > 0 [m], got {self.lmap_std}")
        if not 0 < self.min_wall_prob < 1:
            raise ValueError(f"MCLConfig.min_wall_prob must be in (0, 1), got {self.min_wall_prob}")

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the fields (round-trips through from_dict)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> MCLConfig:
        """Build from a dict; unknown keys are an error naming them."""
        return config_from_dict(cls, data)


class DiffDriveOdometry:
    """Dead-reckoned odometry pose from cumulative encoder ticks (odom frame): the
    midpoint rule of ``geometry.odometry``, theta wrapped to [-pi, pi).

    Args (keyword-only):
        wheel_diameter: [m]. wheel_base: track width [m].
        counts_per_rev: encoder counts per motor revolution. gear_ratio: motor turns per
            wheel turn.
    """

    def __init__(
        self,
        *,
        wheel_diameter: float,
        wheel_base: float,
        counts_per_rev: float,
        gear_ratio: float,
    ) -> None:
        self._m_per_tick = metres_per_count(
            wheel_diameter=wheel_diameter, gear_ratio=gear_ratio, counts_per_rev=counts_per_rev
        )
        self._base = float(wheel_base)
        self._last: tuple[int, int] | None = None
        self.pose = (0.0, 0.0, 0.0)

    @property
    def ticks(self) -> tuple[int, int] | None:
        """The cumulative (left, right) ticks of :attr:`pose`, or None before any."""
        return self._last

    def advance(
        self,
        pose: tuple[float, float, float],
        since: tuple[int, int],
        ticks: tuple[int, int],
    ) -> tuple[float, float, float]:
        """``pose`` (x [m], y [m], theta [rad], any frame) moved by the wheel travel from
        ticks ``since`` to ``ticks``, as one midpoint step: a pose recorded with the
        ticks it belongs to, brought up to newer ticks (e.g. across a restart)."""
        dl = (ticks[0] - since[0]) * self._m_per_tick
        dr = (ticks[1] - since[1]) * self._m_per_tick
        x, y, th, _ = diff_drive_step(
            *pose, dl, dr, wheel_base=self._base, rule=HeadingRule.MIDPOINT
        )
        return (x, y, float(wrap_angle(th)))

    def update(self, left: int, right: int) -> tuple[float, float, float]:
        """Integrate new cumulative ticks; return the odom pose (x [m], y [m], theta [rad])."""
        if self._last is None:
            self._last = (left, right)
            return self.pose
        dl = (left - self._last[0]) * self._m_per_tick
        dr = (right - self._last[1]) * self._m_per_tick
        self._last = (left, right)
        x, y, th, _ = diff_drive_step(
            *self.pose, dl, dr, wheel_base=self._base, rule=HeadingRule.MIDPOINT
        )
        self.pose = (x, y, float(wrap_angle(th)))
        return self.pose


class MonteCarloLocalizer:
    """Particle filter over (x, y, theta) in the map frame.

    Args (keyword-only):
        occupied: bool array ``[iy, ix]`` of the known map (True = occupied).
        resolution: cell side [m].
        origin: map-frame (x, y) [m] of the lower-left corner of cell (0, 0).
        config: :class:`MCLConfig`.
        seed: seed of the filter's random generator (runs are reproducible).
    """

    def __init__(
        self,
        *,
        occupied: np.ndarray,
        resolution: float,
        origin: tuple[float, float] = (0.0, 0.0),
        config: MCLConfig | None = None,
        seed: int = 0,
    ) -> None:
        self.config = config or MCLConfig()
        self.resolution = float(resolution)
        self.origin = (float(origin[0]), float(origin[1]))
        occ = np.asarray(occupied, dtype=bool)
        self._ny, self._nx = occ.shape
        # Beyond ~2σ the field is under min_wall_prob anyway, so a cap keeps it exact.
        cap = max(1.0, 4.0 * self.config.lmap_std)
        self._cap = cap
        dist = distance_transform(occ, self.resolution, max_distance=cap)
        sigma = self.config.lmap_std
        # Precompute the floored log-likelihood field once (CARMEN's "likelihood map").
        prob = np.exp(-(dist * dist) / (2.0 * sigma * sigma))
        self._outlier = (prob < self.config.min_wall_prob).ravel()
        self._logp = np.log(np.maximum(prob, self.config.min_wall_prob)).ravel()
        self._log_floor = math.log(self.config.min_wall_prob)
        self._rng = np.random.default_rng(seed)
        n = self.config.num_particles
        self.particles = np.zeros((n, 3))
        self.weights = np.full(n, 1.0 / n)
        self._last_odom: tuple[float, float, float] | None = None
        self._moved = 0.0
        self._turned = 0.0
        self.initialized = False
        self.updates = 0  # laser integrations done

    # ------------------------------------------------------------------ set-up
    def initialize(
        self,
        x: float,
        y: float,
        theta: float,
        *,
        std_xy: float = 0.1,
        std_theta: float = 0.05,
    ) -> None:
        """Spread the particles as a Gaussian around pose (x, y [m], theta [rad]).

        ``std_xy`` [m] and ``std_theta`` [rad] are the standard deviations.
        """
        n = self.config.num_particles
        self.particles[:, 0] = x + self._rng.normal(0.0, std_xy, n)
        self.particles[:, 1] = y + self._rng.normal(0.0, std_xy, n)
        self.particles[:, 2] = wrap_angle(theta + self._rng.normal(0.0, std_theta, n))
        self.weights[:] = 1.0 / n
        self._last_odom = None
        self._moved = 0.0
        self._turned = 0.0
        self.initialized = True

    # ------------------------------------------------------------------ motion
    def motion_update(self, odom: tuple[float, float, float]) -> None:
        """Move the particles by the odometry change since the previous call.

        ``odom`` is the dead-reckoned pose (x [m], y [m], theta [rad]) in the odom frame;
        the first call only records it.
        """
        if self._last_odom is None:
            self._last_odom = (float(odom[0]), float(odom[1]), float(odom[2]))
            return
        ox, oy, oth = self._last_odom
        dx, dy = odom[0] - ox, odom[1] - oy
        delta_t = math.hypot(dx, dy)
        delta_theta = float(wrap_angle(odom[2] - oth))
        # Bearing of the translation relative to the previous heading (0 when reversing
        # is not distinguishable, i.e. for tiny steps).
        if delta_t > 1e-6:
            delta_bearing = float(wrap_angle(math.atan2(dy, dx) - oth))
            if abs(delta_bearing) > math.pi / 2:  # driving backwards
                delta_bearing = float(wrap_angle(delta_bearing + math.pi))
                delta_t = -delta_t
        else:
            delta_bearing = 0.0
        self._last_odom = (float(odom[0]), float(odom[1]), float(odom[2]))
        self._moved += abs(delta_t)
        self._turned += abs(delta_theta)
        if delta_t == 0.0 and delta_theta == 0.0:
            return
        c = self.config
        n = self.particles.shape[0]
        at, ath = abs(delta_t), abs(delta_theta)
        sd_t = c.odom_a3 * at + c.odom_a4 * ath
        sd_th = c.odom_a1 * ath + c.odom_a2 * at
        sd_b = c.odom_a1 * abs(delta_bearing) + c.odom_a2 * at
        rng = self._rng
        t = delta_t + (rng.normal(0.0, sd_t, n) if sd_t > 0 else 0.0)
        th = delta_theta + (rng.normal(0.0, sd_th, n) if sd_th > 0 else 0.0)
        b = delta_bearing + (rng.normal(0.0, sd_b, n) if sd_b > 0 else 0.0)
        p = self.particles
        heading = p[:, 2] + b
        p[:, 0] += t * np.cos(heading)
        p[:, 1] += t * np.sin(heading)
        p[:, 2] = wrap_angle(p[:, 2] + th)

    # ------------------------------------------------------------------ sensor
    def _beam_loglik(self, ranges: np.ndarray, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(P, B) floored log-likelihoods and outlier flags of the given beams."""
        p = self.particles
        lx = p[:, 0] + self.config.laser_offset * np.cos(p[:, 2])
        ly = p[:, 1] + self.config.laser_offset * np.sin(p[:, 2])
        ang = p[:, 2:3] + angles[None, :]
        ex = lx[:, None] + ranges[None, :] * np.cos(ang)
        ey = ly[:, None] + ranges[None, :] * np.sin(ang)
        ix = np.floor((ex - self.origin[0]) / self.resolution).astype(np.int64)
        iy = np.floor((ey - self.origin[1]) / self.resolution).astype(np.int64)
        inside = (ix >= 0) & (ix < self._nx) & (iy >= 0) & (iy < self._ny)
        flat = np.where(inside, iy * self._nx + ix, 0)
        logp = np.where(inside, self._logp[flat], self._log_floor)
        outlier = np.where(inside, self._outlier[flat], True)
        return logp, outlier

    def sensor_update(self, ranges: np.ndarray, angles: np.ndarray, range_max: float) -> int:
        """Weight the particles by one scan and resample (low variance).

        ``ranges`` [m] and ``angles`` [rad, base frame] are the full scan; beams are
        subsampled by ``laser_skip`` here. Returns the number of beams used.
        """
        c = self.config
        r = np.asarray(ranges, dtype=float)[:: c.laser_skip]
        a = np.asarray(angles, dtype=float)[:: c.laser_skip]
        lim = min(float(range_max), c.max_range)
        ok = np.isfinite(r) & (r < lim - 1e-6) & (r > 0.0)
        r, a = r[ok], a[ok]
        self._moved = 0.0
        self._turned = 0.0
        if r.size == 0:
            return 0
        logp, outlier = self._beam_loglik(r, a)
        keep = outlier.mean(axis=0) <= c.outlier_fraction
        if not np.any(keep):
            return 0
        ll = logp[:, keep].sum(axis=1)
        ll -= ll.max()
        w = self.weights * np.exp(ll)
        total = w.sum()
        if not np.isfinite(total) or total <= 0:
            w = np.full_like(w, 1.0 / w.size)
        else:
            w /= total
        self.weights = w
        self.updates += 1
        self._resample()
        return int(keep.sum())

    def _resample(self) -> None:
        """Low-variance (systematic) resampling; weights become uniform."""
        n = self.particles.shape[0]
        cum = np.cumsum(self.weights)
        cum[-1] = 1.0
        u = (self._rng.random() + np.arange(n)) / n
        idx = np.searchsorted(cum, u, side="left")
        self.particles = self.particles[np.minimum(idx, n - 1)].copy()
        self.weights = np.full(n, 1.0 / n)

    # ------------------------------------------------------------------ driver
    def needs_laser(self) -> bool:
        """True once the robot has moved update_distance or turned integrate_angle."""
        c = self.config
        return self._moved >= c.update_distance or self._turned >= math.radians(
            c.integrate_angle_deg
        )

    def update(
        self,
        odom: tuple[float, float, float],
        ranges: np.ndarray | None = None,
        angles: np.ndarray | None = None,
        range_max: float = math.inf,
    ) -> bool:
        """One filter step: motion update, then the laser if the robot moved enough.

        Returns True if the laser was incorporated (and the particles resampled).
        """
        self.motion_update(odom)
        if ranges is None or angles is None or not self.needs_laser():
            return False
        self.sensor_update(ranges, angles, range_max)
        return True

    def estimate(self) -> tuple[float, float, float]:
        """Weighted mean pose (x [m], y [m], theta [rad]; circular mean for theta)."""
        w = self.weights
        p = self.particles
        x = float(np.dot(w, p[:, 0]))
        y = float(np.dot(w, p[:, 1]))
        th = math.atan2(float(np.dot(w, np.sin(p[:, 2]))), float(np.dot(w, np.cos(p[:, 2]))))
        return x, y, th

    def spread(self) -> float:
        """Weighted positional standard deviation of the particles [m]."""
        x, y, _ = self.estimate()
        d2 = (self.particles[:, 0] - x) ** 2 + (self.particles[:, 1] - y) ** 2
        return math.sqrt(float(np.dot(self.weights, d2)))
