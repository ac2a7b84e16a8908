"""Process supervision: start each component in its own process group, watch it, apply
the death policy (restart, optional, or end the run), sample its CPU, stop them all.

Children die with the launcher, however it dies: each child's environment names the
launcher (``protocol.node.PARENT_ENV``), and a component run through ``run_node``/``serve``
arms the Linux parent-death signal plus a portable watcher of that pid.

Logs: with a :class:`RunLog` attached (:meth:`Supervisor.attach_log`), each child's stdout
and stderr go through a pipe to one reader thread per child, which copies every line to
the console (stderr) unchanged and to ``<component>.log`` in the run's folder, and the
whole console (children's lines and the launcher's own, see :func:`say`) to
``console.log``. Every line in those files starts with the sim time the launcher last saw
on ``sim/clock`` (``[t=   12.345]``; ``-`` before the first). Lines are written whole
under one lock and flushed as they come; :meth:`Supervisor.stop_all` reads each pipe to its
end once the children have exited, so nothing they printed is lost at shutdown.
"""

from __future__ import annotations

import contextlib
import os
import shlex
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TextIO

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


class Console:
    """The launcher's console: whole lines to stderr under one lock, so children's lines
    (written from their reader threads) and the launcher's own never interleave, and, while
    a :class:`RunLog` is attached, to that run's ``console.log`` too. There is one per
    launcher process (:data:`CONSOLE`), as there is one stderr."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self._log: RunLog | None = None

    def attach(self, log: RunLog | None) -> None:
        """Copy every line to ``log``'s console.log from now on (None: stop)."""
        with self.lock:
            self._log = log

    def line(self, text: str, source: str | None = None) -> None:
        """Write ``text`` (one line, no newline) to stderr, and stamped (naming ``source``,
        a component, if given) to the attached run log's console.log."""
        with self.lock:
            try:
                sys.stderr.write(text + "\n")
                sys.stderr.flush()
            except (OSError, ValueError):  # stderr closed or gone: the files still get it
                pass
            if self._log is not None:
                self._log.write_console(source, text)


CONSOLE = Console()
"""This process's console (stderr)."""


def say(text: str) -> None:
    """One launcher line on stderr (and in the run's console.log)."""
    CONSOLE.line(f"[run_all] {text}")


RUNS_ENV = "RADIC_RUNS_DIR"
"""Environment variable naming the folder that holds the runs' folders (default ``runs``)."""


def make_run_folder(name: str, parent: Path | None = None) -> Path:
    """A new folder ``<parent>/<YYYYmmdd-HHMMSS>-<name>`` (``-2``, ``-3``... when several
    runs start within one second); ``parent`` defaults to ``$RADIC_RUNS_DIR`` or ``runs``
    (relative to the working directory). Raises OSError if it cannot be made."""
    base = parent if parent is not None else Path(os.environ.get(RUNS_ENV) or "runs")
    stamp = time.strftime("%Y%m%d-%H%M%S")
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in name) or "run"
    for n in range(1, 1000):
        folder = base / (f"{stamp}-{safe}" if n == 1 else f"{stamp}-{safe}-{n}")
        try:
            folder.mkdir(parents=True)
        except FileExistsError:
            continue
        return folder
    raise OSError(f"cannot make a new run folder in {base}")


def sim_stamp(t: float | None) -> str:
    """The prefix of a log line written at sim time ``t`` [s] (None: not yet known)."""
    return f"[t={t:9.3f}]" if t is not None else "[t=        -]"


