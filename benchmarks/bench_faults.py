"""Fault benchmark: the fault suite of ``tests/faults`` run N times, as a table.

    .venv/bin/python benchmarks/bench_faults.py [-n 3] [--only kill,flood,signal,launcher]

Each round runs, on real processes (``experiments.faults``):

* ``kill -9`` of sim, reactive, planner and RADIC in turn, at seeded random sim times, during
  hybrid office with ``--restart all`` (seed = round);
* a flood of 10,000 malformed and hostile payloads at 700/s on every key during hybrid office;
* SIGINT and SIGTERM mid-run;
* ``kill -9`` of the launcher.

Prints per fault: faults injected, faults survived (the mission still ok, or the run
stopped cleanly with no process left), points lost (task points not passed in truth),
orphans, and the times that matter (a restarted component's wall seconds until the
launcher started it again; the launcher's exit time on a signal). Prints numbers; asserts
nothing.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from experiments import faults  # noqa: E402

KINDS = faults.KINDS


def main(argv: list[str] | None = None) -> int:
    """Run the rounds and print the table (and, with ``--json``, the rows)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("-n", "--rounds", type=int, default=3, help="rounds (default: 3)")
    p.add_argument(
        "--only", default=",".join(KINDS), help=f"comma-separated subset of {', '.join(KINDS)}"
    )
    p.add_argument("--json", action="store_true", help="also print every row as JSON")
    args = p.parse_args(argv)
    kinds = {k.strip() for k in args.only.split(",") if k.strip()}
    if args.rounds < 1 or not kinds <= set(KINDS):
        p.error(f"--rounds must be >= 1 and --only a subset of {', '.join(KINDS)}")
    rows: list[dict[str, Any]] = []
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="bench-faults-") as tmp:
        for i in range(args.rounds):
            for row in faults.suite_round(i, kinds, Path(tmp)):
                rows.append(row)
                print(
                    f"round {i}: {row['fault']:<24} injected {row['injected']:>6} "
                    f"survived {row['survived']:>6} lost {row['points_lost']} "
                    f"(truth missed {row['truth_missed']} at eps, "
                    f"{row['truth_missed_2eps']} at 2 eps) "
                    f"orphans {row['orphans']}  {row['detail']}",
                    flush=True,
                )
    print(f"\n{args.rounds} round(s) in {time.monotonic() - t0:.0f} s\n")
    print(
        "| fault | rounds | faults injected | faults survived | points lost "
        "| missed in truth (eps / 2 eps) | orphans |"
    )
    print("|---|---|---|---|---|---|---|")
    for fault in dict.fromkeys(r["fault"] for r in rows):
        mine = [r for r in rows if r["fault"] == fault]
        print(
            f"| {fault} | {len(mine)} | {sum(r['injected'] for r in mine)} | "
            f"{sum(r['survived'] for r in mine)} | {sum(r['points_lost'] for r in mine)} | "
            f"{sum(r['truth_missed'] for r in mine)} / "
            f"{sum(r['truth_missed_2eps'] for r in mine)} | "
            f"{sum(r['orphans'] for r in mine)} |"
        )
    exits = [
        float(r["detail"].split(" in ")[1].split()[0])
        for r in rows
        if r["fault"] in ("SIGINT", "SIGTERM")
    ]
    if exits:
        med = statistics.median(exits)
        print(f"\nexit on a signal: median {med:.2f} s, max {max(exits):.2f} s")
    if args.json:
        print(json.dumps(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
