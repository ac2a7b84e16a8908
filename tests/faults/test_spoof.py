"""Hostile but well-formed input that only --secure keeps out (stamps far in the past or
future, encoders jumping 2**31 ticks) crashes no component."""

from __future__ import annotations

from pathlib import Path

import pytest

from experiments.faults import spoof

pytestmark = pytest.mark.skipif(
    not Path("/proc/self/stat").exists(), reason="reads the process table from /proc"
)


def test_spoofed_clock_and_encoders_crash_nothing(tmp_path: Path) -> None:
    out = spoof(tmp_path)
    log = out.pop("log")
    print(f"\n{ {k: v for k, v in out.items() if k != 'summary'} }")
    assert out["injected"] >= 2000
    assert out["died"] == [] and out["ran_through"], log[-4000:]
    assert "exited" not in log and "Traceback" not in log, log[-4000:]
    # stopped by our SIGINT, or finished: either way no component died (exit 3)
    assert out["exit"] in (0, 1, 130), log[-4000:]
