"""The unknown-clutter benchmark (experiments/clutter.py): judging and the report on
constructed records, the run command, and one end-to-end run."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from experiments import clutter, worlds
from experiments.runner import RunSpec, command
from tests.conftest import ROOT

CPU = {
    "radic": {"sim": 5.0, "reactive": 2.5, "planner": 0.2, "radic": 3.0},
    "baseline": {"sim": 5.0, "baseline": 9.0},
}
EPS = {"radic": 0.15, "baseline": 0.4}


def _rec(seed: int, system: str, *, t: float, d: float, ok: bool = True, **extra) -> dict:
    """A run record as run_one returns it, for world ``seed`` (ideal 5 m)."""
    total = extra.pop("total", 4 if system == "radic" else 1)
    summary = {
        "ok": ok,
        "reached": total,
        "skipped": 0,
        "total": total,
        "sim_time_s": t,
        "distance_m": d,
        "contacts": 0,
        "cpu_percent": CPU[system],
        "truth_reached": total,
        "truth_epsilon_m": EPS[system],
        "end_error_m": 0.1,
        "failed": None,
    }
    summary.update(extra)
    return {
        "system": system,
        "rtf": 8.0 if system == "radic" else 4.0,
        "exit_code": 0 if ok else 1,
        "trajectory": [[0.0, 1.0, 1.0, 0.0], [1.0, 2.0, 1.5, 0.0], [2.0, 3.0, 1.0, 0.0]],
        "world": {"seed": seed, "kind": worlds.kind_of(seed), "ideal_m": 5.0},
        "extra_sets": [],
        "summary": summary,
    }


def _records() -> list[dict]:
    return [
        # world 0: both fine, RADIC 1.5x slower
        _rec(0, "radic", t=30.0, d=5.5),
        _rec(0, "baseline", t=20.0, d=5.2),
        # world 1: RADIC arrives but moved a plan point (truth 3/4): not a success
        _rec(1, "radic", t=50.0, d=6.0, truth_reached=3),
        _rec(1, "baseline", t=25.0, d=5.1),
        # world 2: RADIC touches a box, the baseline times out
        _rec(2, "radic", t=40.0, d=5.8, ok=False, contacts=2),
        _rec(2, "baseline", t=200.0, d=2.0, ok=False, reached=0, truth_reached=0, end_error_m=3.0),
        # world 3: both fine, RADIC faster
        _rec(3, "radic", t=20.0, d=5.3),
        _rec(3, "baseline", t=40.0, d=5.4),
    ]


def test_success_and_arrived() -> None:
    s = _rec(0, "radic", t=1.0, d=1.0)["summary"]
    assert clutter.success(s) and clutter.arrived(s) and clutter.why(s) == ""
    assert not clutter.success({**s, "truth_reached": 3})
    assert clutter.arrived({**s, "truth_reached": 3})
    assert "truth 3/4" in clutter.why({**s, "truth_reached": 3, "ok": True})
    assert not clutter.success({**s, "contacts": 1}) and not clutter.arrived({**s, "contacts": 1})
    assert not clutter.success({**s, "ok": False})
    assert clutter.arrived({**s, "end_error_m": 0.25})  # RADIC's tolerance 0.15 m + 0.1 m
    assert not clutter.arrived({**s, "end_error_m": 0.26})
    assert clutter.arrived({**s, "end_error_m": 0.5, "truth_epsilon_m": 0.4})
    assert not clutter.success({"ok": False, "failed": "no summary"})
    assert "no summary" in clutter.why({"ok": False, "failed": "no summary"})
    assert "unfinished" in clutter.why({**s, "ok": False, "reached": 1, "truth_reached": 1})


def test_goal_time_is_the_first_true_approach_within_the_common_radius() -> None:
    rec = _rec(0, "radic", t=30.0, d=5.5)
    rec["world"]["goal"] = [3.0, 1.0]
    rec["t_motion"] = 0.5
    rec["trajectory"] = [[0.0, 1.0, 1.0, 0.0], [1.0, 2.0, 1.0, 0.0], [2.0, 2.6, 1.0, 0.0]]
    rec["trajectory"] += [[3.0, 2.9, 1.0, 0.0]]
    assert clutter.goal_time(rec) == pytest.approx(1.5)  # 0.4 m off at t = 2 s, from 0.5 s
    assert clutter.goal_time(rec, 0.2) == pytest.approx(2.5)
    assert clutter.goal_time(rec, 0.05) != clutter.goal_time(rec, 0.05)  # never: NaN
    del rec["world"]["goal"]  # an older record: the goal from its picture
    rec["picture"] = {"world": {"places": {"goal": [3.0, 1.0]}}}
    assert clutter.goal_time(rec) == pytest.approx(1.5)
    del rec["t_motion"]
    assert clutter.goal_time(rec) != clutter.goal_time(rec)


def test_the_ratio_line_also_compares_times_to_a_common_goal_region() -> None:
    recs = _records()
    for r in recs:  # RADIC comes within 0.5 m at t = 2 s; the baseline at t = 1 s
        r["world"]["goal"] = [3.0, 1.0] if r["system"] == "radic" else [2.0, 1.5]
        r["t_motion"] = 0.0
    line = clutter.ratio_line(recs)
    assert "To a common 0.5 m of the goal" in line and ": 2.00 over 3 (max 2.00)" in line


def test_worst_orders_radic_failures_then_time_ratio() -> None:
    recs = _records()
    assert clutter.worst(recs) == [1, 2, 0, 3]  # fails: 1 (ratio 2.0), 2 (0.2); then 0, 3
    assert clutter.worst(recs, 2) == [1, 2]
    only_b = [r for r in recs if r["system"] == "baseline"]
    assert clutter.worst(only_b)[0] == 2  # without RADIC runs, the baseline's failures lead


def test_report_tables() -> None:
    md = clutter.markdown(_records())
    lines = md.splitlines()
    row0 = next(x for x in lines if x.startswith("| 0 |"))
    assert "| open | 5.00 |" in row0 and "| yes | 30.0 | 5.50 | 1.10 |" in row0
    assert row0.rstrip().endswith("| 1.50 |")  # time ratio 30 / 20
    row1 = next(x for x in lines if x.startswith("| 1 |"))
    assert "no (truth 3/4; arrived)" in row1
    row2 = next(x for x in lines if x.startswith("| 2 |"))
    assert "2 contact(s)" in row2 and "unfinished" in row2
    summary = {x.split("|")[1].strip(): x for x in lines if x.startswith("| RADIC |")}
    radic = summary["RADIC"].split("|")
    # worlds, successes (0, 3), arrived (0, 1, 3); medians over arrived runs
    assert [c.strip() for c in radic[2:5]] == ["4", "2", "3"]
    assert radic[5].strip() == "30.0" and radic[6].strip() == "50.0"  # median, max time
    assert radic[7].strip() == "5.50" and radic[8].strip() == "6.00"  # median, max distance
    assert radic[9].strip() == "1.10"  # median distance / ideal
    assert "sim 5.0, reactive 2.5, planner 0.2, radic 3.0" in radic[10]
    base = next(x for x in lines if x.startswith("| baseline |")).split("|")
    assert [c.strip() for c in base[2:5]] == ["4", "3", "3"]
    assert "sim 5.0, baseline 9.0" in base[10]
    # worlds where both arrived: 0 (1.5), 1 (2.0), 3 (0.5) -> median 1.5
    assert "Median time ratio RADIC / baseline: 1.50 over the 3 world(s)" in md
    assert "both succeeded in 2" in md
    assert "Real-time factors: 4, 8" in md
    # the cost: radic + planner (3.0 + 0.2) beside the baseline's 9.0
    assert "RADIC (radic + planner) 3.2 %; baseline (baseline) 9.0 %" in md
    assert "of the baseline's: RADIC 0.36x" in md


def test_report_with_one_system() -> None:
    md = clutter.markdown([r for r in _records() if r["system"] == "radic"])
    assert "baseline success" not in md and "time ratio RADIC/baseline" not in md
    assert "n/a (one system only)" in md


def test_outputs_and_figure(tmp_path: Path) -> None:
    recs = _records()
    scenarios = {s: worlds.generate(s).scenario for s in range(4)}
    files = clutter.write_outputs(tmp_path, recs, scenarios)
    assert {f.name for f in files} == {"runs.json", "clutter.md", "clutter_worst.png"}
    assert json.loads((tmp_path / "runs.json").read_text()) == recs
    assert (tmp_path / "clutter_worst.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert clutter.figure_worst(recs, scenarios, tmp_path / "two.png", n=2) == [1, 2]


def test_load_seeds_errors_name_file_and_field(tmp_path: Path) -> None:
    assert clutter.load_seeds() == list(range(20))
    bad = tmp_path / "s.toml"
    for text, field in (
        ("seeds = []", "'seeds'"),
        ("seed = [1]", "'seeds'"),
        ("seeds = [1, -2]", "'seeds[1]'"),
        ("seeds = [1, 1]", "'seeds[1]'"),
        ("seeds = [1, true]", "'seeds[1]'"),
    ):
        bad.write_text(text)
        with pytest.raises(clutter.ClutterError, match=re.escape(field)) as exc:
            clutter.load_seeds(bad)
        assert str(bad) in str(exc.value)
    bad.write_text("seeds = [")
    with pytest.raises(clutter.ClutterError, match="not valid TOML"):
        clutter.load_seeds(bad)


def test_run_command_keeps_the_scenario_settings(tmp_path: Path) -> None:
    cond = clutter.WorldCondition(
        table="clutter",
        scenario="w.toml",
        speed=0.2,
        system="radic",
        mode="hybrid",
        sets=("time_limit=30",),
        world_seed=7,
    )
    argv = command(RunSpec(cond, 7, 8.0, tmp_path / "r.json"))
    assert cond.label == "clutter-7-radic"
    assert argv[argv.index("--mode") + 1] == "hybrid"
    assert argv[argv.index("--scenario") + 1] == "w.toml"
    sets = [argv[i + 1] for i, a in enumerate(argv) if a == "--set"]
    assert sets == ["seed=7", "time_limit=30"]  # no forced odometry error or speed


def test_bad_input_exits_2(tmp_path: Path, capsys) -> None:
    assert clutter.main(["--worlds", "21", "--out", str(tmp_path)]) == 2
    assert "clutter_seeds.toml: field 'seeds'" in capsys.readouterr().err
    assert clutter.main(["--worlds", "1", "--set", "nonsense=1", "--out", str(tmp_path)]) == 2
    assert "nonsense" in capsys.readouterr().err


def test_one_world_end_to_end(tmp_path: Path) -> None:
    """World 0 in hybrid mode only, cut short at 20 s of sim time (about 10 s of wall time)."""
    out = tmp_path / "out"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "experiments",
            "clutter",
            "--worlds",
            "1",
            "--only",
            "hybrid",
            "--rtf",
            "10",
            "--set",
            "time_limit=20",
            "--out",
            str(out),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=90,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    for name in ("runs.json", "runs.jsonl", "clutter.md", "clutter_worst.png", "runs.log"):
        assert (out / name).stat().st_size > 0, name
    assert (out / "worlds" / "clutter-0.toml").is_file()
    (run,) = json.loads((out / "runs.json").read_text())
    assert run["system"] == "radic" and run["world"]["seed"] == 0
    assert run["exit_code"] in (0, 1) and run["trajectory"]
    assert {"sim", "reactive", "planner", "radic"} <= set(run["summary"]["cpu_percent"])
    assert "| 0 | open |" in result.stdout and "## Summary" in result.stdout
