"""Fig. 3-E: a landmark tracker on the RADIC core, with the laser as extra S-change.

§4.2: "RADIC components with additional exteroceptive sensory input (Figure 3-E) can be
used to detect and track landmarks or other items of interest in a robotcentric
coordinate system." Here the items are posts: small round (or small square) obstacles.
The five functions, as :class:`LandmarkAdapter` implements them:

* **convert_goal** turns D-goals, the posts' map positions given at the start
  (:class:`KnownLandmark`), into goals in M whose value is the post's position in the
  robot's frame (map -> odom through the start pose, odom -> base through the current
  dead-reckoning pose). With ``discover`` on, it also adds a goal for each post the last
  update's scan showed that no goal in M claimed (convert_goal runs with the state of the
  previous update, as Fig. 2 has it); such a goal is *tentative* until the laser has seen it
  ``confirm`` times.
* **update_state** takes S-change = the dead-reckoning pose (:class:`radic.dead_reckoning.
  OdomPose`) plus the newest laser scan with the pose at its stamp, and does the extra
  processing of S-change §3 allows for: it segments the scan into posts
  (:func:`detect_posts`) and brings them into the frame of the current pose.
* **update_goal** predicts each post's robot-relative position from the odometry change
  since it was last updated (a rigid transform; its variance grows with the travel and
  the turn), then corrects it with the nearest detection within a gate (a scalar Kalman
  update with the laser's ``measurement_std``). Association is greedy in M's order: a
  detection one goal claimed is not offered to the goals after it, so posts closer
  together than about two gates (``gate``, 0.3 m) may be confused.
* **default_action** is an empty reading at the update's time (R-out is that time, as for
  the compass of :mod:`radic.virtual_sensors`): the tracker is a virtual sensor and never
  touches a motor command.
* **choose_action** adds each active goal's post to the reading (every goal is active:
  :class:`radic.core.NoBlocking`), unless it is tentative or, with ``max_age``, was last
  seen longer ago than that.

**Goal conditions.** A known post has none: it stays in M for ever. A discovered post
has one, :class:`Unseen` (``"lost"``): a tentative post not seen again within
``tentative_timeout`` s, or a confirmed one not seen for ``forget`` s, leaves M.

**Why robot-centric.** While the laser sees a post, each update corrects its relative
position with a measurement whose error does not depend on how far the robot has driven,
so the dead-reckoning drift (which the odometry error model makes grow with every metre
and every turn) never accumulates into it: only the drift over the filter's short memory
(a few scans) shows. While a post is occluded or outside the laser's 180 degrees it is
predicted by odometry alone: its position drifts as dead reckoning does, its variance
(and with it the association gate, up to ``gate_max``) grows, and its ``age`` (time since
the laser last saw it) says how stale it is. When the laser sees it again within the
gate, it snaps back. A known post the laser has not yet seen is reported from the map
and dead reckoning alone (its age counts from the tracker's first update).

**Detection** (:func:`detect_posts`). A post is a short cluster of consecutive beams:
neighbouring beams within ``jump + jump_ratio * range`` of each other, with a range
discontinuity on both sides to something *farther* (or no echo), not touching either
end of the scan (a cluster cut by the field of view is no whole post), at most
``max_width`` across and nearer than ``max_range``. A partly occluded post (one side's
neighbour nearer) is not taken. Its centre is the circle of the post's radius fitted to
the cluster's points (Gauss-Newton from the nearest beam's point pushed back by the
radius along the beam; a one-beam cluster keeps that starting point).

:class:`LandmarkRadic` bundles the core with a pose history (the laser and the encoders
are stamped separately; each scan is taken at the dead-reckoning pose interpolated at its
stamp). Pure: no bus, no wall clock; times are sim-time stamps.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, fields
from typing import Any, Protocol

import numpy as np

from radic.core import Goal, GoalStrategy, NoBlocking, Radic
from radic.dead_reckoning import DeadReckoning, OdomPose, WheelGeometry

__all__ = [
    "Detection",
    "KnownLandmark",
    "LandmarkAdapter",
    "LandmarkChange",
    "LandmarkConfig",
    "LandmarkRadic",
    "LandmarkReading",
    "LandmarkState",
    "ScanLike",
    "TrackedLandmark",
    "Unseen",
    "detect_posts",
    "fit_post",
    "to_frame",
]

STAMP_SLACK = 1e-3
"""[s] a scan stamped this close to a pose counts as taken at it."""
MAX_SCAN_WAIT = 1.0
"""[s] a scan stamped this far ahead of the newest pose is dropped, not waited for (the
encoders stopped, or a stamp from far ahead)."""
POSE_HISTORY = 64
"""Poses kept to look up a scan's pose (6.4 s at the encoders' 10 Hz)."""


class ScanLike(Protocol):
    """What the tracker reads of a laser scan (``protocol.messages.Scan`` has it): beam i
    at ``angle_min + i * angle_increment`` [rad, base frame], ``ranges`` [m], no echo at
    ``range_max`` [m], taken at sim time ``t`` [s]."""

    @property
    def t(self) -> float: ...
    @property
    def angle_min(self) -> float: ...
    @property
    def angle_increment(self) -> float: ...
    @property
    def range_max(self) -> float: ...
    @property
    def ranges(self) -> Sequence[float]: ...


@dataclass(frozen=True)
class LandmarkConfig:
    """The tracker's parameters.

    Detection: ``radius`` [m] of posts not given at the start (discovered ones);
    ``max_width`` [m] widest cluster (first to last beam's point) taken as a post;
    ``max_range`` [m] farthest post; ``jump`` [m] and ``jump_ratio`` [1]: neighbouring
    beams farther apart in range than ``jump + jump_ratio * range`` split clusters.
    Tracking: ``measurement_std`` [m] of a detected centre; ``prior_std`` [m] of a known
    post's map position; process noise per update of ``odom_trans_noise`` [m per sqrt(m)
    of travel], ``odom_turn_noise`` [rad per sqrt(rad) turned] and ``odom_drift_noise``
    [rad per sqrt(m) of travel] (heading error times the post's range); association
    ``gate`` [m] at least, ``gate_sigmas`` [1] standard deviations, ``gate_max`` [m] at
    most. Discovery: ``discover`` (track posts not given at the start), ``confirm`` [1]
    detections before a discovered post is reported, ``tentative_timeout`` and ``forget``
    [s sim time] unseen before a tentative or a confirmed discovered post leaves M.
    Reporting: ``max_age`` [s sim time] report only posts the laser saw within it (None:
    every post)."""

    radius: float = 0.08
    max_width: float = 0.35
    max_range: float = 5.0
    jump: float = 0.15
    jump_ratio: float = 0.03
    measurement_std: float = 0.02
    prior_std: float = 0.05
    odom_trans_noise: float = 0.02
    odom_turn_noise: float = 0.03
    odom_drift_noise: float = 0.01
    gate: float = 0.3
    gate_sigmas: float = 3.0
    gate_max: float = 0.6
    discover: bool = False
    confirm: int = 3
    tentative_timeout: float = 1.0
    forget: float = 30.0
    max_age: float | None = None

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            where = f"LandmarkConfig.{f.name}"
            if f.name == "discover":
                if not isinstance(v, bool):
                    raise ValueError(f"{where} must be true or false, got {v!r}")
            elif f.name == "confirm":
                if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                    raise ValueError(f"{where} must be an integer >= 1, got {v!r}")
            elif f.name == "max_age" and v is None:
                continue
            elif isinstance(v, bool) or not isinstance(v, int | float):
                raise ValueError(f"{where} must be a number, got {v!r}")
            elif not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{where} must be a finite number >= 0, got {v}")
            elif v == 0 and f.name not in ("jump_ratio", "odom_drift_noise", "odom_turn_noise"):
                raise ValueError(f"{where} must be > 0, got {v}")
        if self.gate_max < self.gate:
            raise ValueError(
                f"LandmarkConfig.gate_max ({self.gate_max}) must be >= gate ({self.gate})"
            )

    def to_dict(self) -> dict[str, Any]:
        """Plain dict; ``LandmarkConfig(**d)`` gives it back."""
        return asdict(self)


@dataclass(frozen=True, slots=True)
class KnownLandmark:
    """A post given at the start (a D-goal): ``id``, centre ``x``, ``y`` [m, map frame],
    ``radius`` [m]."""

    id: str
    x: float
    y: float
    radius: float = 0.08

    def __post_init__(self) -> None:
        if not (isinstance(self.id, str) and self.id):
            raise ValueError(f"landmark id must be a non-empty string, got {self.id!r}")
        for name in ("x", "y", "radius"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ValueError(f"landmark {self.id!r}: {name} must be a finite number")
        if self.radius <= 0:
            raise ValueError(f"landmark {self.id!r}: radius must be > 0 m, got {self.radius}")


@dataclass(frozen=True, slots=True)
class TrackedLandmark:
    """One post of a reading: ``id``, ``x``, ``y`` [m, base frame: x forward, y left] and
    ``age`` [s]: sim time since the laser last saw it (for a known post not yet seen, since
    the tracker's first update)."""

    id: str
    x: float
    y: float
    age: float


@dataclass(frozen=True, slots=True)
class LandmarkReading:
    """The tracker's output at sim time ``t`` [s]: the posts, in M's order, relative to the
    dead-reckoning pose of that update."""

    t: float
    landmarks: tuple[TrackedLandmark, ...] = ()


def to_frame(frm: OdomPose, to: OdomPose, x: Any, y: Any) -> tuple[Any, Any]:
    """Points (x, y) [m] in the base frame of pose ``frm`` -> the base frame of pose ``to``
    (both odom frame); floats or numpy arrays."""
    c, s = math.cos(frm.theta), math.sin(frm.theta)
    dx = frm.x + c * x - s * y - to.x
    dy = frm.y + s * x + c * y - to.y
    c2, s2 = math.cos(to.theta), math.sin(to.theta)
    return c2 * dx + s2 * dy, -s2 * dx + c2 * dy


def fit_post(points: np.ndarray, radius: float) -> tuple[float, float]:
    """The centre [m] of the circle of ``radius`` [m] through a cluster's ``points`` (N, 2)
    [m, seen from the origin]: least squares on the distances, Gauss-Newton from the
    nearest point pushed back by the radius along its beam. One point, or a fit that does
    not converge near that start, gives the start."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    d2 = pts[:, 0] * pts[:, 0] + pts[:, 1] * pts[:, 1]
    near = pts[int(np.argmin(d2))]
    rng = math.hypot(near[0], near[1])
    if rng <= 0.0:
        return float(near[0]), float(near[1])
    start = near * (1.0 + radius / rng)
    if pts.shape[0] < 2:
        return float(start[0]), float(start[1])
    c = start.copy()
    for _ in range(8):
        diff = pts - c
        dist = np.maximum(np.hypot(diff[:, 0], diff[:, 1]), 1e-9)
        res = dist - radius
        jac = -diff / dist[:, None]
        jtj = jac.T @ jac + 1e-9 * np.eye(2)
        try:
            step = np.linalg.solve(jtj, -(jac.T @ res))
        except np.linalg.LinAlgError:
            break
        c = c + step
        if float(step[0] * step[0] + step[1] * step[1]) < 1e-12:
            break
    if not np.all(np.isfinite(c)) or math.hypot(*(c - start)) > radius:
        return float(start[0]), float(start[1])
    return float(c[0]), float(c[1])


@dataclass(eq=False, slots=True)
class Detection:
    """A post seen in a scan: the ``points`` (N, 2) [m] of its beams, in a base frame."""

    points: np.ndarray
    _centres: dict[float, tuple[float, float]] = field(default_factory=dict, repr=False)

    def centre(self, radius: float) -> tuple[float, float]:
        """Its centre [m] for a post of ``radius`` [m] (:func:`fit_post`, cached)."""
        c = self._centres.get(radius)
        if c is None:
            c = self._centres[radius] = fit_post(self.points, radius)
        return c

    def nearest(self) -> tuple[float, float]:
        """Its beam point nearest the frame's origin [m]."""
        p = self.points
        i = int(np.argmin(p[:, 0] * p[:, 0] + p[:, 1] * p[:, 1]))
        return float(p[i, 0]), float(p[i, 1])

    def moved(self, frm: OdomPose, to: OdomPose) -> Detection:
        """The same detection seen from pose ``to`` instead of ``frm`` (odom frame)."""
        x, y = to_frame(frm, to, self.points[:, 0], self.points[:, 1])
        return Detection(np.column_stack((x, y)))


def detect_posts(scan: ScanLike, config: LandmarkConfig) -> list[Detection]:
    """The posts in one laser scan (see the module docstring), as clusters of beam
    points [m, the scan's base frame]."""
    r = np.asarray(scan.ranges, dtype=float)
    n = r.size
    if n < 3:
        return []
    valid = np.isfinite(r) & (r > 0.0) & (r < scan.range_max)
    far = np.where(valid, r, np.inf)  # no echo: infinitely far, a discontinuity
    lo = np.minimum(far[1:], far[:-1])
    hi = np.maximum(far[1:], far[:-1])
    with np.errstate(invalid="ignore"):  # inf - inf between two no-echo beams: a split
        split = ~(hi - lo <= config.jump + config.jump_ratio * lo)
    starts = np.concatenate(([0], np.flatnonzero(split) + 1))
    ends = np.concatenate((starts[1:] - 1, [n - 1]))
    # whole clusters of echoes, inside the field of view, near enough
    ok = (starts > 0) & (ends < n - 1) & valid[starts]
    starts, ends = starts[ok], ends[ok]
    if starts.size == 0:
        return []
    # farther on both sides: the post stands in front of what its neighbours hit
    ok = (far[starts - 1] > far[starts]) & (far[ends + 1] > far[ends])
    starts, ends = starts[ok], ends[ok]
    if starts.size == 0:
        return []
    # each cluster's nearest beam: reduce over [start, end + 1), every other slot
    bounds = np.column_stack((starts, ends + 1)).reshape(-1)
    ok = np.minimum.reduceat(far, bounds)[::2] <= config.max_range
    starts, ends = starts[ok], ends[ok]
    a = scan.angle_min + scan.angle_increment * np.arange(n)
    px, py = r * np.cos(a), r * np.sin(a)
    width = np.hypot(px[ends] - px[starts], py[ends] - py[starts])
    ok = width <= config.max_width
    return [
        Detection(np.column_stack((px[s : e + 1], py[s : e + 1])))
        for s, e in zip(starts[ok].tolist(), ends[ok].tolist(), strict=True)
    ]


@dataclass(frozen=True, slots=True)
class LandmarkChange:
    """S-change of one update at sim time ``t`` [s]: the dead-reckoning ``pose`` (odom
    frame) and, when a scan is to be used, the ``scan`` with the dead-reckoning pose at
    its stamp, ``scan_pose``."""

    t: float
    pose: OdomPose
    scan: ScanLike | None = None
    scan_pose: OdomPose | None = None


@dataclass(slots=True)
class LandmarkState:
    """currentState: the update's sim time ``t`` [s], the dead-reckoning ``pose``, the
    posts the update's scan showed (in the base frame of ``pose``), that scan's stamp
    ``scan_t`` [s], and which detections the goals have claimed so far in this update
    (update_goal's association; the rest may become new goals with ``discover``)."""

    t: float
    pose: OdomPose
    detections: tuple[Detection, ...] = ()
    scan_t: float | None = None
    claimed: set[int] = field(default_factory=set)

    def unclaimed(self) -> list[Detection]:
        """The detections no goal claimed."""
        return [d for i, d in enumerate(self.detections) if i not in self.claimed]


_ORIGIN = OdomPose(0.0, 0.0, 0.0, 0.0)


@dataclass(eq=False, slots=True)
class _Track:
    """A goal's value: post ``id`` at ``x``, ``y`` [m] in the base frame of pose ``ref``,
    with variance ``var`` [m^2] per axis; ``radius`` [m]; ``known`` (given at the start);
    laser ``hits``; ``last_seen`` [s] (None: never); ``since`` [s] of its first update
    (None before it); ``age`` [s] at the last update."""

    id: str
    x: float
    y: float
    ref: OdomPose
    var: float
    radius: float
    known: bool
    hits: int = 0
    last_seen: float | None = None
    since: float | None = None
    age: float = 0.0


@dataclass(frozen=True, slots=True)
class Unseen:
    """Goal condition of a discovered post: it has not been seen for ``tentative`` s
    [sim time] while fewer than ``confirm`` detections confirmed it, or for ``forget`` s
    once confirmed."""

    tentative: float
    forget: float
    confirm: int
    name: str = "lost"

    def __call__(self, goal: Goal[Any], state: LandmarkState) -> bool:
        """True when the post has been out of sight too long."""
        tr: _Track = goal.value
        if tr.last_seen is None:
            return False
        limit = self.forget if tr.hits >= self.confirm else self.tentative
        return state.t - tr.last_seen > limit


class LandmarkAdapter:
    """The five functions of the landmark tracker (see the module docstring)."""

    def __init__(self, *, start_pose: tuple[float, float, float], config: LandmarkConfig) -> None:
        """``start_pose`` (x [m], y [m], theta [rad]): the robot's pose in the map frame at
        the start (the odom frame's origin); ``config``: the tracker's parameters."""
        self.start_pose = start_pose
        self.config = config
        self._next_id = 1
        self.detected = 0  # posts found in scans
        self.matched = 0  # detections that corrected a goal

    def convert_goal(
        self, d_goals: Sequence[KnownLandmark] | None, g_strat: GoalStrategy, state: Any
    ) -> list[Goal[_Track]]:
        """Known posts (map frame) -> goals relative to the robot; with ``discover``, the
        previous update's unclaimed detections -> tentative goals."""
        cfg = self.config
        ref = state.pose if isinstance(state, LandmarkState) else _ORIGIN
        x0, y0, t0 = self.start_pose
        c, s = math.cos(t0), math.sin(t0)
        out: list[Goal[_Track]] = []
        for lm in d_goals or ():
            dx, dy = lm.x - x0, lm.y - y0
            x, y = to_frame(_ORIGIN, ref, c * dx + s * dy, -s * dx + c * dy)
            track = _Track(lm.id, x, y, ref, cfg.prior_std**2, lm.radius, True)
            out.append(Goal(track, (), ordered=False))
        if cfg.discover and isinstance(state, LandmarkState) and state.scan_t is not None:
            lost = (Unseen(cfg.tentative_timeout, cfg.forget, cfg.confirm),)
            for det in state.unclaimed():
                x, y = det.centre(cfg.radius)
                track = _Track(
                    f"L{self._next_id}",
                    x,
                    y,
                    state.pose,
                    cfg.measurement_std**2,
                    cfg.radius,
                    False,
                    hits=1,
                    last_seen=state.scan_t,
                    since=state.scan_t,
                )
                self._next_id += 1
                out.append(Goal(track, lost, ordered=False))
        return out

    def update_state(
        self, state: LandmarkState | None, s_change: LandmarkChange | None
    ) -> LandmarkState:
        """The dead-reckoning pose, and the posts in the scan (if any) seen from it."""
        if s_change is None:
            if state is None:
                return LandmarkState(0.0, _ORIGIN)
            return LandmarkState(state.t, state.pose)
        pose = s_change.pose
        scan = s_change.scan
        if scan is None:
            return LandmarkState(s_change.t, pose)
        found = detect_posts(scan, self.config)
        self.detected += len(found)
        at = s_change.scan_pose
        if at is not None and at != pose:
            found = [d.moved(at, pose) for d in found]
        return LandmarkState(s_change.t, pose, tuple(found), scan.t)

    def default_action(self, r_out: float) -> LandmarkReading:
        """An empty reading; r_out is the update's time t [s]."""
        return LandmarkReading(r_out)

    def update_goal(
        self, goal: Goal[_Track], r_out: Any, s_change: Any, state: LandmarkState
    ) -> _Track:
        """Predict the post's relative position by odometry, then correct it with the
        nearest unclaimed detection within the gate (claiming it)."""
        cfg = self.config
        tr = goal.value
        pose = state.pose
        if tr.ref != pose:
            ref = tr.ref
            travel = math.hypot(pose.x - ref.x, pose.y - ref.y)
            turn = abs(pose.theta - ref.theta)
            tr.x, tr.y = to_frame(ref, pose, tr.x, tr.y)
            tr.ref = pose
            rho2 = tr.x * tr.x + tr.y * tr.y
            tr.var += cfg.odom_trans_noise**2 * travel + rho2 * (
                cfg.odom_turn_noise**2 * turn + cfg.odom_drift_noise**2 * travel
            )
        if state.detections:
            meas = cfg.measurement_std**2
            gate = min(cfg.gate_max, max(cfg.gate, cfg.gate_sigmas * math.sqrt(tr.var + meas)))
            best: tuple[float, int, float, float] | None = None
            for i, det in enumerate(state.detections):
                if i in state.claimed:
                    continue
                nx, ny = det.nearest()
                # the nearest beam lies within a radius of the centre: a cheap pre-gate
                if math.hypot(nx - tr.x, ny - tr.y) > gate + tr.radius:
                    continue
                cx, cy = det.centre(tr.radius)
                d = math.hypot(cx - tr.x, cy - tr.y)
                if d <= gate and (best is None or d < best[0]):
                    best = (d, i, cx, cy)
            if best is not None:
                _, i, cx, cy = best
                state.claimed.add(i)
                k = tr.var / (tr.var + meas)
                tr.x += k * (cx - tr.x)
                tr.y += k * (cy - tr.y)
                tr.var *= 1.0 - k
                tr.hits += 1
                tr.last_seen = state.scan_t
                self.matched += 1
        if tr.since is None:
            tr.since = state.t
        seen = tr.last_seen if tr.last_seen is not None else tr.since
        tr.age = max(0.0, state.t - seen)
        return tr

    def choose_action(self, goal: Goal[_Track], action: LandmarkReading) -> LandmarkReading:
        """Add the post to the reading, unless it is tentative, too old (``max_age``) or
        not finite."""
        tr = goal.value
        cfg = self.config
        if not tr.known and tr.hits < cfg.confirm:
            return action
        if cfg.max_age is not None and tr.age > cfg.max_age:
            return action
        if not (math.isfinite(tr.x) and math.isfinite(tr.y) and math.isfinite(tr.age)):
            return action
        found = TrackedLandmark(tr.id, tr.x, tr.y, tr.age)
        return LandmarkReading(action.t, (*action.landmarks, found))


class LandmarkRadic:
    """The landmark tracker: dead reckoning + core + :class:`LandmarkAdapter`, with the
    pose history that puts each scan at the pose of its stamp."""

    def __init__(
        self,
        *,
        start_pose: tuple[float, float, float],
        landmarks: Sequence[KnownLandmark] = (),
        config: LandmarkConfig | None = None,
        geometry: WheelGeometry | None = None,
        odom: DeadReckoning | None = None,
    ) -> None:
        """``start_pose`` (x [m], y [m], theta [rad]) map frame; ``landmarks``: the posts
        known at the start (map frame); ``config``; ``geometry`` (wheel sizes [m], counts,
        wheel base [m]) for our own dead reckoning, or ``odom``: a dead-reckoning module
        to share, whose owner feeds it and hands us each pose (:meth:`on_pose`)."""
        self.config = config or LandmarkConfig()
        self.odom = (
            odom if odom is not None else DeadReckoning(geometry=geometry or WheelGeometry())
        )
        self.adapter = LandmarkAdapter(start_pose=start_pose, config=self.config)
        self.core = Radic(adapter=self.adapter)
        self._strategy = NoBlocking()
        self._pending: tuple[KnownLandmark, ...] | None = tuple(landmarks)
        self._poses: deque[OdomPose] = deque(maxlen=POSE_HISTORY)
        self._scans: deque[ScanLike] = deque(maxlen=4)
        self.scans_used = 0
        self.scans_dropped = 0  # no pose near their stamp (too old, or too far ahead)

    def on_encoders(self, t: float, left: int, right: int) -> OdomPose:
        """Feed our own dead reckoning one cumulative reading (ticks) at sim time t [s]."""
        pose = self.odom.update(t, left, right)
        self.on_pose(pose)
        return pose

    def on_pose(self, pose: OdomPose) -> None:
        """Note the dead-reckoning pose after an encoder reading (for scans' stamps)."""
        h = self._poses
        if h and pose.t <= h[-1].t:
            if pose.t == h[-1].t:
                h[-1] = pose
                return
            h.clear()  # the clock went back (a restarted simulator): a new timeline
        h.append(pose)

    def on_scan(self, scan: ScanLike) -> None:
        """Keep a laser scan for the next :meth:`read` (the newest four are kept)."""
        self._scans.append(scan)

    def pose_at(self, t: float) -> OdomPose | None:
        """The dead-reckoning pose at sim time t [s], interpolated between the poses noted
        (None when t lies outside them by more than STAMP_SLACK)."""
        h = self._poses
        if not h or t < h[0].t - STAMP_SLACK or t > h[-1].t + STAMP_SLACK:
            return None
        prev = h[0]
        for p in h:
            if p.t >= t - STAMP_SLACK:
                if abs(p.t - t) <= STAMP_SLACK or p is prev:
                    return p
                u = (t - prev.t) / (p.t - prev.t)
                return OdomPose(
                    t,
                    prev.x + u * (p.x - prev.x),
                    prev.y + u * (p.y - prev.y),
                    prev.theta + u * (p.theta - prev.theta),
                )
            prev = p
        return h[-1]

    def read(self, t: float) -> LandmarkReading:
        """The tracked posts at sim time t [s], relative to the newest pose: one core
        update per scan kept (in stamp order) that a pose covers, or one without a scan."""
        pose = self._poses[-1] if self._poses else self.odom.pose
        if pose is None:
            return LandmarkReading(t)
        d_goals, self._pending = self._pending, None
        reading: LandmarkReading | None = None
        waiting: deque[ScanLike] = deque(maxlen=self._scans.maxlen)
        for scan in sorted(self._scans, key=lambda s: s.t):
            if scan.t > pose.t + STAMP_SLACK and scan.t - pose.t <= MAX_SCAN_WAIT:
                waiting.append(scan)  # taken after the newest pose: wait for the next one
                continue
            at = self.pose_at(scan.t)
            if at is None:
                self.scans_dropped += 1
                continue
            change = LandmarkChange(t, pose, scan, at)
            reading = self.core.update(t, change, d_goals, self._strategy)
            d_goals = None
            self.scans_used += 1
        self._scans = waiting
        if reading is None:
            reading = self.core.update(t, LandmarkChange(t, pose), d_goals, self._strategy)
        return reading
