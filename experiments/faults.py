"""The fault suite: real runs of ``run_all.py`` with faults injected from outside.

Each fault returns a plain dict of what was injected and what came of it, so the tests
(``tests/faults``) assert on it and ``benchmarks/bench_faults.py`` tabulates it:

* :func:`kill_each_in_turn`: ``kill -9`` of every component in turn, each at a seeded
  random sim time, during hybrid office with ``--restart all``;
* :func:`flood`: at least 10,000 malformed and hostile payloads at 500/s or more on every
  key (``protocol.fuzz``) during a hybrid run;
* :func:`stop_by_signal`: SIGINT or SIGTERM mid-run;
* :func:`kill_launcher`: ``kill -9`` of the launcher itself.

Runs are bounded by sim time; waits poll the run's log or the process table (readiness),
never a fixed sleep. The process table is read from ``/proc`` (Linux).
"""

from __future__ import annotations

import contextlib
import json
import os
import random
import re
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from experiments import metrics

ROOT = Path(__file__).resolve().parent.parent
READY_TIMEOUT = 60.0
"""Wall seconds for a run to get ready; generous because the machine is shared."""
ORPHAN_LIMIT = 2.0
"""No process of a run may be alive this long [s] after its launcher died."""
HYBRID_OFFICE = ("--mode", "hybrid", "--scenario", "office")
HYBRID_NAMES = {"sim", "reactive", "planner", "radic"}
POLL_S = 0.05
"""How often a wait polls the log or the process table [s of wall time]."""


# --- the process table ----------------------------------------------------------------------


