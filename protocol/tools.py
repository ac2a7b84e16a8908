"""Topic tools for a running system, as ``ros2 topic`` is for ROS::

    python -m protocol.tools list [--duration 2]          live keys: type, rate, count; tokens
    python -m protocol.tools echo KEY [--n N]             decoded, one line per message
    python -m protocol.tools hz KEY [--duration S]        rate and interval statistics
    python -m protocol.tools pub KEY JSON [--type T] [--rate R] [--n N]

Every command takes ``--connect ENDPOINT`` (default the launcher's router,
``tcp/127.0.0.1:7447``) and authenticates like a component when ``RADIC_ZENOH_CREDENTIALS``
names a credentials file (a ``--secure`` run). ``KEY`` is a full key (``robot/r1/cmd_vel``),
a key expression for ``echo``/``hz`` (``robot/r1/**``), or a robot key's leaf
(``cmd_vel``, ``radic/events``) taken for ``--robot`` (default ``r1``).

A message's type comes from its zenoh encoding (``application/msgpack;CmdVel``, which every
publisher of :mod:`protocol.bus` sets), else from the key (:func:`type_for_key`); a payload of
neither kind is shown as plain msgpack. ``pub`` validates its JSON with the message class,
so a wrong field is named before anything is sent; a ``t`` left out is the newest
``sim/clock`` time (0 without a simulator).

Exit codes: 0 done, 1 nothing arrived within ``--duration``, 2 bad input or no router.

The cores (:func:`format_message`, :class:`RateStats`, :func:`parse_message`,
:func:`type_for_key`) are plain functions and classes; the commands are thin loops over a
zenoh session around them.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import math
import os
import queue
import signal
import statistics
import sys
import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import msgpack

from protocol import keys, schema
from protocol.bus import (
    DEFAULT_ENDPOINT,
    BusError,
    Latest,
    ZenohBus,
    schema_of,
    zenoh_config,
)
from protocol.errors import ProtocolError
from protocol.messages import MESSAGE_TYPES, Clock, Message
from protocol.secure import CREDENTIALS_ENV, Credentials, CredentialsError

EXIT_NOTHING = 1
EXIT_BAD_INPUT = 2


class ToolError(ValueError):
    """Bad input to a tool (a key, a type, a JSON message); the text says which and why."""


def type_for_key(key: str) -> type[Message] | None:
    """The message type the wire contract puts on ``key`` (:func:`protocol.schema.message_type`),
    or None (a foreign key, or a key expression with wildcards)."""
    return schema.message_type(key)


def type_named(name: str) -> type[Message]:
    """The message class called ``name``; ToolError listing the choices otherwise."""
    cls = MESSAGE_TYPES.get(name)
    if cls is None:
        raise ToolError(
            f"--type {name!r}: no such message type (one of {', '.join(sorted(MESSAGE_TYPES))})"
        )
    return cls


def resolve_key(key: str, robot: str) -> str:
    """``key`` as given, or ``robot/<robot>/<key>`` when ``key`` is a robot key's leaf
    (``cmd_vel``, ``radic/events``); ToolError for an empty or malformed key."""
    key = key.strip()
    if not key or key.startswith("/") or key.endswith("/") or "//" in key or " " in key:
        raise ToolError(f"KEY {key!r}: not a key expression (chunks separated by single '/')")
    if key in schema.ROBOT_TOPICS:
        try:
            return keys.robot_key(robot, key)
        except keys.InvalidKey as exc:
            raise ToolError(f"--robot: {exc}") from None
    return key


def message_type(key: str, encoding: object) -> tuple[type[Message] | None, str]:
    """The type of a sample on ``key`` with zenoh ``encoding``, and where it came from:
    ``encoding``, ``key`` (the contract's table), or ``?`` (unknown: plain msgpack)."""
    named = schema_of(encoding)
    if named is not None and named in MESSAGE_TYPES:
        return MESSAGE_TYPES[named], "encoding"
    cls = type_for_key(key)
    if cls is not None:
        return cls, "key"
    return None, "?"


def _number(x: float) -> str:
    """A float, compact: 4 decimals at most from 1e-3 up, 3 significant digits below."""
    if not math.isfinite(x):
        return json.dumps(x)  # NaN, Infinity: only a foreign raw payload can carry them
    if x == 0.0:
        return "0.0"
    if abs(x) >= 1e-3:
        text = f"{x:.4f}".rstrip("0")
        return text + "0" if text.endswith(".") else text
    return f"{x:.3g}"


def format_value(value: Any) -> str:
    """``value`` (decoded msgpack or a message's wire dict) as compact JSON-ish text."""
    if isinstance(value, bool) or value is None:
        return json.dumps(value)
    if isinstance(value, float):
        return _number(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, (bytes, bytearray, memoryview)):
        return f'"<{len(value)} bytes>"'
    if isinstance(value, dict):
        return (
            "{"
            + ", ".join(f"{format_value(str(k))}: {format_value(v)}" for k, v in value.items())
            + "}"
        )
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    return json.dumps(str(value))


def decode_sample(key: str, encoding: object, payload: bytes) -> tuple[str, dict[str, Any] | Any]:
    """Decode one sample for display: (type name, value). The value is the message's wire
    dict when its type is known (validated by the codec), else plain msgpack; raises
    ProtocolError for a payload that fails its type's validation (or is not msgpack)."""
    cls, _ = message_type(key, encoding)
    if cls is not None:
        return cls.__name__, cls.decode(payload).to_dict()
    try:
        return "?", msgpack.unpackb(payload, raw=False, strict_map_key=False)
    except Exception as exc:  # msgpack raises several unrelated exception types
        raise ProtocolError("?", f"not msgpack ({exc.__class__.__name__}: {exc})") from None


def format_message(key: str, value: Any, *, with_key: bool) -> str:
    """One line of ``echo``: the value, prefixed with its key when ``with_key``."""
    text = format_value(value)
    return f"{key}: {text}" if with_key else text


def _intervals(stamps: deque[float]) -> list[float]:
    values = list(stamps)
    return [b - a for a, b in zip(values, values[1:], strict=False)]


def _interval_stats(stamps: deque[float]) -> dict[str, float] | None:
    gaps = _intervals(stamps)
    if not gaps:
        return None
    span = stamps[-1] - stamps[0]
    return {
        "rate_hz": len(gaps) / span if span > 0 else math.inf,
        "min_s": min(gaps),
        "max_s": max(gaps),
        "std_s": statistics.pstdev(gaps),
    }


@dataclass
class RateStats:
    """Arrival statistics of one stream, by wall time [s] and by the messages' sim stamps
    ``t`` [s], over the newest ``window`` messages (None: all of them)."""

    window: int | None = None
    count: int = 0
    wall: deque[float] = field(default_factory=deque)
    sim: deque[float] = field(default_factory=deque)

    def __post_init__(self) -> None:
        if self.window is not None and self.window < 2:
            raise ToolError(f"--window must be >= 2 messages, got {self.window}")
        self.wall = deque(maxlen=self.window)
        self.sim = deque(maxlen=self.window)

    def add(self, wall: float, sim: float | None) -> None:
        """One message received at wall time ``wall`` [s] with sim stamp ``sim`` [s] (None
        if it has none)."""
        self.count += 1
        self.wall.append(wall)
        if sim is not None:
            self.sim.append(sim)

    def summary(self) -> dict[str, Any]:
        """``count``, ``window`` and, once two messages arrived, ``wall`` and ``sim``
        statistics: ``rate_hz`` (per wall s, per sim s), ``min_s``, ``max_s``, ``std_s``
        of the intervals."""
        return {
            "count": self.count,
            "window": len(self.wall),
            "wall": _interval_stats(self.wall),
            "sim": _interval_stats(self.sim),
        }


def format_rate(summary: dict[str, Any]) -> str:
    """One human line of :meth:`RateStats.summary`."""
    parts = []
    for clock in ("wall", "sim"):
        s = summary[clock]
        if s is None:
            parts.append(f"{clock}: -")
            continue
        parts.append(
            f"{clock}: {s['rate_hz']:.3f} Hz (interval min {s['min_s']:.4f} max "
            f"{s['max_s']:.4f} std {s['std_s']:.4f} s)"
        )
    return f"{'  '.join(parts)}  n={summary['count']} window={summary['window']}"


def parse_message(text: str, msg_type: type[Message], *, default_t: float | None = None) -> Message:
    """Build a ``msg_type`` from JSON ``text`` (an object of its wire fields), validated by
    the codec; ``default_t`` fills a missing ``t``. ToolError naming the field otherwise
    (a field the type does not have included: a typo would otherwise be dropped)."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ToolError(f"JSON: {exc.msg} at line {exc.lineno} column {exc.colno}") from None
    name = msg_type.__name__
    if not isinstance(data, dict):
        raise ToolError(f"JSON: expected an object of {name}'s fields, got {type(data).__name__}")
    fields = [s.name for s in msg_type.__specs__]
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ToolError(f"{name}: no field {unknown[0]!r} (fields: {', '.join(fields)})")
    if "t" not in data and "t" in fields and default_t is not None:
        data["t"] = default_t
    try:
        return msg_type.from_dict(data)
    except ProtocolError as exc:
        raise ToolError(str(exc)) from None
    except TypeError as exc:  # defensive: from_dict passes only known fields
        raise ToolError(f"{name}: {exc}") from None


# ---------------------------------------------------------------- the zenoh side


def _open_session(endpoint: str) -> Any:
    """A zenoh client session to ``endpoint`` (credentials from the environment if set)."""
    import zenoh

    try:
        creds = Credentials.from_env()
    except CredentialsError as exc:
        raise BusError(f"{exc} (from {CREDENTIALS_ENV})") from exc
    try:
        return zenoh.open(zenoh_config(connect=[endpoint], credentials=creds))
    except Exception as exc:  # zenoh raises ZError without a stable subclass
        raise BusError(f"cannot open a zenoh session to {endpoint}: {exc}") from exc


Sample = tuple[str, str, bytes, float]
"""(key, encoding, payload, wall arrival time [s]) of one received sample."""


class _Listener:
    """Samples on a key expression, handed from zenoh's threads to the caller's."""

    def __init__(self, session: Any, key: str) -> None:
        import zenoh

        self._queue: queue.SimpleQueue[Sample] = queue.SimpleQueue()

        def on_sample(sample: Any) -> None:
            self._queue.put(
                (
                    str(sample.key_expr),
                    str(sample.encoding),
                    sample.payload.to_bytes(),
                    time.monotonic(),
                )
            )

        try:
            self._sub = session.declare_subscriber(key, zenoh.handlers.Callback(on_sample))
        except Exception as exc:  # zenoh rejects a malformed key expression here
            raise ToolError(f"KEY {key!r}: {exc}") from None

    def samples(self, duration: float | None) -> Iterator[Sample]:
        """Received samples until ``duration`` wall seconds passed (None: forever)."""
        end = None if duration is None else time.monotonic() + duration
        while True:
            left = None if end is None else end - time.monotonic()
            if left is not None and left <= 0:
                return
            try:
                yield self._queue.get(timeout=min(left, 0.5) if left is not None else 0.5)
            except queue.Empty:
                continue

    def close(self) -> None:
        """Undeclare the subscriber."""
        with contextlib.suppress(Exception):  # undeclaring on a closing session may fail
            self._sub.undeclare()


def _alive_tokens(session: Any, timeout: float = 1.0) -> list[str]:
    """The liveliness tokens present now (``@alive/<component>/<robot>``)."""
    out = []
    for reply in session.liveliness().get(keys.alive_all(), timeout=timeout):
        if reply.ok is not None:
            out.append(str(reply.ok.key_expr))
    return sorted(set(out))


@dataclass
class _KeySeen:
    count: int = 0
    bytes: int = 0
    type: str = "?"
    source: str = "?"
    encoding: str = ""


def cmd_list(args: argparse.Namespace, out: Callable[[str], None]) -> int:
    """``list``: listen on every key for ``--duration`` wall seconds; print each key with
    its type, rate and count, then the liveliness tokens."""
    session = _open_session(args.connect)
    try:
        listener = _Listener(session, "**")
        seen: dict[str, _KeySeen] = {}
        try:
            for key, encoding, payload, _ in listener.samples(args.duration):
                entry = seen.setdefault(key, _KeySeen())
                entry.count += 1
                entry.bytes += len(payload)
                if entry.count == 1:
                    cls, source = message_type(key, encoding)
                    entry.type = cls.__name__ if cls is not None else "?"
                    entry.source, entry.encoding = source, encoding
        finally:
            listener.close()
        alive = _alive_tokens(session)
    finally:
        session.close()
    rows = [
        {
            "key": key,
            "type": e.type,
            "type_from": e.source,
            "encoding": e.encoding,
            "rate_hz": round(e.count / args.duration, 3),
            "count": e.count,
            "bytes_per_msg": round(e.bytes / e.count),
        }
        for key, e in sorted(seen.items())
    ]
    if args.json:
        out(json.dumps({"duration_s": args.duration, "keys": rows, "alive": alive}))
        return 0
    width = max([len(r["key"]) for r in rows] + [3])
    out(f"{'KEY':<{width}}  {'TYPE':<16} {'RATE (Hz)':>9} {'COUNT':>6} {'BYTES':>6}")
    for r in rows:
        kind = r["type"] + ("" if r["type_from"] != "key" else " (by key)")
        numbers = f"{r['rate_hz']:>9.2f} {r['count']:>6} {r['bytes_per_msg']:>6}"
        out(f"{r['key']:<{width}}  {kind:<16} {numbers}")
    if not rows:
        out(f"(no messages in {args.duration:g} s)")
    out("liveliness tokens:")
    for token in alive:
        out(f"  {token}")
    if not alive:
        out("  (none)")
    return 0


def cmd_echo(args: argparse.Namespace, out: Callable[[str], None]) -> int:
    """``echo KEY``: print each message on KEY decoded, one line each, until ``--n``
    messages or ``--duration`` wall seconds."""
    key = resolve_key(args.key, args.robot)
    wild = "*" in key
    session = _open_session(args.connect)
    shown = 0
    try:
        listener = _Listener(session, key)
        try:
            for skey, encoding, payload, _ in listener.samples(args.duration):
                try:
                    _, value = decode_sample(skey, encoding, payload)
                except ProtocolError as exc:
                    print(f"# {skey}: invalid payload: {exc}", file=sys.stderr, flush=True)
                    continue
                out(format_message(skey, value, with_key=wild))
                shown += 1
                if args.n is not None and shown >= args.n:
                    break
        finally:
            listener.close()
    finally:
        session.close()
    if shown == 0:
        print(f"echo: no message on {key}{_within(args.duration)}", file=sys.stderr)
        return EXIT_NOTHING
    return 0


def cmd_hz(args: argparse.Namespace, out: Callable[[str], None]) -> int:
    """``hz KEY``: rate and interval statistics of KEY, by wall time and by sim stamps;
    a line per wall second (unless ``--json``), and a last one at the end."""
    key = resolve_key(args.key, args.robot)
    stats = RateStats(window=args.window)
    session = _open_session(args.connect)
    try:
        listener = _Listener(session, key)
        next_report = time.monotonic() + 1.0
        try:
            for _, _, payload, wall in listener.samples(args.duration):
                stats.add(wall, schema.read_stamp(payload))
                if not args.json and wall >= next_report:
                    out(format_rate(stats.summary()))
                    next_report = wall + 1.0
                if args.n is not None and stats.count >= args.n:
                    break
        finally:
            listener.close()
    finally:
        session.close()
    summary = {"key": key, **stats.summary()}
    out(json.dumps(summary) if args.json else format_rate(summary))
    if stats.count == 0:
        print(f"hz: no message on {key}{_within(args.duration)}", file=sys.stderr)
        return EXIT_NOTHING
    return 0


async def _pub(args: argparse.Namespace, key: str, msg_type: type[Message]) -> int:
    bus = ZenohBus.open("tools", connect=[args.connect])
    try:
        clock = bus.subscribe(keys.clock(), Clock, Latest())
        wants_t = "t" not in json.loads(args.json_text) and "t" in [
            s.name for s in msg_type.__specs__
        ]
        t_now: float | None = None
        if wants_t:
            try:
                t_now = (await asyncio.wait_for(clock.get(), args.wait)).t
            except TimeoutError:
                print("pub: no sim/clock: t = 0", file=sys.stderr)
                t_now = 0.0
        msg = parse_message(args.json_text, msg_type, default_t=t_now)
        loop = asyncio.get_running_loop()
        deadline = loop.time() + args.wait
        while not bus.matched(key) and loop.time() < deadline:
            await asyncio.sleep(0.01)  # zenoh's matching status follows within ms
        if not bus.matched(key):
            print(f"pub: nobody subscribes to {key}; publishing anyway", file=sys.stderr)
        count = args.n if args.n is not None else (None if args.rate else 1)
        period = 1.0 / args.rate if args.rate else 0.0
        sent = 0
        next_at = loop.time()
        while count is None or sent < count:
            if wants_t:
                latest = clock.get_nowait()
                if latest is not None:
                    msg = parse_message(args.json_text, msg_type, default_t=latest.t)
            bus.publish(key, msg)
            sent += 1
            if count is not None and sent >= count:
                break
            next_at += period
            await asyncio.sleep(max(0.0, next_at - loop.time()))
        print(f"pub: {sent} {msg_type.__name__} on {key}", file=sys.stderr)
        await asyncio.sleep(0.05)  # let the last express put leave before the session closes
        return 0
    finally:
        await bus.aclose()


def cmd_pub(args: argparse.Namespace, out: Callable[[str], None]) -> int:
    """``pub KEY JSON``: validate JSON as the key's message type (or ``--type``) and
    publish it once, ``--n`` times, or at ``--rate`` Hz until Ctrl-C."""
    key = resolve_key(args.key, args.robot)
    if "*" in key or "$" in key or "?" in key or "#" in key:
        raise ToolError(f"KEY {key!r}: pub needs one concrete key, not a key expression")
    if args.type is not None:
        msg_type = type_named(args.type)
    else:
        found = type_for_key(key)
        if found is None:
            raise ToolError(
                f"KEY {key!r}: no message type known for this key; give --type "
                f"(one of {', '.join(sorted(MESSAGE_TYPES))})"
            )
        msg_type = found
    # validate before connecting: a bad message fails fast, naming the field
    parse_message(args.json_text, msg_type, default_t=0.0)
    if args.rate is not None and not (math.isfinite(args.rate) and args.rate > 0):
        raise ToolError(f"--rate must be a positive number of Hz, got {args.rate}")
    return asyncio.run(_pub(args, key, msg_type))


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The command line: one subcommand per tool, each with ``--help``."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--connect",
        default=DEFAULT_ENDPOINT,
        metavar="ENDPOINT",
        help="the zenoh router (default: %(default)s, the launcher's)",
    )
    common.add_argument(
        "--robot",
        default=keys.DEFAULT_ROBOT,
        help="robot id for a KEY given as a leaf (default: %(default)s)",
    )
    p = argparse.ArgumentParser(
        prog="python -m protocol.tools",
        description="Topic tools for a running system, as `ros2 topic` is for ROS: "
        "list, echo, hz, pub (each with --help).",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__.split("\n\n", 2)[2].split("\n\nThe cores")[0],
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="{list,echo,hz,pub}")
    ls = sub.add_parser(
        "list", parents=[common], help="live keys with type and rate; liveliness tokens"
    )
    ls.add_argument(
        "--duration",
        type=_positive_float,
        default=2.0,
        metavar="S",
        help="wall seconds to listen (default: 2)",
    )
    ls.add_argument("--json", action="store_true", help="one JSON object instead of a table")
    ls.set_defaults(run=cmd_list)
    echo = sub.add_parser(
        "echo", parents=[common], help="print messages on KEY, decoded, one per line"
    )
    echo.add_argument(
        "key", metavar="KEY", help="key, key expression (robot/r1/**) or robot leaf (cmd_vel)"
    )
    echo.add_argument("--n", type=_positive_int, metavar="N", help="stop after N messages")
    echo.add_argument(
        "--duration", type=_positive_float, metavar="S", help="stop after S wall seconds"
    )
    echo.set_defaults(run=cmd_echo)
    hz = sub.add_parser("hz", parents=[common], help="rate of KEY, by wall time and by sim stamps")
    hz.add_argument("key", metavar="KEY", help="key, key expression or robot leaf")
    hz.add_argument(
        "--window",
        type=int,
        metavar="N",
        help="statistics over the newest N messages (default: all)",
    )
    hz.add_argument("--n", type=_positive_int, metavar="N", help="stop after N messages")
    hz.add_argument(
        "--duration", type=_positive_float, metavar="S", help="stop after S wall seconds"
    )
    hz.add_argument("--json", action="store_true", help="print only the final statistics, as JSON")
    hz.set_defaults(run=cmd_hz)
    pub = sub.add_parser("pub", parents=[common], help="publish a message given as JSON")
    pub.add_argument("key", metavar="KEY", help="key or robot leaf, e.g. robot/r1/cmd_vel")
    pub.add_argument(
        "json_text", metavar="JSON", help='the message\'s fields, e.g. \'{"v": 0.1, "w": 0}\''
    )
    pub.add_argument(
        "--type", metavar="T", help="message type (default: the key's, from the contract)"
    )
    pub.add_argument(
        "--rate",
        type=float,
        metavar="HZ",
        help="publish repeatedly at this rate [Hz] (until Ctrl-C or --n)",
    )
    pub.add_argument(
        "--n",
        type=_positive_int,
        metavar="N",
        help="publish N times (default: 1, or forever with --rate)",
    )
    pub.add_argument(
        "--wait",
        type=_positive_float,
        default=1.0,
        metavar="S",
        help="wall seconds to wait for a subscriber and for sim/clock (default: 1)",
    )
    pub.set_defaults(run=cmd_pub)
    return p


def _interrupt(signum: int, frame: object) -> None:
    """SIGTERM ends a tool as Ctrl-C does (its session closes in a ``finally``)."""
    raise KeyboardInterrupt


def _within(duration: float | None) -> str:
    return f" within {duration:g} s" if duration is not None else ""


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    args = build_parser().parse_args(argv)
    previous = signal.signal(signal.SIGTERM, _interrupt)

    def out(line: str) -> None:
        print(line, flush=True)

    try:
        return int(args.run(args, out))
    except ToolError as exc:
        print(f"{args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BusError as exc:
        text = str(exc).split("  at /", 1)[0]  # zenoh appends its Rust source location
        print(f"{args.command}: error: {text}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return 0
    except BrokenPipeError:  # `... | head`: the reader left; say nothing more
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - Python flushes stdout at exit
        return 0
    finally:
        signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
