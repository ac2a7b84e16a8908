"""The localizer's core: the baseline's Monte Carlo localizer, run AMCL-style for a low CPU cost.

The filter itself is the CARMEN-style one of :mod:`components.baseline.mcl` (odometry
motion model with carmen.ini's a1..a4, likelihood field over the map's exact distance
transform, outlier beams dropped, low-variance resampling). What differs is how often it
runs and on what, as ROS's AMCL runs it:

* **Odometry on every encoder reading, the filter only on motion.** Each reading is
  integrated into the dead-reckoned odom pose (a few scalar operations). The particles are
  moved, weighted by a scan and perhaps resampled only once the odom pose is
  ``update_distance`` [m] or ``update_angle`` [rad] away from where the filter last ran;
  the motion model then takes the whole odometry change at once. Between filter runs the
  pose is the last estimate carried along by the odometry since (:func:`compose`), so the
  estimate is always as fresh as the encoders.
* **A few beams.** About ``beams`` beams per scan, evenly spread over the beams that have
  an echo (a beam reading ``range_max`` says nothing about where the walls are).
* **Resampling only when needed**: when the effective sample size ``1 / sum(w^2)`` of the
  weights falls below ``resample_ess`` times the particle count (:class:`AdaptiveMCL`).

**Implausible encoder readings.** A reading implying a wheel faster than
``max_wheel_speed`` [m/s] over the time since the last one (counted as at least
``min_dt`` [s], so a burst of readings stamped alike is not a jump, and at most
``max_gap`` [s], so a stamp from the far future licenses no jump) is not integrated:
it becomes the new reference with the pose unchanged (the counters were re-based, or a
glitch jumped them), and :class:`ImplausibleReading` is raised so the node's runner logs
and counts it. At most one reading's travel is lost, and the next filter run corrects it.

**Resuming** (:meth:`LocalizerCore.resume`): the pose of a checkpoint with the encoder
ticks and sim time it belongs to, or at start the start pose at ticks (0, 0) and time 0
(so a localizer that comes up after the robot started moving is not fooled). The first
reading advances it by the ticks counted since, in one odometry step. The ticks tell the
path length and the turn over the gap, not the path: the particles are spread by the
motion model's error (a1..a4) and, when the robot turned on the way, by up to the path
length (a robot that drove 1 m, turned round and drove back is not 2 m ahead). A first
reading stamped more than ``max_rewind`` s before the checkpoint (an earlier run's file,
the simulator started afresh), or with ticks no wheel could have turned in the time
between, does not advance it: the pose is taken as it is, with a spread of
``resume_spread_xy``, ``resume_spread_theta``.

**Wide clouds.** A restart spread wider than ``wide_spread`` gets more particles (up to
``max_particles``), so that the cloud is as dense as the usual one, and is weighed at the
first scan, moved or not. Once it has converged to half of ``wide_spread`` (or after
``wide_runs`` filter runs) it is resampled back to ``particles``: a restart costs CPU for
a few filter runs, not for the rest of the run.

Units: metres, seconds, radians; poses in the map frame unless named odom. Time comes
from the messages' stamps; no clock, no network, no msgpack.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from components.baseline.mcl import (
    DiffDriveOdometry,
    MCLConfig,
    MonteCarloLocalizer,
    config_from_dict,
)
from geometry.angles import wrap_angle
from geometry.odometry import metres_per_count

__all__ = [
    "AdaptiveMCL",
    "ImplausibleReading",
    "LocalizerConfig",
    "LocalizerCore",
    "compose",
]

PoseT = tuple[float, float, float]
"""(x [m], y [m], theta [rad])."""


class ImplausibleReading(ValueError):
    """An encoder reading no wheel could have produced; it was taken as the new reference."""


@dataclass(frozen=True)
class LocalizerConfig:
    """What the localizer spends its CPU on, and its start spread.

    Attributes:
        particles: number of particles (the baseline runs 250).
        beams: most beams [-] weighed per scan, spread over the beams with an echo.
        update_distance: odometry travel [m] since the last filter run that triggers one.
        update_angle: odometry turn [rad] since the last filter run that triggers one.
        resample_ess: resample when the effective sample size is below this fraction of
            ``particles`` (1.0: at every filter run, as the baseline does).
        init_std_xy: initial particle spread (std) [m] around the start pose.
        init_std_theta: initial heading spread (std) [rad].
        max_wheel_speed: fastest plausible wheel [m/s] (4x the simulated Pioneer's
            1.2 m/s); a reading implying more is implausible.
        min_dt: least time [s] the plausibility bound assumes between two readings.
        max_gap: most time [s] it assumes between two readings (at most
            ``max_wheel_speed * max_gap`` m of travel per reading, whatever the stamps).
        max_down: most time [s] it assumes between a checkpoint and the first reading
            after a restart.
        max_rewind: [s] a resumed checkpoint may lie after the first reading and still
            be advanced (a simulator restored from its own, slightly older, checkpoint).
        resume_spread_xy: spread (std) [m] of a checkpoint pose that cannot be advanced.
        resume_spread_theta: heading spread (std) [rad] of such a pose.
        resume_turn_error: heading error (std) [rad] per rad turned while the localizer
            was down, the odometry's (a few per cent: a wheel base off by that much).
        wide_spread: a restart spread (std) [m] above which more particles are used, as
            many per square metre as ``particles`` have in a cloud of this spread.
        max_particles: most particles of such a wide cloud.
        wide_runs: filter runs after which a wide cloud goes back to ``particles`` even if
            it has not converged to half of ``wide_spread``.
    """

    particles: int = 100
    beams: int = 30
    update_distance: float = 0.10
    update_angle: float = 0.20
    resample_ess: float = 0.5
    init_std_xy: float = 0.05
    init_std_theta: float = 0.03
    max_wheel_speed: float = 5.0
    min_dt: float = 0.1
    max_gap: float = 2.0
    max_down: float = 120.0
    max_rewind: float = 1.0
    resume_spread_xy: float = 0.3
    resume_spread_theta: float = 0.2
    resume_turn_error: float = 0.05
    wide_spread: float = 0.2
    max_particles: int = 5000
    wide_runs: int = 30

    def __post_init__(self) -> None:
        for name in ("particles", "beams", "max_particles", "wide_runs"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"LocalizerConfig.{name} must be an integer >= 1, got {value!r}")
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"LocalizerConfig.{f.name} must be finite and >= 0, got {value}")
        if not 0 < self.resample_ess <= 1:
            raise ValueError(
                f"LocalizerConfig.resample_ess must be in (0, 1], got {self.resample_ess}"
            )
        for name in ("max_wheel_speed", "min_dt", "max_gap", "max_down", "wide_spread"):
            if getattr(self, name) <= 0:
                raise ValueError(f"LocalizerConfig.{name} must be > 0, got {getattr(self, name)}")

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the fields (round-trips through :meth:`from_dict`)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LocalizerConfig:
        """Build from a dict; unknown keys are an error naming them."""
        return config_from_dict(cls, data)

    def filter_config(self) -> MCLConfig:
        """The baseline filter's configuration: carmen.ini's motion and sensor model, this
        particle count; every beam handed to it is used (the beams are chosen here)."""
        return MCLConfig(
            num_particles=self.particles,
            laser_skip=1,
            update_distance=self.update_distance,
            integrate_angle_deg=math.degrees(self.update_angle),
        )


class AdaptiveMCL(MonteCarloLocalizer):
    """The baseline's particle filter, resampling only when the weights degenerate.

    The baseline resamples after every laser integration, which throws away diversity when
    one scan hardly tells the particles apart. Here the resampling step (the filter's
    ``_resample`` hook, run at the end of each sensor update) resamples only when the
    effective sample size falls below ``resample_ess`` x N; otherwise the weights are kept
    and multiply into the next scan's. Other arguments: as :class:`MonteCarloLocalizer`.
    """

    def __init__(self, *, resample_ess: float, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.resample_ess = float(resample_ess)
        self.resamples = 0

    def effective_sample_size(self) -> float:
        """``1 / sum(w^2)`` of the normalised weights [particles]: N when uniform, 1 when
        one particle carries all the weight."""
        return 1.0 / float(np.dot(self.weights, self.weights))

    def _resample(self) -> None:
        if self.effective_sample_size() < self.resample_ess * self.weights.size:
            super()._resample()
            self.resamples += 1


def compose(estimate: PoseT, anchor: PoseT, odom: PoseT) -> PoseT:
    """``estimate`` (map frame) moved by the odometry from ``anchor`` to ``odom`` (odom
    frame): the motion, expressed in the robot's frame at ``anchor``, applied at
    ``estimate``. Poses are (x [m], y [m], theta [rad]); theta wrapped to [-pi, pi)."""
    dx, dy = odom[0] - anchor[0], odom[1] - anchor[1]
    ca, sa = math.cos(anchor[2]), math.sin(anchor[2])
    forward, left = ca * dx + sa * dy, -sa * dx + ca * dy
    ce, se = math.cos(estimate[2]), math.sin(estimate[2])
    return (
        estimate[0] + ce * forward - se * left,
        estimate[1] + se * forward + ce * left,
        wrap_angle(estimate[2] + odom[2] - anchor[2]),
    )


class LocalizerCore:
    """Monte Carlo localization on a known map, driven by encoder readings and scans.

    Args (keyword-only):
        occupied: bool array ``[iy, ix]`` of the known map (True = occupied).
        resolution: cell side [m]. origin: map-frame (x, y) [m] of cell (0, 0)'s corner.
        start: initial pose (x [m], y [m], theta [rad]), map frame.
        wheel_diameter [m], wheel_base [m], counts_per_rev, gear_ratio: odometry geometry.
        config: :class:`LocalizerConfig`.
        seed: seed of the filter's random generator (runs are reproducible).
        start_ticks: the cumulative (left, right) encoder ticks ``start`` belongs to: the
            simulator's counters read (0, 0) at the start pose, so a localizer that comes
            up after the robot has moved takes the odometry since the start into account
            (as a resumed checkpoint's, see the module docstring). None: the pose at the
            first reading, whatever its ticks, is ``start``.
    """

    def __init__(
        self,
        *,
        occupied: np.ndarray,
        resolution: float,
        origin: tuple[float, float],
        start: Sequence[float],
        wheel_diameter: float,
        wheel_base: float,
        counts_per_rev: float,
        gear_ratio: float,
        config: LocalizerConfig | None = None,
        seed: int = 0,
        start_ticks: tuple[int, int] | None = (0, 0),
    ) -> None:
        self.config = c = config or LocalizerConfig()
        self.odometry = DiffDriveOdometry(
            wheel_diameter=wheel_diameter,
            wheel_base=wheel_base,
            counts_per_rev=counts_per_rev,
            gear_ratio=gear_ratio,
        )
        self._geometry = {
            "wheel_diameter": wheel_diameter,
            "wheel_base": wheel_base,
            "counts_per_rev": counts_per_rev,
            "gear_ratio": gear_ratio,
        }
        self._m_per_tick = metres_per_count(
            wheel_diameter=wheel_diameter, gear_ratio=gear_ratio, counts_per_rev=counts_per_rev
        )
        self.filter = AdaptiveMCL(
            occupied=occupied,
            resolution=resolution,
            origin=origin,
            config=c.filter_config(),
            seed=seed,
            resample_ess=c.resample_ess,
        )
        x, y, th = (float(v) for v in start)
        self.filter.initialize(x, y, th, std_xy=c.init_std_xy, std_theta=c.init_std_theta)
        self._estimate: PoseT = (x, y, th)  # the filter's estimate at its last run
        self._anchor: PoseT | None = None  # the odom pose the estimate belongs to
        self._t: float | None = None  # stamp of the last reading integrated [s]
        self._resume: tuple[PoseT, tuple[int, int], float] | None = None
        self._rng = np.random.default_rng([seed, 1])  # for wide clouds (the filter has its own)
        self._wide_runs: int | None = None  # filter runs of a wide cloud so far, or None
        if start_ticks is not None:
            self._resume = ((x, y, th), (int(start_ticks[0]), int(start_ticks[1])), 0.0)
        self.updates = 0  # filter runs (motion + scan)
        self.rejected = 0  # implausible encoder readings
        self.scans = 0

    # ------------------------------------------------------------------ state
    @property
    def pose(self) -> PoseT:
        """The current estimate (map frame): the filter's last, carried by the odometry."""
        if self._anchor is None:
            return self._estimate
        return compose(self._estimate, self._anchor, self.odometry.pose)

    @property
    def pose_ticks(self) -> tuple[int, int] | None:
        """The cumulative (left, right) encoder ticks :attr:`pose` belongs to, or None."""
        return self.odometry.ticks

    @property
    def pose_t(self) -> float | None:
        """The stamp [s] of the encoder reading :attr:`pose` belongs to, or None."""
        return self._t

    def _restart_filter(
        self,
        pose: PoseT,
        std_xy: float,
        std_theta: float,
        *,
        centre: tuple[float, float] | None = None,
        radius: float = 0.0,
    ) -> None:
        """Spread the particles: headings ``pose[2]`` with std ``std_theta`` [rad];
        positions anywhere in a disc of ``radius`` [m] around ``centre`` (default: the
        pose's position), blurred with std ``std_xy`` [m]. A spread wider than
        ``wide_spread`` gets more particles (see the module docstring) and a filter run at
        the next scan, moved or not."""
        c = self.config
        self.filter.initialize(*pose, std_xy=std_xy, std_theta=std_theta)
        cx, cy = centre if centre is not None else pose[:2]
        spread = math.hypot(std_xy, radius / 2)  # per axis; a uniform disc's is radius / 2
        n = c.particles
        if spread > c.wide_spread:
            # As many particles per square metre as the usual cloud has in its own.
            n = min(c.max_particles, math.ceil(n * (spread / c.wide_spread) ** 2))
        if n > c.particles or radius > 0:
            rng = self._rng
            rho = radius * np.sqrt(rng.random(n))  # uniform over the disc's area
            phi = rng.uniform(-math.pi, math.pi, n)
            self.filter.particles = np.column_stack(
                [
                    cx + rho * np.cos(phi) + rng.normal(0.0, std_xy, n),
                    cy + rho * np.sin(phi) + rng.normal(0.0, std_xy, n),
                    wrap_angle(rng.normal(pose[2], std_theta, n)),
                ]
            )
            self.filter.weights = np.full(n, 1.0 / n)
        self._wide_runs = 0 if n > c.particles else None
        self._estimate = (cx, cy, pose[2])
        self._anchor = None

    def _shrink(self) -> None:
        """Back to ``particles`` particles, drawn by weight, once a wide cloud has
        converged (or has had ``wide_runs`` filter runs to)."""
        c, f = self.config, self.filter
        assert self._wide_runs is not None
        self._wide_runs += 1
        if f.spread() > c.wide_spread / 2 and self._wide_runs < c.wide_runs:
            return
        keep = self._rng.choice(f.weights.size, size=c.particles, p=f.weights)
        f.particles = f.particles[keep]
        f.weights = np.full(c.particles, 1.0 / c.particles)
        self._wide_runs = None

    def resume(self, pose: Sequence[float], ticks: tuple[int, int] | None, t: float) -> None:
        """Go on from a checkpoint: ``pose`` (x [m], y [m], theta [rad], map frame) at
        encoder ``ticks`` and sim time ``t`` [s]. The first reading advances it by the
        ticks counted since (see the module docstring); with ``ticks`` None the pose is
        taken as it is. Any odometry integrated so far is forgotten."""
        x, y, th = (float(v) for v in pose)
        c = self.config
        self.odometry = DiffDriveOdometry(**self._geometry)
        self._t = None
        self._restart_filter((x, y, th), c.init_std_xy, c.init_std_theta)
        self._resume = None if ticks is None else ((x, y, th), (int(ticks[0]), int(ticks[1])), t)

    def _travel(self, since: tuple[int, int], ticks: tuple[int, int]) -> float:
        """The longer wheel's travel [m] between two readings."""
        return self._m_per_tick * max(abs(ticks[0] - since[0]), abs(ticks[1] - since[1]))

    def _plausible(
        self, since: tuple[int, int], t0: float, ticks: tuple[int, int], t: float, gap: float
    ) -> bool:
        """Whether a wheel could have turned from ``since`` to ``ticks`` between sim times
        ``t0`` and ``t`` [s], the time counted as at least ``min_dt`` and at most ``gap``
        [s] (a stamp from the far future or past licenses no jump)."""
        dt = min(max(abs(t - t0), self.config.min_dt), gap)
        return self._travel(since, ticks) <= self.config.max_wheel_speed * dt

    def _take_up_resume(self, t: float, ticks: tuple[int, int]) -> None:
        assert self._resume is not None
        (pose, since, t_saved), self._resume = self._resume, None
        c = self.config
        fresh = t >= t_saved - c.max_rewind
        if not (fresh and self._plausible(since, t_saved, ticks, t, c.max_down)):
            # Ticks that do not belong to the checkpoint's: keep its pose, less sure of it.
            self._restart_filter(pose, c.resume_spread_xy, c.resume_spread_theta)
            return
        moved = self.odometry.advance(pose, since, ticks)
        # What the ticks say: the path length and the turn, not the path. One step over
        # the gap is right for a straight run; a robot that turned on the way may be
        # anywhere within the path length (one that drove 1 m, turned round and drove back
        # is not 2 m ahead). So the more it turned, the more the cloud is a disc around
        # the checkpoint's position instead of a blob around the one-step guess.
        d_left = (ticks[0] - since[0]) * self._m_per_tick
        d_right = (ticks[1] - since[1]) * self._m_per_tick
        path = 0.5 * (abs(d_left) + abs(d_right))
        turn = abs(d_right - d_left) / self._geometry["wheel_base"]
        f = min(1.0, turn / math.pi)
        a = self.filter.config
        self._restart_filter(
            moved,
            c.init_std_xy + a.odom_a3 * path + a.odom_a4 * turn,
            c.init_std_theta + c.resume_turn_error * turn + a.odom_a2 * path,
            centre=(moved[0] + f * (pose[0] - moved[0]), moved[1] + f * (pose[1] - moved[1])),
            radius=f * path,
        )

    # ------------------------------------------------------------------ inputs
    def on_encoders(self, t: float, left: int, right: int) -> PoseT:
        """Integrate cumulative wheel ticks read at sim time ``t`` [s]; returns :attr:`pose`.

        Raises :class:`ImplausibleReading` (after taking the reading as the new
        reference) for ticks no wheel could have turned since the last reading.
        """
        ticks = (int(left), int(right))
        if self._resume is not None:
            self._take_up_resume(t, ticks)
        last, t_last = self.odometry.ticks, self._t
        gap = self.config.max_gap
        if (
            last is not None
            and t_last is not None
            and not self._plausible(last, t_last, ticks, t, gap)
        ):
            self.rejected += 1
            # Re-base the ticks, not the pose: the odom frame, and with it the particles'
            # reference and the anchor, go on unchanged.
            rebased = DiffDriveOdometry(**self._geometry)
            rebased.pose = self.odometry.pose
            rebased.update(*ticks)
            self.odometry, self._t = rebased, t
            raise ImplausibleReading(
                f"encoders at t={t:.6g} s: {self._travel(last, ticks):.3g} m of wheel travel "
                f"in {t - t_last:.3g} s exceeds {self.config.max_wheel_speed:g} m/s; "
                "taken as the new reference"
            )
        self.odometry.update(*ticks)
        self._t = t
        if self._anchor is None:
            # The first reading since the filter (re)started: its motion model works on
            # odometry changes from here.
            self._anchor = self.odometry.pose
            self.filter.motion_update(self._anchor)
        return self.pose

    def needs_update(self) -> bool:
        """Whether the odometry has moved ``update_distance`` or turned ``update_angle``
        since the filter last ran (never before the first encoder reading)."""
        if self._anchor is None:
            return False
        if self._wide_runs == 0:
            return True  # a wide cloud is weighed at once: the sooner it converges the better
        odom, anchor = self.odometry.pose, self._anchor
        c = self.config
        return (
            math.dist(odom[:2], anchor[:2]) >= c.update_distance
            or abs(wrap_angle(odom[2] - anchor[2])) >= c.update_angle
        )

    def on_scan(
        self,
        t: float,
        angle_min: float,
        angle_increment: float,
        range_max: float,
        ranges: Sequence[float],
    ) -> PoseT:
        """A laser scan at sim time ``t`` [s] (beam i at ``angle_min + i *
        angle_increment`` [rad], ranges [m], no echo reading ``range_max``); runs the
        filter if the robot moved enough, and returns :attr:`pose`."""
        self.scans += 1
        if not self.needs_update():
            return self.pose
        r = np.asarray(ranges, dtype=float)
        echo = np.flatnonzero((r > 0.0) & (r < range_max - 1e-6))
        if echo.size > self.config.beams:
            pick = np.linspace(0, echo.size - 1, self.config.beams).round().astype(np.intp)
            echo = echo[pick]
        odom = self.odometry.pose
        self.filter.motion_update(odom)
        if echo.size:
            self.filter.sensor_update(r[echo], angle_min + angle_increment * echo, range_max)
        if self._wide_runs is not None:
            self._shrink()
        self._estimate, self._anchor = self.filter.estimate(), odom
        self.updates += 1
        return self._estimate
