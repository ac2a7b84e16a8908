"""The Markdown tables on constructed run records: every column a cell, medians and ranges."""

from __future__ import annotations

from typing import Any

from experiments import report


def _run(table: str, scenario: str, system: str, seed: int, **summary: Any) -> dict[str, Any]:
    base = {
        "ok": True,
        "reached": 3,
        "skipped": 0,
        "total": 3,
        "distance_m": 3.4,
        "sim_time_s": 17.0,
        "contacts": 0,
        "cte_rms_m": 0.02,
        "cte_max_m": 0.05,
        "end_error_m": 0.1,
        "cpu_percent": {"radic": 3.0, "baseline": 40.0, "sim": 9.0},
    }
    base.update(summary)
    return {
        "table": table,
        "condition": f"{table}-{scenario}-{system}",
        "scenario": scenario,
        "speed": 0.20,
        "system": system,
        "floating_points": True,
        "seed": seed,
        "summary": base,
    }


def _rows(md: str) -> list[dict[str, str]]:
    lines = md.splitlines()
    head = [c.strip() for c in lines[0].strip("|").split("|")]
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in lines[2:]]
    assert all(len(r) == len(head) for r in rows), md
    return [dict(zip(head, r, strict=True)) for r in rows]


def test_table2_has_cpu_skipped_and_errors() -> None:
    runs = [
        _run("table2", "s-shape", "radic", 1, skipped=1, cpu_percent={"radic": 2.0}),
        _run("table2", "s-shape", "radic", 2, cte_max_m=0.08, cpu_percent={"radic": 4.0}),
        _run("table2", "s-shape", "radic", 3, end_error_m=0.3, cpu_percent={"radic": 3.0}),
    ]
    (row,) = _rows(report.table2_markdown(runs))
    assert row["%CPU (RADIC)"] == "3.0 [2.0–4.0]"
    assert row["skipped"] == "0 [0–1]"
    assert row["RMS / max cross-track (m)"] == "0.020 / 0.050 [0.050–0.080]"
    assert row["end error (m)"] == "0.100 [0.100–0.300]"
    assert row["paper dist"] == "3.34"  # the paper's figure stays beside ours


def test_comparison_tables_have_errors_and_skipped() -> None:
    runs = [
        _run("table3", "square", "baseline", 1, skipped=2, end_error_m=0.2, loc_error_m=0.04),
        _run("table3", "square", "baseline", 2, cte_max_m=0.3, loc_error_m=0.06),
        _run("table3", "square", "radic", 1),
        {**_run("table3", "square", "radic", 2), "summary": {"ok": False, "failed": "x"}},
    ]
    rows = {r["system"]: r for r in _rows(report.comparison_markdown(runs, "table3"))}
    base, radic = rows["CARMEN-style baseline"], rows["RADIC (hybrid)"]
    assert base["skipped"] == "1 [0–2]"
    assert base["end error (m)"] == "0.150 [0.100–0.200]"
    assert base["RMS / max cross-track (m)"] == "0.020 / 0.175 [0.050–0.300]"
    assert base["%CPU"] == "40.0" and base["loc. error (m)"] == "0.050 [0.040–0.060]"
    assert "46.3" in base.values()  # the paper's baseline CPU
    # a run without a summary leaves its cells to the runs that have one
    assert radic["%CPU"] == "3.0" and radic["skipped"] == "0" and radic["ok"] == "1/2"
    assert radic["loc. error (m)"] == "n/a"


def test_reached_shows_the_ground_truth_count_beside_the_navigators() -> None:
    runs = [
        _run("table2", "square", "radic", 1, reached=4, total=4, truth_reached=3),
        _run("table2", "square", "radic", 2, reached=4, total=4, truth_reached=4),
    ]
    (row,) = _rows(report.table2_markdown(runs))
    assert row["reached (truth)"] == "4/4 (3), 4/4 (4)"


def test_comparison_tables_give_the_time_to_a_common_goal_region() -> None:
    def run(seed: int, t_near: float) -> dict[str, Any]:
        rec = _run("table4", "tangent", "radic", seed)
        rec["plan"] = {"points": [[1.0, 0.0], [3.0, 0.0]]}
        rec["t_motion"] = 0.5
        # 0.6 m short of the goal until t_near, then 0.45 m short
        rec["trajectory"] = [[0.0, 0.0, 0.0, 0.0], [t_near - 1.0, 2.4, 0.0, 0.0]]
        rec["trajectory"] += [[t_near, 2.55, 0.0, 0.0], [t_near + 1.0, 2.9, 0.0, 0.0]]
        return rec

    no_path = _run("table4", "tangent", "radic", 3)  # no trajectory: no cell of its own
    (row,) = _rows(report.comparison_markdown([run(1, 10.5), run(2, 12.5), no_path], "table4"))
    assert row["time to 0.5 m (s)"] == "11.0 [10.0–12.0]"  # from t_motion 0.5 s
    assert row["time (s)"] == "17.0"
