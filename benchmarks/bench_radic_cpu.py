"""RADIC's process CPU in the square run, beside the transport floor of any mediator.

Runs ``run_all.py --mode radic-only --scenario square`` (real processes over zenoh) N
times, then, in the same invocation, the same launch N times each with RADIC swapped for

* ``benchmarks/passthrough_mediator.py`` ("pass-through"), which receives the reactive
  commands and the encoders over the project's bus and forwards every command unchanged:
  the least any mediator built on ``protocol.bus`` must do, and
* ``benchmarks/floor_mediator.py`` ("floor"), plain zenoh with no project code: callbacks
  on zenoh's threads for every key RADIC reads, each reactive payload re-published raw from
  the callback, nothing decoded: the least any Python mediator on this bus must do, and
* ``benchmarks/runner_mediator.py`` ("runner"): every key RADIC reads, through the node
  runner and the codec, each reactive command forwarded and nothing else done; the step
  from the floor to it is the project's plumbing, from it to RADIC is RADIC's own work.

The figures are the launcher's ``cpu_percent``: the process's CPU seconds per simulated
second x 100, as a % of one core, median over the runs with the range. Besides the
mediator's it prints every other process's median (sim, reactive), and the ratios of RADIC's
median to the floor's and to the pass-through's. Issue target, radic-only square at
``--rtf 2``, 3 runs of each variant, medians: RADIC <= 1.0 % of a core and <= 1.6x the
floor mediator in the same invocation. The other variants' runs are bounded by the first
RADIC run's sim time, since they never finish the plan; the variants take turns, round by
round, so slow drift in the machine's speed hits all of them alike. Each launch hosts its
router on a free port, so concurrent launches on port 7447 do not interfere.

    .venv/bin/python benchmarks/bench_radic_cpu.py [--runs N] [--rtf F] [--set KEY=VALUE]
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from experiments.suites import FLOOR_SWAP, SuiteError, launch  # noqa: E402

PASSTHROUGH = "radic={python} benchmarks/passthrough_mediator.py {bus}"
FLOOR = FLOOR_SWAP
RUNNER = "radic={python} benchmarks/runner_mediator.py {bus}"
VARIANTS = ("radic", "pass-through", "floor", "runner")
TARGET_CPU = 1.0
TARGET_RATIO = 1.6


def run(rtf: float, sets: list[str], extra: list[str]) -> dict:
    """One radic-only square launch (:func:`experiments.suites.launch`); its JSON summary."""
    argv = ["--mode", "radic-only", "--scenario", "square", "--rtf", str(rtf)]
    argv += [a for s in sets for a in ("--set", s)]
    try:
        return launch([*argv, *extra], timeout=600)
    except SuiteError as exc:
        raise SystemExit(f"run failed: {exc}") from None


def main() -> None:
    """Run and print."""
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        epilog="Variants: radic (the real mediator), pass-through "
        "(benchmarks/passthrough_mediator.py, project bus) and floor "
        "(benchmarks/floor_mediator.py, plain zenoh) and runner "
        "(benchmarks/runner_mediator.py, RADIC's inputs through the node runner). 4 x runs "
        "launches, each "
        "the plan's sim time / rtf plus a few seconds of start-up.",
    )
    ap.add_argument("--runs", type=int, default=3, help="launches per variant (default 3)")
    ap.add_argument("--rtf", type=float, default=2.0, help="simulator real-time factor (default 2)")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="scenario override for every run (e.g. sonar=false), repeatable",
    )
    a = ap.parse_args()
    if a.runs < 1 or not a.rtf > 0:
        ap.error("--runs must be >= 1 and --rtf > 0")
    rows: dict[str, list[dict]] = {name: [] for name in VARIANTS}
    swaps = {"pass-through": PASSTHROUGH, "floor": FLOOR, "runner": RUNNER}
    bounded: list[str] = []
    for _ in range(a.runs):
        # One round runs every variant once, so drift in the machine's speed (large on
        # this shared virtual machine) hits all of them alike.
        rows["radic"].append(run(a.rtf, a.set, []))
        if not bounded:
            bounded = ["--time-limit", f"{rows['radic'][0]['sim_time_s']:.1f}"]
        for name, swap in swaps.items():
            rows[name].append(run(a.rtf, a.set, ["--swap", swap, *bounded]))
    others = sorted({p for rs in rows.values() for r in rs for p in r["cpu_percent"]} - {"radic"})
    print(
        f"square, radic-only, rtf {a.rtf:g}, {a.runs} runs each"
        + (f", --set {' '.join(a.set)}" if a.set else "")
    )
    print(
        f"{'mediator':<14} {'ok':>5} {'sim s':>7} {'CPU % (median)':>15} {'range':>14}"
        + "".join(f" {p + ' %':>11} {'range':>13}" for p in others)
    )
    med = {}
    for name, rs in rows.items():
        cpu = [r["cpu_percent"]["radic"] for r in rs]
        med[name] = statistics.median(cpu)
        ok = sum(bool(r["ok"]) for r in rs)
        sim_s = statistics.median(r["sim_time_s"] for r in rs)
        line = (
            f"{name:<14} {ok:>2}/{len(rs):<2} {sim_s:7.1f}"
            f" {med[name]:15.2f} {min(cpu):6.2f}-{max(cpu):<6.2f}"
        )
        for p in others:
            vals = [r["cpu_percent"][p] for r in rs if p in r["cpu_percent"]]
            line += (
                f" {statistics.median(vals):11.2f} {min(vals):6.2f}-{max(vals):<6.2f}"
                if vals
                else f" {'-':>11} {'':13}"
            )
        print(line)
    print(
        f"RADIC above the pass-through floor: {med['radic'] - med['pass-through']:.2f} "
        f"% of one core; target for RADIC: < 1 %"
    )

    def ratio(name: str) -> str:
        return f"{med['radic'] / med[name]:.2f}x" if med[name] > 0 else "n/a"

    print(
        f"RADIC / floor (medians): {ratio('floor')} (target <= {TARGET_RATIO:g}x); "
        f"RADIC / pass-through: {ratio('pass-through')}"
    )
    print(
        f"split of RADIC's median: floor {med['floor']:.2f} + project plumbing "
        f"{med['runner'] - med['floor']:.2f} (runner - floor) + RADIC's own work "
        f"{med['radic'] - med['runner']:.2f} (radic - runner) % of one core"
    )
    verdict = med["radic"] <= TARGET_CPU and (
        med["floor"] > 0 and med["radic"] / med["floor"] <= TARGET_RATIO
    )
    print(
        f"target (RADIC <= {TARGET_CPU:g} % and <= {TARGET_RATIO:g}x floor): "
        f"{'met' if verdict else 'not met'}"
    )


if __name__ == "__main__":
    main()
