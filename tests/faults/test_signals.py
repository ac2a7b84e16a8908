"""SIGINT and SIGTERM mid-run: the launcher exits within 1 s and leaves no process behind."""

from __future__ import annotations

import signal
from pathlib import Path

import pytest

from experiments.faults import stop_by_signal

EXIT_LIMIT = 1.0  # the bound [s] from the signal to the launcher's exit

pytestmark = pytest.mark.skipif(
    not Path("/proc/self/stat").exists(), reason="reads the process table from /proc"
)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_mid_run_exits_within_1_s_with_no_orphans(tmp_path: Path, signum: int) -> None:
    out = stop_by_signal(tmp_path, signum)
    print(f"\n{out}")
    assert out["exit"] == 128 + signum
    assert out["orphans"] == 0
    assert out["exit_s"] <= EXIT_LIMIT, out
