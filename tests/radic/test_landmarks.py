"""Fig. 3-E landmark tracker: posts in scenarios, detection in synthetic scans, tracking
with plain values, the RADIC node's Landmarks stream, and a closed loop with the simulator
(odometry error on) that holds the tracked posts within 10 cm of the truth."""

from __future__ import annotations

import asyncio
import math
import subprocess
import sys

import numpy as np
import pytest

from components.reactive.schemas import ReactiveLayer
from protocol import keys
from protocol.bus import Fifo, MemoryBus, MemoryNetwork
from protocol.messages import CmdVel, Encoders, Landmarks, Plan, Scan, Sonar
from radic.dead_reckoning import OdomPose
from radic.landmarks import (
    Detection,
    KnownLandmark,
    LandmarkConfig,
    LandmarkRadic,
    detect_posts,
    fit_post,
    to_frame,
)
from radic.node import RadicNode, build_parser, configure, main, node_spec
from sim.scenario import Scenario, ScenarioError, load_scenario
from sim.simulation import Simulation

R = "r1"
ROOM = (-1.0, -3.0, 8.0, 3.0)
POST_R = 0.08


# --- a synthetic laser -----------------------------------------------------------------


def synth_scan(t, pose, posts, room=ROOM, noise=0.0, seed=0, range_max=8.0):
    """A 181-beam scan over 180 degrees from ``pose`` (x, y, theta) in a rectangular
    ``room`` (None: open space, no echo) with round ``posts`` [(x, y, r), ...]."""
    x, y, th = pose
    rel = -math.pi / 2 + math.radians(1.0) * np.arange(181)
    ux, uy = np.cos(th + rel), np.sin(th + rel)
    d = np.full(181, np.inf)
    for cx, cy, r in posts:
        px, py = x - cx, y - cy
        b = ux * px + uy * py
        disc = b * b - (px * px + py * py - r * r)
        s = -b - np.sqrt(np.maximum(disc, 0.0))
        d = np.where((disc >= 0) & (s > 0), np.minimum(d, s), d)
    if room is not None:
        x0, y0, x1, y1 = room
        with np.errstate(divide="ignore"):
            sx = np.where(ux > 0, (x1 - x) / ux, np.where(ux < 0, (x0 - x) / ux, np.inf))
            sy = np.where(uy > 0, (y1 - y) / uy, np.where(uy < 0, (y0 - y) / uy, np.inf))
        d = np.minimum(d, np.minimum(sx, sy))
    if noise:
        d = d + np.random.default_rng(seed).normal(0.0, noise, d.shape)
    ranges = np.clip(np.where(np.isfinite(d), d, range_max), 0.05, range_max)
    return Scan(
        t=t,
        angle_min=-math.pi / 2,
        angle_increment=math.radians(1.0),
        range_min=0.05,
        range_max=range_max,
        ranges=tuple(ranges.tolist()),
    )


def in_base(pose, px, py):
    """Map point -> base frame of map pose (x, y, theta)."""
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    dx, dy = px - x, py - y
    return c * dx + s * dy, -s * dx + c * dy


# --- scenario: posts --------------------------------------------------------------------


def _scenario(obstacle):
    return {
        "world": {"bounds": [-2, -2, 4, 2], "obstacles": [obstacle]},
        "robots": [{"id": "r1", "start": [0, 0, 0]}],
    }


def test_posts_are_marked_and_queryable():
    sc = Scenario.from_dict(
        _scenario(
            {"name": "p", "box": {"center": [2.0, 1.0], "size": [0.1, 0.2]}, "landmark": True}
        )
    )
    ((lm_id, x, y, radius),) = sc.landmarks()
    assert lm_id == "p" and (x, y) == pytest.approx((2.0, 1.0))
    assert radius == pytest.approx(math.sqrt(0.02 / math.pi))
    assert sc.world.obstacles[0].to_dict()["landmark"] is True
    assert Scenario.from_dict(sc.to_dict()) == sc
    plain = Scenario.from_dict(_scenario({"name": "b", "box": {"center": [2, 1], "size": [1, 1]}}))
    assert plain.landmarks() == () and "landmark" not in plain.world.obstacles[0].to_dict()


