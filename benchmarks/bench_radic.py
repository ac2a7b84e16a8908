"""RADIC benchmarks: update() cost per call, and the mediator process's latency and CPU.

1. Core: the median over repeats of the mean cost per on_reactive() call (Fig. 2 +
   to_cmd), with 10 plan points in M and with 10,000 queued, and the ratio (targets:
   < 20 us; ratio <= 1.5); and with 10 goals all active (no blocking goals). The robot
   sits still, so the active goal is never reached and every call does the full work:
   the active goal's conditions, updateGoal, chooseAction.
2. Process (``--process S``): a router, ``python -m radic`` and, in this process, a fake
   reactive layer (cmd_vel at 20 Hz on reactive/cmd_vel) and a fake base (encoders at
   50 Hz), for S wall seconds, with a 10,000-point plan queued. Each reactive command is
   stamped with time.monotonic() in ``t``; RADIC copies ``t`` into its cmd_vel (F3), so an
   observer session (a separate client of the router, as the simulator is) measures
   publish-to-receive latency of the reactive command directly (the path without RADIC)
   and of RADIC's cmd_vel (the path through RADIC): p50/p99 of each and of the per-command
   difference (RADIC's added latency). It also reports the radic process's CPU time over
   the run as % of one core (utime+stime from /proc), at this real-time load.

    .venv/bin/python benchmarks/bench_radic.py [--calls N] [--repeats R] [--process S]
"""

from __future__ import annotations

import argparse
import asyncio
import os
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from radic.core import NoBlocking  # noqa: E402
from radic.dead_reckoning import WheelGeometry  # noqa: E402
from radic.navigation import NavConfig, NavigationRadic  # noqa: E402


def cost_per_call(
    n_points: int, calls: int, repeats: int, all_active: bool = False, **cfg: object
) -> float:
    """Median over ``repeats`` of the mean wall time per update [s]. ``all_active``: the
    goals get no blocking goals (every one acts in chooseAction) instead of §4.1's ordered
    blocking (one acts, the rest wait)."""
    nav = NavigationRadic(
        config=NavConfig(**cfg), geometry=WheelGeometry(), start_pose=(0.0, 0.0, 0.0)
    )
    if all_active:
        nav.strategy = NoBlocking()
    nav.on_encoders(0.0, 0, 0)
    nav.submit_plan(t=0.0, plan_id=1, points=[(5.0 + i, 0.0) for i in range(n_points)])
    nav.on_reactive(t=0.0, v=0.2, w=0.0)  # the plan enters M (not timed)
    out = []
    t = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            t += 0.1
            nav.on_reactive(t=t, v=0.2, w=0.05)
        out.append((time.perf_counter() - start) / calls)
    assert len(nav.core.memory) >= n_points  # nothing was reached
    return statistics.median(out)


