"""Process supervision: start each component in its own process group, watch it, apply
the death policy (restart, optional, or end the run), sample its CPU, stop them all.

Children die with the launcher, however it dies: each child's environment names the
launcher (``protocol.node.PARENT_ENV``), and a component run through ``run_node``/``serve``
arms the Linux parent-death signal plus a portable watcher of that pid.
"""

from __future__ import annotations

import contextlib
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass, field

from launcher.description import ROOT, Component

_CLK_TCK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100

MAX_RESTARTS = 10
"""Restarts of one component before its death ends the run."""


def cpu_seconds(pid: int) -> float | None:
    """User + system CPU seconds of a live process (from /proc), or None."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            stat = f.read()
    except OSError:
        return None
    fields = stat.rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / _CLK_TCK


def say(text: str) -> None:
    """One launcher line on stderr."""
    print(f"[run_all] {text}", file=sys.stderr, flush=True)


_SETPRIV = shutil.which("setpriv") if sys.platform.startswith("linux") else None


def _with_pdeathsig(argv: list[str]) -> list[str]:
    """``argv`` run through util-linux's ``setpriv --pdeathsig KILL`` where it exists: the
    parent-death signal survives ``exec``, so any command (a user's swapped binary or
    script, which knows nothing of ``protocol.node``) dies with the launcher, ``kill -9``
    included. Components built on ``protocol.node`` arm their own (SIGTERM, for a clean
    shutdown) on top, which replaces this one."""
    return [_SETPRIV, "--pdeathsig", "KILL", *argv] if _SETPRIV else list(argv)


@dataclass
class Child:
    """A component process: its argv, extra environment, restarts and CPU readings."""

    comp: Component
    argv: list[str]
    env: Mapping[str, str] = field(default_factory=dict)
    proc: subprocess.Popen[bytes] | None = None
    restarts: int = 0
    ended: bool = False
    cpu_base: float = 0.0
    cpu_last: float = 0.0
    cpu_before: float = 0.0
    """CPU seconds of earlier incarnations (before restarts), since the base was taken."""

    def start(self) -> None:
        """Start the process in its own process group, its stdout joined to our stderr.

        The Linux parent-death signal the child arms fires when the *thread* that spawned
        it exits: call this only from the launcher's main thread (the event loop's).
        """
        from protocol.node import PARENT_ENV

        self.proc = subprocess.Popen(
            _with_pdeathsig(self.argv),
            cwd=ROOT,
            stdout=sys.stderr,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            env={**os.environ, **self.env, PARENT_ENV: str(os.getpid())},
        )
        say(f"started {self.comp.name} (pid {self.proc.pid}): {shlex.join(self.argv)}")

    def restart(self) -> None:
        """Start a new incarnation, keeping the CPU the old one used."""
        self.cpu_before += max(0.0, self.cpu_last - self.cpu_base)
        self.cpu_base = 0.0
        self.cpu_last = 0.0
        self.restarts += 1
        self.start()

    def sample_cpu(self) -> None:
        """Remember the latest CPU reading (so it survives the process's exit)."""
        if self.proc is not None:
            cpu = cpu_seconds(self.proc.pid)
            if cpu is not None:
                self.cpu_last = cpu

    def reset_cpu(self) -> None:
        """Count CPU from now on (the run's start, once everything is alive)."""
        self.sample_cpu()
        self.cpu_base = self.cpu_last
        self.cpu_before = 0.0

    def cpu_used(self) -> float:
        """CPU seconds used since :meth:`reset_cpu`, over every incarnation."""
        return self.cpu_before + max(0.0, self.cpu_last - self.cpu_base)

    def signal(self, signum: int) -> None:
        """Send ``signum`` to the process group."""
        if self.proc is not None and self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(self.proc.pid, signum)


@dataclass
class Supervisor:
    """The death policy: ``restart`` names components started again when they die (up to
    :data:`MAX_RESTARTS` times), ``optional`` ones may end without ending the run; any
    other death ends the run."""

    children: list[Child]
    restart: set[str] = field(default_factory=set)
    optional: set[str] = field(default_factory=set)

    def start_all(self) -> None:
        """Start every child."""
        for child in self.children:
            child.start()

    def poll(self) -> str | None:
        """Apply the policy to children that have exited; the reason the run must end,
        or None. Call from the launcher's main thread (restarts spawn processes)."""
        for child in self.children:
            proc = child.proc
            if proc is None or child.ended or proc.poll() is None:
                continue
            child.sample_cpu()
            code = proc.returncode
            name = child.comp.name
            if name in self.optional:
                child.ended = True
                say(f"optional component {name!r} exited with code {code}; carrying on")
                continue
            if name in self.restart and child.restarts < MAX_RESTARTS:
                say(f"{name} exited with code {code}; restarting ({child.restarts + 1})")
                child.restart()
                continue
            return f"component {name!r} exited unexpectedly with code {code}"
        return None

    def sample_cpu(self) -> None:
        """Take a CPU reading of every child."""
        for child in self.children:
            child.sample_cpu()

    def stop_all(self, grace: float) -> None:
        """SIGTERM every child's group, then SIGKILL what is left after ``grace`` [s]."""
        stop_children(self.children, grace)


def stop_children(children: list[Child], grace: float) -> None:
    """SIGTERM every child's group, then SIGKILL what is left after ``grace`` seconds."""
    for child in children:
        child.sample_cpu()
        child.signal(signal.SIGTERM)
    deadline = time.monotonic() + grace
    for child in children:
        if child.proc is None:
            continue
        try:
            child.proc.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            say(f"{child.comp.name} ignored SIGTERM; killing it")
            child.signal(signal.SIGKILL)
            child.proc.wait()
        # the group may hold grandchildren
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(child.proc.pid, signal.SIGKILL)
