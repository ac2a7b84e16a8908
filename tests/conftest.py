"""Shared fixtures: a real zenoh router on a free loopback port, and process helpers."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def spawn(log: Path, *args: str) -> subprocess.Popen:
    """Start ``python *args`` from the repo root in its own process group, stderr to ``log``."""
    with log.open("w") as fh:
        return subprocess.Popen(
            [sys.executable, *args],
            cwd=ROOT,
            start_new_session=True,
            stdout=subprocess.DEVNULL,
            stderr=fh,
        )


def stop_process(
    proc: subprocess.Popen,
    timeout: float = 10.0,
    signum: int = signal.SIGTERM,
    *,
    close: bool = True,
) -> None:
    """Send ``signum`` to the process group, then SIGKILL it if it has not exited in time;
    with ``close``, close its pipes (a failed test must not leave them for a later test's
    garbage collector to report)."""
    try:
        if proc.poll() is None:
            try:
                os.killpg(proc.pid, signum)
            except ProcessLookupError:
                return
            try:
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout)
    finally:
        for pipe in (proc.stdin, proc.stdout, proc.stderr) if close else ():
            if pipe is not None:
                pipe.close()


def stop_logged(proc: subprocess.Popen, log: Path, timeout: float = 15.0) -> str:
    """SIGINT the process group (SIGKILL after ``timeout`` s); returns its stderr log."""
    stop_process(proc, timeout, signal.SIGINT)
    return log.read_text()


@pytest.fixture(autouse=True, scope="session")
def _runs_in_a_temporary_folder(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """Every run the suite launches keeps its folder (logs, summary) under a temporary
    directory, not in the checkout's ``runs/``."""
    old = os.environ.get("RADIC_RUNS_DIR")
    os.environ["RADIC_RUNS_DIR"] = str(tmp_path_factory.mktemp("runs"))
    yield
    if old is None:
        os.environ.pop("RADIC_RUNS_DIR", None)
    else:
        os.environ["RADIC_RUNS_DIR"] = old


@pytest.fixture
def router() -> Iterator[str]:
    """Start ``python -m protocol.router`` on a free port; yields its endpoint."""
    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "protocol.router", "--port", str(port)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()  # readiness: the router prints once it listens
        assert "listening" in line, f"router did not start: {line!r}"
        yield f"tcp/127.0.0.1:{port}"
    finally:
        stop_process(proc)
        if proc.stdout:
            proc.stdout.close()
