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
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from experiments.fleet import generate  # noqa: E402
from experiments.worlds import to_toml  # noqa: E402


def run(n: int, seed: int, rtf: float, sets: list[str], port: int) -> dict:
    """One hybrid run of the ``n``-robot floor of ``seed``; its ``--json`` summary."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"fleet-{seed}-{n}.toml"
        path.write_text(to_toml(generate(seed, n)))
        cmd = [sys.executable, "run_all.py", "--mode", "hybrid", "--scenario", str(path)]
        cmd += ["--rtf", f"{rtf:g}", "--json", "--port", str(port), "--wait-timeout", "180"]
        for item in sets:
            cmd += ["--set", item]
        proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=3600)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    if not lines:
        tail = proc.stderr[-3000:]
        raise SystemExit(f"no summary for {n} robots (exit {proc.returncode}):\n{tail}")
    return json.loads(lines[-1])


def mean_of(cpu: dict[str, float], name: str) -> float:
    """Mean CPU [%] of the components called ``name`` (``name`` or ``name@<robot>``)."""
    vals = [v for k, v in cpu.items() if k == name or k.startswith(f"{name}@")]
    return statistics.fmean(vals) if vals else 0.0


def main(argv: list[str] | None = None) -> int:
    """Run the sizes and print the table."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sizes", default="1,5,10", help="fleet sizes, comma-separated")
    p.add_argument("--seed", type=int, default=0, help="the floor's seed")
    p.add_argument("--rtf", type=float, default=1.0, help="real-time factor asked for")
    p.add_argument("--port", type=int, default=7471, help="router port of the runs")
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
        s = run(n, args.seed, args.rtf, args.sets, args.port)
        robots = s.get("robots", {})
        ok = sum(1 for r in robots.values() if r.get("ok"))
        cpu = s["cpu_percent"]
        total = sum(cpu.values())
        rtf = s.get("rtf_achieved", float("nan"))
        print(
            f"{n:>6} {ok:>3}/{len(robots):<3} {s['contacts']:>8} {s['sim_time_s']:>7.1f} "
            f"{rtf:>6.2f} {total:>8.1f} {total * rtf / 100:>6.2f} {cpu.get('sim', 0):>6.1f} "
            f"{mean_of(cpu, 'radic'):>6.2f} {mean_of(cpu, 'reactive'):>8.2f} "
            f"{mean_of(cpu, 'planner'):>7.2f}",
            flush=True,
        )
        bad = {rid: r.get("failed") for rid, r in robots.items() if not r.get("ok")}
        if bad:
            print(f"       not ok: {bad}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
