"""Per-component log files with sim time on every line, in a run folder that outlives the
run; and the run's picture next to its record."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

from launcher.supervise import Console, RunLog, make_run_folder, sim_stamp
from tests.conftest import ROOT, free_port

STAMP = re.compile(r"^\[t=( {0,8}\d+\.\d{3}| {8}-)\] ")


def test_run_log_copies_a_childs_lines_stamped_with_sim_time(tmp_path: Path) -> None:
    clock = [None, 1.25]
    log = RunLog(make_run_folder("unit", tmp_path), clock=lambda: clock[-1], console=Console())
    code = "import sys\nprint('to stdout')\nprint('to stderr', file=sys.stderr)\nprint('last')"
    proc = subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.STDOUT
    )
    assert proc.stdout is not None
    log.follow("child", proc.stdout)
    proc.wait(30)
    log.close()  # drains the pipe: the last line is there
    lines = log.path("child").read_text().splitlines()
    assert lines == ["[t=    1.250] to stdout", "[t=    1.250] to stderr", "[t=    1.250] last"]
    console = (log.folder / "console.log").read_text().splitlines()
    assert console[-1] == "[t=    1.250] [child] last"
    assert sim_stamp(None) == "[t=        -]"
    # two runs within one second get two folders
    assert make_run_folder("unit", tmp_path) != make_run_folder("unit", tmp_path)


def test_a_run_leaves_logs_with_sim_time_and_a_picture(tmp_path: Path) -> None:
    runs, record = tmp_path / "runs", tmp_path / "square.json"
    proc = subprocess.run(
        [sys.executable, "run_all.py", "--mode", "radic-only", "--scenario", "square"]
        + ["--rtf", "8", "--time-limit", "4", "--json", "--port", str(free_port())]
        + ["--record", str(record)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=180,
        env={**os.environ, "RADIC_RUNS_DIR": str(runs)},
    )
    assert proc.returncode in (0, 1), proc.stderr[-3000:]  # 1: the time limit ended it
    (folder,) = runs.iterdir()
    assert f"logs: {folder}" in proc.stderr
    names = {p.name for p in folder.iterdir()}
    assert {"sim.log", "reactive.log", "radic.log", "console.log", "summary.json"} <= names
    for name in ("sim.log", "reactive.log", "radic.log", "console.log"):
        lines = (folder / name).read_text().splitlines()
        assert lines and all(STAMP.match(line) for line in lines), (name, lines[:5])
        # once the simulator runs, lines carry its time
        assert any(not line.startswith("[t=        -]") for line in lines), name
    # nothing lost at shutdown: each component's last words are in its file
    for name in ("sim", "reactive", "radic"):
        assert "stopping" in (folder / f"{name}.log").read_text(), name
    assert json.loads((folder / "summary.json").read_text())["mode"] == "radic-only"
    # the record's picture: next to it, and the record holds what it was drawn from
    png = record.with_suffix(".png")
    assert f"picture: {png}" in proc.stderr
    assert png.stat().st_size > 10_000
    extras = json.loads(record.read_text())["picture"]
    assert extras["world"]["bounds"] and "contacts" in extras


def test_no_picture_draws_none_and_keeps_the_record(tmp_path: Path) -> None:
    record = tmp_path / "square.json"
    proc = subprocess.run(
        [sys.executable, "run_all.py", "--mode", "radic-only", "--scenario", "square"]
        + ["--rtf", "8", "--time-limit", "2", "--json", "--port", str(free_port())]
        + ["--record", str(record), "--no-picture"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=180,
        env={**os.environ, "RADIC_RUNS_DIR": str(tmp_path / "runs")},
    )
    assert proc.returncode in (0, 1), proc.stderr[-3000:]
    assert "picture:" not in proc.stderr
    assert not record.with_suffix(".png").exists()
    assert json.loads(record.read_text())["summary"]["mode"] == "radic-only"