@pytest.mark.parametrize(
    ("obstacle", "field", "detail"),
    [
        (
            {"name": "p", "box": {"center": [2, 1], "size": [0.1, 0.1]}, "landmark": 1},
            "landmark",
            "true or false",
        ),
        (
            {"name": "big", "box": {"center": [2, 1], "size": [0.5, 0.5]}, "landmark": True},
            "landmark",
            "at most 0.3 m",
        ),
    ],
)
def test_bad_posts_name_the_field(obstacle, field, detail):
    with pytest.raises(ScenarioError) as e:
        Scenario.from_dict(_scenario(obstacle), "x.toml")
    assert e.value.field == f"world.obstacles[0].{field}" and detail in str(e.value)


def test_the_posts_scenario():
    sc = load_scenario("posts")
    posts = sc.landmarks()
    assert [p.id for p in posts] == [f"post-{c}" for c in "abcde"]
    for p in posts:
        assert 0.077 < p.radius < 0.08  # 12-sided posts of 0.08 m outer radius
    assert sc.robots[0].odometry_error.enabled and sc.task.points


# --- detection ----------------------------------------------------------------------------


def test_fit_post_finds_the_centre_of_a_circle():
    a = np.linspace(2.6, 3.6, 6)  # the side of a circle at (2, 1) facing the origin
    pts = np.column_stack((2.0 + 0.1 * np.cos(a), 1.0 + 0.1 * np.sin(a)))
    assert fit_post(pts, 0.1) == pytest.approx((2.0, 1.0), abs=1e-6)
    # one beam: its point pushed back by the radius along the beam
    assert fit_post(np.array([[3.0, 0.0]]), 0.1) == pytest.approx((3.1, 0.0))


@pytest.mark.parametrize(("px", "py"), [(1.0, 0.0), (2.0, 1.5), (0.5, -2.0), (4.0, -1.0)])
def test_a_post_in_front_of_a_wall_is_found_within_a_centimetre(px, py):
    scan = synth_scan(0.0, (0.0, 0.0, 0.0), [(px, py, POST_R)])
    (det,) = detect_posts(scan, LandmarkConfig())
    assert det.centre(POST_R) == pytest.approx((px, py), abs=0.01)
    noisy = synth_scan(0.0, (0.0, 0.0, 0.0), [(px, py, POST_R)], noise=0.01, seed=3)
    (det,) = detect_posts(noisy, LandmarkConfig())
    assert math.dist(det.centre(POST_R), (px, py)) < 0.03


def test_what_is_no_post():
    cfg = LandmarkConfig()
    origin = (0.0, 0.0, 0.0)
    assert detect_posts(synth_scan(0.0, origin, []), cfg) == []  # walls only
    # too far, too wide, cut by the field of view
    assert detect_posts(synth_scan(0.0, origin, [(5.5, 0.0, POST_R)]), cfg) == []
    assert detect_posts(synth_scan(0.0, origin, [(2.0, 0.0, 0.3)]), cfg) == []
    assert detect_posts(synth_scan(0.0, origin, [(0.0, 1.5, POST_R)]), cfg) == []
    # partly hidden behind a nearer post: only the nearer one is taken
    both = [(1.0, 0.0, POST_R), (2.0, 0.12, POST_R)]
    (det,) = detect_posts(synth_scan(0.0, origin, both), cfg)
    assert det.centre(POST_R) == pytest.approx((1.0, 0.0), abs=0.01)
    # against no echo at all (open space) a post still stands out
    (det,) = detect_posts(synth_scan(0.0, origin, [(2.0, 0.5, POST_R)], room=None), cfg)
    assert det.centre(POST_R) == pytest.approx((2.0, 0.5), abs=0.01)


def test_a_detection_moves_between_frames_like_a_point():
    a, b = OdomPose(0.0, 0.0, 0.0, 0.0), OdomPose(1.0, 1.0, 0.5, math.pi / 2)
    det = Detection(np.array([[2.0, 0.0], [2.0, 0.1]]))
    moved = det.moved(a, b)
    expected = [to_frame(a, b, 2.0, 0.0), to_frame(a, b, 2.0, 0.1)]
    assert moved.points.ravel().tolist() == pytest.approx(np.ravel(expected).tolist())
    assert to_frame(a, b, 2.0, 0.0) == pytest.approx((-0.5, -1.0))


# --- tracking with plain values -------------------------------------------------------------


