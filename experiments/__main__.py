"""Reproduce the paper's Tables 2-4 and Figures 4-6 with real processes.

    python -m experiments table2|table3|table4|all [--seeds 3] [--out results] [--publish]
    python -m experiments clutter [--worlds 20] [--out DIR]   (see experiments/clutter.py)
    python -m experiments plot run.mcap|run.json [--out X.png]   (see experiments/plot.py)
    python -m experiments readme [--check]   (the README's tables from docs/results.json)

Every run is a ``run_all.py`` invocation (simulator, layers, RADIC or the CARMEN-style
baseline as separate processes). Each invocation writes a folder ``<out>/<timestamp>/`` with
``tableN.md`` (ours beside the paper's), ``runs.json`` (every run's record: summary,
trajectory, events, CPU series), ``fig4.png``, ``fig5.png``, ``fig6.png`` and ``report.md``.

``all`` also runs the suites beside the tables (``--skip`` leaves some out): the clutter
suite (``--worlds`` seeded worlds, hybrid RADIC and the baseline), the fault suite (one
round of ``experiments.faults.suite_round``), the fleet (1, 5 and 10 robots) and the CPU
comparison (RADIC beside the floor mediator). It writes ``results.json`` (the headline
figures as data, with the previous published ones) and ``results.md`` (every table and
figure), and with ``--publish`` copies them and the figures into ``docs/`` and rewrites the
README's generated tables (:mod:`experiments.results`).

CPU figures are CPU seconds per simulated second (x 100), so they do not depend on the
real-time factor as long as no process is starved of the CPU: ``--rtf`` only sets how long
the runs take on the wall clock. The default keeps the busiest condition well below the
machine's two cores.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from experiments import report
from experiments import results as res
from experiments.conditions import TABLES, Condition
from experiments.runner import Progress as Bar
from experiments.runner import RunSpec, run_one

SUITES = ("clutter", "faults", "fleet", "cpu")
"""The suites ``all`` runs after the tables."""
DOCS = Path(__file__).resolve().parents[1] / "docs"
README = DOCS.parent / "README.md"
FIGURES = ("fig4.png", "fig5.png", "fig6.png", "clutter_worst.png")

FAULT_RTF = 3.0
"""Real-time factor of the fault suite's hybrid office runs (the fault tests' own)."""
FLEET_RTF = {1: 4.0, 5: 3.0, 10: 2.0}
"""Fleet size -> real-time factor: a robot's processes take about 6 % of a core per sim
second, so each size stays near one core of the two (10 robots: 63 % x 2)."""
CPU_RTF = 2.0
CPU_ROUNDS = 3
"""The CPU comparison: radic-only square at rtf 2, 3 runs each of RADIC and the floor."""

DEFAULT_RTF = {"radic": 12.0, "baseline": 4.0}
"""Real-time factor per system. A RADIC run's processes take 0.5-0.65 of a core at rtf 8
(sim, reactive, RADIC, planner); the baseline's localizer and planner take 0.7-0.93 at
rtf 4, so it runs slower to keep its single process unstarved on two cores."""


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
    p.add_argument(
        "--skip",
        default="",
        metavar="LIST",
        help=f"with all: comma-separated suites not to run, of {', '.join(SUITES)}",
    )
    p.add_argument("--worlds", type=int, default=20, help="with all: clutter worlds (default: 20)")
    p.add_argument(
        "--publish",
        action="store_true",
        help="with all: copy results.md, results.json and the figures into docs/ and "
        "rewrite the README's generated tables",
    )
    args = p.parse_args(argv)
    args.skip = {x.strip() for x in args.skip.split(",") if x.strip()}
    if not args.skip <= set(SUITES):
        p.error(
            f"--skip: unknown suite(s) {sorted(args.skip - set(SUITES))}; of {', '.join(SUITES)}"
        )
    if args.worlds < 1:
        p.error(f"--worlds must be >= 1, got {args.worlds}")
    if args.publish and args.what != "all":
        p.error("--publish goes with all")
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


def run_suites(args: argparse.Namespace, folder: Path) -> dict[str, Any]:
    """The suites ``all`` runs besides the tables (those not in ``--skip``); their rows,
    records and Markdown, each one's wall time [s] under ``wall_s``, and under ``errors``
    the suites that failed (each is reported and the others still run: what was measured
    is kept)."""
    out: dict[str, Any] = {"wall_s": {}, "markdown": [], "errors": {}}
    for name in SUITES:
        if name in args.skip:
            continue
        t0 = time.monotonic()
        try:
            SUITE_RUNNERS[name](args, folder, out)
        except Exception as exc:  # one broken suite must not lose the others' figures
            print(f"experiments: suite {name} failed: {type(exc).__name__}: {exc}", file=sys.stderr)
            out["errors"][name] = f"{type(exc).__name__}: {exc}"[:2000]
        out["wall_s"][name] = round(time.monotonic() - t0)
    return out


def rtfs_of(args: argparse.Namespace) -> dict[str, float]:
    """The real-time factor of each system's runs: ``--rtf`` for all, else the defaults."""
    return DEFAULT_RTF if args.rtf is None else dict.fromkeys(DEFAULT_RTF, args.rtf)


