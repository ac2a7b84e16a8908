"""CPU and accuracy of the localizer component against the simulator (prints numbers; not a test).

One ``run_all.py`` run of a launch written for the purpose: the simulator, the reactive
layer wandering (it drives), the localizer, and, unless ``--no-baseline``, the CARMEN-style
baseline navigator with its motor command remapped away (``baseline/cmd_vel``: it drives
nothing and has no goal, so what it spends is its Monte Carlo localizer at carmen.ini's
settings plus its laser map updates). The launcher's referee judges the localizer's pose
(``localizer/pose``) against the ground truth.

Prints, for ``--sim-seconds`` of sim time on ``--scenario`` (odometry error on unless
``--no-odometry-error``), at ``--rtf`` (1: real time, as the issue's CPU target is stated):

* ``cpu_percent`` of each component: process CPU seconds / sim seconds x 100, as the
  launcher's ``--json`` summary counts it (from the moment every component is alive);
* the localizer's pose error against the truth: mean and max [m] over its published poses,
  each compared with the first truth sample at or after its stamp (as the summary's
  ``loc_error_m``), and the heading error (mean, max) [rad].

Usage: python benchmarks/bench_localizer.py [--scenario office] [--sim-seconds 60] [--rtf 1]
       [--no-baseline] [--no-odometry-error] [--set KEY=VALUE] [--localizer-arg=--particles=150]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

SIM = (
    '[[component]]\nname = "sim"\ncommand = ["{python}", "-m", "sim", "--scenario", '
    '"{scenario}", "{sets}", "--rtf", "{rtf}", "{bus}"]\n'
)
REACTIVE = (
    '[[component]]\nname = "reactive"\ncommand = ["{python}", "-m", "components.reactive", '
    '"--seed", "{seed}", "{bus}"]\n'
)
BASELINE = (
    '[[component]]\nname = "baseline"\ncommand = ["{python}", "-m", "components.baseline", '
    '"--scenario", "{scenario}", "{sets}", "{bus}"]\nremaps = { cmd_vel = "baseline/cmd_vel" }\n'
)


def launch_text(localizer_args: list[str], baseline: bool) -> str:
    """The benchmark's launch description (TOML): the referee judges the localizer's pose;
    nothing receives a task, the reactive layer wanders."""
    extra = "".join(f", {json.dumps(a)}" for a in localizer_args)
    localizer = (
        '[[component]]\nname = "localizer"\ncommand = ["{python}", "-m", '
        f'"components.localizer", "--scenario", "{{scenario}}", "{{sets}}"{extra}, "{{bus}}"]\n'
    )
    head = (
        'name = "bench-localizer"\n[task]\npoints = "none"\ngoal = "none"\n'
        '[referee]\nstatus = ""\nestimate = "localizer/pose"\njudge = "truth"\nwander = true\n'
    )
    return head + SIM + REACTIVE + localizer + (BASELINE if baseline else "")


def pose_errors(estimates: list, trajectory: list) -> tuple[np.ndarray, np.ndarray]:
    """Position [m] and heading [rad] error of each (t, x, y, theta) estimate against the
    first truth sample at or after its time."""
    est = np.asarray(estimates, dtype=float).reshape(-1, 4)
    tru = np.asarray(trajectory, dtype=float).reshape(-1, 4)
    i = np.clip(np.searchsorted(tru[:, 0], est[:, 0]), 0, len(tru) - 1)
    pos = np.hypot(est[:, 1] - tru[i, 1], est[:, 2] - tru[i, 2])
    head = np.abs((est[:, 3] - tru[i, 3] + np.pi) % (2 * np.pi) - np.pi)
    return pos, head


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; returns the exit code (0, or run_all's when it produced nothing)."""
    p = argparse.ArgumentParser(
        prog="python benchmarks/bench_localizer.py",
        description=__doc__.split("\n\n")[0],
    )
    p.add_argument("--scenario", default="office", help="scenario (default: %(default)s)")
    p.add_argument(
        "--sim-seconds", type=float, default=60.0, help="sim time [s] to run (default: %(default)s)"
    )
    p.add_argument("--rtf", type=float, default=1.0, help="real-time factor (default: %(default)s)")
    p.add_argument("--port", type=int, default=7491, help="router port (default: %(default)s)")
    p.add_argument(
        "--no-baseline", action="store_true", help="do not run the baseline for comparison"
    )
    p.add_argument(
        "--no-odometry-error", action="store_true", help="simulate perfect odometry instead"
    )
    p.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="scenario override"
    )
    p.add_argument(
        "--localizer-arg",
        action="append",
        default=[],
        metavar="ARG",
        help="extra argument for the localizer, e.g. --localizer-arg=--particles=150",
    )
    args = p.parse_args(argv)
    sets = [f"odometry_error={'false' if args.no_odometry_error else 'true'}", *args.set]
    with tempfile.TemporaryDirectory() as tmp:
        launch = Path(tmp) / "bench.toml"
        launch.write_text(launch_text(args.localizer_arg, not args.no_baseline))
        record = Path(tmp) / "run.json"
        cmd = [
            sys.executable,
            str(ROOT / "run_all.py"),
            "--launch",
            str(launch),
            "--scenario",
            args.scenario,
            *[a for s in sets for a in ("--set", s)],
            "--time-limit",
            f"{args.sim_seconds:g}",
            "--rtf",
            f"{args.rtf:g}",
            "--port",
            str(args.port),
            "--json",
            "--record",
            str(record),
        ]
        proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        if not record.exists():
            print(proc.stderr[-3000:], file=sys.stderr)
            return proc.returncode or 1
        run = json.loads(record.read_text())
    summary = run["summary"]
    pos, head = pose_errors(run["estimates"], run["trajectory"])
    print(
        f"scenario {args.scenario}, {args.sim_seconds:g} s of sim time at rtf {args.rtf:g}, "
        f"{' '.join(sets)}; {os.cpu_count()} CPUs"
    )
    print(f"robot travelled {summary['distance_m']:.1f} m, {summary['contacts']} contact(s)")
    for name, cpu in sorted(summary["cpu_percent"].items()):
        print(f"  cpu_percent {name:<10} {cpu:6.2f} % of a core")
    if pos.size:
        print(
            f"localizer pose error over {pos.size} poses: position mean {pos.mean():.3f} m, "
            f"max {pos.max():.3f} m; heading mean {head.mean():.3f} rad, max {head.max():.3f} rad"
        )
    else:
        print("localizer published no pose")
    return 0


if __name__ == "__main__":
    sys.exit(main())
