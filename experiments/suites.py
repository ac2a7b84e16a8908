"""The suites beside the paper's tables, as real ``run_all.py`` launches: the fleet and the
mediator CPU comparison (the clutter suite is :func:`experiments.clutter.run_suite`, the
fault suite :func:`experiments.faults.suite_round`).

Each returns plain JSON-able rows for :mod:`experiments.results`. CPU figures are the
launcher's ``cpu_percent``: a process's CPU seconds per simulated second x 100, as a % of
one core. Every launch hosts its router on a free port.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from experiments.runner import ROOT, free_port

FLOOR_SWAP = "radic={python} benchmarks/floor_mediator.py {bus}"
"""``benchmarks/floor_mediator.py`` in RADIC's slot: plain zenoh-python callbacks on every
key RADIC reads, each reactive command re-published raw, nothing decoded, no project code."""


class SuiteError(RuntimeError):
    """A launch of a suite that gave no summary; the message has its exit code and log tail."""


def launch(argv: list[str], *, timeout: float = 1800.0) -> dict[str, Any]:
    """One ``run_all.py ... --json`` launch (arguments after ``run_all.py``); its summary."""
    cmd = [sys.executable, str(ROOT / "run_all.py"), *argv, "--json", "--port", str(free_port())]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    lines = [ln for ln in done.stdout.splitlines() if ln.startswith("{")]
    if not lines:
        raise SuiteError(
            f"{' '.join(argv)}: no summary (exit {done.returncode}): {done.stderr[-2000:]}"
        )
    return json.loads(lines[-1])


def mean_of(cpu: dict[str, float], name: str) -> float:
    """Mean CPU [%] of the components called ``name`` (``name`` or ``name@<robot>``)."""
    vals = [v for k, v in cpu.items() if k == name or k.startswith(f"{name}@")]
    return statistics.fmean(vals) if vals else 0.0


def fleet_run(n: int, seed: int, rtf: float, sets: list[str] | tuple[str, ...] = ()) -> dict:
    """One hybrid run of the ``n``-robot floor of ``seed`` (:mod:`experiments.fleet`); its
    ``--json`` summary."""
    from experiments.fleet import generate
    from experiments.worlds import to_toml

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"fleet-{seed}-{n}.toml"
        path.write_text(to_toml(generate(seed, n)))
        argv = ["--mode", "hybrid", "--scenario", str(path), "--rtf", f"{rtf:g}"]
        argv += ["--wait-timeout", "180"]
        for item in sets:
            argv += ["--set", item]
        return launch(argv, timeout=3600.0)


def fleet_row(n: int, summary: dict[str, Any]) -> dict[str, Any]:
    """A fleet table row from a run's summary: robots ok, contacts, sim time [s], the rtf
    achieved, the summed CPU [%] and per-robot means of RADIC, reactive and planner."""
    robots = summary.get("robots", {})
    cpu = summary.get("cpu_percent", {})
    return {
        "robots": n,
        "ok": sum(1 for r in robots.values() if r.get("ok")),
        "of": len(robots),
        "contacts": summary.get("contacts"),
        "sim_time_s": summary.get("sim_time_s"),
        "rtf": summary.get("rtf_achieved"),
        "cpu_sum": round(sum(cpu.values()), 2),
        "sim": cpu.get("sim"),
        "radic": round(mean_of(cpu, "radic"), 2),
        "reactive": round(mean_of(cpu, "reactive"), 2),
        "planner": round(mean_of(cpu, "planner"), 2),
    }


def fleet_suite(rtfs: dict[int, float], *, seed: int = 0) -> list[dict[str, Any]]:
    """The fleet table: one hybrid run per size (the keys of ``rtfs``, each run at its
    real-time factor) on the floor of ``seed``; each row also gives the rtf asked for."""
    return [{**fleet_row(n, fleet_run(n, seed, rtf)), "rtf_asked": rtf} for n, rtf in rtfs.items()]


def cpu_suite(*, rounds: int = 3, rtf: float = 2.0) -> dict[str, Any]:
    """RADIC beside the floor mediator: radic-only square, ``rounds`` launches of each,
    interleaved round by round (so drift in the machine's speed hits both alike); the floor
    runs are bounded by the first RADIC run's sim time (they never finish the plan). Returns
    every run's per-process CPU [%] under ``radic`` and ``floor``."""
    runs: dict[str, list[dict[str, float]]] = {"radic": [], "floor": []}
    base = ["--mode", "radic-only", "--scenario", "square", "--rtf", f"{rtf:g}"]
    bound: list[str] = []
    for _ in range(rounds):
        first = launch(base)
        runs["radic"].append(first["cpu_percent"])
        if not bound:
            bound = ["--time-limit", f"{first['sim_time_s']:.1f}"]
        runs["floor"].append(launch([*base, "--swap", FLOOR_SWAP, *bound])["cpu_percent"])
    return {"rtf": rtf, "rounds": rounds, **runs}
