"""A fleet and a run spread over two launchers, end to end (real router and processes).

Runs are bounded by sim time and use a high real-time factor; wall-clock timeouts are
generous because the machine is shared. The second launcher is started only once the
first one's router is up and it waits for the components run elsewhere (its stderr
says so): readiness, not a sleep.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from tests.conftest import ROOT, free_port, stop_process

WALL_TIMEOUT = 300.0


def _summary(stdout: str, stderr: str) -> dict[str, Any]:
    lines = [ln for ln in stdout.strip().splitlines() if ln.startswith("{")]
    assert lines, stderr[-4000:]
    return json.loads(lines[-1])


def test_three_robots_each_reach_their_own_points_and_see_each_other() -> None:
    argv = [sys.executable, "run_all.py", "--mode", "hybrid", "--scenario", "tangent"]
    argv += ["--robots", "3", "--rtf", "6", "--json", "--port", str(free_port())]
    proc = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=WALL_TIMEOUT)
    s = _summary(proc.stdout, proc.stderr)
    assert proc.returncode == 0 and s["ok"], (s, proc.stderr[-4000:])
    assert set(s["robots"]) == {"r1", "r2", "r3"}
    for rid, own in s["robots"].items():
        assert own["ok"] and own["contacts"] == 0, (rid, own)
        # a goal another robot stood by may be reached moved clear of it ("moved"): the
        # truth then passes near it, not through it
        assert own["total"] >= 1 and own["truth_reached"] + own["moved"] >= own["total"], own
        assert set(own["cpu_percent"]) == {"reactive", "planner", "radic"}
    assert s["reached"] == sum(r["reached"] for r in s["robots"].values())
    assert {"sim", "radic@r1", "radic@r2", "radic@r3"} <= set(s["cpu_percent"])


def _wait_for(log: Path, needle: str, proc: subprocess.Popen[str], timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if needle in log.read_text():
            return
        assert proc.poll() is None, log.read_text()[-4000:]
        time.sleep(0.05)
    raise AssertionError(f"no {needle!r} within {timeout} s:\n{log.read_text()[-4000:]}")


def test_two_launchers_complete_the_office_mission_together(tmp_path: Path) -> None:
    port = free_port()
    common = ["--mode", "hybrid", "--scenario", "office", "--rtf", "6", "--json"]
    log_a, log_b = tmp_path / "a.log", tmp_path / "b.log"
    with log_a.open("w") as err_a, log_b.open("w") as err_b:
        host = subprocess.Popen(
            [sys.executable, "run_all.py", *common, "--port", str(port), "--only", "sim,reactive"],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=err_a,
            text=True,
            start_new_session=True,
        )
        guest = None
        try:
            _wait_for(log_a, "waiting for components run elsewhere", host, 120.0)
            guest = subprocess.Popen(
                [sys.executable, "run_all.py", *common]
                + ["--connect", f"tcp/127.0.0.1:{port}", "--only", "planner,radic"],
                cwd=ROOT,
                stdout=subprocess.PIPE,
                stderr=err_b,
                text=True,
                start_new_session=True,
            )
            out_b, _ = guest.communicate(timeout=WALL_TIMEOUT)
            out_a, _ = host.communicate(timeout=60.0)
        finally:
            if guest is not None:
                stop_process(guest)
            stop_process(host)
    a = _summary(out_a, log_a.read_text())
    b = _summary(out_b, log_b.read_text())
    assert host.returncode == 0 and a["ok"], (a, log_a.read_text()[-3000:])
    assert guest.returncode == 0 and b["ok"], (b, log_b.read_text()[-3000:])
    assert set(a["cpu_percent"]) == {"sim", "reactive"}
    assert set(b["cpu_percent"]) == {"planner", "radic"}
    assert a["contacts"] == b["contacts"] == 0
    # only the launcher that runs the planner hands the goal over
    assert "goal sent: kitchen" in log_b.read_text()
    assert "goal sent" not in log_a.read_text()