def _stat_fields(pid: int) -> list[bytes] | None:
    """The fields of /proc/<pid>/stat after ``(comm)``: state, ppid, ...; None if gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_bytes()
    except OSError:
        return None
    return stat[stat.rindex(b")") + 2 :].split()


def alive(pid: int) -> bool:
    """Whether ``pid`` runs: a zombie (dead, not yet reaped) counts as dead."""
    fields = _stat_fields(pid)
    return fields is not None and fields[0] not in (b"Z", b"X")


def descendants(pid: int) -> set[int]:
    """Every live process below ``pid`` (children, grandchildren, ...)."""
    parent: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            fields = _stat_fields(int(entry))
            if fields is not None and fields[0] not in (b"Z", b"X"):
                parent[int(entry)] = int(fields[1])
    out: set[int] = set()
    frontier = [pid]
    while frontier:
        p = frontier.pop()
        kids = [c for c, pp in parent.items() if pp == p]
        out.update(kids)
        frontier.extend(kids)
    return out


def wait_dead(pids: set[int], limit: float) -> tuple[float, set[int]]:
    """Poll until none of ``pids`` is alive or ``limit`` s passed; returns the seconds it
    took and the pids still alive."""
    t0 = time.monotonic()
    while True:
        left = {p for p in pids if alive(p)}
        elapsed = time.monotonic() - t0
        if not left or elapsed >= limit:
            return elapsed, left
        time.sleep(POLL_S)


def kill_left(pids: set[int]) -> None:
    """SIGKILL whatever of ``pids`` is still alive."""
    for pid in pids:
        if alive(pid):
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.kill(pid, signal.SIGKILL)


def wait_for_text(path: Path, needle: str, timeout: float = READY_TIMEOUT) -> str:
    """Poll the log ``path`` until it contains ``needle``; returns its text."""
    deadline = time.monotonic() + timeout
    text = ""
    while time.monotonic() < deadline:
        if path.exists():
            text = path.read_text(errors="replace")
            if needle in text:
                return text
        time.sleep(POLL_S)
    raise AssertionError(f"no {needle!r} in {path} after {timeout} s:\n{text[-4000:]}")


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


# --- a run ----------------------------------------------------------------------------------

_STARTED = re.compile(r"^\[run_all\] started (\S+) \(pid (\d+)\)")
_STATUS_T = re.compile(r"^\[run_all\] t=\s*([0-9.]+) s")


@dataclass
class Run:
    """A ``run_all.py`` process in its own session: stderr to ``log``, its ``--json``
    summary to ``log`` with the suffix ``.json``."""

    log: Path
    args: tuple[str, ...]
    port: int = field(default_factory=free_port)
    proc: subprocess.Popen[bytes] | None = None

    @property
    def out(self) -> Path:
        """Where the run's stdout (its JSON summary last) goes."""
        return self.log.with_suffix(".json")

    def start(self) -> Run:
        """Start it; returns itself."""
        with self.log.open("w") as err, self.out.open("w") as out:
            self.proc = subprocess.Popen(
                [sys.executable, str(ROOT / "run_all.py"), *self.args]
                + ["--port", str(self.port), "--json"],
                cwd=ROOT,
                stdout=out,
                stderr=err,
                start_new_session=True,
            )
        return self

    @property
    def pid(self) -> int:
        """The launcher's pid."""
        assert self.proc is not None
        return self.proc.pid

    def text(self) -> str:
        """The log so far."""
        return self.log.read_text(errors="replace") if self.log.exists() else ""

    def wait_for(self, needle: str, timeout: float = READY_TIMEOUT) -> str:
        """Poll the log until it contains ``needle``; returns the log."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            text = self.text()
            if needle in text:
                return text
            if self.proc is not None and self.proc.poll() is not None:
                break
            time.sleep(POLL_S)
        raise AssertionError(f"no {needle!r} in {self.log}:\n{self.text()[-4000:]}")

    def ready(self, names: set[str]) -> set[int]:
        """Wait until every component is alive; returns every process of the run."""
        text = self.wait_for("[run_all] alive:")
        started = self.pids(text)
        if set(started) != names:
            raise AssertionError(f"started {sorted(started)}, expected {sorted(names)}")
        return descendants(self.pid)

    @staticmethod
    def pids(text: str) -> dict[str, int]:
        """Each component's newest pid, from the log's ``started`` lines."""
        out = {}
        for line in text.splitlines():
            m = _STARTED.match(line)
            if m:
                out[m.group(1)] = int(m.group(2))
        return out

    def sim_time(self) -> float:
        """The newest sim time [s] of the launcher's status lines (0 before the first)."""
        t = 0.0
        for line in self.text().splitlines()[-50:]:
            m = _STATUS_T.match(line)
            if m:
                t = float(m.group(1))
        return t

    def wait_sim_time(self, t: float, timeout: float) -> None:
        """Poll the status lines until sim time ``t`` [s] has passed."""
        deadline = time.monotonic() + timeout
        while self.sim_time() < t:
            if time.monotonic() > deadline or (self.proc and self.proc.poll() is not None):
                raise AssertionError(f"sim time {t} s not reached:\n{self.text()[-3000:]}")
            time.sleep(POLL_S)

    def finish(self, timeout: float) -> tuple[int, dict[str, Any]]:
        """Wait for the exit; returns (exit code, summary)."""
        assert self.proc is not None
        code = self.proc.wait(timeout)
        lines = self.out.read_text().strip().splitlines() if self.out.exists() else []
        if not lines:
            raise AssertionError(f"no summary (exit {code}):\n{self.text()[-4000:]}")
        return code, json.loads(lines[-1])

    def stop(self) -> None:
        """SIGKILL the launcher and its whole run, if anything is left."""
        run = descendants(self.pid) if self.proc is not None else set()
        if self.proc is not None and self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(30)
        kill_left(run)


def reached_in_order(record: dict[str, Any], plan_id: int | None) -> tuple[bool, list[int]]:
    """Whether the ``reached`` events of ``plan_id`` in a ``--record`` file name each point
    once and in order; returns that and the indices."""
    idx = [
        e["index"]
        for e in record.get("events", [])
        if e.get("kind") == "reached" and e.get("plan_id") == plan_id
    ]
    return idx == sorted(set(idx)) and idx == list(range(len(idx))), idx


# --- the faults -----------------------------------------------------------------------------


