"""Navigation RADIC in closed loop with the project's simulator and reactive cores.

No processes and no zenoh: the sim core's outputs feed the reactive layer core and the
navigator directly, as the nodes would over the bus (Fig. 3-D, radic-only; the range
readings also go to the navigator's range guard, as the RADIC node subscribes to them).
Bounded by sim time; a few seconds of wall time each.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from components.reactive.schemas import ReactiveLayer
from protocol.messages import Scan, Sonar
from radic.dead_reckoning import WheelGeometry
from radic.navigation import NavConfig, NavigationRadic, scan_points, sonar_points
from sim.scenario import load_scenario
from sim.simulation import Simulation


def rms_cross_track(traj, poly):
    def seg(p, a, b):
        dx, dy = b[0] - a[0], b[1] - a[1]
        n = dx * dx + dy * dy
        u = 0.0 if n == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / n))
        return math.hypot(p[0] - a[0] - u * dx, p[1] - a[1] - u * dy)

    e = [min(seg(p, poly[i], poly[i + 1]) for i in range(len(poly) - 1)) for p in traj]
    return math.sqrt(sum(x * x for x in e) / len(e))


def run(name, overrides=None, points=None, visited=None, **cfg):
    """One closed-loop run; ``visited``, a list, receives the kinds of the goals that
    left M by a condition, in order."""
    sc = load_scenario(name, overrides or {})
    sim = Simulation(scenario=sc)
    spec, task = sc.robots[0], sc.task
    nav = NavigationRadic(
        config=NavConfig(
            speed=task.speed, epsilon=task.epsilon, floating_points=task.floating_points, **cfg
        ),
        geometry=WheelGeometry.from_params(spec.params.to_dict()),
        start_pose=spec.start,
    )
    reactive = ReactiveLayer(rng=np.random.default_rng(0))
    points = points or task.points
    nav.submit_plan(t=0.0, plan_id=1, points=points, speed=task.speed)
    events, traj, contacts, max_v = [], [], 0, 0.0
    while sim.t < task.time_limit and not any(e.kind == "done" for e in events):
        for o in sim.step():
            if o.kind == "encoders":
                nav.on_encoders(o.t, o.data["left"], o.data["right"])
            elif o.kind == "truth":
                traj.append((o.data["x"], o.data["y"]))
                contacts = o.data["collisions"]
            elif o.kind in ("sonar", "scan") and not any(e.kind == "done" for e in events):
                msg = Sonar(t=o.t, **o.data) if o.kind == "sonar" else Scan(t=o.t, **o.data)
                rv, rw = reactive.step(msg)
                if o.kind == "scan":
                    fov = (
                        msg.angle_min,
                        msg.angle_min + msg.angle_increment * (len(msg.ranges) - 1),
                    )
                    nav.on_ranges(
                        o.t,
                        "laser",
                        scan_points(msg.ranges, msg.angle_min, msg.angle_increment, msg.range_max),
                        fov,
                    )
                else:
                    nav.on_ranges(
                        o.t, "sonar", sonar_points(msg.angles, msg.ranges, msg.fov, msg.range_max)
                    )
                v, w, ev = nav.on_reactive(t=o.t, v=rv, w=rw)
                events += ev
                if visited is not None:
                    visited += [r.goal.value.kind for r in nav.core.removed if r.condition]
                if not any(e.kind == "done" for e in ev):  # after done: pass-through
                    max_v = max(max_v, v)
                sim.command(spec.id, v, w)
    poly = [tuple(spec.start[:2]), *points]
    return events, traj, contacts, max_v, rms_cross_track(traj, poly), len(points)


@pytest.mark.parametrize("speed", ["0.2", "0.05"])
def test_square_all_points_in_order_without_contact(speed):
    events, traj, contacts, max_v, _, n = run("square", {"speed": speed})
    assert [e.index for e in events if e.kind == "reached"] == list(range(n))
    assert events[-1].kind == "done"
    assert contacts == 0
    assert max_v <= float(speed) + 1e-9
    assert math.hypot(*traj[-1]) < 0.15 + 0.05  # ended at the closing point (0, 0)


def test_floating_points_and_segment_pursuit_each_reduce_triangle_cross_track_error():
    # With floating points on, each goal by default also pulls along its leg (the
    # carrot, NavConfig.floating_lookahead); the two effects are measured apart. The
    # carrot alone: floating points on (which enables the carrot) with c so large that
    # no leg is longer than 2·f(s), so none is placed. No odometry error: the deviation
    # is RADIC's own, not dead-reckoning drift (the same for every seed).
    sets = {"odometry_error": "false", "seed": "2"}
    cells = {
        "plain": ({"floating_points": "false"}, {}),
        "floating": ({"floating_points": "true"}, {"floating_lookahead": 0.0}),
        "carrot": ({"floating_points": "true"}, {"floating_c": 100.0}),
        "both": ({"floating_points": "true"}, {}),
    }
    rms, kinds = {}, {}
    for cell, (overrides, cfg) in cells.items():
        kinds[cell] = []
        events, _, contacts, _, rms[cell], _ = run(
            "triangle", {**sets, **overrides}, visited=kinds[cell], **cfg
        )
        assert [e.index for e in events if e.kind == "reached"] == [0, 1, 2]
        assert contacts == 0
    fp_kinds = ["plan", "outgoing", "incoming", "plan", "outgoing", "incoming", "plan"]
    assert kinds["plain"] == kinds["carrot"] == ["plan"] * 3
    assert kinds["floating"] == kinds["both"] == ["outgoing", "incoming", *fp_kinds]
    # measured RMS [m]: plain 0.038, floating 0.025, carrot 0.023, both 0.020 (before the
    # reactive vector fell off in the open, NavConfig.reactive_range: 0.085, 0.064, 0.046,
    # 0.043; the wander no longer bends the legs, so there is less for either to correct)
    assert rms["floating"] < 0.85 * rms["plain"]  # floating points without the carrot
    assert rms["carrot"] < 0.7 * rms["plain"]  # the carrot without floating points
    assert rms["both"] < 0.9 * rms["floating"]  # the carrot on top of floating points
    assert rms["both"] < rms["carrot"]  # and floating points on top of the carrot


def test_tangent_box_passed():
    events, _, contacts, _, _, _ = run("tangent")
    assert [e.kind for e in events] == ["reached", "done"]
    assert contacts == 0


# What the planner sends in hybrid mode for goal=goal: it does not know the box, and its
# second point lies 3 cm behind the box, where the robot's body cannot be.
PLANNER_PLAN = [(1.05, 0.05), (2.05, 0.05), (3.0, 0.0)]


@pytest.mark.parametrize("name", ["obstruct", "tangent"])
@pytest.mark.parametrize("speed", ["0.2", "0.05"])
def test_unknown_box_is_passed_without_contact(name, speed):
    sets = {"speed": speed, "odometry_error": "true", "seed": "1"}
    events, traj, contacts, _, _, _ = run(name, sets, points=PLANNER_PLAN)
    # the point behind the box was moved clear, and its event says so with the point
    # (at 0.05 m/s the way round the box may be slow enough to report a stall: no planner
    # here answers it)
    events = [e for e in events if e.kind != "stalled"]
    assert [e.kind for e in events] == ["reached", "moved", "reached", "done"]
    assert "moved" in events[1].reason and events[1].x is not None and events[1].y is not None
    assert math.hypot(events[1].x - 2.05, events[1].y - 0.05) > 0.1
    assert contacts == 0
    assert math.hypot(traj[-1][0] - 3.0, traj[-1][1]) < 0.45  # dead reckoning drifts