def _clutter_suite(args: argparse.Namespace, folder: Path, out: dict[str, Any]) -> None:
    from experiments import clutter

    rtfs = rtfs_of(args)
    sub = folder / "clutter"
    generated = clutter.generate_worlds(sub, clutter.load_seeds()[: args.worlds])
    records = clutter.run_suite(sub, generated, list(clutter.DEFAULT_MODES), rtfs)
    out["clutter_records"] = records
    clutter.write_outputs(sub, records, {w.seed: w.scenario for w, _ in generated})
    if (sub / "clutter_worst.png").exists():
        (folder / "clutter_worst.png").write_bytes((sub / "clutter_worst.png").read_bytes())
    body = clutter.markdown(records).split("\n", 1)[1]  # its own title goes
    out["markdown"] += [
        "## Unknown clutter: hybrid RADIC against the CARMEN-style baseline\n",
        body.replace("\n## ", "\n### "),
        "![The five worst clutter worlds](clutter_worst.png)\n",
    ]


def _fault_suite(args: argparse.Namespace, folder: Path, out: dict[str, Any]) -> None:
    from experiments import faults

    (folder / "faults").mkdir(exist_ok=True)
    rows = faults.suite_round(args.first_seed, set(faults.KINDS), folder / "faults", rtf=FAULT_RTF)
    out["fault_rows"] = rows
    lines = [
        "| fault | injected | survived | points lost | orphans | detail |",
        "|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {r['fault']} | {r['injected']} | {r['survived']} | {r['points_lost']} "
        f"| {r['orphans']} | {r['detail']} |"
        for r in rows
    ]
    out["markdown"] += [
        f"## Fault suite (experiments/faults.py, one round, rtf {FAULT_RTF:g})\n",
        "\n".join(lines),
        "",
    ]


def _fleet_suite(args: argparse.Namespace, folder: Path, out: dict[str, Any]) -> None:
    from experiments import suites

    out["fleet_rows"] = suites.fleet_suite(FLEET_RTF)


def _cpu_suite(args: argparse.Namespace, folder: Path, out: dict[str, Any]) -> None:
    from experiments import suites

    out["cpu"] = cpu = suites.cpu_suite(rounds=CPU_ROUNDS, rtf=CPU_RTF)
    procs = sorted({p for runs in (cpu["radic"], cpu["floor"]) for c in runs for p in c})
    lines = [
        "| in RADIC's slot | run | " + " | ".join(procs) + " |",
        "|---|---|" + "---|" * len(procs),
    ]
    for name in ("radic", "floor"):
        for i, c in enumerate(cpu[name]):
            lines.append(
                f"| {'RADIC' if name == 'radic' else 'floor mediator'} | {i + 1} | "
                + " | ".join(f"{c.get(p, math.nan):.2f}" for p in procs)
                + " |"
            )
    out["markdown"] += [
        f"## CPU: RADIC beside the floor mediator (radic-only square, rtf {CPU_RTF:g})\n",
        "Every process's CPU (% of one core) in each run; the floor mediator "
        "(benchmarks/floor_mediator.py) reads RADIC's keys with plain zenoh-python and "
        "forwards each reactive command undecoded.\n",
        "\n".join(lines),
        "",
    ]


SUITE_RUNNERS = {
    "clutter": _clutter_suite,
    "faults": _fault_suite,
    "fleet": _fleet_suite,
    "cpu": _cpu_suite,
}


