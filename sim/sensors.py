"""Range sensors by ray casting in :class:`sim.world.World` (pure core).

* :class:`SonarRing`: the P2-DX front ring of 8 sonars at +90, +50, +30, +10, -10, -30, -50
  and -90 degrees (ARIA ``params/p2dx.p`` / ``p2de.p``, ``SonarUnit 0..7``). Each transducer
  sits on the body's edge (at ``radius`` from the centre, along its axis), and its beam is a
  cone of ``fov`` (30 degrees, the Polaroid 6500's main lobe) from there, sampled by
  ``rays_per_beam`` rays; the nearest echo wins, as with a real sonar. The transducer measures
  d in [range_min, range_max] (SonarConfig, from the transducer); the ring *reports* ranges
  from the robot's centre along the beam axis, r = radius + d, like the laser, so an echo
  point is simply (r cos a, r sin a) in the base frame. Reported limits are therefore
  ``radius + range_min`` and ``radius + range_max`` (:meth:`SonarRing.limits`, also what the
  Sonar message carries); no echo reads the reported maximum. One whole ring per cycle
  (10 Hz).
* :class:`Laser`: a SICK LMS200-like scanner at the robot's centre: 181 beams over 180
  degrees (1 degree apart, from -90 to +90 degrees), 8 m range, Gaussian range noise
  (sigma 1 cm by default), 10 Hz. No return reads ``range_max``; readings are clipped to
  [range_min, range_max] so they are always finite.

Angles are in the base frame (x forward, y left, CCW); ranges in m. Noise comes from a
``numpy.random.Generator`` the caller seeds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.world import SimRobot, World

P2DX_SONAR_ANGLES_DEG = (90.0, 50.0, 30.0, 10.0, -10.0, -30.0, -50.0, -90.0)


@dataclass(frozen=True)
class SonarConfig:
    """Sonar ring: ``angles`` [rad, base frame], beam cone ``fov`` [rad], ``rays_per_beam``,
    ``range_min``/``range_max`` [m], range noise ``noise_std`` [m], ``rate`` [Hz]."""

    angles: tuple[float, ...] = tuple(math.radians(a) for a in P2DX_SONAR_ANGLES_DEG)
    fov: float = math.radians(30.0)
    rays_per_beam: int = 5
    range_min: float = 0.1
    range_max: float = 5.0
    noise_std: float = 0.01
    rate: float = 10.0


@dataclass(frozen=True)
class LaserConfig:
    """Laser: ``beams`` from ``angle_min`` [rad] over ``fov`` [rad], ``range_min``/``range_max``
    [m], Gaussian ``noise_std`` [m], ``rate`` [Hz]."""

    beams: int = 181
    fov: float = math.pi
    range_min: float = 0.05
    range_max: float = 8.0
    noise_std: float = 0.01
    rate: float = 10.0

    @property
    def angle_min(self) -> float:
        """Angle of the first beam [rad] (the scan is centred on the robot's heading)."""
        return -0.5 * self.fov

    @property
    def angle_increment(self) -> float:
        """Angle between beams [rad]."""
        return self.fov / (self.beams - 1) if self.beams > 1 else 0.0


class SonarRing:
    """The front sonar ring of one robot."""

    def __init__(
        self,
        *,
        config: SonarConfig | None = None,
        radius: float,
        rng: np.random.Generator | None = None,
    ) -> None:
        """config: ring geometry and limits; radius [m]: where the transducers sit; rng:
        noise source."""
        self.config = config or SonarConfig()
        self.radius = radius
        self._rng = rng if rng is not None else np.random.default_rng(0)
        c = self.config
        n = max(1, c.rays_per_beam)
        spread = np.linspace(-0.5 * c.fov, 0.5 * c.fov, n) if n > 1 else np.zeros(1)
        self._axes = np.asarray(c.angles, dtype=float)
        # Ray angles relative to the body, beam-major: beam i owns rays [i*n, (i+1)*n).
        self._ray_rel = (self._axes[:, None] + spread[None, :]).reshape(-1)
        self._n = n

    def limits(self) -> tuple[float, float]:
        """Reported (range_min, range_max) [m], measured from the robot's centre."""
        return self.radius + self.config.range_min, self.radius + self.config.range_max

    def read(self, world: World, robot: SimRobot) -> tuple[float, ...]:
        """One ring cycle: a range [m] per beam, from the robot's centre along the beam axis
        (radius + the transducer's own reading); no echo reads ``limits()[1]``."""
        c = self.config
        x, y, th = robot.pose
        axes = th + self._axes
        mounts = np.stack([x + self.radius * np.cos(axes), y + self.radius * np.sin(axes)], 1)
        origins = np.repeat(mounts, self._n, axis=0)
        hits = world.cast_rays(origins, th + self._ray_rel, c.range_max, exclude=robot.id)
        near = hits.reshape(-1, self._n).min(axis=1)
        echo = np.isfinite(near)
        if c.noise_std > 0:
            near = np.where(echo, near + self._rng.normal(0.0, c.noise_std, near.shape), near)
        ranges = np.where(echo, np.clip(near, c.range_min, c.range_max), c.range_max)
        return tuple(float(self.radius + r) for r in ranges)


class Laser:
    """A planar laser scanner at the robot's centre."""

    def __init__(
        self, *, config: LaserConfig | None = None, rng: np.random.Generator | None = None
    ) -> None:
        """config: scan geometry, limits and noise; rng: noise source."""
        self.config = config or LaserConfig()
        self._rng = rng if rng is not None else np.random.default_rng(0)
        c = self.config
        self._rel = c.angle_min + c.angle_increment * np.arange(c.beams)

    def read(self, world: World, robot: SimRobot) -> tuple[float, ...]:
        """One scan: a range [m] per beam, beam i at angle_min + i * angle_increment."""
        c = self.config
        x, y, th = robot.pose
        origins = np.broadcast_to(np.array([x, y]), (c.beams, 2))
        # The centre of a body the contact solver keeps out of obstacles is never inside one.
        hits = world.cast_rays(
            origins, th + self._rel, c.range_max, exclude=robot.id, check_inside=False
        )
        echo = np.isfinite(hits)
        if c.noise_std > 0:
            hits = np.where(echo, hits + self._rng.normal(0.0, c.noise_std, hits.shape), hits)
        ranges = np.where(echo, np.clip(hits, c.range_min, c.range_max), c.range_max)
        return tuple(float(r) for r in ranges)
