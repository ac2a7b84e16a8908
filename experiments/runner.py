"""Run conditions through ``run_all.py`` as real processes and collect their records."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from experiments.conditions import Condition

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class RunSpec:
    """One run: a condition, a seed, the real-time factor and where its record goes."""

    condition: Condition
    seed: int
    rtf: float
    record: Path


def free_port() -> int:
    """A free TCP port on 127.0.0.1 for this run's router."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def command(spec: RunSpec) -> list[str]:
    """The ``run_all.py`` command line of one run."""
    c = spec.condition
    argv = [
        sys.executable,
        str(ROOT / "run_all.py"),
        "--mode",
        c.mode,
        "--scenario",
        c.scenario,
        "--rtf",
        f"{spec.rtf:g}",
        "--json",
        "--no-picture",  # the tables' figures are drawn from the records
        "--record",
        str(spec.record),
        "--port",
        str(free_port()),
    ]
    for item in c.overrides(spec.seed):
        argv += ["--set", item]
    return argv


def run_one(spec: RunSpec, *, log: TextIO, timeout: float = 900.0) -> dict[str, Any]:
    """Run one condition and seed; returns its record (with ``summary``) or an error record."""
    argv = command(spec)
    started = time.monotonic()
    # each run's folder (per-component logs, summary) beside its record, not in ./runs
    env = {**os.environ, "RADIC_RUNS_DIR": str(spec.record.parent / "logs")}
    proc = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=log, text=True, env=env)
    try:
        out, _ = proc.communicate(timeout=timeout)
        code: int | None = proc.returncode
    except subprocess.TimeoutExpired:
        # SIGTERM lets run_all stop its components (they run in their own sessions, so a
        # SIGKILL of run_all alone would orphan them); SIGKILL only if it does not exit
        proc.send_signal(signal.SIGTERM)
        try:
            out, _ = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
        code = None
    wall = time.monotonic() - started
    record: dict[str, Any] = {}
    if spec.record.exists():
        try:
            record = json.loads(spec.record.read_text())
        except json.JSONDecodeError as exc:
            record = {"error": f"{spec.record}: unreadable record: {exc}"}
    summary = record.get("summary")
    if summary is None:
        summary = {"ok": False, "failed": "no summary"}
        lines = [x for x in (out or "").strip().splitlines() if x.startswith("{")]
        if lines:
            try:
                summary = json.loads(lines[-1])
            except json.JSONDecodeError:
                summary = {"ok": False, "failed": f"unreadable summary line: {lines[-1][:200]}"}
        if code is None:
            summary["failed"] = f"timed out after {timeout:g} s of wall time"
        record["summary"] = summary
    record.update(
        condition=spec.condition.label,
        table=spec.condition.table,
        scenario=spec.condition.scenario,
        speed=spec.condition.speed,
        system=spec.condition.system,
        floating_points=spec.condition.floating_points,
        seed=spec.seed,
        rtf=spec.rtf,
        exit_code=code,
        wall_s=round(wall, 2),
        command=argv,
    )
    return record


class Progress:
    """A one-line progress bar on a terminal stream."""

    def __init__(self, *, total: int, stream: TextIO, width: int = 30) -> None:
        """``total`` items, drawn on ``stream``, ``width`` characters wide."""
        self.total, self.done, self.stream, self.width = total, 0, stream, width
        self.started = time.monotonic()

    def show(self, label: str) -> None:
        """Redraw the bar with ``label`` as the current item."""
        frac = self.done / self.total if self.total else 1.0
        filled = int(frac * self.width)
        elapsed = time.monotonic() - self.started
        eta = elapsed / self.done * (self.total - self.done) if self.done else 0.0
        bar = "#" * filled + "-" * (self.width - filled)
        self.stream.write(
            f"\r[{bar}] {self.done}/{self.total} {elapsed:5.0f}s eta {eta:4.0f}s  {label:<44.44s}"
        )
        self.stream.flush()

    def step(self, label: str) -> None:
        """Count one finished item."""
        self.done += 1
        self.show(label)
        if self.done == self.total:
            self.stream.write("\n")
            self.stream.flush()
