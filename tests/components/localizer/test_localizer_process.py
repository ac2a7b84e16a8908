"""The localizer as a process over zenoh: ``run_all.py`` runs the simulator (odometry error
on), the reactive layer wandering, and the localizer with the very commands the
``hybrid-localized`` mode launches them with; the referee judges the localizer's pose
against the ground truth. The run is bounded by sim time (``--time-limit``); the launcher
waits on every component's liveliness, not on a sleep."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from launcher.description import load_mode
from tests.conftest import ROOT, free_port

SIM_SECONDS = 20.0  # [s] of sim time
RTF = "5"
WALL_TIMEOUT = 180.0  # [s]; generous: the machine is shared


def launch_file(path: Path) -> Path:
    """sim + reactive + localizer from the hybrid-localized mode, the reactive layer
    driving the base itself (no remap): its wander is the motion to localize."""
    mode = load_mode("hybrid-localized")
    lines = [
        'name = "localizer-process-test"',
        '[task]\npoints = "none"\ngoal = "none"',
        '[referee]\nstatus = ""\nestimate = "localizer/pose"\njudge = "truth"\nwander = true',
    ]
    for name in ("sim", "reactive", "localizer"):
        comp = mode.component(name)
        lines.append(
            f"[[component]]\nname = {json.dumps(name)}\ncommand = {json.dumps(comp.command)}"
        )
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.timeout(WALL_TIMEOUT + 30)
def test_the_published_pose_tracks_the_truth_with_odometry_error(tmp_path: Path) -> None:
    record = tmp_path / "run.json"
    argv = ["--launch", str(launch_file(tmp_path / "launch.toml")), "--scenario", "office"]
    argv += ["--set", "odometry_error=true", "--time-limit", f"{SIM_SECONDS:g}", "--rtf", RTF]
    argv += ["--port", str(free_port()), "--record", str(record)]
    # on a timeout run_all is killed, and its children with it (they die with their parent)
    done = subprocess.run(
        [sys.executable, "run_all.py", *argv],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=WALL_TIMEOUT,
    )
    err = done.stderr
    assert record.exists(), err[-3000:]
    run = json.loads(record.read_text())
    summary = run["summary"]
    assert summary["failed"] is None, (summary, err[-3000:])
    assert summary["distance_m"] > 1.0 and summary["contacts"] == 0, summary
    assert summary["cpu_percent"]["localizer"] > 0
    est = np.asarray(run["estimates"], dtype=float)
    truth = np.asarray(run["trajectory"], dtype=float)
    # one pose per scan (10 Hz), from the moment the launcher listened
    assert len(est) >= 0.8 * 10 * SIM_SECONDS, len(est)
    i = np.clip(np.searchsorted(truth[:, 0], est[:, 0]), 0, len(truth) - 1)
    error = np.hypot(est[:, 1] - truth[i, 1], est[:, 2] - truth[i, 2])
    # the truth is sampled at 20 Hz: up to 0.05 s (about 0.02 m) of the error is sampling
    assert summary["loc_error_m"] < 0.08 and error.max() < 0.15, (summary, error.max())
