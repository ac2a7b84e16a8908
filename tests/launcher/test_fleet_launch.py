"""The launcher's fleet and subsets (``--robots N``, ``--only``), without starting processes."""

from __future__ import annotations

import pytest

import run_all
from launcher.description import LaunchError
from launcher.run import Launcher
from protocol.messages import RadicEvent, Truth


def launcher(*argv: str) -> Launcher:
    opts, scenario = run_all.resolve(run_all.parse_args(list(argv)))
    return Launcher(opts=opts, scenario=scenario)


def robot_of(argv: list[str]) -> str:
    return argv[argv.index("--robot") + 1]


def test_a_fleet_runs_one_simulator_and_each_robot_scoped_component_per_robot() -> None:
    la = launcher("--mode", "hybrid", "--scenario", "office", "--robots", "3")
    assert la.robots == ["r1", "r2", "r3"] and la.fleet
    labels = [c.label for c in la.children]
    assert labels.count("sim") == 1
    for name in ("reactive", "planner", "radic"):
        assert [lb for lb in labels if lb.startswith(name)] == [f"{name}@r{i}" for i in (1, 2, 3)]
    for child in la.children:
        # every process loads the same replicated scenario, and serves its own robot
        assert "robots=3" in child.argv or child.comp.name == "reactive"
        assert robot_of(child.argv) == (child.robot or "r1")
    # each robot gets its own goal; the referees know each robot's point
    assert len({la.referees[r].points for r in la.robots}) == 3


def test_one_robot_runs_as_before() -> None:
    la = launcher("--mode", "hybrid", "--scenario", "office")
    assert la.robots == ["r1"] and not la.fleet
    assert [c.label for c in la.children] == ["sim", "reactive", "planner", "radic"]


def test_robots_flag_errors() -> None:
    with pytest.raises(LaunchError, match="1..64"):
        launcher("--robots", "0")
    with pytest.raises(LaunchError, match="give one of them"):
        launcher("--robots", "2", "--set", "robots=3")
    with pytest.raises(LaunchError, match="room for only"):
        launcher("--mode", "hybrid", "--scenario", "office", "--robots", "9")
    with pytest.raises(LaunchError, match="--secure runs one robot"):
        launcher("--scenario", "tangent", "--robots", "2", "--secure")


def test_only_starts_a_subset_and_waits_for_the_rest() -> None:
    la = launcher("--mode", "hybrid", "--only", "sim,reactive")
    assert [c.label for c in la.children] == ["sim", "reactive"]
    assert la.elsewhere == [("planner", "r1"), ("radic", "r1")]
    fleet = launcher("--scenario", "tangent", "--robots", "2", "--only", "radic")
    assert [c.label for c in fleet.children] == ["radic@r1", "radic@r2"]
    assert ("sim", "r1") in fleet.elsewhere and ("planner", "r2") in fleet.elsewhere


def test_only_errors_name_the_component() -> None:
    with pytest.raises(LaunchError, match="--only nav: no component named 'nav'"):
        launcher("--mode", "hybrid", "--only", "sim,nav")
    with pytest.raises(LaunchError, match="--only: expected one or more"):
        launcher("--only", " , ")
    with pytest.raises(LaunchError, match="not with --only"):
        launcher("--only", "sim", "--secure")


def _arrive(la: Launcher, robot: str, contacts: int = 0) -> None:
    prog = la.referees[robot]
    x, y = prog.points[-1]
    for t, px in ((0.0, x - 1.0), (1.0, x - 0.5), (2.0, x)):
        prog.on_truth(Truth(t=t, x=px, y=y, theta=0.0, collisions=contacts))
    prog.own(1)
    prog.on_event(RadicEvent(t=2.0, plan_id=1, kind="reached", index=0))
    prog.on_event(RadicEvent(t=2.0, plan_id=1, kind="done"))


def test_the_fleet_summary_is_ok_only_when_every_robot_is() -> None:
    la = launcher("--mode", "radic-only", "--scenario", "office", "--robots", "2")
    _arrive(la, "r1")
    assert not la.done
    _arrive(la, "r2", contacts=1)
    assert la.done
    s = la.summary()
    assert set(s["robots"]) == {"r1", "r2"}
    assert s["robots"]["r1"]["ok"] and not s["robots"]["r2"]["ok"]
    assert not s["ok"] and s["contacts"] == 1 and s["reached"] == 2 and s["total"] == 2
    assert s["distance_m"] == pytest.approx(2.0)


def test_a_one_robot_summary_has_the_robots_map_too() -> None:
    la = launcher("--mode", "radic-only", "--scenario", "office")
    _arrive(la, "r1")
    s = la.summary()
    assert s["ok"] and list(s["robots"]) == ["r1"] and s["robots"]["r1"]["ok"]
