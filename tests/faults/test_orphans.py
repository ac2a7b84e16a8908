"""No orphans: every process of a run dies with the launcher, however the launcher dies.

Real processes throughout: run_all.py with its components, and small probes built on
``protocol.node.run_node`` for the parent-death signal and its portable fallback.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from experiments.faults import (
    ORPHAN_LIMIT,
    READY_TIMEOUT,
    kill_launcher,
    kill_left,
    wait_dead,
    wait_for_text,
)
from protocol.node import ORPHAN_EXIT_S, PARENT_ENV
from tests.conftest import ROOT, stop_process

TIMEOUT = READY_TIMEOUT

pytestmark = pytest.mark.skipif(
    not Path("/proc/self/stat").exists(), reason="reads the process table from /proc"
)


def test_kill_9_of_the_launcher_leaves_no_process_alive_2_s_later(tmp_path: Path) -> None:
    out = kill_launcher(tmp_path)
    print(f"\nlast of {out['processes']} processes gone {out['gone_s']:.3f} s after kill -9")
    assert out["processes"] >= 3
    assert out["orphans"] == 0, f"alive {ORPHAN_LIMIT} s after kill -9 of the launcher"
    assert out["gone_s"] <= ORPHAN_LIMIT


def test_a_swapped_foreign_command_dies_with_the_launcher_too(tmp_path: Path) -> None:
    """A component that is not built on protocol.node (here ``sleep``) gets the
    parent-death signal from the launcher (setpriv), so kill -9 leaves it no orphan."""
    import shutil

    if shutil.which("setpriv") is None:
        pytest.skip("needs util-linux's setpriv")
    from experiments.faults import Run, descendants

    launch = tmp_path / "launch.toml"
    launch.write_text('[[component]]\nname = "sleeper"\ncommand = "sleep 1000"\nalive = false\n')
    run = Run(tmp_path / "run_all.log", ("--launch", str(launch))).start()
    left: set[int] = set()
    try:
        run.wait_for("alive: sleeper")
        procs = descendants(run.pid)
        assert procs, run.text()
        os.kill(run.pid, signal.SIGKILL)
        _, left = wait_dead(procs, ORPHAN_LIMIT)
        assert not left, f"alive {ORPHAN_LIMIT} s after kill -9 of the launcher: {sorted(left)}"
    finally:
        run.stop()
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
