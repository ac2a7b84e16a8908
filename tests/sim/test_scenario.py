"""Scenario files: every shipped one loads; malformed ones name the file and the field."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from sim.robot import OdometryError, RobotParams
from sim.scenario import (
    Scenario,
    ScenarioError,
    _circle_polygon_overlap,
    list_scenarios,
    load_scenario,
    parse_set_args,
)

SHIPPED = ["s-shape", "square", "triangle", "tangent", "obstruct", "planet", "office", "crossing"]


def test_every_paper_world_is_shipped():
    assert set(SHIPPED) <= set(list_scenarios())


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_scenario_loads_and_round_trips(name):
    sc = load_scenario(name)
    assert sc.name == name and Path(sc.path).name == f"{name}.toml"
    assert sc.robots and sc.robots[0].id == "r1"
    assert Scenario.from_dict(sc.to_dict(), sc.path) == sc
    assert sc.task.time_limit > 0 and sc.task.speed > 0
    # Every named place and plan point leaves room for the robot's body.
    r = sc.robots[0].params.radius
    b = sc.world.bounds
    spots = list(sc.world.places.values()) + list(sc.task.points or [])
    door = [k for k in sc.world.places if k.startswith("door")]
    for p in spots:
        assert b[0] + r <= p[0] <= b[2] - r and b[1] + r <= p[1] <= b[3] - r
    for key, p in sc.world.places.items():
        if key in door:
            continue
        for o in sc.world.obstacles:
            assert not _circle_polygon_overlap(p, r, o.polygon), (name, key, o.name)


def test_geometric_trajectories_are_the_papers_points_in_metres():
    assert load_scenario("s-shape").task.points == ((0.5, 0.0), (2.0, 1.5), (3.0, 1.5))
    assert load_scenario("square").task.points == ((1.5, 0.0), (1.5, 1.5), (0.0, 1.5), (0.0, 0.0))
    assert load_scenario("triangle").task.points == ((3.0, 0.75), (0.0, 0.75), (0.0, 0.0))
    for name in ("s-shape", "square", "triangle"):
        sc = load_scenario(name)
        x0, y0, x1, y1 = sc.world.bounds
        assert (x1 - x0, y1 - y0) == (6.0, 6.0)
        assert sc.robots[0].start == (0.0, 0.0, 0.0)
        # Well inside: at least 1 m of floor around every point.
        for x, y in sc.task.points:
            assert x0 + 1.0 <= x <= x1 - 1.0 and y0 + 1.0 <= y <= y1 - 1.0


def _box(sc):
    (box,) = sc.world.obstacles
    xs = [p[0] for p in box.polygon]
    ys = [p[1] for p in box.polygon]
    return box, min(xs), max(xs), min(ys), max(ys)


def test_obstruct_and_tangent_match_section_5_3():
    ob = load_scenario("obstruct")
    tg = load_scenario("tangent")
    for sc in (ob, tg):
        box, x0, _, _, _ = _box(sc)
        assert box.known is False  # the planner does not know it
        assert x0 == pytest.approx(1.5)  # nearest edge 1.5 m ahead of the start
        assert sc.task.points == ((3.0, 0.0),)
    r = ob.robots[0].params.radius
    _, _, _, y0, y1 = _box(ob)
    assert (y0 + y1) / 2 == pytest.approx(0.0) and y0 < -r + 1e-9 and y1 > r - 1e-9
    _, _, _, ty0, ty1 = _box(tg)
    assert (ty0 + ty1) / 2 - (y0 + y1) / 2 == pytest.approx(0.26)  # shifted 26 cm
    assert ty0 == pytest.approx(0.0)  # its edge is tangent to the path line


def test_office_has_rooms_doors_wide_enough():
    sc = load_scenario("office")
    for key in ("kitchen", "lab", "door-1", "door-6", "corridor-west"):
        assert key in sc.world.places
    assert sc.task.goal == "kitchen"
    r = sc.robots[0].params.radius
    # Each door gap: a robot-sized circle fits with margin at the door's centre.
    for key, p in sc.world.places.items():
        if key.startswith("door"):
            clear = min(_distance_to_polygon(p, o.polygon) for o in sc.world.obstacles)
            assert clear >= 0.5 > r, key


def _distance_to_polygon(p, poly):
    best = math.inf
    for i in range(len(poly)):
        (ax, ay), (bx, by) = poly[i], poly[(i + 1) % len(poly)]
        dx, dy = bx - ax, by - ay
        t = max(0.0, min(1.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / (dx * dx + dy * dy)))
        best = min(best, math.hypot(ax + t * dx - p[0], ay + t * dy - p[1]))
    return best


def test_planet_is_a_5_by_6_room_with_rocks():
    sc = load_scenario("planet")
    x0, y0, x1, y1 = sc.world.bounds
    assert (x1 - x0, y1 - y0) == (5.0, 6.0)
    assert len(sc.world.obstacles) >= 3
    assert sc.task.points is None and sc.task.goal is None


def test_crossing_has_a_box_shuttling_across_the_path():
    sc = load_scenario("crossing")
    (cart,) = sc.world.dynamic
    assert cart.loop and cart.speed > 0
    xs = {p[0] for p in cart.waypoints}
    ys = [p[1] for p in cart.waypoints]
    assert len(xs) == 1 and 0.0 < xs.pop() < 3.0 and min(ys) < 0.0 < max(ys)


def test_overrides_parse_and_apply():
    sc = load_scenario(
        "square",
        {
            "speed": "0.05",
            "floating_points": "true",
            "odometry_error": "yes",
            "seed": "3",
            "goal_timeout": "30",
            "time_limit": "120",
            "laser": "off",
        },
    )
    assert sc.task.speed == 0.05 and sc.task.floating_points is True
    assert sc.task.goal_timeout == 30.0 and sc.task.time_limit == 120.0
    assert sc.seed == 3
    assert sc.robots[0].odometry_error == OdometryError(enabled=True)
    assert sc.robots[0].sensors.laser is False and sc.robots[0].sensors.sonar is True
    assert load_scenario("office", {"goal": "lab"}).task.goal == "lab"
    assert load_scenario("office", {"goal": "3.5, 4"}).task.goal == (3.5, 4.0)
    assert load_scenario("square", {"task.points": "1,0;1,1"}).task.points == (
        (1.0, 0.0),
        (1.0, 1.0),
    )
    assert load_scenario("square", {"goal_timeout": "none"}).task.goal_timeout is None
    assert parse_set_args(["speed=0.05", "seed = 2"]) == {"speed": "0.05", "seed": "2"}


@pytest.mark.parametrize(
    "key,value,match",
    [
        ("speed", "fast", "speed"),
        ("speed", "nan", "speed"),
        ("speed", "-1", "task.speed"),
        ("floating_points", "maybe", "floating_points"),
        ("seed", "1.5", "seed"),
        ("goal", "nowhere", "task.goal"),
        ("colour", "red", "colour"),
    ],
)
def test_bad_overrides_give_a_clear_error(key, value, match):
    with pytest.raises(ScenarioError, match=match) as info:
        load_scenario("office", {key: value})
    assert "office.toml" in str(info.value)


def test_set_args_without_equals_is_an_error():
    with pytest.raises(ScenarioError, match="key=value"):
        parse_set_args(["speed"])


GOOD = """
[world]
bounds = [0.0, 0.0, 5.0, 5.0]
[[world.obstacles]]
name = "b"
box = {center = [3.0, 3.0], size = [0.5, 0.5]}
[[robots]]
id = "r1"
start = [1.0, 1.0, 0.0]
[task]
points = [[4.0, 1.0]]
"""


@pytest.mark.parametrize(
    "old,new,field",
    [
        ("bounds = [0.0, 0.0, 5.0, 5.0]", "bounds = [0.0, 0.0, 5.0]", "world.bounds"),
        ("bounds = [0.0, 0.0, 5.0, 5.0]", "bounds = [5.0, 0.0, 0.0, 5.0]", "world.bounds"),
        ("size = [0.5, 0.5]", 'size = [0.5, "big"]', "world.obstacles[0].box.size[1]"),
        ("size = [0.5, 0.5]", "size = [0.5, -0.5]", "world.obstacles[0].box.size"),
        (
            "box = {center = [3.0, 3.0], size = [0.5, 0.5]}",
            "polygon = [[0, 0], [2, 2], [2, 0], [1, 1.5]]",
            "world.obstacles[0].polygon",
        ),
        ("start = [1.0, 1.0, 0.0]", "start = [1.0, 1.0]", "robots[0].start"),
        ("start = [1.0, 1.0, 0.0]", "start = [3.0, 3.1, 0.0]", "robots[0].start"),
        ("start = [1.0, 1.0, 0.0]", "start = [9.0, 1.0, 0.0]", "robots[0].start"),
        ('id = "r1"', 'id = "r/1"', "robots[0].id"),
        ('id = "r1"', 'id = "r1"\nparams = {radius = -0.2}', "robots[0].params"),
        ('id = "r1"', 'id = "r1"\nparams = {wheels = 3}', "robots[0].params"),
        ('id = "r1"', 'id = "r1"\nsensors = {sonar = "yes"}', "robots[0].sensors.sonar"),
        ('id = "r1"', 'id = "r1"\nodometry_error = {enabled = 1}', "robots[0].odometry_error"),
        ("points = [[4.0, 1.0]]", 'points = [[4.0, 1.0]]\nspeed = "slow"', "task.speed"),
        ("points = [[4.0, 1.0]]", "points = [[40.0, 1.0]]", "task.points[0]"),
        ("points = [[4.0, 1.0]]", 'goal = "mars"', "task.goal"),
        ("points = [[4.0, 1.0]]", "points = [[4.0, 1.0]]\nspeeed = 0.2", "task.speeed"),
        ('name = "b"', 'name = "b"\nknown = "no"', "world.obstacles[0].known"),
    ],
)
def test_malformed_files_name_the_file_and_the_field(tmp_path, old, new, field):
    assert old in GOOD
    path = tmp_path / "bad.toml"
    path.write_text(GOOD.replace(old, new))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.field == field
    assert str(path) in str(info.value) and field in str(info.value)


def test_the_good_file_loads(tmp_path):
    path = tmp_path / "good.toml"
    path.write_text(GOOD)
    sc = load_scenario(path)
    assert sc.name == "good" and sc.robots[0].params == RobotParams()


def test_not_toml_and_missing_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[world\nbounds = 1")
    with pytest.raises(ScenarioError, match="broken.toml.*TOML"):
        load_scenario(path)
    with pytest.raises(ScenarioError, match="no such scenario"):
        load_scenario("no-such-world")
    with pytest.raises(ScenarioError, match="robots"):
        path.write_text("[world]\nbounds = [0, 0, 1, 1]\n")
        load_scenario(path)


def test_non_utf8_file_is_a_scenario_error_naming_file_and_offset(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(GOOD.replace('name = "b"', 'name = "caf\xe9"').encode("latin-1"))
    offset = GOOD.index('name = "b"') + len('name = "caf')
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.field == "<file>"
    assert str(path) in str(info.value) and "UTF-8" in str(info.value)
    assert f"offset {offset}" in str(info.value) and "0xe9" in str(info.value)


def test_scenario_error_is_a_value_error():
    assert issubclass(ScenarioError, ValueError)
