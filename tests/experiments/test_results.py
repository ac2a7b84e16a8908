"""The headline results as data (experiments.results) and the README tables rendered from
them: the committed README must be what docs/results.json renders."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from experiments import results as res
from experiments.__main__ import load_results, main, readme_main

ROOT = Path(__file__).resolve().parents[2]


def test_the_readme_tables_are_what_the_committed_results_render():
    results = load_results(ROOT / "docs" / "results.json")
    assert results is not None, "docs/results.json is missing"
    for name in ("README.md", "docs/results.md"):
        text = (ROOT / name).read_text(encoding="utf-8")
        assert res.splice(text, results, name) == text, (
            f"{name}'s results tables differ from docs/results.json: run "
            "python -m experiments readme"
        )


def _run(table, scenario, speed, system, seed, *, fp=False, **summary):
    label = f"{table}-{scenario}-{speed:.2f}-{system}{'-fp' if fp else ''}"
    return {
        "table": table,
        "condition": label,
        "scenario": scenario,
        "speed": speed,
        "system": system,
        "floating_points": fp,
        "seed": seed,
        "summary": summary,
    }


def _records():
    out = []
    for seed, (d, t) in enumerate([(6.0, 31.0), (6.2, 33.0), (6.4, 35.0)]):
        out.append(
            _run(
                "table2",
                "square",
                0.2,
                "radic",
                seed,
                distance_m=d,
                sim_time_s=t,
                cte_rms_m=0.1,
                ok=True,
                cpu_percent={"radic": 2.0 + seed, "sim": 6.0},
            )
        )
        out.append(
            _run(
                "table3",
                "square",
                0.2,
                "radic",
                seed,
                distance_m=d,
                sim_time_s=t,
                ok=seed != 2,
                cpu_percent={"radic": 2.0, "sim": 8.0, "planner": 0.1, "reactive": 2.5},
            )
        )
        out.append(
            _run(
                "table3",
                "square",
                0.2,
                "baseline",
                seed,
                distance_m=5.0,
                sim_time_s=28.0,
                ok=True,
                cpu_percent={"baseline": 20.0, "sim": 8.0},
            )
        )
    return out


def test_build_takes_medians_per_condition_and_keeps_the_previous_results():
    previous = {"format": res.FORMAT, "meta": {"date": "old"}, "previous": {"x": 1}}
    previous["table34"] = [
        {"table": "table3", "run": "square", "speed": 0.2, "system": "radic", "dist": 7.0}
    ]
    cpu = {
        "rtf": 2.0,
        "rounds": 2,
        "radic": [{"radic": 2.0}, {"radic": 2.4}],
        "floor": [
            {"radic": 1.0},
            {"radic": 1.2},
        ],
    }
    out = res.build(records=_records(), cpu=cpu, meta={"date": "new"}, previous=previous)
    (t2,) = out["table2"]
    assert (t2["dist"], t2["time"], t2["cpu"], t2["ok"]) == (6.2, 33.0, 3.0, [3, 3])
    radic = res._find(out["table34"], system="radic")
    assert radic is not None and radic["ok"] == [2, 3]
    assert radic["processes"] == {"planner": 0.1, "radic": 2.0, "reactive": 2.5, "sim": 8.0}
    c = out["cpu"]
    assert (c["radic"], c["floor"], c["ratio"]) == (2.2, 1.1, 2.0)
    assert c["baseline_to_radic"] == 10.0  # 20 % against hybrid RADIC's 2 %
    assert "previous" not in out["previous"]  # one generation back only
    md = res.headline_markdown(out)
    # square at 0.20 m/s: now 6.20, before 7.00, paper 7.74 (Table 3), in that order
    row = next(ln for ln in md.splitlines() if ln.startswith("| square | 0.20 | RADIC"))
    assert row.index("6.20") < row.index("7.00") < row.index("7.74")
    assert "| RADIC / floor | 2.00x | – | – |" in md
    assert 'before": old' in md and "Measured new" in md
    assert "Clutter" not in md and "Fleet" not in md  # sections not run are left out


def test_the_clutter_faults_and_fleet_sections_render_beside_the_previous_ones():
    rows = [
        {"fault": "SIGINT", "injected": 1, "survived": 1, "points_lost": 0, "orphans": 0},
        {"fault": "SIGINT", "injected": 1, "survived": 0, "points_lost": 2, "orphans": 1},
    ]
    fleet = [{"robots": 5, "ok": 5, "of": 5, "contacts": 0, "sim_time_s": 90.0, "cpu_sum": 26.0}]
    previous = {
        "format": res.FORMAT,
        "faults": [{"fault": "SIGINT", "injected": 2, "survived": 2}],
        "fleet": [{"robots": 5, "ok": 4, "of": 5, "sim_time_s": 99.0, "cpu_sum": 30.0}],
    }
    out = res.build(fault_rows=rows, fleet_rows=fleet, previous=previous)
    assert out["faults"] == [
        {"fault": "SIGINT", "runs": 2, "injected": 2, "survived": 1, "points_lost": 2, "orphans": 1}
    ]
    md = res.headline_markdown(out)
    assert "| SIGINT | 2 | 2 | 1/2 | 2/2 | 2 | 1 |" in md
    assert "| 5 robots | 5/5 | 4/5 | 90.0 | 99.0 |" in md


def test_splice_needs_exactly_one_generated_block():
    results = {"format": res.FORMAT, "meta": {"date": "d"}}
    text = f"intro\n{res.BEGIN}\nstale\n{res.END}\noutro\n"
    new = res.splice(text, results)
    assert new.startswith("intro\n") and new.endswith("\noutro\n") and "stale" not in new
    assert "Measured d" in new and res.splice(new, results) == new
    for bad in ("no markers here", text + text):
        with pytest.raises(res.ResultsError, match="README.md: expected one generated"):
            res.splice(bad, results)


def test_a_bad_results_file_is_refused_naming_the_file_and_the_field(tmp_path):
    path = tmp_path / "results.json"
    path.write_text("{not json")
    with pytest.raises(res.ResultsError, match=r"results.json: not JSON"):
        load_results(path)
    path.write_text(json.dumps({"format": 99}))
    with pytest.raises(res.ResultsError, match=r"results.json: field 'format'"):
        load_results(path)
    path.write_text(json.dumps({"format": res.FORMAT, "fleet": 3}))
    with pytest.raises(res.ResultsError, match=r"field 'fleet'"):
        load_results(path)
    assert load_results(tmp_path / "none.json") is None


def test_readme_check_fails_on_a_hand_edited_table_and_the_command_repairs_it(tmp_path, capsys):
    readme, page = tmp_path / "README.md", tmp_path / "results.md"
    shutil.copy(ROOT / "README.md", readme)
    shutil.copy(ROOT / "docs" / "results.md", page)
    args = ["--readme", str(readme), "--page", str(page)]
    args += ["--results", str(ROOT / "docs" / "results.json")]
    assert readme_main([*args, "--check"]) == 0
    text = readme.read_text()
    line = next(ln for ln in text.splitlines() if ln.startswith("| square | 0.20 | RADIC"))
    readme.write_text(text.replace(line, line.replace("|", "| 9.99", 1)))
    assert readme_main([*args, "--check"]) == 1
    assert "differs" in capsys.readouterr().err
    assert readme_main(args) == 0
    assert readme.read_text() == text
    page.write_text(page.read_text().replace("| RADIC / floor |", "| RADIC / floor | 0 |"))
    assert readme_main([*args, "--check"]) == 1  # the results page is checked too
    assert readme_main(args) == 0 and readme_main([*args, "--check"]) == 0
    assert readme_main([*args[:4], "--results", str(tmp_path / "x.json")]) == 2


def test_all_refuses_bad_suite_options(capsys):
    with pytest.raises(SystemExit):
        main(["all", "--skip", "clutter,nonsense"])
    assert "unknown suite" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["table2", "--publish"])
    assert "--publish goes with all" in capsys.readouterr().err
