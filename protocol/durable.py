"""Durable state of a component process: atomic writes, reads that name the file on error.

A process restarted by its launcher (``kill -9``, then a new one) reads back what it had
decided, so it neither repeats nor forgets it. ``RADIC_CHECKPOINT_DIR`` (set by
``run_all.py`` for every child; may be unset) names the directory; each process keeps one
file there, ``<component>-<robot>.ckpt``.

A write goes to a temporary file in the same directory, is flushed and fsynced, then
``os.replace``-d over the old file (atomic on POSIX): a crash at any moment leaves either
the old state or the new one, never half of one. A file that cannot be read or parsed is
a :class:`CheckpointError` naming the file (and the field, for the caller's checks).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = [
    "CHECKPOINT_ENV",
    "CheckpointError",
    "CheckpointFile",
    "checkpoint_file",
    "fingerprint",
    "write_atomic",
]

CHECKPOINT_ENV = "RADIC_CHECKPOINT_DIR"
"""Environment variable naming the directory of the components' checkpoint files."""


class CheckpointError(ValueError):
    """A checkpoint file that cannot be used; the message names the file and the field."""


class CheckpointFile:
    """One JSON state file at ``path``: :meth:`load` and atomic :meth:`save`."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.saves = 0

    def __repr__(self) -> str:
        return f"CheckpointFile({str(self.path)!r})"

    def load(self) -> dict[str, Any] | None:
        """The stored object, or None if there is no file; CheckpointError if unreadable."""
        try:
            text = self.path.read_text(encoding="utf-8")
        except FileNotFoundError:
            return None
        except (OSError, UnicodeDecodeError) as exc:
            raise CheckpointError(f"checkpoint {self.path}: cannot read it: {exc}") from None
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise CheckpointError(
                f"checkpoint {self.path}: not JSON ({exc.msg} at line {exc.lineno}, "
                f"column {exc.colno})"
            ) from None
        if not isinstance(data, dict):
            raise CheckpointError(
                f"checkpoint {self.path}: expected a JSON object, got {type(data).__name__}"
            )
        return data

    def save(self, state: Mapping[str, Any]) -> None:
        """Write ``state`` atomically (temp file, fsync, ``os.replace``); OSError on failure."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # allow_nan=False: a NaN would make a file json.loads reads back but nobody else can.
        write_atomic(self.path, json.dumps(state, allow_nan=False, separators=(",", ":")))
        self.saves += 1


def write_atomic(path: str | os.PathLike[str], data: bytes | str, *, fsync: bool = True) -> None:
    """Replace ``path`` by ``data`` atomically: a reader sees the old contents or the new
    ones, never a part (a temporary file in the same directory, then ``os.replace``). With
    ``fsync`` the data and the rename are also synced to disk (they survive a power cut, not
    only a killed process, whose writes the page cache keeps). On failure the old file is
    untouched and OSError raises."""
    path = Path(path)
    raw = data.encode() if isinstance(data, str) else data
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(raw)
            if fsync:
                fh.flush()
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    if fsync:
        # the rename itself is durable only once the directory is synced (where a
        # directory cannot be opened, the rename is still atomic)
        with contextlib.suppress(OSError):
            dfd = os.open(path.parent, os.O_RDONLY)
            try:
                os.fsync(dfd)
            finally:
                os.close(dfd)


def fingerprint(*parts: Any) -> str:
    """A short stable digest of a process's configuration (JSON-able values, or bytes
    such as a map's cells): a checkpoint written under another map or configuration (a
    reused ``--checkpoint-dir``) is told apart and refused."""
    h = hashlib.sha256()
    for part in parts:
        if isinstance(part, bytes | bytearray | memoryview):
            h.update(bytes(part))
        else:
            h.update(json.dumps(part, sort_keys=True, separators=(",", ":"), default=str).encode())
        h.update(b"\0")
    return h.hexdigest()[:16]


def checkpoint_file(
    component: str, robot: str, environ: Mapping[str, str] | None = None
) -> CheckpointFile | None:
    """``$RADIC_CHECKPOINT_DIR/<component>-<robot>.ckpt``, or None when the variable is unset
    or empty (no checkpoints)."""
    env = os.environ if environ is None else environ
    directory = env.get(CHECKPOINT_ENV, "").strip()
    if not directory:
        return None
    return CheckpointFile(Path(directory) / f"{component}-{robot}.ckpt")