class Drive:
    """A robot driving (v [m/s], w [rad/s]) in truth while its odometry turns by
    ``turn_bias`` [1] more and drifts by ``drift`` [rad/s]: the tracker's poses are the
    odometry's, its scans are the truth's."""

    def __init__(self, tracker, posts, *, turn_bias=0.05, drift=0.01, noise=0.01):
        self.tracker, self.posts = tracker, posts
        self.truth = [0.0, 0.0, 0.0]
        self.odom = [0.0, 0.0, 0.0]
        self.turn_bias, self.drift, self.noise = turn_bias, drift, noise
        self.t = 0.0
        self.scans = 0
        tracker.on_pose(OdomPose(0.0, 0.0, 0.0, 0.0))

    def step(self, v, w, *, scan=True, dt=0.1):
        for p, ww in ((self.truth, w), (self.odom, w * (1 + self.turn_bias) + self.drift)):
            p[2] += ww * dt
            p[0] += v * dt * math.cos(p[2])
            p[1] += v * dt * math.sin(p[2])
        self.t = round(self.t + dt, 9)
        self.tracker.on_pose(OdomPose(self.t, *self.odom))
        if scan:
            self.scans += 1
            self.tracker.on_scan(
                synth_scan(self.t, self.truth, self.posts, noise=self.noise, seed=self.scans)
            )
        return self.tracker.read(self.t)

    def truth_of(self, x, y):
        return in_base(self.truth, x, y)

    def dead_reckoned(self, x, y):
        return in_base(self.odom, x, y)


POSTS = [(4.0, 1.0, POST_R), (4.5, -1.0, POST_R)]
KNOWN = [KnownLandmark("a", 4.0, 1.0, POST_R), KnownLandmark("b", 4.5, -1.0, POST_R)]


def test_tracking_holds_the_relative_positions_while_dead_reckoning_drifts():
    tracker = LandmarkRadic(start_pose=(0.0, 0.0, 0.0), landmarks=KNOWN)
    drive = Drive(tracker, POSTS)
    worst = dr_worst = 0.0
    for i in range(200):  # 20 s: weaving towards the posts, which stay in view
        reading = drive.step(0.12, 0.25 * math.sin(i / 15))
        got = {lm.id: lm for lm in reading.landmarks}
        assert set(got) == {"a", "b"}
        for lm_id, (px, py, _) in zip(("a", "b"), POSTS, strict=True):
            truth = drive.truth_of(px, py)
            worst = max(worst, math.dist((got[lm_id].x, got[lm_id].y), truth))
            dr_worst = max(dr_worst, math.dist(drive.dead_reckoned(px, py), truth))
            assert got[lm_id].age == pytest.approx(0.0)  # every scan saw both
    assert worst < 0.05
    assert dr_worst > 0.3  # what dead reckoning alone would report by the end
    assert tracker.adapter.matched == 2 * 200


def test_out_of_view_a_post_is_predicted_by_odometry_and_ages_then_snaps_back():
    tracker = LandmarkRadic(start_pose=(0.0, 0.0, 0.0), landmarks=KNOWN[:1])
    # 2 % more turn in the odometry: a full turn puts the post 0.5 m off, inside the gate
    drive = Drive(tracker, POSTS[:1], turn_bias=0.02, drift=0.0)
    for _ in range(10):
        before = drive.step(0.2, 0.0)
    (seen,) = before.landmarks
    # the robot turns its back on the post: no detections, prediction by odometry only
    prev_pose = tracker._poses[-1]
    prev = (seen.x, seen.y)
    for _ in range(40):
        (lm,) = drive.step(0.0, 0.8).landmarks
        pose = tracker._poses[-1]
        if lm.age > 0.0:  # the laser did not see it in this update's scan
            assert (lm.x, lm.y) == pytest.approx(to_frame(prev_pose, pose, *prev), abs=1e-9)
        bx, by = drive.truth_of(4.0, 1.0)
        if abs(math.atan2(by, bx)) > math.radians(95):
            assert lm.age > 0.0
        prev_pose, prev = pose, (lm.x, lm.y)
    assert lm.age > 1.5  # it was out of view for a while
    stale = math.dist((lm.x, lm.y), drive.truth_of(4.0, 1.0))
    assert stale > 0.1  # the odometry's extra turn shows while it is out of view
    for _ in range(80):  # keep turning until it is back in view and seen again
        (lm,) = drive.step(0.0, 0.8).landmarks
        if lm.age == 0.0:
            break
    assert lm.age == 0.0
    assert math.dist((lm.x, lm.y), drive.truth_of(4.0, 1.0)) < 0.03