def _lost(summary: dict[str, Any], record: dict[str, Any]) -> dict[str, int]:
    """``points_lost``: the task's points the navigator did not reach (skipped or never
    reported); ``truth_missed``: those the robot did not pass within the referee's epsilon
    in ground truth, in order; ``truth_missed_2eps`` likewise within twice that. Dead
    reckoning with office's odometry error already passes its points 0.09-0.199 m away
    with epsilon 0.2 m in a clean run, so a fault that costs a centimetre shows at epsilon
    but not at twice it, where a lost or skipped point (a metre or more away) still does."""
    total = int(summary.get("total", 0))
    points = [tuple(p) for p in record.get("plan", {}).get("points", [])]
    xy = [(x, y) for _, x, y, _ in record.get("trajectory", [])]
    eps = float(summary.get("truth_epsilon_m", 0.0))
    passed = metrics.points_reached_in_order(xy, points, 2 * eps) if points else 0
    return {
        "points_lost": max(0, total - int(summary.get("reached", 0))),
        "truth_missed": max(0, total - int(summary.get("truth_reached", total))),
        "truth_missed_2eps": len(points) - passed,
    }


def kill_each_in_turn(
    workdir: Path,
    *,
    seed: int = 0,
    rtf: float = 2.0,
    names: tuple[str, ...] = ("sim", "reactive", "planner", "radic"),
    window: tuple[float, float] = (4.0, 44.0),
) -> dict[str, Any]:
    """``kill -9`` each of ``names`` in turn at seeded random sim times in ``window`` [s]
    during hybrid office with ``--restart all``. Returns what was injected and survived,
    the points lost (the task's points not passed in truth), how long each restarted
    component took to be alive again [s of wall time], and the run's summary."""
    rng = random.Random(seed)
    times = sorted(rng.uniform(*window) for _ in names)
    order = list(names)
    rng.shuffle(order)
    record = workdir / "record.json"
    run = Run(
        workdir / "run_all.log",
        (*HYBRID_OFFICE, "--rtf", f"{rtf:g}", "--restart", "all", "--record", str(record)),
    ).start()
    injected: list[dict[str, Any]] = []
    try:
        run.ready(HYBRID_NAMES)
        for name, t_kill in zip(order, times, strict=True):
            run.wait_sim_time(t_kill, timeout=READY_TIMEOUT + t_kill / rtf * 4)
            before = run.text().count(f"started {name} ")
            pid = run.pids(run.text())[name]
            resumed_before = run.text().count("resumed from checkpoint")
            t0 = time.monotonic()
            os.kill(pid, signal.SIGKILL)
            # back: started again, and its liveliness seen by the launcher's status line
            deadline = t0 + READY_TIMEOUT
            while run.text().count(f"started {name} ") <= before:
                if time.monotonic() > deadline:
                    raise AssertionError(f"{name} was not restarted:\n{run.text()[-3000:]}")
                time.sleep(POLL_S)
            kill = {
                "component": name,
                "sim_time_s": round(run.sim_time(), 2),
                "restart_s": round(time.monotonic() - t0, 3),
            }
            if name == "radic":
                # RADIC logs its resume at the first message it handles, which it answers
                # with a motor command: kill -9 to driving again, on the wall clock
                resumed = resumed_before + 1
                while run.text().count("resumed from checkpoint") < resumed:
                    if time.monotonic() > deadline:
                        raise AssertionError(f"RADIC did not resume:\n{run.text()[-3000:]}")
                    time.sleep(POLL_S)
                kill["resume_s"] = round(time.monotonic() - t0, 3)
            injected.append(kill)
        code, summary = run.finish(timeout=600.0)
    finally:
        run.stop()
    data = json.loads(record.read_text()) if record.exists() else {}
    in_order, indices = reached_in_order(data, data.get("plan", {}).get("plan_id"))
    return {
        "fault": "kill -9 each component",
        "injected": len(injected),
        "survived": len(injected) if code == 0 and summary.get("ok") else 0,
        **_lost(summary, data),
        "reached_once_in_order": in_order,
        "reached_indices": indices,
        "kills": injected,
        "exit": code,
        "summary": summary,
        "log": run.text(),
    }


