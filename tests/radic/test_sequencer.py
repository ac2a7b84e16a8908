"""The sequencer adapter (Fig. 3-B): steps, each kind's goal condition, the seek search on
a synthetic field, the steps' lifecycle, the node with plain messages, and one run in
closed loop with the simulator and reactive cores (no processes)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from components.reactive.schemas import ReactiveLayer
from protocol import keys
from protocol.errors import NotMsgpack
from protocol.messages import CmdVel, Encoders, RadicEvent, RadicStatus, Scan, Sonar, Step, Steps
from radic.core import OrderedBlocking, Radic
from radic.dead_reckoning import WheelGeometry
from radic.navigation import NavConfig, NavEvent, scan_points, sonar_points
from radic.sequencer.core import (
    SeqAction,
    SeqConfig,
    SeqState,
    SequencerAdapter,
    SequencerRadic,
    StepRejected,
    parse_steps,
)
from radic.sequencer.core import StepBatch as Batch
from radic.sequencer.field import FieldFileError, field_strength, load_field, scenario_field
from radic.sequencer.node import (
    SequencerNode,
    build_parser,
    configure,
    node_spec,
    spec_from_args,
)
from radic.sequencer.search import FieldSearch, SeekConfig, sweep_waypoints
from radic.virtual_sensors import FieldPoint, FieldRadic
from sim.scenario import load_scenario
from sim.simulation import Simulation

BOUNDS = (0.0, 0.0, 5.0, 6.0)
PLACES = {"door": (4.0, 1.0), "field-1": (1.0, 1.0)}


# --- steps -------------------------------------------------------------------------


def test_wire_steps_become_validated_steps() -> None:
    steps = parse_steps(
        [
            Step(kind="goto", place="door"),
            Step(kind="goto", x=1.5, y=2.0),
            Step(kind="face", heading=4.0),
            Step(kind="face", place="door"),
            Step(kind="wait", seconds=2.5),
            Step(kind="seek"),
            Step(kind="seek", strength=0.7),
        ],
        places=PLACES,
        bounds=BOUNDS,
    )
    assert [(s.kind, s.x, s.y) for s in steps[:2]] == [("goto", 4.0, 1.0), ("goto", 1.5, 2.0)]
    assert steps[2].heading == pytest.approx(4.0 - 2 * math.pi)  # wrapped to [-pi, pi)
    assert (steps[3].x, steps[3].y, steps[3].heading) == (4.0, 1.0, None)
    assert steps[4].seconds == 2.5
    assert steps[5].strength is None and steps[6].strength == 0.7
    assert [s.describe() for s in steps[:5]] == [
        "goto door",
        "goto 1.5 2",
        f"face {steps[2].heading:g}",
        "face door",
        "wait 2.5",
    ]


@pytest.mark.parametrize(
    ("entry", "needle"),
    [
        (Step(kind="jump"), "steps[0].kind: 'jump' is not one of"),
        (Step(kind="goto", x=1.0), "steps[0].y: goto to a point needs both x and y"),
        (Step(kind="goto", place="kitchen"), "steps[0].place: no place 'kitchen'"),
        (Step(kind="goto", x=9.0, y=1.0), "steps[0].x: point (9, 1) is outside the world"),
        (Step(kind="goto", place="door", seconds=1.0), "steps[0].seconds: not a field of goto"),
        (Step(kind="wait", seconds=0.0), "steps[0].seconds: wait needs seconds > 0"),
        (Step(kind="wait"), "steps[0].seconds: wait needs seconds > 0"),
        (Step(kind="seek", place="gold"), "steps[0].place: not a field of seek"),
        (Step(kind="seek", strength=-1.0), "steps[0].strength: must be > 0"),
        (Step(kind="face"), "steps[0].place: face needs a place or a point"),
        (Step(kind="face", heading=1.0, place="door"), "steps[0].heading: face takes a heading"),
    ],
)
def test_a_bad_step_is_rejected_naming_its_index_and_field(entry, needle) -> None:
    with pytest.raises(StepRejected, match=None) as info:
        parse_steps([entry], places=PLACES, bounds=BOUNDS)
    assert needle in str(info.value)


def test_seek_needs_a_field_detector_and_bounds() -> None:
    with pytest.raises(StepRejected, match="field detector"):
        parse_steps([Step(kind="seek")], bounds=BOUNDS, has_field=False)
    with pytest.raises(StepRejected, match="bounds"):
        parse_steps([Step(kind="seek")], bounds=None)
    with pytest.raises(StepRejected, match="max_steps"):
        parse_steps([Step(kind="wait", seconds=1.0)] * 3, max_steps=2)


# --- each kind's condition, on the core with plain values --------------------------


def core_with(*entries, config=None):  # type: ignore[no-untyped-def]
    adapter = SequencerAdapter(config=config or SeqConfig(), bounds=BOUNDS)
    core = Radic(adapter=adapter)
    steps = parse_steps(list(entries), places=PLACES, bounds=BOUNDS)
    return core, Batch(7, steps)


def removed(core: Radic) -> list[tuple[int, str]]:
    return [(r.goal.value.index, r.reason) for r in core.removed]


def test_face_turns_on_the_spot_until_the_heading_error_is_within_delta() -> None:
    core, batch = core_with(Step(kind="face", heading=1.0), config=SeqConfig(face_tolerance=0.05))
    strategy = OrderedBlocking()
    a = core.update((0.2, 0.0), SeqState(0.0, 1.0, 1.0, 0.0), batch, strategy)
    assert a.mode == "turn" and a.err == pytest.approx(1.0) and not core.removed
    a = core.update((0.2, 0.0), SeqState(0.1, 1.0, 1.0, 0.9), None, strategy)
    assert a.mode == "turn" and a.err == pytest.approx(0.1) and not core.removed
    a = core.update((0.2, 0.3), SeqState(0.2, 1.0, 1.0, 0.96), None, strategy)
    assert removed(core) == [(0, "facing")]
    assert a == SeqAction("pass", 0.2, 0.3)  # no step left: the reactive command passes


def test_face_a_point_tracks_its_bearing() -> None:
    core, batch = core_with(Step(kind="face", place="door"))  # door at (4, 1)
    a = core.update((0.0, 0.0), SeqState(0.0, 4.0, 3.0, 0.0), batch, OrderedBlocking())
    assert a.mode == "turn" and a.err == pytest.approx(-math.pi / 2)
    core.update((0.0, 0.0), SeqState(0.1, 4.0, 3.0, -math.pi / 2 + 0.01), None, OrderedBlocking())
    assert removed(core) == [(0, "facing")]


def test_wait_holds_still_for_t_seconds_of_sim_time_after_it_became_active() -> None:
    core, batch = core_with(Step(kind="face", heading=0.0), Step(kind="wait", seconds=2.0))
    s = OrderedBlocking()
    core.update((0.2, 0.0), SeqState(10.0, 0.0, 0.0, 0.0), batch, s)  # face holds at once
    assert removed(core) == [(0, "facing")]
    assert core.adapter.default_action((0.2, 0.0)).mode == "pass"
    a = core.update((0.2, 0.1), SeqState(11.0, 0.0, 0.0, 0.0), None, s)
    assert a.mode == "hold" and not core.removed
    a = core.update((0.2, 0.1), SeqState(11.9, 0.0, 0.0, 0.0), None, s)
    assert a.mode == "hold" and not core.removed  # the wait became active at t = 10
    core.update((0.2, 0.1), SeqState(12.0, 0.0, 0.0, 0.0), None, s)
    assert removed(core) == [(1, "waited")]


def test_goto_drives_to_its_place_until_the_navigator_reports_it_reached() -> None:
    core, batch = core_with(Step(kind="goto", place="door"), Step(kind="wait", seconds=1.0))
    s = OrderedBlocking()
    a = core.update((0.1, 0.0), SeqState(0.0, 0.0, 0.0, 0.0), batch, s)
    assert (a.mode, a.x, a.y) == ("nav", 4.0, 1.0) and a.nav_id is not None
    other = NavEvent(0.1, a.nav_id + 99, "reached", 0, "within")
    a2 = core.update((0.1, 0.0), SeqState(0.1, 1.0, 0.0, 0.0, nav=(other,)), None, s)
    assert not core.removed and a2.nav_id == a.nav_id  # another plan's report changes nothing
    said = NavEvent(0.2, a.nav_id, "reached", 0, "within")
    a3 = core.update((0.1, 0.0), SeqState(0.2, 3.9, 1.0, 0.0, nav=(said,)), None, s)
    assert removed(core) == [(0, "within")] and a3.mode == "hold"


def test_seek_holds_when_the_field_reads_at_least_s() -> None:
    core, batch = core_with(Step(kind="seek", strength=0.6))
    s = OrderedBlocking()
    a = core.update((0.1, 0.0), SeqState(0.0, 1.0, 1.0, 0.0, strength=0.0), batch, s)
    assert a.mode == "nav" and not core.removed  # exploring: drive to a sweep waypoint
    core.update((0.1, 0.0), SeqState(0.1, 1.0, 1.1, 0.0, strength=0.59), None, s)
    assert not core.removed
    core.update((0.1, 0.0), SeqState(0.2, 1.0, 1.2, 0.0, strength=0.6), None, s)
    assert removed(core) == [(0, "strength")]


def test_seek_takes_the_default_strength_when_the_step_gives_none() -> None:
    cfg = SeqConfig(seek=SeekConfig(strength=0.4))
    core, batch = core_with(Step(kind="seek"), config=cfg)
    core.update((0.1, 0.0), SeqState(0.0, 1.0, 1.0, 0.0, strength=0.39), batch, OrderedBlocking())
    assert not core.removed
    core.update((0.1, 0.0), SeqState(0.1, 1.0, 1.0, 0.0, strength=0.41), None, OrderedBlocking())
    assert removed(core) == [(0, "strength")]


# --- the seek search on a synthetic field, with a point robot ---------------------


def cone_field(points: list[tuple[float, float, float]], falloff: float = 0.5):  # type: ignore[no-untyped-def]
    """The §5.4 reading as a plain function (strength of the nearest point, falling off)."""

    def read(x: float, y: float) -> float:
        d, s = min((math.hypot(x - px, y - py), ps) for px, py, ps in points)
        return max(0.0, s - falloff * d)

    return read


def drive(search: FieldSearch, read, start, until, limit=1500.0):  # type: ignore[no-untyped-def]
    """A unicycle at 0.2 m/s turning at most 1 rad/s towards the search's target, with
    acceleration limits, fed only readings; returns (t, x, y, reading) when ``until``
    holds, or None."""
    x, y, th = start
    t, dt, v = 0.0, 0.1, 0.0
    while t < limit:
        r = read(x, y)
        if until(r):
            return t, x, y, r
        search.update(t, x, y, th, r)
        if search.target is None:
            return None
        tx, ty = search.target
        e = (math.atan2(ty - y, tx - x) - th + math.pi) % (2 * math.pi) - math.pi
        th += max(-1.0, min(1.0, 1.5 * e)) * dt
        want = 0.2 * math.cos(e) if abs(e) < 1.0 else 0.0
        v = min(want, v + 0.03) if want > v else max(want, v - 0.03)
        x, y, t = x + v * math.cos(th) * dt, y + v * math.sin(th) * dt, t + dt
    return None


def test_the_sweep_covers_the_bounds_lane_by_lane_from_the_nearer_side() -> None:
    wps = sweep_waypoints(BOUNDS, 0.5, 1.5, (4.4, 0.6))
    xs = sorted({x for x, _ in wps})
    assert xs[0] == 0.5 and xs[-1] == 4.5 and max(np.diff(xs)) <= 1.5
    assert wps[0] == (4.5, 0.5) and wps[1] == (4.5, 5.5)  # nearest lane, nearer end first
    assert all(
        abs(a[0] - b[0]) < 1e-9 or abs(a[1] - b[1]) < 1e-9
        for a, b in zip(wps, wps[1:], strict=False)
    )


@pytest.mark.parametrize("seed", range(6))
def test_the_search_finds_the_strongest_of_several_basins_from_readings_alone(seed) -> None:
    rng = np.random.default_rng(seed)
    peaks = [(*rng.uniform((0.5, 0.5), (4.5, 5.5)), s) for s in (0.6, 0.8, 1.0)]
    start = (*rng.uniform((0.5, 0.5), (4.5, 5.5)), rng.uniform(-3, 3))
    search = FieldSearch(config=SeekConfig(), bounds=BOUNDS, start=start[:2])
    found = drive(search, cone_field(peaks), start, until=lambda r: r >= 0.9)
    assert found is not None, (peaks, start, search.peaks)
    _, x, y, _ = found
    assert math.hypot(x - peaks[2][0], y - peaks[2][1]) <= 0.2 + 1e-6
    # the weaker basins it climbed are remembered at their tops
    for p in search.peaks:
        top = min(peaks[:2], key=lambda q: math.hypot(q[0] - p.x, q[1] - p.y))
        assert p.value <= top[2] + 1e-9


def test_a_search_that_never_reads_s_is_exhausted_after_the_sweep() -> None:
    search = FieldSearch(config=SeekConfig(), bounds=BOUNDS, start=(1.0, 1.0))
    read = cone_field([(2.5, 3.0, 0.5)])
    assert drive(search, read, (1.0, 1.0, 0.0), until=lambda r: r >= 0.9) is None
    assert search.exhausted and search.target is None
    (peak,) = search.peaks
    assert math.hypot(peak.x - 2.5, peak.y - 3.0) < 0.1 and peak.value > 0.45
    assert search.best[2] == pytest.approx(peak.value)


# --- the field --------------------------------------------------------------------


def test_the_planet_field_has_one_strongest_point_and_reads_as_the_detector() -> None:
    sc = load_scenario("planet")
    spec = scenario_field(sc)
    assert spec.names == ("field-1", "field-2", "field-3")
    assert [p.strength for p in spec.points] == [0.6, 0.8, 1.0] and spec.falloff == 0.5
    name, best = spec.strongest()  # type: ignore[misc]
    assert name == "field-3" and (best.x, best.y) == sc.world.places["field-3"]
    detector = FieldRadic(
        geometry=WheelGeometry(), start_pose=(2.0, 4.0, 0.0), points=spec.points, falloff=0.5
    )
    assert spec.strength_at(2.0, 4.0) == pytest.approx(detector.read(0.0).strength)
    assert spec.strength_at(3.4, 5.3) == 1.0 and spec.strength_at(0.8, 0.8) == 0.0


def test_a_bad_field_file_names_the_file_and_the_field(tmp_path: Path) -> None:
    f = tmp_path / "f.toml"
    f.write_text("[strength]\nfield-9 = 1.0\n")
    with pytest.raises(FieldFileError, match=r"f.toml: field 'strength.field-9'"):
        load_field({"field-1": (0.0, 0.0)}, path=f)
    f.write_text("falloff = -1\n")
    with pytest.raises(FieldFileError, match="field 'falloff'"):
        load_field({"field-1": (0.0, 0.0)}, path=f)
    # no field file: every field-* place at strength 1
    spec = load_field({"field-1": (0.0, 0.0), "door": (1.0, 1.0)})
    assert spec.points == (FieldPoint(0.0, 0.0, 1.0),)
    assert field_strength(spec.points, 0.5, 1.0, 0.0) == 0.5


# --- the steps' lifecycle ----------------------------------------------------------


def radic(**kw):  # type: ignore[no-untyped-def]
    return SequencerRadic(
        nav_config=NavConfig(),
        geometry=WheelGeometry(),
        start_pose=(1.0, 1.0, 0.0),
        bounds=BOUNDS,
        places=PLACES,
        field_points=(FieldPoint(3.0, 3.0, 1.0),),
        **kw,
    )


def kinds(events):  # type: ignore[no-untyped-def]
    return [(e.plan_id, e.kind, e.index) for e in events]


def test_each_accepted_message_ends_in_exactly_one_terminal_event() -> None:
    r = radic()
    assert r.submit_steps(t=0.0, plan_id=1, steps=[Step(kind="wait", seconds=5.0)]) == []
    # replaced before it started: superseded at once
    assert kinds(r.submit_steps(t=0.0, plan_id=2, steps=[Step(kind="wait", seconds=5.0)])) == [
        (1, "superseded", None)
    ]
    _, _, ev = r.on_reactive(t=0.0, v=0.2, w=0.0)
    assert ev == [] and r.status()["plan_id"] == 2 and r.status()["active"] == 0
    r.submit_steps(t=0.1, plan_id=3, steps=[Step(kind="face", heading=0.0)], append=True)
    ev = r.submit_steps(
        t=0.1, plan_id=4, steps=[Step(kind="wait", seconds=1.0)]
    )  # replaces 2 and 3
    assert kinds(ev) == [(3, "superseded", None)]  # 3 was still waiting: at once
    _, _, ev = r.on_reactive(t=0.2, v=0.2, w=0.0)
    assert kinds(ev) == [(2, "superseded", None)]  # 2 was under way: when 4 is applied
    _, _, ev = r.on_reactive(t=1.2, v=0.2, w=0.0)
    assert kinds(ev) == [(4, "reached", 0), (4, "done", None)]
    assert ev[0].reason == "waited 1 s" and (ev[0].x, ev[0].y) == (1.0, 1.0)
    bad = r.submit_steps(t=1.4, plan_id=5, steps=[Step(kind="goto", place="nowhere")])
    assert kinds(bad) == [(5, "rejected", None)] and "steps[0]" in bad[0].reason
    r.submit_steps(t=1.5, plan_id=6, steps=[Step(kind="wait", seconds=9.0)])
    r.on_reactive(t=1.6, v=0.2, w=0.0)
    assert kinds(r.submit_steps(t=1.7, plan_id=7, steps=[])) == [(6, "cancelled", None)]
    v, w, ev = r.on_reactive(t=1.8, v=0.2, w=0.1)
    assert (v, w, ev) == (0.2, 0.1, [])  # nothing left: pass-through
    assert r.status() == {"plan_id": 7, "active": None, "remaining": 0, "reached": 0, "skipped": 0}
    # no steps appended: a sequencer's end-of-input marker, acknowledged at once
    assert kinds(r.submit_steps(t=2.0, plan_id=8, steps=[], append=True)) == [(8, "done", None)]


def test_appended_messages_keep_their_ids_and_run_in_order() -> None:
    r = radic()
    r.submit_steps(t=0.0, plan_id=1, steps=[Step(kind="wait", seconds=1.0)])
    r.submit_steps(t=0.0, plan_id=2, steps=[Step(kind="wait", seconds=1.0)], append=True)
    r.on_reactive(t=0.0, v=0.0, w=0.0)
    r.on_reactive(t=0.1, v=0.0, w=0.0)  # the second is applied one update later
    assert r.status()["remaining"] == 2
    _, _, ev = r.on_reactive(t=1.0, v=0.0, w=0.0)
    assert kinds(ev) == [(1, "reached", 0), (1, "done", None)]
    _, _, ev = r.on_reactive(t=2.0, v=0.0, w=0.0)
    assert kinds(ev) == [(2, "reached", 0), (2, "done", None)]


def test_turn_and_hold_commands_let_a_reactive_layer_that_backs_away_through() -> None:
    r = radic()
    r.submit_steps(
        t=0.0,
        plan_id=1,
        steps=[Step(kind="face", heading=math.pi / 2), Step(kind="wait", seconds=9.0)],
    )
    v, w, _ = r.on_reactive(t=0.0, v=0.2, w=-0.3)
    assert v == 0.0 and w == pytest.approx(r.nav.config.max_turn_rate)  # 1.5 * pi/2 > 1 rad/s
    assert r.on_reactive(t=0.1, v=-0.1, w=0.4)[:2] == (-0.1, 0.4)  # backing off: passes
    r.submit_steps(t=0.2, plan_id=2, steps=[Step(kind="wait", seconds=9.0)])
    r.on_reactive(t=0.2, v=0.2, w=0.0)
    assert r.on_reactive(t=0.3, v=0.2, w=0.5)[:2] == (0.0, 0.0)


def test_a_goto_runs_the_navigation_radic_towards_its_place() -> None:
    r = radic()
    r.on_encoders(0.0, 0, 0)
    r.submit_steps(
        t=0.0, plan_id=1, steps=[Step(kind="goto", place="door")]
    )  # (4, 1): straight ahead
    v, w, _ = r.on_reactive(t=0.1, v=0.2, w=0.0)
    assert v > 0.0 and abs(w) < 1e-6
    assert r.nav.status()["remaining"] == 1  # the navigator holds the one-point plan


# --- the node ---------------------------------------------------------------------


def planet_node() -> SequencerNode:
    return SequencerNode(**configure(build_parser().parse_args(["--scenario", "planet"])))


def test_the_node_takes_the_scenario_s_places_field_and_bounds() -> None:
    node = planet_node()
    assert node.radic.bounds == (0.0, 0.0, 5.0, 6.0)
    assert node.radic.field is not None and "field-3" in node.radic.places
    assert node.radic.nav.config.avoid_past is False  # the planet task's avoid-past is off here
    spec = spec_from_args(build_parser().parse_args(["--scenario", "planet"]))
    assert spec.name == "radic"  # RADIC, with another adapter
    assert keys.sequencer_steps("r1") in spec.reads() and keys.cmd_vel("r1") in spec.writes()


def test_the_node_answers_each_command_and_reports_steps() -> None:
    node = planet_node()
    node.on_encoders(Encoders(t=0.0, left=0, right=0))
    out = node.on_steps(Steps(t=0.0, plan_id=1, steps=(Step(kind="wait", seconds=0.5),)))
    assert [type(m).__name__ for _, m in out] == ["RadicStatus"]
    cmds = []
    for i in range(10):
        out = node.on_reactive(CmdVel(t=0.1 * i, v=0.2, w=0.0))
        cmds += [m for k, m in out if k == node.k_cmd]
        events = [m for _, m in out if isinstance(m, RadicEvent)]
        if events:
            break
    assert len(cmds) == i + 1  # one command out per command in
    assert all(c.v == 0.0 for c in cmds[:-1]) and cmds[-1].v == 0.2  # held, then passed
    assert cmds[-1].t == pytest.approx(0.5)  # the wait became active at t = 0
    assert [(e.kind, e.index) for e in events] == [("reached", 0), ("done", None)]
    assert any(isinstance(m, RadicStatus) for _, m in out)
    bad = node.on_steps(Steps(t=0.0, plan_id=2, steps=(Step(kind="fly"),)))
    (ev,) = [m for _, m in bad if isinstance(m, RadicEvent)]
    assert ev.kind == "rejected" and "steps[0].kind" in ev.reason
    ((k, ev),) = node.on_bad_steps(node.k_events, NotMsgpack("Steps", "not msgpack"))
    assert ev.plan_id == -1 and "malformed" in ev.reason


def test_the_node_stops_the_base_when_the_reactive_layer_falls_silent() -> None:
    node = planet_node()
    node.on_reactive(CmdVel(t=0.0, v=0.2, w=0.0))
    out = node.on_encoders(Encoders(t=0.3, left=0, right=0))
    assert not [m for k, m in out if k == node.k_cmd]
    out = node.on_encoders(Encoders(t=0.9, left=0, right=0))
    assert [(m.v, m.w) for k, m in out if k == node.k_cmd] == [(0.0, 0.0)]


# --- closed loop: the planet task without processes --------------------------------


def test_seek_finds_the_planet_s_strongest_transmission_in_closed_loop() -> None:
    """The simulator and reactive cores feed the sequencer RADIC, as the nodes would over
    the bus; seek alone, from the start pose, must find field-3 (the strongest, and the
    farthest from the start) by sweeping the room and climbing the basins it meets."""
    sc = load_scenario("planet")
    sim = Simulation(scenario=sc)
    spec = sc.robots[0]
    node = SequencerNode(**configure(build_parser().parse_args(["--scenario", "planet"])))
    rad = node.radic
    reactive = ReactiveLayer(rng=np.random.default_rng(3))
    rad.submit_steps(t=0.0, plan_id=1, steps=[Step(kind="seek")])
    events: list[NavEvent] = []
    truth, contacts = (0.0, 0.0), 0
    while sim.t < 500.0 and not any(e.kind == "done" for e in events):
        for o in sim.step():
            if o.kind == "encoders":
                rad.on_encoders(o.t, o.data["left"], o.data["right"])
            elif o.kind == "truth":
                truth, contacts = (o.data["x"], o.data["y"]), o.data["collisions"]
            elif o.kind in ("sonar", "scan"):
                msg = Sonar(t=o.t, **o.data) if o.kind == "sonar" else Scan(t=o.t, **o.data)
                rv, rw = reactive.step(msg)
                if isinstance(msg, Scan):
                    pts = scan_points(msg.ranges, msg.angle_min, msg.angle_increment, msg.range_max)
                    fov = (msg.angle_min, msg.angle_min + msg.angle_increment * 180)
                    rad.on_ranges(o.t, "laser", pts, fov)
                else:
                    rad.on_ranges(o.t, "sonar", sonar_points(msg.angles, msg.ranges, msg.fov, 5.0))
                v, w, ev = rad.on_reactive(t=o.t, v=rv, w=rw)
                events += ev
                sim.command(spec.id, v, w)
    assert [(e.kind, e.index) for e in events if e.kind != "stalled"] == [
        ("reached", 0),
        ("done", None),
    ], events
    assert contacts == 0
    field3 = sc.world.places["field-3"]
    # s = 0.9 holds within 0.2 m of field-3 (strength 1, falloff 0.5 /m) by dead reckoning
    assert math.dist(truth, field3) < 0.3, truth
    assert scenario_field(sc).strength_at(*truth) > 0.85


def test_the_sequencer_radic_leaves_the_sonar_undecoded_while_the_laser_is_fresh():
    node = planet_node()
    sonar_in = next(i for i in node_spec(node).inputs if i.key == keys.sonar(node.robot))
    assert sonar_in.wanted is not None and sonar_in.wanted()  # no laser yet
    scan = Scan(
        t=1.0,
        angle_min=-0.5,
        angle_increment=0.5,
        range_min=0.02,
        range_max=8.0,
        ranges=(4.0, 4.0, 4.0),
    )
    node.on_encoders(Encoders(t=1.0, left=0, right=0))
    node.on_scan(scan)
    assert not sonar_in.wanted()
    node.on_encoders(Encoders(t=1.0 + node.radic.nav.config.guard_max_age + 0.05, left=0, right=0))
    assert sonar_in.wanted()