def test_max_age_leaves_out_posts_not_seen_lately():
    tracker = LandmarkRadic(
        start_pose=(0.0, 0.0, 0.0), landmarks=KNOWN, config=LandmarkConfig(max_age=0.5)
    )
    drive = Drive(tracker, POSTS[:1])  # post b is in the map but not in the world
    reading = drive.step(0.0, 0.0)
    assert {lm.id for lm in reading.landmarks} == {"a", "b"}  # b: not seen, age 0 s so far
    for _ in range(6):
        reading = drive.step(0.0, 0.0)
    assert [lm.id for lm in reading.landmarks] == ["a"]


def test_discovered_posts_are_confirmed_first_and_spurious_ones_are_lost():
    cfg = LandmarkConfig(discover=True, confirm=3, tentative_timeout=0.5)
    tracker = LandmarkRadic(start_pose=(0.0, 0.0, 0.0), config=cfg)
    drive = Drive(tracker, POSTS, noise=0.0)
    reports = [drive.step(0.1, 0.0) for _ in range(4)]
    # the first scan's posts become tentative goals in the next update's convert_goal,
    # which that update's scan confirms a second time; the third sighting reports them
    assert [len(r.landmarks) for r in reports] == [0, 0, 2, 2]
    ids = sorted(lm.id for lm in reports[-1].landmarks)
    assert ids == ["L1", "L2"]
    for lm in reports[-1].landmarks:
        px, py, _ = POSTS[0] if lm.y > 0 else POSTS[1]
        assert math.dist((lm.x, lm.y), drive.truth_of(px, py)) < 0.02
    # a post seen once (it is taken away again) never becomes a landmark and leaves M
    drive.posts = [*POSTS, (3.0, 0.0, POST_R)]
    drive.step(0.0, 0.0)
    drive.posts = POSTS
    sizes, removed = [], []
    for _ in range(8):
        r = drive.step(0.0, 0.0)
        assert sorted(lm.id for lm in r.landmarks) == ids
        sizes.append(len(tracker.core.memory))
        removed += [(g.goal.value.id, g.reason) for g in tracker.core.removed]
    assert sizes[0] == 3 and sizes[-1] == 2
    assert removed == [("L3", "lost")]


def test_scans_are_taken_at_the_pose_of_their_stamp():
    tracker = LandmarkRadic(start_pose=(0.0, 0.0, 0.0), landmarks=KNOWN[:1])
    tracker.on_pose(OdomPose(0.0, 0.0, 0.0, 0.0))
    tracker.on_pose(OdomPose(0.1, 0.2, 0.0, 0.0))
    assert tracker.pose_at(0.05) == OdomPose(0.05, 0.1, 0.0, 0.0)
    # a scan taken at t = 0.05 from x = 0.1: the post is reported from the newest pose
    tracker.on_scan(synth_scan(0.05, (0.1, 0.0, 0.0), POSTS[:1]))
    (lm,) = tracker.read(0.1).landmarks
    assert (lm.x, lm.y, lm.age) == pytest.approx((3.8, 1.0, 0.05), abs=0.01)
    assert tracker.scans_used == 1
    # a scan newer than every pose waits for the pose that covers it
    tracker.on_scan(synth_scan(0.2, (0.4, 0.0, 0.0), POSTS[:1]))
    tracker.read(0.1)
    assert tracker.scans_used == 1
    tracker.on_pose(OdomPose(0.2, 0.4, 0.0, 0.0))
    (lm,) = tracker.read(0.2).landmarks
    assert tracker.scans_used == 2 and lm.age == pytest.approx(0.0)
    # one older than the history is dropped, and the clock going back starts a new one
    tracker.on_scan(synth_scan(-5.0, (0.0, 0.0, 0.0), POSTS[:1]))
    tracker.read(0.2)
    assert tracker.scans_dropped == 1
    tracker.on_pose(OdomPose(0.0, 0.4, 0.0, 0.0))
    assert tracker.pose_at(0.1) is None and tracker.pose_at(0.0) is not None


def test_config_errors_name_the_parameter():
    for kw, name in (
        ({"radius": 0.0}, "radius"),
        ({"gate": math.nan}, "gate"),
        ({"confirm": 0}, "confirm"),
        ({"discover": 1}, "discover"),
        ({"gate": 0.7}, "gate_max"),
        ({"max_age": -1.0}, "max_age"),
    ):
        with pytest.raises(ValueError, match=rf"LandmarkConfig\.{name}\b"):
            LandmarkConfig(**kw)
    assert LandmarkConfig(**LandmarkConfig(max_age=2.0).to_dict()) == LandmarkConfig(max_age=2.0)
    with pytest.raises(ValueError, match="radius"):
        KnownLandmark("p", 1.0, 2.0, -0.1)


