"""RADIC tests: no checkpoint unless a test asks for one."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def _no_checkpoint_dir(monkeypatch: pytest.MonkeyPatch) -> None:
    # A developer's (or the launcher's) RADIC_CHECKPOINT_DIR must not make the node
    # tests resume from, or write, checkpoints.
    monkeypatch.delenv("RADIC_CHECKPOINT_DIR", raising=False)