class RunLog:
    """The run's log files in ``folder``: ``<component>.log`` per child and
    ``console.log`` (everything on the console, each line naming its source), every line
    prefixed with :func:`sim_stamp` of ``clock()``, the newest sim time [s] the launcher
    has seen (None before the first). ``clock`` is called from reader threads: it must
    only read a value."""

    def __init__(
        self, folder: Path, clock: Callable[[], float | None], console: Console = CONSOLE
    ) -> None:
        self.folder = folder
        self.clock = clock
        self.console = console
        self._files: dict[str, TextIO] = {}
        self._threads: list[threading.Thread] = []
        self._closed = False
        self._console_file = self._open("console")
        console.attach(self)

    def _open(self, name: str) -> TextIO:
        # line-buffered: each line reaches the file as it is written
        return open(self.folder / f"{name}.log", "a", buffering=1, encoding="utf-8")  # noqa: SIM115

    def path(self, name: str) -> Path:
        """The log file of component ``name``."""
        return self.folder / f"{name}.log"

    def write_console(self, source: str | None, text: str) -> None:
        """One console line into console.log, naming its ``source`` component if given
        (the console's lock is held)."""
        if not self._closed:
            where = f" [{source}]" if source else ""
            self._console_file.write(f"{sim_stamp(self.clock())}{where} {text}\n")

    def note(self, name: str, text: str) -> None:
        """A line of the launcher's about component ``name`` (started, restarted) in its log."""
        with self.console.lock:
            self._component(name).write(f"{sim_stamp(self.clock())} [run_all] {text}\n")

    def _component(self, name: str) -> TextIO:
        f = self._files.get(name)
        if f is None:
            f = self._files[name] = self._open(name)
        return f

    def follow(self, name: str, pipe: IO[bytes]) -> None:
        """Copy every line from ``pipe`` (a child's stdout and stderr) to the console and to
        ``<name>.log``, on a thread of its own, until the pipe ends."""
        with self.console.lock:
            self._component(name)  # the file exists even if the child never prints

        def pump() -> None:
            with pipe:
                for raw in iter(pipe.readline, b""):
                    text = raw.decode("utf-8", "replace").rstrip("\r\n")
                    self.console.line(text, source=name)
                    with self.console.lock:
                        if not self._closed:
                            self._files[name].write(f"{sim_stamp(self.clock())} {text}\n")

        thread = threading.Thread(target=pump, name=f"log-{name}", daemon=True)
        thread.start()
        self._threads = [t for t in self._threads if t.is_alive()] + [thread]

    def drain(self, timeout: float = 5.0) -> None:
        """Wait up to ``timeout`` wall seconds for every pipe to end (the children have
        exited), so that their last lines are written."""
        deadline = time.monotonic() + timeout
        for thread in self._threads:
            thread.join(max(0.0, deadline - time.monotonic()))

    def close(self) -> None:
        """Drain the pipes, detach from the console and close the files (idempotent)."""
        if self._closed:
            return
        self.drain()
        self.console.attach(None)
        with self.console.lock:
            self._closed = True
            for f in [self._console_file, *self._files.values()]:
                f.close()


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
    log: RunLog | None = None
    """Where its output goes besides the console (see :class:`RunLog`), if anywhere."""
    robot: str | None = None
    """The robot a robot-scoped component of a fleet serves (None: a one-robot run, or a
    world-scoped component)."""

    @property
    def label(self) -> str:
        """Its name in logs, messages and CPU figures: the component's name, with
        ``@<robot>`` in a fleet (``reactive@r2``)."""
        return self.comp.name if self.robot is None else f"{self.comp.name}@{self.robot}"

    def start(self) -> None:
        """Start the process in its own process group, its stdout joined to our stderr
        (through its :class:`RunLog`, if it has one).

        The Linux parent-death signal the child arms fires when the *thread* that spawned
        it exits: call this only from the launcher's main thread (the event loop's).
        """
        from protocol.node import PARENT_ENV

        env = {**os.environ, **self.env, PARENT_ENV: str(os.getpid())}
        if self.log is not None:
            env.setdefault("PYTHONUNBUFFERED", "1")  # a print reaches the log at once
        self.proc = subprocess.Popen(
            _with_pdeathsig(self.argv),
            cwd=ROOT,
            stdout=subprocess.PIPE if self.log is not None else sys.stderr,
            stderr=subprocess.STDOUT if self.log is not None else None,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            env=env,
        )
        started = f"started {self.label} (pid {self.proc.pid}): {shlex.join(self.argv)}"
        if self.log is not None and self.proc.stdout is not None:
            self.log.note(self.label, started)
            self.log.follow(self.label, self.proc.stdout)
        say(started)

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

    def start_all(self, first: bool | None = None) -> None:
        """Start every child; with ``first`` True only those marked ``start_first``, with
        False only the others."""
        for child in self.children:
            if first is None or child.comp.start_first == first:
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
            name, label = child.comp.name, child.label
            if name in self.optional or child.comp.optional:
                child.ended = True
                say(f"optional component {label!r} exited with code {code}; carrying on")
                continue
            if name in self.restart and child.restarts < MAX_RESTARTS:
                say(f"{label} exited with code {code}; restarting ({child.restarts + 1})")
                child.restart()
                continue
            return f"component {label!r} exited unexpectedly with code {code}"
        return None

    def sample_cpu(self) -> None:
        """Take a CPU reading of every child."""
        for child in self.children:
            child.sample_cpu()

    def attach_log(self, log: RunLog) -> None:
        """Send every child's output (from its next start on) through ``log`` as well."""
        for child in self.children:
            child.log = log

    def stop_all(self, grace: float) -> None:
        """SIGTERM every child's group, then SIGKILL what is left after ``grace`` [s];
        then read the children's output to its end (a :class:`RunLog`'s pipes)."""
        stop_children(self.children, grace)
        logs = {id(c.log): c.log for c in self.children if c.log is not None}
        for log in logs.values():
            log.drain()


def stop_children(children: list[Child], grace: float) -> None:
    """SIGTERM every child's group, then SIGKILL what is left after ``grace`` seconds; the
    children marked ``start_first`` (a recorder) only once the others have ended."""
    later = [c for c in children if c.comp.start_first]
    if later and len(later) < len(children):
        _stop_group([c for c in children if not c.comp.start_first], grace)
        _stop_group(later, grace)
    else:
        _stop_group(children, grace)


def _stop_group(children: list[Child], grace: float) -> None:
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
            say(f"{child.label} ignored SIGTERM; killing it")
            child.signal(signal.SIGKILL)
            child.proc.wait()
        # the group may hold grandchildren
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(child.proc.pid, signal.SIGKILL)