# --- the RADIC node ---------------------------------------------------------------------------


def _sim_inputs(sim):
    """The encoders and the scan of the simulator's current step, as messages."""
    out = {o.kind: o for o in sim.outputs_now({"encoders", "scan"})}
    return (
        Encoders(t=sim.t, **out["encoders"].data),
        Scan(t=sim.t, **out["scan"].data),
    )


def test_configure_turns_the_tracker_on_where_the_scenario_has_posts():
    kw = configure(build_parser().parse_args(["--scenario", "posts"]))
    assert kw["landmarks"] is not None and not kw["landmarks"].discover
    assert [p.id for p in kw["landmark_posts"]] == [f"post-{c}" for c in "abcde"]
    assert configure(build_parser().parse_args(["--scenario", "square"]))["landmarks"] is None
    off = configure(build_parser().parse_args(["--scenario", "posts", "--no-landmarks"]))
    assert off["landmarks"] is None
    found = configure(
        build_parser().parse_args(
            ["--scenario", "square", "--landmarks", "--landmark-max-age", "2"]
        )
    )
    assert found["landmarks"].discover and found["landmarks"].max_age == 2.0
    for flag, value in (("--landmark-radius", "0"), ("--landmark-max-age", "-1")):
        with pytest.raises(ValueError, match=flag):
            configure(build_parser().parse_args(["--landmarks", flag, value]))