def flood(
    workdir: Path, *, seed: int = 3, count: int = 10_000, rate: float = 700.0, rtf: float = 2.0
) -> dict[str, Any]:
    """``count`` malformed and hostile payloads at ``rate`` per second on every key during
    hybrid office; returns what the flooder sent, the outcome and the log's size."""
    record = workdir / "record.json"
    run = Run(
        workdir / "run_all.log", (*HYBRID_OFFICE, "--rtf", f"{rtf:g}", "--record", str(record))
    ).start()
    try:
        procs = run.ready(HYBRID_NAMES)
        sent = subprocess.run(
            [sys.executable, "-m", "protocol.fuzz", "--connect", f"tcp/127.0.0.1:{run.port}"]
            + ["--count", str(count), "--rate", f"{rate:g}", "--seed", str(seed)],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=READY_TIMEOUT + count / 100,
        )
        during = run.proc is not None and run.proc.poll() is None
        if sent.returncode != 0:
            raise AssertionError(f"the flooder failed: {sent.stderr[-2000:]}")
        stats = json.loads(sent.stdout.strip().splitlines()[-1])
        died = sorted(p for p in procs if not alive(p))
        code, summary = run.finish(timeout=600.0)
    finally:
        run.stop()
    text = run.text()
    return {
        "fault": "flood of bad input",
        "injected": int(stats["sent"]),
        "survived": int(stats["sent"]) if code == 0 and summary.get("ok") else 0,
        **_lost(summary, json.loads(record.read_text()) if record.exists() else {}),
        "flood": stats,
        "during_run": during,
        "died_during_flood": died,
        "restarted_or_died": ("exited" in text) or ("restarting" in text),
        "log_bytes": len(text.encode()),
        "exit": code,
        "summary": summary,
        "log": text,
    }


def stop_by_signal(workdir: Path, signum: int, *, rtf: float = 2.0) -> dict[str, Any]:
    """SIGINT or SIGTERM to the launcher mid-run (a plan under way); returns the exit
    code, the seconds to exit and the processes left behind."""
    run = Run(workdir / "run_all.log", (*HYBRID_OFFICE, "--rtf", f"{rtf:g}")).start()
    left: set[int] = set()
    try:
        procs = run.ready(HYBRID_NAMES)
        run.wait_for("goal sent")
        run.wait_for("points 1/")  # a plan is being followed
        t0 = time.monotonic()
        os.kill(run.pid, signum)
        assert run.proc is not None
        code = run.proc.wait(30.0)
        took = time.monotonic() - t0
        _, left = wait_dead(procs, ORPHAN_LIMIT)
    finally:
        run.stop()
        kill_left(left)
    return {
        "fault": signal.Signals(signum).name,
        "injected": 1,
        "survived": int(code == 128 + signum and not left),
        "exit": code,
        "exit_s": round(took, 3),
        "orphans": len(left),
    }


def kill_launcher(workdir: Path, *, rtf: float = 1.0) -> dict[str, Any]:
    """``kill -9`` of the launcher once its run is ready; returns how long the last of its
    processes lived on [s] and how many outlived :data:`ORPHAN_LIMIT`."""
    run = Run(
        workdir / "run_all.log",
        ("--mode", "radic-only", "--scenario", "square", "--rtf", f"{rtf:g}"),
    ).start()
    left: set[int] = set()
    try:
        procs = run.ready({"sim", "reactive", "radic"})
        os.kill(run.pid, signal.SIGKILL)
        elapsed, left = wait_dead(procs, ORPHAN_LIMIT)
    finally:
        run.stop()
        kill_left(left)
    return {
        "fault": "kill -9 launcher",
        "injected": 1,
        "survived": int(not left),
        "processes": len(procs),
        "gone_s": round(elapsed, 3),
        "orphans": len(left),
    }


