"""Read a recorded run's raw bus messages back, and republish them by sim time.

``python -m protocol.replay run.mcap [--rate X] [--only KEYS] [--connect E]`` publishes the
recording's raw channels on the bus in the order they were recorded, paced by their sim
stamps (``--rate`` times real time): a message is sent when the wall clock has run
``(t - t0) / rate`` since the start, and one stamped earlier than one already sent (it came
late when it was recorded too) goes at once. ``sim/clock`` is among them, so a component
re-run against the recording sees the same clock. Each payload goes out as it was recorded,
through :meth:`protocol.bus.ZenohBus.publish_raw`: a plain zenoh put, which zenoh batches
when puts queue up, as it does the bus's typed droppable publishers (not *express*: see
:data:`protocol.bus.EXPRESS_DROPPABLE`), so the bursts the recording holds are not dropped.
Queryables' replies (channels with ``source`` = ``query``: ``sim/world``, RADIC's pose) are
not republished: nobody put them on the bus.

``--only`` takes comma-separated keys or key expressions (``sim/clock``, ``robot/*/scan``)
or robot key leaves (``reactive/cmd_vel``, for ``robot/<--robot>/reactive/cmd_vel``).
``--start T`` replays only the messages stamped at or after sim time T [s], in recorded
order: one that was recorded late, after later-stamped ones, but is stamped before T
belongs to the time before the start and is left out (a component started at T had not
seen it either). ``--wait NAME`` waits for component NAME's liveliness first (repeatable).

The MCAP layout (written by :mod:`components.viewer.recorder`; ``docs/PROTOCOL.md``,
"Recordings"): a raw channel per zenoh key, topic = the key, message encoding
``msgpack``, schema named after the message class with a JSON Schema (encoding
``jsonschema``), channel metadata ``source`` (``put`` or ``query``) and ``message_type``;
log_time = publish_time = the payload's ``t`` in ns of sim time; file order = the order
the recorder received them. The viewer's own channels (``/world``, ``/tf``, ...: Foxglove
protobuf schemas) share the file; :func:`read_raw` skips them.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import math
import sys
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from protocol import keys
from protocol.bus import Bus, key_matches
from protocol.node import add_bus_args, run_node

log = logging.getLogger("protocol.replay")

RAW_ENCODING = "msgpack"
"""The message encoding of a recording's raw channels."""


class RecordingError(ValueError):
    """A recording cannot be read; the text names the file."""


@dataclass(frozen=True)
class RawMessage:
    """One recorded bus message: its ``key``, sim time ``t`` [s] (the log time), the raw
    msgpack ``payload``, and its channel's ``source`` (``put`` or ``query``)."""

    key: str
    t: float
    payload: bytes
    source: str = "put"


