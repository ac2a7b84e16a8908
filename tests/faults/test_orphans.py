"""No orphans: every process of a run dies with the launcher, however the launcher dies.

Real processes throughout: run_all.py with its components, and small probes built on
``protocol.node.run_node`` for the parent-death signal and its portable fallback.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from protocol.node import ORPHAN_EXIT_S, PARENT_ENV
from tests.conftest import ROOT, free_port, stop_process

TIMEOUT = 60.0  # wall seconds to get ready; generous because the machine is shared
ORPHAN_LIMIT = 2.0  # the bound: no process of the run alive 2 s after kill -9

pytestmark = pytest.mark.skipif(
    not Path("/proc/self/stat").exists(), reason="reads the process table from /proc"
)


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
    """Poll every 50 ms until none of ``pids`` is alive or ``limit`` s passed; returns the
    seconds it took and the pids still alive."""
    t0 = time.monotonic()
    while True:
        left = {p for p in pids if alive(p)}
        elapsed = time.monotonic() - t0
        if not left or elapsed >= limit:
            return elapsed, left
        time.sleep(0.05)  # polling the process table, not synchronising on a sleep


def wait_for_text(path: Path, needle: str, timeout: float = TIMEOUT) -> str:
    """Poll the log ``path`` until it contains ``needle``; returns its text."""
    deadline = time.monotonic() + timeout
    text = ""
    while time.monotonic() < deadline:
        if path.exists():
            text = path.read_text()
            if needle in text:
                return text
        time.sleep(0.05)  # polling a log for readiness, not synchronising on a sleep
    raise AssertionError(f"no {needle!r} in {path} after {timeout} s:\n{text}")


def kill_left(pids: set[int]) -> None:
    for pid in pids:
        if alive(pid):
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.kill(pid, signal.SIGKILL)


# --- the launcher ---------------------------------------------------------------------------


def start_run(log: Path) -> subprocess.Popen[bytes]:
    with log.open("w") as fh:
        return subprocess.Popen(
            [sys.executable, "run_all.py", "--mode", "radic-only", "--scenario", "square"]
            + ["--rtf", "1", "--port", str(free_port()), "--json"],
            cwd=ROOT,
            stdout=subprocess.DEVNULL,
            stderr=fh,
            start_new_session=True,
        )


def started_pids(text: str) -> dict[str, int]:
    out = {}
    for line in text.splitlines():
        if line.startswith("[run_all] started "):
            out[line.split()[2]] = int(line.split("(pid ")[1].split(")")[0])
    return out


def ready_run(log: Path) -> tuple[subprocess.Popen[bytes], set[int]]:
    """A launcher whose components are all alive on the bus, and every process below it."""
    proc = start_run(log)
    try:
        text = wait_for_text(log, "[run_all] alive:")
        started = started_pids(text)
        assert set(started) == {"sim", "reactive", "radic"}, text
        run = descendants(proc.pid)
        assert set(started.values()) <= run, (started, run)
    except BaseException:
        stop_process(proc)
        raise
    return proc, run


def test_kill_9_of_the_launcher_leaves_no_process_alive_2_s_later(tmp_path: Path) -> None:
    log = tmp_path / "run_all.log"
    proc, run = ready_run(log)
    left: set[int] = set(run)
    try:
        os.kill(proc.pid, signal.SIGKILL)
        elapsed, left = wait_dead(run, ORPHAN_LIMIT)
        proc.wait(TIMEOUT)
        print(f"\nlast of {len(run)} processes gone {elapsed:.3f} s after kill -9")
        assert not left, (
            f"alive {ORPHAN_LIMIT} s after kill -9 of the launcher: {sorted(left)}\n"
            + log.read_text()
        )
        assert elapsed <= ORPHAN_LIMIT
    finally:
        stop_process(proc)
        kill_left(left)


def test_sigterm_to_the_launcher_ends_the_run_and_leaves_no_orphans(tmp_path: Path) -> None:
    log = tmp_path / "run_all.log"
    proc, run = ready_run(log)
    left: set[int] = set(run)
    try:
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        # bounded: the components stop on SIGTERM well inside the launcher's 3 s grace
        code = proc.wait(15.0)
        took = time.monotonic() - t0
        _, left = wait_dead(run, ORPHAN_LIMIT)
        assert code == 128 + signal.SIGTERM, log.read_text()
        assert took < 10.0, f"run_all took {took:.1f} s to stop on SIGTERM"
        assert not left, f"alive after run_all stopped: {sorted(left)}\n" + log.read_text()
    finally:
        stop_process(proc)
        kill_left(left)


# --- the node's side: probes on run_node ----------------------------------------------------

PROBE = textwrap.dedent(
    """
    import argparse, asyncio, sys, time
    sys.path.insert(0, {root!r})
    from protocol import node

    if {no_pdeathsig!r}:
        node._set_pdeathsig = lambda signum: True  # leave only the portable fallback

    async def main(bus, args):
        bus.ready()
        print("probe ready", file=sys.stderr, flush=True)
        try:
            await asyncio.Event().wait()
        finally:
            if {hang!r}:
                time.sleep(60)  # a shutdown that hangs, the event loop blocked

    parser = argparse.ArgumentParser()
    node.add_bus_args(parser)
    sys.exit(node.run_node("orphan-probe", parser.parse_args(), main))
    """
)

MIDDLE = textwrap.dedent(
    """
    import os, subprocess, sys, time
    env = dict(os.environ)
    env.pop({env!r}, None)
    if sys.argv[1] == "launcher":
        env[{env!r}] = str(os.getpid())
    child = subprocess.Popen(sys.argv[2:], env=env)
    print(child.pid, flush=True)
    time.sleep(120)
    """
)


def close(proc: subprocess.Popen[str]) -> None:
    if proc.stdout is not None:
        proc.stdout.close()


def probe_argv(endpoint: str, *, no_pdeathsig: bool = False, hang: bool = False) -> list[str]:
    code = PROBE.format(root=str(ROOT), no_pdeathsig=no_pdeathsig, hang=hang)
    return [sys.executable, "-c", code, "--connect", endpoint]


def start_under_middle(
    argv: list[str], log: Path, *, as_launcher: bool = True
) -> tuple[subprocess.Popen[str], int]:
    """Start ``argv`` as the child of a middle process (a launcher if ``as_launcher``: it
    sets the variable run_all.py sets); returns the middle process and the probe's pid."""
    with log.open("w") as fh:
        middle = subprocess.Popen(
            [sys.executable, "-c", MIDDLE.format(env=PARENT_ENV)]
            + ["launcher" if as_launcher else "shell", *argv],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=fh,
            text=True,
            start_new_session=True,
        )
    assert middle.stdout is not None
    return middle, int(middle.stdout.readline())


