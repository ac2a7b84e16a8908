"""``python -m experiments plot FILE [--out X.png]``: the picture of a recorded run.

``FILE`` is an MCAP recording (``run_all.py --record run.mcap``) or a JSON record
(``--record run.json``, or one run of an experiment's ``runs/`` folder). The picture is
the one the launcher draws at the end of a run (:mod:`experiments.picture`); it goes to
``--out``, by default ``FILE`` with the suffix ``.png``.

An MCAP's bus channels (message encoding ``msgpack``, schema named after the message
class, one channel per zenoh key) are decoded with the protocol's codec; channels in other
encodings (the viewer's Foxglove ones) are skipped, and so is a message that fails to
decode (counted and reported). Exit codes: 0 written, 2 bad input (no such file, not a
record or recording, nothing to draw).
"""

from __future__ import annotations

import argparse
import json
import struct
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError

from experiments.picture import RunPicture, draw, from_messages, from_record
from protocol.errors import ProtocolError
from protocol.messages import MESSAGE_TYPES, Message

BUS_ENCODING = "msgpack"
"""The MCAP message encoding of the raw bus channels."""


class PlotError(ValueError):
    """The file cannot be drawn; the text says which and why."""


def read_mcap(path: Path) -> tuple[list[tuple[str, Message]], int]:
    """The decoded bus messages of an MCAP recording, ``(key, message)`` in log-time
    order, and how many failed to decode. A recording cut short (no summary: the recorder
    was killed) is read front to back as far as it goes. PlotError if it is no MCAP."""
    from mcap.reader import NonSeekingReader, make_reader

    out: list[tuple[str, Message]] = []
    bad = [0]
    try:
        f = path.open("rb")
    except FileNotFoundError:
        raise PlotError(f"{path}: no such file") from None
    except OSError as exc:
        raise PlotError(f"{path}: cannot read ({exc})") from None
    with f:
        if not f.read(8).startswith(MCAP_MAGIC):
            raise PlotError(f"{path}: not an MCAP file")
        f.seek(0)
        try:
            _decode(make_reader(f).iter_messages(log_time_order=True), out, bad)
            return out, bad[0]
        except _READ_ERRORS as exc:
            first = exc
        out.clear()
        bad[0] = 0
        f.seek(0)
        try:
            _decode(NonSeekingReader(f).iter_messages(), out, bad)
        except _READ_ERRORS as exc:
            if not out:
                raise PlotError(f"{path}: not a readable MCAP file ({first})") from None
            print(
                f"plot: {path}: recording cut short ({exc}); drawing what was read", file=sys.stderr
            )
    return out, bad[0]


MCAP_MAGIC = b"\x89MCAP"
"""The first bytes of every MCAP file."""

_READ_ERRORS: tuple[type[BaseException], ...] = (
    McapError,
    EOFError,
    ValueError,
    KeyError,
    struct.error,
    OSError,
)
"""What the mcap reader raises on a damaged or cut-short file."""


def _decode(
    items: Iterator[tuple[Any, Any, Any]], out: list[tuple[str, Message]], bad: list[int]
) -> None:
    """Decode the bus channels' messages into ``out`` (skipping other encodings),
    counting failures in ``bad[0]``."""
    for schema, channel, message in items:
        if channel.message_encoding != BUS_ENCODING or schema is None:
            continue
        cls = MESSAGE_TYPES.get(schema.name)
        if cls is None:
            bad[0] += 1
            continue
        try:
            out.append((channel.topic, cls.decode(message.data)))
        except ProtocolError:
            bad[0] += 1


def read_json(path: Path) -> dict[str, Any]:
    """A launcher record (``--record FILE.json``); PlotError if it is not one."""
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise PlotError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise PlotError(f"{path}: not a JSON record ({exc})") from None
    if isinstance(data, list):
        raise PlotError(
            f"{path}: a list of {len(data)} records (an experiment's runs.json); "
            "plot one run's file from its runs/ folder"
        )
    if not isinstance(data, dict) or not ("trajectory" in data or "summary" in data):
        raise PlotError(f"{path}: not a launcher record (no 'trajectory' or 'summary')")
    return data


def picture_of(path: Path, robot: str | None = None) -> RunPicture:
    """The picture of an MCAP recording or a JSON record (by content, then suffix)."""
    try:
        with path.open("rb") as f:
            magic = f.read(8)
    except FileNotFoundError:
        raise PlotError(f"{path}: no such file") from None
    except OSError as exc:
        raise PlotError(f"{path}: cannot read ({exc})") from None
    if magic.startswith(MCAP_MAGIC) or path.suffix.lower() == ".mcap":
        messages, bad = read_mcap(path)
        if bad:
            print(f"plot: {path}: {bad} messages did not decode, skipped", file=sys.stderr)
        return from_messages(messages, robot=robot, title=path.name)
    return from_record(read_json(path))


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m experiments plot``; returns the exit code."""
    p = argparse.ArgumentParser(
        prog="python -m experiments plot",
        description="The picture of a recorded run.",
        epilog=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("file", type=Path, metavar="FILE", help="run.mcap or run.json")
    p.add_argument(
        "--out", type=Path, metavar="PNG", help="where the picture goes (default: FILE.png)"
    )
    p.add_argument("--robot", help="which robot of a recording (default: the first with a truth)")
    args = p.parse_args(argv)
    out = args.out if args.out is not None else args.file.with_suffix(".png")
    try:
        pic = picture_of(args.file, args.robot)
        if pic.is_empty():
            raise PlotError(f"{args.file}: nothing to draw (no world, no path, no plan)")
        draw(pic, out)
    except PlotError as exc:
        print(f"plot: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"plot: error: cannot write {out}: {exc}", file=sys.stderr)
        return 2
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
