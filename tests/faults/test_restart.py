"""A restart loses nothing: ``kill -9`` of each component in turn, at seeded random sim
times, during hybrid office with ``--restart all``; the mission completes with every point
reached once and in order."""

from __future__ import annotations

from pathlib import Path

import pytest

from experiments.faults import kill_each_in_turn

pytestmark = pytest.mark.skipif(
    not Path("/proc/self/stat").exists(), reason="reads the process table from /proc"
)


def test_kill_9_of_each_component_in_turn_loses_no_point(tmp_path: Path) -> None:
    out = kill_each_in_turn(tmp_path, seed=1, rtf=3.0)
    log, summary = out.pop("log"), out["summary"]
    print(f"\nkills: {out['kills']}\nsummary: {summary}")
    assert out["injected"] == 4 and {k["component"] for k in out["kills"]} == {
        "sim",
        "reactive",
        "planner",
        "radic",
    }
    assert out["exit"] == 0 and summary["ok"], (summary, log[-5000:])
    assert summary["reached"] == summary["total"] > 0 and summary["skipped"] == 0
    assert out["points_lost"] == 0, summary
    assert out["reached_once_in_order"], out["reached_indices"]
    # in truth too, within twice the referee's epsilon (see experiments.faults._lost)
    assert out["truth_missed_2eps"] == 0, (out["truth_missed"], summary)
