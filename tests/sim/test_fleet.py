"""A fleet from one robot (sim.fleet) and robots with tasks of their own (sim.scenario)."""

from __future__ import annotations

import itertools
import math

import pytest

from sim.fleet import FleetError, fleet_ids, replicate
from sim.scenario import ScenarioError, _circle_polygon_overlap, load_scenario


def test_ids_count_on_from_the_first_robots_number() -> None:
    assert fleet_ids("r1", 3) == ["r1", "r2", "r3"]
    assert fleet_ids("bot7", 2) == ["bot7", "bot8"]
    assert fleet_ids("alpha", 3) == ["alpha", "alpha-2", "alpha-3"]


@pytest.mark.parametrize(("name", "n"), [("office", 4), ("planet", 5), ("tangent", 3)])
def test_replicas_stand_apart_clear_of_obstacles_with_shifted_tasks(name: str, n: int) -> None:
    base = load_scenario(name)
    fleet = load_scenario(name, {"robots": str(n)})
    assert [r.id for r in fleet.robots] == fleet_ids(base.robots[0].id, n)
    assert fleet.robots[0] == base.robots[0]
    first = base.robots[0]
    for a, b in itertools.combinations(fleet.robots, 2):
        assert math.dist(a.start[:2], b.start[:2]) >= 1.5 - 1e-9
    for r in fleet.robots[1:]:
        assert r.start[2] == first.start[2] and r.sensors == first.sensors
        dx, dy = r.start[0] - first.start[0], r.start[1] - first.start[1]
        for o in fleet.world.obstacles:
            assert not _circle_polygon_overlap(r.start[:2], r.params.radius, o.polygon)
        task = fleet.task_for(r.id)
        if base.task.goal is not None:
            g = base.task.goal
            gx, gy = fleet.world.places[g] if isinstance(g, str) else g
            assert task.goal == pytest.approx((gx + dx, gy + dy)) and task.points is None
        elif base.task.points:
            want = [c for x, y in base.task.points for c in (x + dx, y + dy)]
            got = [c for p in task.points or () for c in p]
            assert got == pytest.approx(want) and task.goal is None
        else:  # nothing to go to: nothing to shift
            assert task == base.task
        assert task.speed == base.task.speed and task.epsilon == base.task.epsilon


def test_one_robot_is_the_scenario_unchanged() -> None:
    assert load_scenario("square", {"robots": "1"}) == load_scenario("square")


def test_a_fleet_that_does_not_fit_names_the_override() -> None:
    with pytest.raises(ScenarioError, match=r"--set robots.*room for only 4 robots"):
        load_scenario("office", {"robots": "5"})
    with pytest.raises(ScenarioError, match=r"--set robots"):
        load_scenario("office", {"robots": "many"})


def test_replicating_a_scenario_of_several_robots_is_refused() -> None:
    two = load_scenario("tangent", {"robots": "2"})
    with pytest.raises(FleetError, match="has 2 robots already"):
        replicate(two, 3)
    with pytest.raises(FleetError, match="1 to 64"):
        replicate(two, 0)


def _with_robots(robots: str) -> str:
    return f"""
[world]
bounds = [0.0, 0.0, 6.0, 4.0]
[world.places]
door = [5.0, 2.0]
{robots}
[task]
goal = "door"
"""


def test_a_robot_may_have_its_own_goal_or_points(tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "own.toml"
    path.write_text(
        _with_robots(
            """
[[robots]]
id = "a"
start = [1.0, 1.0, 0.0]
[[robots]]
id = "b"
start = [1.0, 3.0, 0.0]
goal = [5.0, 3.0]
[[robots]]
id = "c"
start = [3.0, 3.0, 0.0]
points = [[4.0, 3.0], [4.0, 1.0]]
"""
        )
    )
    sc = load_scenario(path)
    assert sc.task_for("a").goal == "door"
    assert sc.task_for("b").goal == (5.0, 3.0) and sc.task_for("b").points is None
    assert sc.task_for("c").points == ((4.0, 3.0), (4.0, 1.0)) and sc.task_for("c").goal is None
    assert type(sc).from_dict(sc.to_dict(), sc.path) == sc


@pytest.mark.parametrize(
    ("extra", "field"),
    [
        ('goal = "nowhere"', "robots[0].goal"),
        ("goal = [9.0, 1.0]", "robots[0].goal"),
        ("points = [[1.0]]", "robots[0].points[0]"),
        ('goal = "door"\npoints = [[4.0, 3.0]]', "robots[0]"),
    ],
)
def test_a_robots_bad_task_names_the_field(tmp_path, extra: str, field: str) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "bad.toml"
    path.write_text(_with_robots(f'[[robots]]\nid = "a"\nstart = [1.0, 1.0, 0.0]\n{extra}\n'))
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert err.value.field == field