def read_raw(path: Path | str, only: Iterable[str] | None = None) -> Iterator[RawMessage]:
    """The raw bus messages of the MCAP recording at ``path``, in file (receive) order;
    ``only`` keeps the keys matching one of its key expressions. Raises RecordingError
    naming the file when it is not a readable MCAP; a truncated one (its recorder killed
    hard) yields the messages before the damage, with a warning."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader

    patterns = list(only) if only is not None else None
    try:
        fh = open(path, "rb")  # noqa: SIM115 (closed below, the generator may pause)
    except OSError as exc:
        raise RecordingError(f"{path}: cannot read: {exc.strerror}") from None
    channels: dict[int, tuple[str, str] | None] = {}  # id -> (key, source), None: skip
    n = 0
    try:
        # The stream reader reads records in file order and needs no summary section.
        for record in StreamReader(fh, skip_magic=False, emit_chunks=False).records:
            if isinstance(record, Channel):
                keep = record.message_encoding == RAW_ENCODING and (
                    patterns is None or any(key_matches(p, record.topic) for p in patterns)
                )
                source = record.metadata.get("source", "put")
                channels[record.id] = (record.topic, source) if keep else None
            elif isinstance(record, Message):
                n += 1
                found = channels.get(record.channel_id)
                if found is not None:
                    key, source = found
                    yield RawMessage(key, record.log_time / 1e9, bytes(record.data), source)
    except (McapError, ValueError, EOFError, OSError) as exc:
        if n == 0:
            raise RecordingError(f"{path}: not a readable MCAP recording: {exc!r}") from None
        # a recorder killed hard leaves a truncated file: what came before is good
        log.warning("%s: truncated after %d messages (%r); keeping those", path, n, exc)
    finally:
        fh.close()


def starting_at(messages: Iterable[RawMessage], t: float) -> Iterator[RawMessage]:
    """The messages stamped at or after ``t`` [s], in recorded order (one that came late
    but is stamped before ``t`` is left out, wherever it was recorded)."""
    for msg in messages:
        if msg.t >= t:
            yield msg


def schedule(messages: Iterable[RawMessage], rate: float) -> Iterator[tuple[float, RawMessage]]:
    """Each message with the wall time offset [s] from the start at which to send it:
    ``(t - t0) / rate`` for a stamp ahead of every earlier one, else the offset of the
    newest so far (a message that was late when recorded goes at once after it)."""
    if not (math.isfinite(rate) and rate > 0):
        raise ValueError(f"rate must be a positive number, got {rate}")
    t0: float | None = None
    newest = -math.inf
    for msg in messages:
        if t0 is None:
            t0 = msg.t
        newest = max(newest, msg.t)
        yield (newest - t0) / rate, msg


def only_patterns(items: list[str], robot: str) -> list[str] | None:
    """``--only`` items as key expressions: a robot key leaf (no ``robot/`` or ``sim/``
    prefix) becomes ``robot/<robot>/<leaf>``. None: no filter."""
    if not items:
        return None
    out = []
    for item in (p.strip() for group in items for p in group.split(",")):
        if not item:
            continue
        if item.startswith(("robot/", "sim/", "*")) or item == "**":
            out.append(item)
        else:
            out.append(keys.robot_key(robot, item))
    return out


def publish(bus: Bus, msg: RawMessage) -> None:
    """Publish one recorded message as it was recorded (raw bytes)."""
    bus.publish_raw(msg.key, msg.payload)


async def replay(bus: Bus, args: argparse.Namespace) -> None:
    """Republish the recording named by ``args`` on ``bus`` (see the module docstring)."""
    if args.wait:
        await bus.wait_alive([(name, args.robot) for name in args.wait], timeout=args.wait_timeout)
    bus.ready()
    only = only_patterns(args.only, args.robot)
    messages = starting_at(
        (m for m in read_raw(args.recording, only) if m.source == "put"),
        args.start if args.start is not None else -math.inf,
    )
    counts: dict[str, int] = {}
    start = time.monotonic()
    last_t = None
    for offset, msg in schedule(messages, args.rate):
        delay = start + offset - time.monotonic()
        if delay > 0:
            await asyncio.sleep(delay)
        publish(bus, msg)
        counts[msg.key] = counts.get(msg.key, 0) + 1
        last_t = msg.t
    total = sum(counts.values())
    log.info(
        "replayed %d messages on %d keys up to t=%s s in %.1f s",
        total,
        len(counts),
        f"{last_t:.3f}" if last_t is not None else "-",
        time.monotonic() - start,
    )
    print(f"replayed {total} messages on {len(counts)} keys", file=sys.stderr, flush=True)


def build_parser() -> argparse.ArgumentParser:
    """The replay's command line."""
    p = argparse.ArgumentParser(
        prog="python -m protocol.replay",
        description="republish a recording's raw bus messages (run_all.py --record "
        "FILE.mcap) by sim time",
    )
    p.add_argument("recording", type=Path, help="the MCAP file")
    p.add_argument(
        "--rate", type=float, default=1.0, help="sim seconds per wall second (default: 1)"
    )
    p.add_argument(
        "--only",
        action="append",
        default=[],
        metavar="KEYS",
        help="comma-separated keys, key expressions or robot key leaves to replay "
        "(default: every key that was put on the bus)",
    )
    p.add_argument(
        "--start",
        type=float,
        metavar="T",
        help="replay only the messages stamped at or after sim time T [s], in recorded order",
    )
    p.add_argument(
        "--wait",
        action="append",
        default=[],
        metavar="NAME",
        help="wait for component NAME's liveliness before starting (repeatable)",
    )
    p.add_argument(
        "--wait-timeout",
        type=float,
        default=30.0,
        metavar="S",
        help="wall seconds to wait for them (default: %(default)s)",
    )
    add_bus_args(p)
    return p


def cli(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m protocol.replay``; 2 for bad input (naming it)."""
    args = build_parser().parse_args(argv)
    if not (math.isfinite(args.rate) and args.rate > 0):
        print(f"replay: --rate must be a positive number, got {args.rate}", file=sys.stderr)
        return 2
    try:
        patterns = only_patterns(args.only, args.robot)
        for _ in read_raw(args.recording, patterns):  # readable, before opening the bus
            break
    except (RecordingError, ValueError) as exc:
        print(f"replay: {exc}", file=sys.stderr)
        return 2

    async def main(bus: Bus, a: argparse.Namespace) -> None:
        try:
            await replay(bus, a)
        except (RecordingError, TimeoutError) as exc:
            log.error("%s", exc)
            raise SystemExit(2) from None

    return run_node("replay", args, main)


if __name__ == "__main__":
    sys.exit(cli())