def orphan_probe(
    router: str, tmp_path: Path, *, no_pdeathsig: bool, hang: bool = False
) -> tuple[float, str]:
    """kill -9 the probe's launcher; returns how long the probe outlived it, and its log."""
    log = tmp_path / "probe.log"
    argv = probe_argv(router, no_pdeathsig=no_pdeathsig, hang=hang)
    middle, probe = start_under_middle(argv, log)
    try:
        wait_for_text(log, "probe ready")
        middle.kill()
        elapsed, left = wait_dead({probe}, ORPHAN_LIMIT)
        assert not left, "probe outlived its launcher:\n" + log.read_text()
        return elapsed, log.read_text()
    finally:
        stop_process(middle)
        kill_left({probe})
        close(middle)


def test_parent_death_signal_stops_the_node(router: str, tmp_path: Path) -> None:
    if not sys.platform.startswith("linux"):
        pytest.skip("PR_SET_PDEATHSIG is Linux's")
    _, text = orphan_probe(router, tmp_path, no_pdeathsig=False)
    assert "stopping on SIGTERM (parent gone)" in text, text


def test_fallback_watcher_stops_the_node_when_reparented(router: str, tmp_path: Path) -> None:
    _, text = orphan_probe(router, tmp_path, no_pdeathsig=True)
    assert "stopping on parent gone" in text, text


def test_an_orphan_whose_shutdown_hangs_still_dies(router: str, tmp_path: Path) -> None:
    elapsed, text = orphan_probe(router, tmp_path, no_pdeathsig=True, hang=True)
    assert "exiting hard" in text, text
    assert elapsed >= ORPHAN_EXIT_S  # it had its chance to shut down cleanly


def test_fallback_watcher_follows_a_launcher_that_is_not_the_parent(
    router: str, tmp_path: Path
) -> None:
    # something between the launcher and the node (a wrapper shell): the node watches the
    # launcher's pid; here the "launcher" is an unrelated process the test ends
    launcher = subprocess.Popen(["sleep", "120"], start_new_session=True)
    log = tmp_path / "probe.log"
    try:
        with log.open("w") as fh:
            probe = subprocess.Popen(
                probe_argv(router),
                cwd=ROOT,
                env={**os.environ, PARENT_ENV: str(launcher.pid)},
                stderr=fh,
                start_new_session=True,
            )
        wait_for_text(log, "probe ready")
        launcher.kill()  # a zombie until reaped below: already dead to the probe
        code = probe.wait(ORPHAN_LIMIT + 2 * 0.5)
        launcher.wait()
    finally:
        stop_process(launcher)
        stop_process(probe)
    assert code == 0
    assert "stopping on parent gone" in log.read_text()


def test_a_launcher_gone_before_the_node_starts_ends_it_at_once(
    router: str, tmp_path: Path
) -> None:
    dead = subprocess.Popen(["true"])
    dead.wait()
    log = tmp_path / "probe.log"
    with log.open("w") as fh:
        probe = subprocess.Popen(
            probe_argv(router),
            cwd=ROOT,
            env={**os.environ, PARENT_ENV: str(dead.pid)},
            stderr=fh,
            start_new_session=True,
        )
    try:
        code = probe.wait(TIMEOUT)
    finally:
        stop_process(probe)
    text = log.read_text()
    assert code == 0
    assert "parent gone" in text
    assert "probe ready" not in text


def test_a_node_started_by_hand_outlives_its_shell(router: str, tmp_path: Path) -> None:
    # no launcher variable (a user's shell): the shell's death must not stop the node
    log = tmp_path / "probe.log"
    middle, probe = start_under_middle(probe_argv(router), log, as_launcher=False)
    try:
        wait_for_text(log, "probe ready")
        middle.kill()
        middle.wait()
        # two of the fallback's polling periods and more: long enough to have acted
        _, left = wait_dead({probe}, 3 * 0.5)
        assert left == {probe}, "a hand-started node died with its shell:\n" + log.read_text()
    finally:
        stop_process(middle)
        kill_left({probe})
        close(middle)
