"""Shutdown benchmark: how long each component takes to exit on SIGINT and on SIGTERM.

    .venv/bin/python benchmarks/bench_shutdown.py [--repeat N]

Starts a router and, one at a time, each built-in component (sim, reactive, planner, RADIC,
the CARMEN-style baseline) on the square scenario; waits for its liveliness token (it is
up, its session open, its subscriptions declared), sends the signal, and times the wait
until the process has exited (target: under 1 s, with the zenoh session closed in a
finally). Prints per component the median and max over ``--repeat`` runs and the exit
codes. Prints numbers; asserts nothing.
"""

from __future__ import annotations

import argparse
import asyncio
import signal
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from protocol.bus import ZenohBus  # noqa: E402
from protocol.router import open_router  # noqa: E402

SCENARIO = ["--scenario", "square"]
COMMANDS = {
    "sim": ["-m", "sim", *SCENARIO, "--rtf", "1"],
    "reactive": ["-m", "components.reactive"],
    "planner": ["-m", "components.planner", *SCENARIO],
    "radic": ["-m", "radic", *SCENARIO],
    "baseline": ["-m", "components.baseline", *SCENARIO],
}


async def one(endpoint: str, name: str, signum: int) -> tuple[float, int]:
    """Start component ``name``, wait until alive, signal it; (seconds to exit, code)."""
    proc = subprocess.Popen(
        [sys.executable, *COMMANDS[name], "--connect", endpoint, "--log-level", "WARNING"],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    watcher = ZenohBus.open("bench-shutdown", connect=[endpoint])
    try:
        await watcher.wait_alive([(name, "r1")], timeout=60)
        start = time.monotonic()
        proc.send_signal(signum)
        while proc.poll() is None:
            if time.monotonic() - start > 30:
                proc.kill()
                break
            await asyncio.sleep(0.002)
        return time.monotonic() - start, proc.wait()
    finally:
        await watcher.aclose()
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def main() -> None:
    """Run and print."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs per component and signal")
    a = ap.parse_args()
    if a.repeat < 1:
        ap.error("--repeat must be >= 1")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    endpoint = f"tcp/127.0.0.1:{port}"
    router = open_router([endpoint])
    try:
        print(f"{'component':<10} {'signal':<8} {'median [ms]':>12} {'max [ms]':>9}  exit codes")
        for name in COMMANDS:
            for signum in (signal.SIGINT, signal.SIGTERM):
                res = [asyncio.run(one(endpoint, name, signum)) for _ in range(a.repeat)]
                ms = [1e3 * r[0] for r in res]
                codes = sorted({r[1] for r in res})
                print(
                    f"{name:<10} {signal.Signals(signum).name:<8} "
                    f"{statistics.median(ms):12.1f} {max(ms):9.1f}  {codes}"
                )
    finally:
        router.close()  # type: ignore[attr-defined]
    print("target: every component exits in under 1000 ms")


if __name__ == "__main__":
    main()