def test_bad_landmark_flags_exit_2_naming_the_flag():
    proc = subprocess.run(
        [sys.executable, "-m", "radic", "--landmarks", "--landmark-radius", "-1"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2 and "--landmark-radius" in proc.stderr
    assert "--landmarks" in build_parser().format_help()


def test_the_node_publishes_landmarks_in_the_base_frame_only_while_someone_listens():
    node = RadicNode(**configure(build_parser().parse_args(["--scenario", "posts"])))
    listening = {node.k_landmarks: False}
    node.listening = lambda key: listening.get(key, True)
    sim = Simulation(scenario=load_scenario("posts"))
    enc, scan = _sim_inputs(sim)
    out = node.on_encoders(enc) + node.on_scan(scan)
    assert node.k_landmarks not in [k for k, _ in out]
    assert node.landmarks is not None and node.landmarks.core.memory.__len__() == 0
    listening[node.k_landmarks] = True
    for _ in range(10):  # 0.1 s
        sim.world.step()
    enc, _ = _sim_inputs(sim)
    (msg,) = [m for k, m in node.on_encoders(enc) if k == node.k_landmarks]
    assert isinstance(msg, Landmarks) and msg.frame == "base" and msg.t == enc.t
    x, y, th = sim.world.robots[R].pose
    truth = {p.id: in_base((x, y, th), p.x, p.y) for p in load_scenario("posts").landmarks()}
    assert [lm.id for lm in msg.landmarks] == list(truth)
    assert len(msg.age) == len(msg.landmarks)
    for lm, age in zip(msg.landmarks, msg.age, strict=True):
        assert math.dist((lm.x, lm.y), truth[lm.id]) < 0.03
        assert age == pytest.approx(0.1)  # the scan at t = 0 saw every post


async def test_the_node_spec_declares_and_sends_the_stream():
    net = MemoryNetwork()
    world = MemoryBus("world", R, network=net)
    bus = MemoryBus("radic", R, network=net)
    args = build_parser().parse_args(["--scenario", "posts"])
    node = RadicNode(**configure(args))
    assert keys.radic_landmarks(R) in node_spec(node).writes()
    sub = world.subscribe(keys.radic_landmarks(R), Landmarks, Fifo())
    task = asyncio.ensure_future(main(bus, args, node))
    try:
        await world.wait_alive([("radic", R)], timeout=5.0)
        sim = Simulation(scenario=load_scenario("posts"))
        enc, scan = _sim_inputs(sim)
        world.publish(keys.encoders(R), enc)
        world.publish(keys.scan(R), scan)
        world.publish(keys.encoders(R), Encoders(t=0.2, left=enc.left, right=enc.right))
        for _ in range(10):
            await asyncio.sleep(0)
        got = []
        while (m := sub.get_nowait()) is not None:
            got.append(m)
        assert [m.t for m in got] == [0.0, 0.2]
        assert len(got[-1].landmarks) == 5 and max(got[-1].age) == pytest.approx(0.2)
    finally:
        task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await task


# --- closed loop with the simulator ------------------------------------------------------------


IN_VIEW_BEARING = math.radians(85.0)  # [rad] off the heading: inside the laser's 180 degrees
IN_VIEW_RANGE = 4.8  # [m] nearer than the tracker's max_range (5 m) with the post's radius


def closed_loop(limit=90.0):
    """RADIC (navigation and the landmark tracker, dead reckoning only) drives the robot
    round the posts scenario with the reactive layer, odometry error on; returns, per
    Landmarks message, (t, true pose, message, RADIC's map pose)."""
    sc = load_scenario("posts")
    node = RadicNode(**configure(build_parser().parse_args(["--scenario", "posts"])))
    sim = Simulation(scenario=sc)
    reactive = ReactiveLayer(rng=np.random.default_rng(0))
    node.on_plan(Plan(t=0.0, plan_id=1, points=sc.task.points, speed=sc.task.speed))
    truth, rows, done = None, [], False

    def act(out):
        nonlocal done
        for key, m in out:
            if key == node.k_cmd:
                sim.command(R, m.v, m.w)
            elif key == node.k_events and m.kind == "done":
                done = True
            elif key == node.k_landmarks:
                rows.append((m.t, truth, m, node.nav.pose_map()))

    while sim.t < limit and not done:
        # the truth of this step first: the messages below are stamped with it
        for o in sorted(sim.step(), key=lambda o: o.kind != "truth"):
            if o.kind == "truth":
                truth = (o.data["x"], o.data["y"], o.data["theta"])
            elif o.kind == "encoders":
                act(node.on_encoders(Encoders(t=o.t, **o.data)))
            elif o.kind in ("scan", "sonar"):
                msg = Scan(t=o.t, **o.data) if o.kind == "scan" else Sonar(t=o.t, **o.data)
                act(node.on_scan(msg) if o.kind == "scan" else node.on_sonar(msg))
                rv, rw = reactive.step(msg)
                act(node.on_reactive(CmdVel(t=o.t, v=rv, w=rw)))
    return sc, sim, node, rows


def test_closed_loop_tracked_posts_stay_within_10_cm_of_the_truth_with_odometry_error():
    sc, sim, node, rows = closed_loop()
    assert sim.world.robots[R].collisions == 0 and sim.t > 55.0
    posts = {p.id: p for p in sc.landmarks()}
    in_view_err, fresh, unseen_err, dr_err = [], [], [], []
    was_in_view: dict[str, bool] = {}
    for _, pose, msg, (_, ex, ey, eth) in rows:
        assert [lm.id for lm in msg.landmarks] == list(posts)  # known posts, never lost
        for lm, age in zip(msg.landmarks, msg.age, strict=True):
            lm_id = lm.id
            p = posts[lm_id]
            bx, by = in_base(pose, p.x, p.y)
            err = math.dist((lm.x, lm.y), (bx, by))
            dr_err.append(math.dist(in_base((ex, ey, eth), p.x, p.y), (bx, by)))
            view = abs(math.atan2(by, bx)) < IN_VIEW_BEARING and math.hypot(bx, by) < IN_VIEW_RANGE
            # in view now and at the previous message: the scans this message took saw it
            if view and was_in_view.get(lm_id, False):
                in_view_err.append(err)
                fresh.append(age <= 0.25)
            elif not view:
                unseen_err.append(err)
            was_in_view[lm_id] = view
    print(
        f"in view: {len(in_view_err)} readings, error mean {np.mean(in_view_err):.4f} m, "
        f"max {max(in_view_err):.4f} m, seen within 0.25 s: {np.mean(fresh):.1%}; "
        f"out of view: max {max(unseen_err):.3f} m; dead reckoning alone: max "
        f"{max(dr_err):.3f} m"
    )
    assert len(in_view_err) > 800
    assert max(in_view_err) < 0.10
    assert np.mean(fresh) > 0.9  # the laser, not odometry, kept them in view
    assert max(dr_err) > 0.3  # the drift the tracker did not let in
    # out of view: predicted by odometry; the drift since last seen, well inside the gate
    # once back in view (measured 0.44 m for the post out of view longest, 35 s)
    assert max(unseen_err) < 0.6
