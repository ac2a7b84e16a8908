"""radic.movers: a moving box is found and tracked, a static world gives no mover, and the
push points out of the mover's way."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radic.movers import MoverConfig, MoverWatch

N = 181
A_MIN = -math.pi / 2
INC = math.pi / (N - 1)
R_MAX = 8.0


def cast(pose, boxes):
    """Ranges [m] of a 181-beam front laser at ``pose`` (x, y, theta) among axis-aligned
    boxes ((cx, cy, half),...) and a wall at x = 4 (ray marching, 5 mm steps)."""
    x, y, th = pose
    out = np.full(N, R_MAX)
    steps = np.arange(0.005, R_MAX, 0.005)
    for i in range(N):
        a = th + A_MIN + i * INC
        px, py = x + steps * math.cos(a), y + steps * math.sin(a)
        hit = px >= 4.0
        for cx, cy, h in boxes:
            hit |= (np.abs(px - cx) <= h) & (np.abs(py - cy) <= h)
        k = np.flatnonzero(hit)
        if k.size:
            out[i] = steps[k[0]]
    return out


def crossing_watch(until: float = 3.0) -> MoverWatch:
    """A watch that saw a box cross 1.5 m ahead from the right at 0.15 m/s."""
    w = MoverWatch()
    for k in range(int(round(until / 0.1))):
        t = 0.1 * k
        box = (1.5, -1.2 + 0.15 * t, 0.18)
        w.observe(t, (0.0, 0.0, 0.0), cast((0.0, 0.0, 0.0), [box]), A_MIN, INC, R_MAX)
    return w


def test_a_box_crossing_ahead_is_tracked_with_its_velocity():
    (m,) = crossing_watch().movers()
    assert m.vx == pytest.approx(0.0, abs=0.06)
    assert m.vy == pytest.approx(0.15, abs=0.04)


def test_a_static_world_gives_no_mover_while_the_robot_drives_and_turns():
    w = MoverWatch()
    boxes = [(1.5, 0.5, 0.2), (2.5, -0.6, 0.3)]
    for k in range(40):
        t = 0.1 * k
        pose = (0.02 * k, 0.005 * k, 0.3 * math.sin(0.2 * k))
        w.observe(t, pose, cast(pose, boxes), A_MIN, INC, R_MAX)
    assert w.detections == 0
    assert w.movers() == []
    assert w.repulsion(4.0, (0.8, 0.2, 0.0)) == (0.0, 0.0)


def test_the_push_leads_out_of_the_lane_on_the_robots_side():
    w = crossing_watch()
    t = 3.0
    # in the lane, just short of its line (x = 1.5), the box coming from the right:
    # out of the lane the near way, -x (the robot facing +x: backwards)
    fx, fy = w.repulsion(t, (1.25, -0.2, 0.0))
    assert fx < 0.0 and abs(fx) > abs(fy)
    # beyond the line: +x; facing +y the push is to the robot's right
    fx, fy = w.repulsion(t, (1.75, -0.2, math.pi / 2))
    assert fy < 0.0 and abs(fy) > abs(fx)
    # on the sweep's line, squarely in the box's way: a full push, square to its motion
    (m,) = w.movers()
    lx, ly = m.at(t)
    speed = math.hypot(m.vx, m.vy)
    on_line = (lx + 0.3 * m.vx / speed, ly + 0.3 * m.vy / speed, 0.0)
    fx, fy = w.repulsion(t, on_line)
    assert math.hypot(fx, fy) > 0.9 * w.config.gain and abs(fx) > 5.0 * abs(fy)
    # off the sweep: nothing
    assert w.repulsion(t, (0.0, 0.0, 0.0)) == (0.0, 0.0)
    assert w.repulsion(t, (1.5, 3.0, 0.0)) == (0.0, 0.0)


def test_a_mover_out_of_view_is_predicted_then_forgotten():
    w = crossing_watch()
    # the robot turned its back on the lane: the scans show the wall-less empty half
    for k in range(30, 40):
        w.observe(0.1 * k, (0.0, 0.0, math.pi), np.full(N, R_MAX), A_MIN, INC, R_MAX)
    (m,) = w.movers()
    px, py = m.at(4.0)
    assert py == pytest.approx(-1.2 + 0.15 * 4.0 + 0.18, abs=0.15)  # the leading face
    assert w.repulsion(4.0, (1.3, py + 0.3, 0.0)) != (0.0, 0.0)
    w.observe(11.0, (0.0, 0.0, math.pi), np.full(N, R_MAX), A_MIN, INC, R_MAX)
    assert w.movers() == []


def test_a_mover_that_turns_back_leaves_no_ghost():
    w = crossing_watch()
    # the box reverses at t = 3 s: the old track's prediction (still going +y) is seen
    # free, so only a track going -y is left
    for k in range(30, 60):
        t = 0.1 * k
        box = (1.5, -1.2 + 0.15 * 3.0 - 0.15 * (t - 3.0), 0.18)
        w.observe(t, (0.0, 0.0, 0.0), cast((0.0, 0.0, 0.0), [box]), A_MIN, INC, R_MAX)
    assert [m.vy < 0.0 for m in w.movers()] == [True]


@pytest.mark.parametrize(
    "kw",
    [{"baseline": 0.0}, {"fit_window": 0.0}, {"min_hits": 0}, {"gain": -1.0}, {"link": math.nan}],
)
def test_bad_parameters_are_refused(kw):
    with pytest.raises(ValueError, match=next(iter(kw))):
        MoverConfig(**kw)


def test_the_navigator_pushes_its_command_away_from_a_tracked_mover():
    from radic.dead_reckoning import WheelGeometry
    from radic.navigation import NavConfig, NavigationRadic

    def run(on: bool) -> tuple[float, float, int]:
        nav = NavigationRadic(
            config=NavConfig(mover_avoidance=on), geometry=WheelGeometry(), start_pose=(0, 0, 0)
        )
        nav.submit_plan(t=0.0, plan_id=1, points=[(3.0, 0.0)], speed=0.2)
        cmd = (0.0, 0.0)
        for k in range(30):  # standing still, a box crossing 0.9 m ahead from the right
            t = 0.1 * k
            box = (0.9, -1.2 + 0.15 * t, 0.18)
            # the scan comes first: it waits for its tick's encoder reading
            nav.on_scan(t, cast((0.0, 0.0, 0.0), [box]), A_MIN, INC, R_MAX)
            nav.on_encoders(t, 0, 0)
            v, w, _ = nav.on_reactive(t=t + 0.01, v=0.2, w=0.0)
            cmd = (v, w)
        movers = len(nav.movers.movers()) if nav.movers is not None else 0
        return cmd[0], cmd[1], movers

    v_off, w_off, n_off = run(False)
    v_on, w_on, n_on = run(True)
    assert (n_off, n_on) == (0, 1)
    assert w_off == pytest.approx(0.0, abs=1e-9)
    # the box's sweep lies ahead and it is still on the right: the push holds the robot
    # back and turns it left, away from the box
    assert v_on <= v_off and w_on > 0.02
