"""The whole system end to end (issue [4/6]): real processes through run_all.py.

Runs are bounded by sim time (each scenario's time limit or --time-limit) and use a high
real-time factor; wall-clock timeouts are generous because the machine is shared.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from tests.conftest import ROOT, free_port, stop_process

RTF = "8"
WALL_TIMEOUT = 240.0


def run_all(*args: str, record: Path | None = None) -> dict[str, Any]:
    """Run run_all.py to the end and return its JSON summary."""
    argv = [sys.executable, "run_all.py", "--rtf", RTF, "--json", "--port", str(free_port()), *args]
    if record is not None:
        argv += ["--record", str(record)]
    proc = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=WALL_TIMEOUT)
    assert proc.stdout.strip(), proc.stderr[-4000:]
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    # the exit code tells the outcome: 0 only for an ok mission, 1 for a failed one
    assert proc.returncode == (0 if summary["ok"] else 1), proc.stderr[-4000:]
    return summary


def test_radic_only_square_reaches_all_points_in_order(tmp_path: Path) -> None:
    record = tmp_path / "square.json"
    summary = run_all(
        "--mode", "radic-only", "--scenario", "square", "--set", "speed=0.2", record=record
    )
    assert summary["ok"], summary
    assert summary["reached"] == summary["total"] == 4 and summary["skipped"] == 0
    assert summary["contacts"] == 0
    events = json.loads(record.read_text())["events"]
    reached = [e["index"] for e in events if e["kind"] == "reached"]
    assert reached == [0, 1, 2, 3]
    assert events[-1]["kind"] == "done"
    # RADIC's belief agrees with the ground-truth referee
    assert summary["truth_reached"] >= 3 and summary["end_error_m"] < 0.3


def test_the_reactive_layer_alone_does_not_follow_the_square() -> None:
    summary = run_all("--mode", "reactive", "--scenario", "square", "--time-limit", "60")
    assert summary["total"] == 4
    assert summary["truth_reached"] < 4 and not summary["ok"]
    assert summary["contacts"] == 0


def test_floating_points_reduce_the_triangles_cross_track_error() -> None:
    common = ("--mode", "radic-only", "--scenario", "triangle", "--set", "speed=0.2")
    without = run_all(*common, "--set", "floating_points=false")
    with_fp = run_all(*common, "--set", "floating_points=true")
    assert without["ok"] and with_fp["ok"]
    assert with_fp["cte_rms_m"] < without["cte_rms_m"], (with_fp, without)


def test_hybrid_reaches_a_named_place_on_the_office_map() -> None:
    summary = run_all("--mode", "hybrid", "--scenario", "office", "--set", "goal=kitchen")
    assert summary["ok"], summary
    assert summary["reached"] == summary["total"] > 2
    assert summary["contacts"] == 0
    assert summary["end_error_m"] < 0.35  # the planner's last point is the kitchen itself


def test_killing_the_planner_does_not_stop_the_plan(tmp_path: Path) -> None:
    """I2: RADIC executes the plan on its own once it has it."""
    argv = [
        sys.executable,
        "run_all.py",
        "--rtf",
        RTF,
        "--json",
        "--port",
        str(free_port()),
        "--mode",
        "hybrid",
        "--scenario",
        "office",
        "--optional",
        "planner",
    ]
    proc = subprocess.Popen(
        argv,
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        assert proc.stderr is not None
        planner_pid = None
        deadline = time.monotonic() + WALL_TIMEOUT
        lines = []
        while time.monotonic() < deadline:
            line = proc.stderr.readline()
            assert line, "run_all ended early:\n" + "".join(lines[-50:])
            lines.append(line)
            if line.startswith("[run_all] started planner"):
                planner_pid = int(line.split("(pid ")[1].split(")")[0])
            if "event reached plan=" in line:  # RADIC has the plan and is executing it
                break
        assert planner_pid is not None
        os.kill(planner_pid, signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=WALL_TIMEOUT)
    finally:
        stop_process(proc)
    assert proc.returncode == 0, stderr[-3000:]
    assert "optional component 'planner' exited" in stderr
    summary = json.loads(stdout.strip().splitlines()[-1])
    assert summary["ok"] and summary["reached"] == summary["total"] > 2
