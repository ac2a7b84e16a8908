"""Process tests: ``run_all.py --mode baseline`` runs sim + the CARMEN-style baseline over
zenoh (real router, real processes); runs are bounded by the scenarios' sim time limits."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT, free_port, stop_process

TIMEOUT = 180.0  # wall seconds; generous because the machine is shared
RTF = 3.0  # the baseline replans every 0.2 s of sim time: keep it able to keep up


def run_baseline(scenario: str, record: Path | None = None) -> dict:
    """Run sim + baseline on ``scenario``; return the ``--json`` summary.

    With ``record``, run_all also writes the run (events, truth trajectory) there.
    """
    extra = ["--record", str(record)] if record is not None else []
    proc = subprocess.Popen(
        [
            sys.executable,
            "run_all.py",
            "--mode",
            "baseline",
            "--scenario",
            scenario,
            "--rtf",
            str(RTF),
            "--port",
            str(free_port()),
            "--json",
            *extra,
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        out, err = proc.communicate(timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        stop_process(proc)
        pytest.fail(f"run_all --mode baseline --scenario {scenario} did not finish")
    lines = [ln for ln in out.splitlines() if ln.startswith("{")]
    assert lines, f"no JSON summary; stderr tail:\n{err[-2000:]}"
    assert "CARMEN-style baseline" in err and "CARMEN " not in err.replace("CARMEN-style", "")
    return json.loads(lines[-1])


def truth_at(trajectory: list, t: float) -> tuple[float, float]:
    """The recorded true (x, y) [m] at the first sample at or after sim time ``t`` [s]."""
    for ts, x, y, _ in trajectory:
        if ts >= t:
            return x, y
    return trajectory[-1][1], trajectory[-1][2]


def test_process_square_points_in_order(tmp_path: Path) -> None:
    record = tmp_path / "square.json"
    res = run_baseline("square", record)
    assert res["ok"] is True and res["mode"] == "baseline"
    assert (res["reached"], res["skipped"], res["total"]) == (4, 0, 4)
    assert res["contacts"] == 0
    assert res["cpu_percent"]["baseline"] > 0
    assert res["loc_error_m"] < 0.2
    # The order: the navigator's events for the plan, as run_all received them.
    run = json.loads(record.read_text())
    plan_id, points = run["plan"]["plan_id"], run["plan"]["points"]
    events = [e for e in run["events"] if e.get("plan_id") == plan_id]
    kinds = [e["kind"] for e in events]
    reached = [e for e in events if e["kind"] == "reached"]
    assert [e["index"] for e in reached] == [0, 1, 2, 3], kinds
    assert kinds[-1] == "done" and "skipped" not in kinds, kinds
    times = [e["t"] for e in reached]
    assert times == sorted(times) and times[-1] <= events[-1]["t"]
    # Each reached event is real: the true pose was near that point at that moment
    # (navigator_goal_size 0.4 m on the estimate, plus the localization error).
    for e in reached:
        near = math.dist(truth_at(run["trajectory"], e["t"]), points[e["index"]])
        assert near < 0.4 + 0.2, f"reached {e['index']} at t={e['t']}: truth {near:.2f} m away"


def test_process_obstruct_reaches_the_end_without_contact() -> None:
    res = run_baseline("obstruct")
    assert res["ok"] is True and (res["reached"], res["total"]) == (1, 1)
    assert res["contacts"] == 0
    assert res["end_error_m"] < 0.4 + 0.05  # within navigator_goal_size of (3, 0)
