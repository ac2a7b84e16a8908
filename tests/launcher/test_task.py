"""The launcher hands each task form over as its launch description says, over the wire."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from launcher.description import LaunchError, builtin_modes, load_mode
from launcher.run import Launcher, task_message
from protocol.messages import Goal, Plan
from sim.scenario import TaskSpec, load_scenario, scenario_path

OFFICE = load_scenario("office")  # a named goal with a place in world.places
SQUARE = load_scenario("square")  # a points task


def with_task(scenario, **task):  # type: ignore[no-untyped-def]
    return replace(scenario, task=replace(scenario.task, **task))


def test_every_mode_has_a_form_for_both_task_kinds_and_no_fixed_placeholder() -> None:
    for mode, path in builtin_modes().items():
        launch = load_mode(mode)
        assert launch.name == mode
        assert "{fixed}" not in path.read_text()
        assert launch.task.points in ("goal", "plan", "none")
        assert launch.task.goal in ("goal", "plan", "none")


def test_hybrid_sends_both_forms_as_a_goal_for_any_planner() -> None:
    hybrid = load_mode("hybrid")
    leaf, msg = task_message(hybrid, SQUARE, 2.0)  # type: ignore[misc]
    assert leaf == "goal" and isinstance(msg, Goal)
    assert msg.points == tuple(SQUARE.task.points) and msg.speed == SQUARE.task.speed
    assert msg.t == 2.0 and msg.place is None
    leaf, msg = task_message(hybrid, OFFICE, 0.0)  # type: ignore[misc]
    assert leaf == "goal" and isinstance(msg, Goal) and msg.place == OFFICE.task.goal
    xy = with_task(OFFICE, goal=(1.0, 2.0))
    leaf, msg = task_message(hybrid, xy, 0.0)  # type: ignore[misc]
    assert isinstance(msg, Goal) and (msg.x, msg.y) == (1.0, 2.0) and msg.place is None


def test_radic_only_turns_a_named_goal_into_a_one_point_plan() -> None:
    launch = load_mode("radic-only")
    leaf, msg = task_message(launch, OFFICE, 0.0)  # type: ignore[misc]
    assert leaf == "plan" and isinstance(msg, Plan)
    assert msg.points == (OFFICE.world.places[OFFICE.task.goal],)
    leaf, msg = task_message(launch, SQUARE, 0.0)  # type: ignore[misc]
    assert leaf == "plan" and isinstance(msg, Plan) and msg.points == tuple(SQUARE.task.points)


def test_baseline_takes_points_as_a_plan_and_a_goal_as_a_goal() -> None:
    launch = load_mode("baseline")
    assert task_message(launch, SQUARE, 0.0)[0] == "plan"  # type: ignore[index]
    assert task_message(launch, OFFICE, 0.0)[0] == "goal"  # type: ignore[index]


def test_reactive_sends_nothing_and_the_referee_judges_truth() -> None:
    launch = load_mode("reactive")
    assert task_message(launch, SQUARE, 0.0) is None
    assert task_message(launch, OFFICE, 0.0) is None
    assert launch.referee.judge == "truth" and launch.referee.wander


def test_an_unknown_place_is_a_clear_error_before_anything_starts() -> None:
    bad = with_task(OFFICE, goal="nowhere")
    with pytest.raises(LaunchError, match="task.goal.*nowhere"):
        task_message(load_mode("radic-only"), bad, 0.0)


def test_the_referee_follows_the_launch_data() -> None:
    from run_all import parse_args, resolve

    def progress(mode: str, scenario: str):  # type: ignore[no-untyped-def]
        opts, sc = resolve(parse_args(["--mode", mode, "--scenario", scenario]))
        return Launcher(opts=opts, scenario=sc).progress

    assert progress("baseline", "square").epsilon == 0.4  # its own goal_size
    assert progress("radic-only", "square").epsilon == SQUARE.task.epsilon
    reactive = progress("reactive", "office")
    assert reactive.by_truth and reactive.points == (OFFICE.world.places[OFFICE.task.goal],)
    hybrid = progress("hybrid", "office")
    assert not hybrid.by_truth and hybrid.has_goal


def test_task_spec_is_unchanged_by_the_launcher() -> None:
    assert isinstance(SQUARE.task, TaskSpec) and SQUARE.task.points


def test_a_scenario_file_reaches_the_children_as_an_absolute_path(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The children run in the repo root: a file named relative to the caller's directory
    must not be looked up there (the simulator exited with "no such scenario file")."""
    from run_all import parse_args, resolve

    (tmp_path / "w").mkdir()
    (tmp_path / "w" / "mine.toml").write_bytes(scenario_path("square").read_bytes())
    monkeypatch.chdir(tmp_path)
    opts, _ = resolve(parse_args(["--mode", "radic-only", "--scenario", "w/mine.toml"]))
    assert opts.scenario_name == str(tmp_path / "w" / "mine.toml")
    opts, _ = resolve(parse_args(["--mode", "radic-only", "--scenario", "square"]))
    assert opts.scenario_name == "square"
