"""Reproduce the paper's Tables 2-4 and Figures 4-6 with real processes.

    python -m experiments table2|table3|table4|all [--seeds 3] [--out results]
    python -m experiments clutter [--worlds 20] [--out DIR]   (see experiments/clutter.py)
    python -m experiments plot run.mcap|run.json [--out X.png]   (see experiments/plot.py)

Every run is a ``run_all.py`` invocation (simulator, layers, RADIC or the CARMEN-style
baseline as separate processes). Each invocation writes a folder ``<out>/<timestamp>/`` with
``tableN.md`` (ours beside the paper's), ``runs.json`` (every run's record: summary,
trajectory, events, CPU series), ``fig4.png``, ``fig5.png``, ``fig6.png`` and ``report.md``.

CPU figures are CPU seconds per simulated second (x 100), so they do not depend on the
real-time factor as long as no process is starved of the CPU: ``--rtf`` only sets how long
the runs take on the wall clock. The default keeps the busiest condition well below the
machine's two cores.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

from experiments import report
from experiments.conditions import TABLES, Condition
from experiments.runner import Progress as Bar
from experiments.runner import RunSpec, run_one

DEFAULT_RTF = {"radic": 8.0, "baseline": 4.0}
"""Real-time factor per system: the baseline's localizer and planner need more CPU per sim
second, so it runs slower to keep its process unstarved on two cores."""


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    """The command line."""
    p = argparse.ArgumentParser(
        prog="python -m experiments",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__.split("\n\n", 2)[2],
    )
    p.add_argument(
        "what",
        choices=[*TABLES, "all"],
        help="which table to reproduce ('clutter': the unknown-clutter benchmark, see "
        "python -m experiments clutter --help; 'plot': a run's picture, see "
        "python -m experiments plot --help)",
    )
    p.add_argument("--seeds", type=int, default=3, help="runs per condition (default: 3)")
    p.add_argument("--first-seed", type=int, default=1, help="first seed (default: 1)")
    p.add_argument(
        "--out",
        type=Path,
        default=Path("results"),
        help="parent folder of the results (default: results)",
    )
    p.add_argument(
        "--rtf",
        type=float,
        help="one real-time factor for every run "
        f"(default: {DEFAULT_RTF['radic']:g} for RADIC, "
        f"{DEFAULT_RTF['baseline']:g} for the baseline)",
    )
    p.add_argument(
        "--only",
        action="append",
        default=[],
        metavar="TEXT",
        help="run only conditions whose label contains TEXT (repeatable)",
    )
    args = p.parse_args(argv)
    if args.seeds < 1:
        p.error(f"--seeds must be >= 1, got {args.seeds}")
    if args.first_seed < 0:
        p.error(f"--first-seed must be >= 0, got {args.first_seed}")
    if args.rtf is not None and not (args.rtf > 0 and math.isfinite(args.rtf)):
        p.error(f"--rtf must be positive, got {args.rtf}")
    return args


def select(args: argparse.Namespace) -> list[Condition]:
    """The conditions to run."""
    names = list(TABLES) if args.what == "all" else [args.what]
    conds = [c for n in names for c in TABLES[n]()]
    if args.only:
        conds = [c for c in conds if any(t in c.label for t in args.only)]
    return conds


def write_outputs(folder: Path, records: list[dict[str, Any]], tables: set[str]) -> list[Path]:
    """Write tables, figures and the JSON of every run; returns the files written."""
    written = []
    runs = folder / "runs.json"
    runs.write_text(json.dumps(records))
    written.append(runs)
    parts = [
        "# Reproduction of Kramer & Scheutz, Tables 2-4\n",
        'Cells are median [min–max] over seeds. "paper" columns are the published '
        "figures (Tables 2, 3, 4 of the paper). CPU is % of one core of this machine "
        "(CPU s per sim s x 100); the paper's is % of an 850 MHz Pentium III. "
        '"reached" lists each seed\'s points reached / total as the navigator reported '
        "them, and in brackets how many the ground truth passed, in order, within the "
        "navigator's own tolerance (RADIC: the task's epsilon, 0.15 m; the CARMEN-style "
        "baseline: its goal_size, 0.4 m); the navigator judges by its own pose estimate, "
        'so the two can differ; "skipped" counts the points '
        "the navigator gave up on. Cross-track error is against the ideal polyline (the "
        "start, then the plan points); end error is the distance from the last ground-truth "
        "position to the last plan point.\n",
    ]
    if "table2" in tables:
        md = report.table2_markdown(records)
        (folder / "table2.md").write_text(md + "\n")
        parts += ["## Table 2: RADIC geometric trajectories (radic-only, Fig. 3-D)\n", md, ""]
        report.figure4(records, folder / "fig4.png")
        written += [folder / "table2.md", folder / "fig4.png"]
    if "table3" in tables:
        md = report.comparison_markdown(records, "table3")
        (folder / "table3.md").write_text(md + "\n")
        parts += ["## Table 3: trajectory navigation at 0.20 m/s\n", md, ""]
        report.comparison_figure(
            records, "table3", folder / "fig5.png", "Fig. 5: RADIC vs CARMEN-style baseline"
        )
        written += [folder / "table3.md", folder / "fig5.png"]
    if "table4" in tables:
        md = report.comparison_markdown(records, "table4")
        (folder / "table4.md").write_text(md + "\n")
        parts += ["## Table 4: obstructed-path navigation (box unknown to the map)\n", md, ""]
        report.comparison_figure(
            records,
            "table4",
            folder / "fig6.png",
            "Fig. 6: unknown obstacles, RADIC vs CARMEN-style baseline",
        )
        written += [folder / "table4.md", folder / "fig6.png"]
    rtfs = sorted({r["rtf"] for r in records})
    parts.append(f"Real-time factors used: {', '.join(f'{x:g}' for x in rtfs)}.\n")
    (folder / "report.md").write_text("\n".join(parts))
    written.append(folder / "report.md")
    return written


def main(argv: list[str] | None = None) -> int:
    """Run the selected tables; returns 0 if every run produced a summary."""
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["clutter"]:
        from experiments import clutter

        return clutter.main(argv[1:], default_rtf=DEFAULT_RTF)
    if argv[:1] == ["plot"]:
        from experiments import plot

        return plot.main(argv[1:])
    args = parse_args(argv)
    conds = select(args)
    if not conds:
        print("experiments: error: --only matched no condition", file=sys.stderr)
        return 2
    folder = args.out / time.strftime("%Y%m%d-%H%M%S")
    suffix = 1
    while folder.exists():  # two invocations within one second get separate folders
        suffix += 1
        folder = args.out / f"{time.strftime('%Y%m%d-%H%M%S')}-{suffix}"
    (folder / "runs").mkdir(parents=True)
    log_path = folder / "runs.log"
    specs = [
        RunSpec(
            c,
            seed,
            args.rtf or DEFAULT_RTF[c.system],
            folder / "runs" / f"{c.label}-seed{seed}.json",
        )
        for c in conds
        for seed in range(args.first_seed, args.first_seed + args.seeds)
    ]
    print(f"experiments: {len(specs)} runs -> {folder}", file=sys.stderr)
    bar = Bar(total=len(specs), stream=sys.stderr)
    records = []
    with open(log_path, "w") as log, open(folder / "runs.jsonl", "w") as partial:
        for spec in specs:
            bar.show(f"{spec.condition.label} seed {spec.seed}")
            records.append(run_one(spec, log=log))
            # one line per finished run, so an interrupted batch keeps what it measured
            partial.write(json.dumps(records[-1]) + "\n")
            partial.flush()
            bar.step(f"{spec.condition.label} seed {spec.seed}")
    files = write_outputs(folder, records, {c.table for c in conds})
    failed = [r for r in records if r.get("exit_code") not in (0,)]
    for f in files:
        print(f)
    if failed:
        print(
            f"experiments: {len(failed)} of {len(records)} runs did not finish cleanly "
            f"(see {log_path})",
            file=sys.stderr,
        )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