def spoof(
    workdir: Path, *, count: int = 2000, rate: float = 500.0, rtf: float = 4.0
) -> dict[str, Any]:
    """Well-formed spoofed input that only ``--secure`` keeps out (``protocol.fuzz --spoof``:
    stamps far in the past or future, encoders jumping 2**31 ticks) during a radic-only
    square; returns whether every component stayed alive. The mission itself may suffer."""
    run = Run(
        workdir / "run_all.log",
        ("--mode", "radic-only", "--scenario", "square", "--rtf", f"{rtf:g}"),
    ).start()
    try:
        procs = run.ready({"sim", "reactive", "radic"})
        sent = subprocess.run(
            [sys.executable, "-m", "protocol.fuzz", "--connect", f"tcp/127.0.0.1:{run.port}"]
            + ["--count", str(count), "--rate", f"{rate:g}", "--spoof"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=READY_TIMEOUT + count / 100,
        )
        if sent.returncode != 0:
            raise AssertionError(f"the flooder failed: {sent.stderr[-2000:]}")
        stats = json.loads(sent.stdout.strip().splitlines()[-1])
        died = sorted(p for p in procs if not alive(p))
        running = run.proc is not None and run.proc.poll() is None
        if running:
            os.kill(run.pid, signal.SIGINT)
        code, summary = run.finish(timeout=60.0)
    finally:
        run.stop()
    return {
        "fault": "spoofed well-formed input",
        "injected": int(stats["sent"]),
        "survived": int(stats["sent"]) if not died else 0,
        "died": died,
        "ran_through": running,
        "exit": code,
        "summary": summary,
        "log": run.text(),
    }


KINDS = ("kill", "flood", "signal", "launcher")
"""The fault kinds of :func:`suite_round`."""
_RESUMED = re.compile(r"resumed from checkpoint .*? taken at t=([0-9.]+) s")


def suite_round(i: int, kinds: set[str], tmp: Path, *, rtf: float = 2.0) -> list[dict[str, Any]]:
    """Every fault of round ``i`` (a subset of :data:`KINDS`), each run in a folder of its
    own under ``tmp``, the hybrid runs at real-time factor ``rtf``; each a result row:
    ``fault``, ``injected``, ``survived``, ``points_lost``, ``truth_missed`` (at epsilon and
    2 epsilon), ``orphans``, ``detail``."""
    rows: list[dict[str, Any]] = []
    if "kill" in kinds:
        d = tmp / f"kill{i}"
        d.mkdir()
        out = kill_each_in_turn(d, seed=i, rtf=rtf)
        resumed = [float(m) for m in _RESUMED.findall(out["log"])]
        rows.append(
            {
                **_suite_row(out),
                "orphans": 0,
                "detail": "; ".join(
                    f"{k['component']}@{k['sim_time_s']:.0f}s back in {k['restart_s']:.2f}s"
                    for k in out["kills"]
                )
                + "".join(
                    f"; RADIC driving {k['resume_s']:.2f} s after kill -9"
                    for k in out["kills"]
                    if "resume_s" in k
                )
                + (f" (checkpoint of t={resumed[0]:.1f} s)" if resumed else "")
                + ("" if out["reached_once_in_order"] else f"; ORDER {out['reached_indices']}"),
            }
        )
    if "flood" in kinds:
        d = tmp / f"flood{i}"
        d.mkdir()
        out = flood(d, seed=i, rtf=rtf)
        rows.append(
            {
                **_suite_row(out),
                "orphans": 0,
                "detail": f"{out['flood']['rate']:.0f}/s, "
                f"{out['flood'].get('hostile', 0)} hostile, log {out['log_bytes'] / 1e3:.0f} kB",
            }
        )
    if "signal" in kinds:
        for signum in (signal.SIGINT, signal.SIGTERM):
            d = tmp / f"sig{signum}-{i}"
            d.mkdir()
            out = stop_by_signal(d, signum, rtf=rtf)
            rows.append(
                {**_suite_row(out), "detail": f"exit {out['exit']} in {out['exit_s']:.2f} s"}
            )
    if "launcher" in kinds:
        d = tmp / f"launcher{i}"
        d.mkdir()
        out = kill_launcher(d)
        rows.append(
            {**_suite_row(out), "detail": f"{out['processes']} gone in {out['gone_s']:.2f} s"}
        )
    return rows


def _suite_row(out: dict[str, Any]) -> dict[str, Any]:
    return {
        "fault": out["fault"],
        "injected": out["injected"],
        "survived": out["survived"],
        "points_lost": out.get("points_lost", 0),
        "truth_missed": out.get("truth_missed", 0),
        "truth_missed_2eps": out.get("truth_missed_2eps", 0),
        "orphans": out.get("orphans", 0),
    }
