"""Fig. 3-B end to end: ``run_all.py --mode sequencer --scenario planet --script FILE``,
real processes (simulator, reactive layer, RADIC's sequencer node, the sequencer), and the
point the seek step found checked against the scenario's field (ground truth)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

from radic.sequencer.field import scenario_field
from sim.scenario import load_scenario
from tests.conftest import ROOT, free_port

WALL_TIMEOUT = 240.0  # generous: the machine is shared
FOUND_WITHIN_M = 0.5
"""How near [m] the point found must be to the field's strongest point (the seek's
condition, field strength >= 0.9, holds within 0.2 m of it by dead reckoning)."""


def test_the_planet_script_finds_the_strongest_transmission(tmp_path: Path) -> None:
    script = tmp_path / "planet.seq"
    script.write_text((ROOT / "sim" / "scenarios" / "planet.seq").read_text())
    argv = [sys.executable, "run_all.py", "--mode", "sequencer", "--scenario", "planet"]
    argv += ["--script", str(script), "--json", "--rtf", "12", "--port", str(free_port())]
    proc = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=WALL_TIMEOUT)
    assert proc.stdout.strip(), proc.stderr[-4000:]
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert proc.returncode == 0 and summary["ok"], (summary, proc.stderr[-4000:])
    assert summary["steps_done"] == summary["steps_total"] == 4 and summary["contacts"] == 0
    (seek,) = summary["seek"]
    planet = load_scenario("planet")
    field = scenario_field(planet)
    name, best = field.strongest()  # type: ignore[misc]
    assert name == "field-3" and seek["field_max"] == [best.x, best.y]
    assert math.dist(seek["found"], (best.x, best.y)) < FOUND_WITHIN_M, seek
    assert field.strength_at(*seek["found"]) > 0.8, seek
    # the sequencer printed each step's completion with its sim time
    assert "step 4/4" in proc.stderr and "4 of 4 steps reached; all done" in proc.stderr
