"""Every mode works with both task forms, a list of points and a named goal: the launcher
hands each over as the mode's launch file says, and the summary is honest about it."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.e2e.test_system import run_all

GOAL_ROOM = str(Path(__file__).resolve().parent / "fixtures" / "goal_room.toml")


@pytest.mark.parametrize("mode", ["hybrid", "radic-only", "baseline"])
def test_a_navigation_mode_reaches_a_named_goal(mode: str) -> None:
    summary = run_all("--mode", mode, "--scenario", GOAL_ROOM)
    assert summary["ok"], summary
    assert summary["reached"] >= 1 and summary["contacts"] == 0
    # the goal's point is passed in truth (within the navigator's own tolerance)
    assert summary["end_error_m"] <= summary["truth_epsilon_m"] + 0.05, summary


def test_hybrid_mode_follows_a_list_of_points_sent_as_a_goal() -> None:
    """The points form in hybrid mode: the launcher sends them on the goal key and the
    planner serves them. (radic-only and baseline with points: tests/e2e/test_system.py,
    tests/components/baseline/test_baseline_process.py.)"""
    summary = run_all("--mode", "hybrid", "--scenario", "square", "--set", "time_limit=120")
    assert summary["ok"], summary
    assert summary["reached"] == summary["total"] == 4


def test_reactive_mode_is_judged_on_the_goal_in_truth_and_not_ok_when_it_misses_it() -> None:
    summary = run_all("--mode", "reactive", "--scenario", GOAL_ROOM, "--time-limit", "20")
    # no navigator: one point (the place) judged from ground truth; wandering seldom hits it
    assert summary["total"] == 1
    assert summary["ok"] is (summary["truth_reached"] == 1)