def finish_all(
    args: argparse.Namespace,
    folder: Path,
    records: list[dict[str, Any]],
    started: float,
    errors: dict[str, str],
) -> list[Path]:
    """After the tables of ``all``: the suites, then ``results.json`` and ``results.md``
    (and, with ``--publish``, docs/ and the README); the files written. Suites that
    failed go into ``errors``."""
    tables_wall = round(time.monotonic() - started)
    suites = run_suites(args, folder)
    errors.update(suites["errors"])
    previous = load_results(DOCS / "results.json")
    meta = {
        "date": time.strftime("%Y-%m-%d"),
        "commit": _commit(),
        "seeds": args.seeds,
        "rtf": rtfs_of(args),
        "wall_s": {"tables": tables_wall, **suites["wall_s"]},
    }
    if suites["errors"]:
        meta["errors"] = suites["errors"]
    meta["wall_s"]["all"] = round(time.monotonic() - started)
    results = res.build(
        records=records,
        clutter_records=suites.get("clutter_records"),
        fault_rows=suites.get("fault_rows"),
        fleet_rows=suites.get("fleet_rows"),
        cpu=suites.get("cpu"),
        meta=meta,
        previous=previous,
    )
    (folder / "results.json").write_text(json.dumps(results, indent=1) + "\n")
    report_md = (folder / "report.md").read_text(encoding="utf-8")
    details = report_md.split("\n", 1)[1]  # report.md's title goes
    page = [
        "# Results\n",
        "Generated by `python -m experiments all --publish`; every figure below comes from "
        "that run (`results.json` holds the headline figures as data). The tables first sit "
        "beside the paper's figures and this project's previous ones (\"before\").\n",
        f"The run took {meta['wall_s']['all'] / 60:.1f} min on this 2-core machine ("
        + ", ".join(f"{k} {v / 60:.1f} min" for k, v in meta["wall_s"].items() if k != "all")
        + ").\n",
        "## Headline\n",
        res.readme_block(results) + "\n",
        "## Tables 2-4 in full\n",
        details.replace("\n## ", "\n### "),
        "![Fig. 4](fig4.png)\n",
        "![Fig. 5](fig5.png)\n",
        "![Fig. 6](fig6.png)\n",
        *suites["markdown"],
        *[f"Suite {k} failed: {v}\n" for k, v in suites["errors"].items()],
    ]
    (folder / "results.md").write_text("\n".join(page))
    written = [folder / "results.json", folder / "results.md"]
    if args.publish and errors:
        print(
            f"experiments: not published ({', '.join(errors)} failed); the results are in {folder}",
            file=sys.stderr,
        )
    elif args.publish:
        written += publish(folder, results)
    return written


def _commit() -> str:
    try:
        done = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            cwd=DOCS.parent,
            capture_output=True,
            text=True,
            timeout=10,
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return done.stdout.strip() or "unknown"


def load_results(path: Path) -> dict[str, Any] | None:
    """The results in ``path`` (None when there is no file); ResultsError naming it."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise res.ResultsError(f"{path}: cannot read it: {exc}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise res.ResultsError(f"{path}: not JSON ({exc.msg} at line {exc.lineno})") from None
    return res.check(data, str(path))


def publish(folder: Path, results: dict[str, Any]) -> list[Path]:
    """Copy the run's results page, data and figures into docs/ and rewrite the README's
    generated tables; the files written."""
    written = []
    for name in ("results.md", "results.json", *FIGURES):
        src = folder / name
        if src.exists():
            (DOCS / name).write_bytes(src.read_bytes())
            written.append(DOCS / name)
    README.write_text(res.splice(README.read_text(encoding="utf-8"), results, str(README)))
    written.append(README)
    return written


def readme_main(argv: list[str]) -> int:
    """``python -m experiments readme``: rewrite (or ``--check``) the generated tables of the
    README and of docs/results.md."""
    p = argparse.ArgumentParser(
        prog="python -m experiments readme",
        description="Render the generated results tables of the README and of "
        "docs/results.md from docs/results.json.",
    )
    p.add_argument("--results", type=Path, default=DOCS / "results.json", help="results file")
    p.add_argument("--readme", type=Path, default=README, help="the README to rewrite")
    p.add_argument(
        "--page",
        type=Path,
        default=DOCS / "results.md",
        help="the results page to rewrite too, if it exists (default: docs/results.md)",
    )
    p.add_argument(
        "--check",
        action="store_true",
        help="change nothing; exit 1 if a file's tables differ from the results",
    )
    args = p.parse_args(argv)
    targets = [args.readme, *([args.page] if args.page.exists() else [])]
    try:
        results = load_results(args.results)
        if results is None:
            raise res.ResultsError(f"{args.results}: no such file")
        texts = {t: t.read_text(encoding="utf-8") for t in targets}
        new = {t: res.splice(text, results, str(t)) for t, text in texts.items()}
    except (res.ResultsError, OSError) as exc:
        print(f"experiments readme: error: {exc}", file=sys.stderr)
        return 2
    stale = [t for t in targets if new[t] != texts[t]]
    if args.check:
        for t in stale:
            print(
                f"experiments readme: {t} differs from what {args.results} renders; "
                "run python -m experiments readme",
                file=sys.stderr,
            )
        return 1 if stale else 0
    for t in stale:
        t.write_text(new[t], encoding="utf-8")
        print(f"rewrote the results tables of {t}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run the selected tables; returns 0 if every run produced a summary."""
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["readme"]:
        return readme_main(argv[1:])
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
    started = time.monotonic()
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
    suite_errors: dict[str, str] = {}
    if args.what == "all":
        files += finish_all(args, folder, records, started, suite_errors)
    failed = [r for r in records if r.get("exit_code") not in (0,)]
    for f in files:
        print(f)
    if failed:
        print(
            f"experiments: {len(failed)} of {len(records)} runs did not finish cleanly "
            f"(see {log_path})",
            file=sys.stderr,
        )
    return 1 if failed or suite_errors else 0


if __name__ == "__main__":
    sys.exit(main())
