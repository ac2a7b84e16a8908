"""Per-call costs of the CARMEN-style baseline's cores (prints numbers; not a test).

* MCL: one motion update, one laser integration (250 particles, 181 beams, laser_skip 3,
  i.e. 61 beams) and the resampling, as ``MonteCarloLocalizer.update`` runs them.
* Navigator: one full replan as run on a laser scan: map update from the scan (cost window
  rebuilt), the whole-grid dynamic program from the goal, hill-climbing and smoothing, on
  6 x 6 m and 20 x 20 m maps at 0.05 and 0.1 m cells.
* Processes (unless ``--no-cpu``): the baseline's cpu_percent and RADIC's on the same square
  run, side by side in one invocation (``run_all.py --mode baseline`` and
  ``--mode radic-only`` on scenario ``square``, at ``--rtf`` 1 by default, i.e. real time
  as on the paper's robot). The paper saw about 46 % (CARMEN) against 3 % (RADIC); the
  ratio here is reported as measured, neither side tuned for it.

Usage: python benchmarks/bench_baseline.py [--repeat N] [--no-cpu] [--rtf R] [--port P]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from components.baseline.mcl import MonteCarloLocalizer  # noqa: E402
from components.baseline.navigator import ConventionalPlanner  # noqa: E402
from components.grid import OccupancyGrid  # noqa: E402


def office(size: float, res: float) -> OccupancyGrid:
    """A square room of side ``size`` [m] with walls, a partition with a door, and boxes."""
    t = 0.1
    s = size
    polys = [
        ((0, 0), (s, 0), (s, t), (0, t)),
        ((0, s - t), (s, s - t), (s, s), (0, s)),
        ((0, 0), (t, 0), (t, s), (0, s)),
        ((s - t, 0), (s, 0), (s, s), (s - t, s)),
        # partition at x = s/2 with a 1 m door near the top
        ((s / 2, 0), (s / 2 + t, 0), (s / 2 + t, s - 2.0), (s / 2, s - 2.0)),
        ((s * 0.2, s * 0.3), (s * 0.3, s * 0.3), (s * 0.3, s * 0.4), (s * 0.2, s * 0.4)),
        ((s * 0.7, s * 0.6), (s * 0.8, s * 0.6), (s * 0.8, s * 0.7), (s * 0.7, s * 0.7)),
    ]
    return OccupancyGrid.from_polygons((0, 0, s, s), polys, resolution=res)


def cast(occ, res, pose, angles, rmax):
    x, y, th = pose
    steps = np.arange(0.0, rmax, res / 2.0)
    ang = th + angles[:, None]
    ix = np.floor((x + steps * np.cos(ang)) / res).astype(int)
    iy = np.floor((y + steps * np.sin(ang)) / res).astype(int)
    ny, nx = occ.shape
    inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
    hit = np.where(inside, occ[np.clip(iy, 0, ny - 1), np.clip(ix, 0, nx - 1)], True)
    return np.where(hit.any(axis=1), steps[np.argmax(hit, axis=1)], rmax)


def timed(fn, repeat: int) -> tuple[float, float]:
    """(median, max) wall time [ms] of ``fn`` over ``repeat`` calls after one warm-up."""
    fn()
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        samples.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(samples), max(samples)


def bench_mcl(repeat: int) -> None:
    grid = office(6.0, 0.05)
    angles = np.linspace(-math.pi / 2, math.pi / 2, 181)
    pose = (1.0, 1.0, 0.3)
    ranges = cast(grid.occupied, 0.05, pose, angles, 8.0)
    t0 = time.perf_counter()
    mcl = MonteCarloLocalizer(occupied=grid.occupied, resolution=0.05, origin=grid.origin)
    build = (time.perf_counter() - t0) * 1e3
    mcl.initialize(*pose, std_xy=0.1, std_theta=0.05)
    state = {"x": 0.0}

    def step_motion() -> None:
        state["x"] += 0.02
        mcl.motion_update((state["x"], 0.0, 0.0))

    def step_full() -> None:
        state["x"] += 0.02
        mcl.motion_update((state["x"], 0.0, 0.0))
        mcl.sensor_update(ranges, angles, 8.0)

    med_m, max_m = timed(step_motion, repeat)
    med_f, max_f = timed(step_full, repeat)
    n = mcl.config.num_particles
    beams = len(range(0, 181, mcl.config.laser_skip))
    print(f"MCL build (6x6 m @ 0.05 m, likelihood field): {build:8.2f} ms")
    print(f"MCL motion update ({n} particles):             {med_m:8.3f} ms median, {max_m:.3f} max")
    print(
        f"MCL motion+laser+resample ({n} p, 181 beams, skip "
        f"{mcl.config.laser_skip} = {beams}): {med_f:8.3f} ms median, {max_f:.3f} max"
    )


def bench_replan(size: float, res: float, repeat: int) -> None:
    grid = office(size, res)
    t0 = time.perf_counter()
    planner = ConventionalPlanner(occupied=grid.occupied, resolution=res, origin=grid.origin)
    build = (time.perf_counter() - t0) * 1e3
    angles = np.linspace(-math.pi / 2, math.pi / 2, 181)
    pose = (1.0, 1.0, 0.6)
    goal = (size - 1.0, 1.0)  # on the other side of the partition: through the door
    # An unknown box 1.2 m ahead, as the laser sees it.
    truth = grid.occupied.copy()
    bx, by = int((1.0 + 1.2 * math.cos(0.6)) / res), int((1.0 + 1.2 * math.sin(0.6)) / res)
    k = max(1, int(0.2 / res))
    truth[by - k : by + k, bx - k : bx + k] = True
    ranges = cast(truth, res, pose, angles, 8.0)

    def replan() -> None:
        planner.update_map(pose, ranges, angles, 8.0)
        path = planner.plan(pose, goal)
        assert path, "no path"

    med, mx = timed(replan, repeat)
    ny, nx = grid.occupied.shape
    print(
        f"replan {size:4.0f}x{size:<3.0f}m @ {res:.2f} m ({nx}x{ny} cells): "
        f"{med:9.2f} ms median, "
        f"{mx:9.2f} max   (planner build {build:.1f} ms; at 5 Hz = "
        f"{min(100.0, med * 5 / 10):.0f}% of a core)"
    )


ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run_mode(mode: str, rtf: float, port: int) -> dict:
    """One ``run_all.py --json`` run of the square; its summary (the last stdout line)."""
    cmd = [
        sys.executable,
        os.path.join(ROOT, "run_all.py"),
        "--mode",
        mode,
        "--scenario",
        "square",
        "--rtf",
        str(rtf),
        "--port",
        str(port),
        "--json",
    ]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=900)
    lines = [ln for ln in proc.stdout.splitlines() if ln.strip().startswith("{")]
    if not lines:
        tail = "\n".join(proc.stderr.splitlines()[-5:])
        raise RuntimeError(f"run_all --mode {mode} gave no summary (rc {proc.returncode}):\n{tail}")
    return json.loads(lines[-1])


def bench_cpu(rtf: float, port: int) -> None:
    print(f"\nsquare run, side by side (run_all.py --rtf {rtf}; cpu_percent of one core):")
    base = run_mode("baseline", rtf, port)
    radic = run_mode("radic-only", rtf, port + 1)
    for name, res in (("CARMEN-style baseline", base), ("RADIC (radic-only)", radic)):
        cpu = res.get("cpu_percent", {})
        parts = ", ".join(f"{k} {v:.2f}%" for k, v in cpu.items())
        print(
            f"  {name:22s} ok={res.get('ok')} reached {res.get('reached')}/{res.get('total')}"
            f" sim {res.get('sim_time_s')} s, {res.get('distance_m')} m, contacts "
            f"{res.get('contacts')}; cpu: {parts}"
        )
    b = base.get("cpu_percent", {}).get("baseline")
    r = sum(v for k, v in radic.get("cpu_percent", {}).items() if k in ("radic", "reactive"))
    rr = radic.get("cpu_percent", {}).get("radic")
    if b is not None and rr:
        print(
            f"  baseline / radic process: {b:.2f}% / {rr:.2f}% = {b / rr:.1f}x; "
            f"baseline / (radic + reactive): {b:.2f}% / {r:.2f}% = {b / r:.1f}x "
            f"(paper: 46.3% / 2.9% = 16x)"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=20, help="timed calls per case (default 20)")
    ap.add_argument("--no-cpu", action="store_true", help="skip the side-by-side process runs")
    ap.add_argument("--rtf", type=float, default=1.0, help="sim real-time factor (default 1)")
    ap.add_argument("--port", type=int, default=17480, help="router port for the runs")
    args = ap.parse_args()
    print(
        f"CARMEN-style baseline core benchmark — Python {platform.python_version()}, "
        f"numpy {np.__version__}, {platform.machine()}, {os.cpu_count()} CPUs"
    )
    bench_mcl(max(args.repeat, 50))
    for size in (6.0, 20.0):
        for res in (0.1, 0.05):
            bench_replan(size, res, args.repeat if size < 10 else max(3, args.repeat // 4))
    if not args.no_cpu:
        bench_cpu(args.rtf, args.port)


if __name__ == "__main__":
    main()
