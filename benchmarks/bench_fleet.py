"""A fleet in hybrid mode: 1, 5 and 10 robots on a large seeded floor (prints numbers; not a
test).

For each fleet size, ``experiments/fleet.py`` generates the floor of ``--seed`` (20 m x
14 m, known boxes) with that many robots, each crossing it to a goal of its own, and one
``run_all.py --mode hybrid --rtf R --json`` run launches the simulator (one for every
robot) and, per robot, a reactive layer, a planner and a RADIC. Printed per size:

* ``ok``: robots whose own summary is ok (goal reached, no contact), of the fleet;
* ``contacts``: contacts over every robot (ground truth);
* ``sim_s``: sim seconds until the last robot arrived;
* ``rtf``: the real-time factor achieved (sim seconds per wall second, from readiness to
  the end), against the ``--rtf`` asked for;
* ``cpu_sum``: the CPU of every process of the run, summed (``cpu_percent``: CPU seconds
  per sim second x 100), and ``cores``: the same as cores busy in wall time
  (``cpu_sum`` x ``rtf`` / 100; the machine has 2);
* ``sim``, ``radic``, ``reactive``, ``planner``: the simulator's CPU, and the mean per
  robot of the others.

Usage: python benchmarks/bench_fleet.py [--sizes 1,5,10] [--seed 0] [--rtf 1]
       [--set KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from experiments.suites import fleet_row, fleet_run  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    """Run the sizes and print the table."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sizes", default="1,5,10", help="fleet sizes, comma-separated")
    p.add_argument("--seed", type=int, default=0, help="the floor's seed")
    p.add_argument("--rtf", type=float, default=1.0, help="real-time factor asked for")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE")
    args = p.parse_args(argv)
    try:
        sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
    except ValueError:
        p.error(f"--sizes: expected integers separated by commas, got {args.sizes!r}")
    print(
        f"{'robots':>6} {'ok':>7} {'contacts':>8} {'sim_s':>7} {'rtf':>6} {'cpu_sum':>8} "
        f"{'cores':>6} {'sim':>6} {'radic':>6} {'reactive':>8} {'planner':>7}",
        flush=True,
    )
    for n in sizes:
        s = fleet_run(n, args.seed, args.rtf, args.sets)
        row = fleet_row(n, s)
        rtf = row["rtf"] if row["rtf"] is not None else float("nan")
        print(
            f"{n:>6} {row['ok']:>3}/{row['of']:<3} {row['contacts']:>8} "
            f"{row['sim_time_s']:>7.1f} {rtf:>6.2f} {row['cpu_sum']:>8.1f} "
            f"{row['cpu_sum'] * rtf / 100:>6.2f} {row['sim'] or 0:>6.1f} "
            f"{row['radic']:>6.2f} {row['reactive']:>8.2f} {row['planner']:>7.2f}",
            flush=True,
        )
        robots = s.get("robots", {})
        bad = {rid: r.get("failed") for rid, r in robots.items() if not r.get("ok")}
        if bad:
            print(f"       not ok: {bad}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