def _cpu_seconds(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as fh:
        fields = fh.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _pct(values: list[float], q: float) -> float:
    v = sorted(values)
    return v[min(len(v) - 1, int(q * len(v)))]


MEDIATORS = {
    "RADIC": ["-m", "radic", "--start", "0,0,0", "--log-level", "WARNING"],
    # plain zenoh-python, forwarding from zenoh's callback: the least any mediator adds
    "floor": [str(ROOT / "benchmarks" / "floor_mediator.py")],
}


def process_bench(seconds: float, name: str = "RADIC") -> None:
    """Run one mediator process under a real-time load and print latency and CPU."""
    from protocol.router import open_router

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    endpoint = f"tcp/127.0.0.1:{port}"
    router = open_router([endpoint])
    proc = subprocess.Popen(
        [sys.executable, *MEDIATORS[name], "--connect", endpoint],
        cwd=ROOT,
    )
    try:
        res = asyncio.run(_timed_run(endpoint, proc.pid, seconds))
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        router.close()  # type: ignore[attr-defined]
    d, th = res["direct"], res["through"]
    added = [th[t] - d[t] for t in th if t in d]
    print(
        f"process run ({name}): {seconds:g} s wall, reactive 20 Hz + encoders 50 Hz, "
        f"10,000-point plan queued; {len(res['sent'])} commands sent, "
        f"{len(d)} seen direct, {len(th)} through the mediator"
    )
    for label, lat in (
        ("direct", list(d.values())),
        ("through mediator", list(th.values())),
        ("added", added),
    ):
        ms = [x * 1e3 for x in lat]
        print(f"  {label:<18} p50 {_pct(ms, 0.5):7.3f} ms   p99 {_pct(ms, 0.99):7.3f} ms")
    print(f"  mediator process CPU: {100 * res['cpu'] / res['span']:.2f} % of one core")


async def _timed_run(endpoint: str, pid: int, seconds: float) -> dict[str, object]:
    from protocol import keys
    from protocol.bus import Fifo, ZenohBus
    from protocol.messages import CmdVel, Encoders, Plan

    pub = ZenohBus.open("bench-radic-pub", connect=[endpoint])
    obs = ZenohBus.open("bench-radic-obs", connect=[endpoint])
    direct: dict[float, float] = {}
    through: dict[float, float] = {}

    async def watch(sub: object, out: dict[float, float]) -> None:
        async for m in sub:  # type: ignore[attr-defined]
            out[m.t] = time.monotonic() - m.t

    try:
        sd = obs.subscribe(keys.reactive_cmd_vel(), CmdVel, Fifo())
        st = obs.subscribe(keys.cmd_vel(), CmdVel, Fifo())
        tasks = [
            asyncio.ensure_future(watch(sd, direct)),
            asyncio.ensure_future(watch(st, through)),
        ]
        await obs.wait_alive([("radic", keys.DEFAULT_ROBOT)], timeout=60)
        await asyncio.sleep(0.5)  # let subscriptions propagate through the router
        now = time.monotonic()
        pub.publish(keys.encoders(), Encoders(t=now, left=0, right=0))
        pts = tuple((5.0 + 0.1 * i, 0.0) for i in range(10_000))
        pub.publish(keys.plan(), Plan(t=now, plan_id=1, points=pts, speed=0.2))
        await asyncio.sleep(0.5)
        # one command so the plan enters M (convert_goal of 10,000 points) before timing
        pub.publish(keys.reactive_cmd_vel(), CmdVel(t=time.monotonic(), v=0.3, w=0.0))
        await asyncio.sleep(0.5)
        direct.clear()
        through.clear()
        sent: list[float] = []
        cpu0, t0 = _cpu_seconds(pid), time.monotonic()
        k = 0
        while time.monotonic() - t0 < seconds:
            k += 1
            now = time.monotonic()
            pub.publish(keys.encoders(), Encoders(t=now, left=10 * k, right=10 * k))
            if k % 5 in (0, 3):  # 2 of every 5 encoder periods: 20 Hz against 50 Hz
                pub.publish(keys.reactive_cmd_vel(), CmdVel(t=now, v=0.3, w=0.05))
                sent.append(now)
            await asyncio.sleep(max(0.0, t0 + 0.02 * k - time.monotonic()))
        span = time.monotonic() - t0
        cpu = _cpu_seconds(pid) - cpu0
        await asyncio.sleep(1.0)
        for t in tasks:
            t.cancel()
        sent_set = set(sent)
        return {
            "sent": sent,
            "span": span,
            "cpu": cpu,
            "direct": {t: v for t, v in direct.items() if t in sent_set},
            "through": {t: v for t, v in through.items() if t in sent_set},
        }
    finally:
        await pub.aclose()
        await obs.aclose()


def main() -> None:
    """Run and print."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=20_000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument(
        "--process",
        type=float,
        default=0.0,
        metavar="S",
        help="also run the process benchmark for S wall seconds, for RADIC and then for "
        "the plain-zenoh floor mediator (benchmarks/floor_mediator.py)",
    )
    a = ap.parse_args()
    rows = []
    for label, cfg in (
        ("defaults", {}),
        ("floating+timeout", {"floating_points": True, "goal_timeout": 1e9}),
    ):
        small = cost_per_call(10, a.calls, a.repeats, **cfg)
        big = cost_per_call(10_000, a.calls, a.repeats, **cfg)
        rows.append((label, small, big))
    print(f"{'config':<18} {'10 goals [us]':>14} {'10k queued [us]':>16} {'ratio':>6}")
    for label, small, big in rows:
        print(f"{label:<18} {small * 1e6:14.2f} {big * 1e6:16.2f} {big / small:6.2f}")
    active = cost_per_call(10, a.calls, a.repeats, all_active=True)
    print(
        f"{'10 goals all active':<18} {active * 1e6:14.2f}   (no blocking: every goal's "
        "update_goal and choose_action run)"
    )
    print("targets: < 20 us per update with 10 goals; ratio <= 1.5")
    if a.process > 0:
        for name in MEDIATORS:
            process_bench(a.process, name)


if __name__ == "__main__":
    main()
