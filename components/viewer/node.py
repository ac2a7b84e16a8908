"""The viewer process: ``python -m components.viewer`` serves the run to the Foxglove app
over the Foxglove WebSocket protocol and, with ``--record FILE.mcap``, records it.

It turns what it receives into Foxglove messages with
:class:`components.viewer.core.ViewerCore` (topics in its docstring), every one stamped and
logged at sim time. The WebSocket server listens on ``--host``/``--port`` (127.0.0.1:8765)
and advertises the viewer's channels only; it tells the app the sim time (the ``time``
capability). With ``--record FILE.mcap`` the same channels, and every raw bus message
(:mod:`components.viewer.recorder`: the layout), go into one MCAP file that the Foxglove
app opens directly; ``--no-server`` records without serving. The file is closed on SIGINT
or SIGTERM after everything received has been written.

What it subscribes to (:class:`Feeds`), so that watching a run costs little and changes
nothing in it:

* always, the keys that keep the picture's state (truth, plan, goal, RADIC's status and
  events, planner and navigator events, faults, a localizer's or the baseline's pose);
* while a WebSocket client takes a topic, the keys that feed only it
  (:data:`components.viewer.core.DEMAND`: ``scan`` for ``/scan``, ``radic/vectors`` for
  ``/field``, ...). RADIC computes its on-demand streams (``radic/vectors``,
  ``radic/memory``, ``radic/obstacles``, the virtual sensors) only while someone
  subscribes, so a viewer nobody watches does not make it work;
* with ``--record``, every key the recorder covers (:func:`recorder.record_patterns`), and
  its robot's on-demand keys while another session subscribes to them
  (``bus.matched(key, others=True)``, polled every :data:`TICK_S`): the recording holds
  every message the run's own components asked for, and no stream exists only because it
  is recorded.

It queries ``sim/world`` once the simulator speaks (and again every ``--world-period`` s of
sim time while obstacles move) and RADIC's ``robot/<id>/pose`` every ``--pose-period`` s of
sim time (0.5 s: 2 Hz) for the estimate while someone takes ``/tf`` or ``/paths`` (a client,
or the recording), at most once per :data:`TICK_S` of wall time each.

Threading: the samples wait inside zenoh (``bus.queue()``, one FIFO per key expression)
and one worker thread takes them every :data:`POLL_S` of wall time, in the order the router
received them, and records, decodes, converts and logs them: no Python runs on zenoh's
threads, and a burst costs one wake-up (a Python callback per sample, at a run's 170
samples a second, cost about 1 % of a core more on this project's 2-core test machine).
The core is not thread-safe and need not be: only the worker touches it. The event loop
runs the queries and the housekeeping and hands replies and client subscriptions to the
worker through a queue. A sample's stamp is read without decoding it; only what is drawn,
and due, is decoded. A payload that fails to decode is recorded as it came, counted per
key, logged (rate-limited) and noted on ``/log``; it never stops the viewer.
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import contextlib
import logging
import math
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import foxglove
import foxglove.channels as fc
from foxglove.messages import LogLevel
from foxglove.websocket import Capability, ChannelView, Client, ServerListener

from components.viewer.convert import ns
from components.viewer.core import DEMAND, PATHS, TF, TOPICS, ViewerConfig, ViewerCore
from components.viewer.recorder import (
    METADATA_NAME,
    RAW_ENCODING,
    RawRecorder,
    open_mcap,
    record_patterns,
)
from protocol import keys
from protocol.bus import Bus, RateLimitedLog
from protocol.errors import ProtocolError
from protocol.messages import Pose, World
from protocol.node import add_bus_args, run_node
from protocol.schema import ON_DEMAND, message_type, read_stamp

COMPONENT = "viewer"
log = logging.getLogger("components.viewer")

__all__ = [
    "Feeds",
    "Viewer",
    "ViewerSession",
    "build_parser",
    "cli",
    "config_from_args",
    "main",
    "state_keys",
]

POLL_S = 0.1
"""[wall s] between the worker's drains of the queued samples (the live view's latency)."""
FLUSH_PERIOD_S = 5.0
"""[wall s] between MCAP flushes: a hard kill loses at most this much."""
TICK_S = 0.5
"""[wall s] the event loop's housekeeping period: queries due, on-demand probes, flushes."""
QUERY_RETRY_S = 1.0
"""[wall s] before asking again after a query nobody answered."""
TIME_BROADCAST_S = 0.1
"""[wall s] between the sim times sent to the app (the server's ``time`` capability)."""


class Feeds:
    """The process's subscriptions, each held for a set of reasons; ``listen(expr)``
    subscribes and returns the undeclare call. Run on the event loop only."""

    def __init__(self, listen: Callable[[str], Callable[[], None]]) -> None:
        self._listen = listen
        self._why: dict[str, set[str]] = {}
        self._undo: dict[str, Callable[[], None]] = {}

    def hold(self, expr: str, reason: str, on: bool = True) -> None:
        """Hold (``on``) or release ``expr`` for ``reason``; subscribe on the first reason,
        undeclare after the last."""
        why = self._why.setdefault(expr, set())
        if on:
            why.add(reason)
            if expr not in self._undo:
                self._undo[expr] = self._listen(expr)
        else:
            why.discard(reason)
            if not why and expr in self._undo:
                with contextlib.suppress(Exception):
                    self._undo.pop(expr)()

    def held(self) -> list[str]:
        """The key expressions subscribed to now."""
        return sorted(self._undo)

    def close(self) -> None:
        """Undeclare everything."""
        for undo in self._undo.values():
            with contextlib.suppress(Exception):
                undo()
        self._undo.clear()
        self._why.clear()


class _Listener(ServerListener):
    """The WebSocket server's listener (called on the server's threads): counts the
    clients of each topic and tells the viewer when that changes."""

    def __init__(self, changed: Callable[[str, int], None]) -> None:
        self._changed = changed
        self._clients: collections.Counter[str] = collections.Counter()
        self._lock = threading.Lock()

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        """A client took a channel."""
        with self._lock:
            self._clients[channel.topic] += 1
            n = self._clients[channel.topic]
        self._changed(channel.topic, n)

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        """A client left a channel (or disconnected)."""
        with self._lock:
            self._clients[channel.topic] = max(0, self._clients[channel.topic] - 1)
            n = self._clients[channel.topic]
        self._changed(channel.topic, n)


Drain = Callable[[], list[tuple[str, bytes]]]
"""Takes every ``(key, payload)`` queued since the last call (``SampleQueue.drain``)."""


class Viewer:
    """The process around a :class:`ViewerCore`: sinks, channels, the worker thread."""

    def __init__(
        self,
        config: ViewerConfig,
        *,
        host: str = "127.0.0.1",
        port: int | None = 8765,
        record: Path | None = None,
        on_clients: Callable[[str, int], None] | None = None,
    ) -> None:
        """``port`` None: no server; ``record``: the MCAP file to write; ``on_clients(topic,
        n)``: called (on a server thread) when the number of clients of a topic changes."""
        self.context = foxglove.Context()
        self.writer: Any = None
        self.server: Any = None
        self.recorder: RawRecorder | None = None
        self.record_path = record
        self._pending: collections.deque[tuple[str, str, bytes]] = collections.deque()
        self._lock = threading.Lock()
        self._drain: Drain = list
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._closed = False
        self._log = RateLimitedLog(log)
        self.invalid: dict[str, int] = {}
        self.errors = 0
        self.received = 0
        self.world_recorded = False
        self._last_time_sent = 0.0
        self._on_clients = on_clients
        if record is not None:
            record.parent.mkdir(parents=True, exist_ok=True)
            self.writer = open_mcap(str(record), self.context)
            self.recorder = RawRecorder(self.context)
        self.channels: dict[str, Any] = {
            topic: getattr(fc, f"{schema}Channel")(topic, context=self.context)
            for topic, schema in TOPICS.items()
        }
        self.core = ViewerCore(config, self._wanted)
        self._pose_key = keys.pose(config.robot)
        self._clock_key = keys.clock()
        if port is not None:
            self.server = foxglove.start_server(
                name=f"radic viewer ({config.robot})",
                host=host,
                port=port,
                capabilities=[Capability.Time],
                server_listener=_Listener(self._clients_changed),
                context=self.context,
                # the raw msgpack channels are for the file; the app cannot decode them
                channel_filter=lambda ch: ch.message_encoding != RAW_ENCODING,
            )

    def _wanted(self, topic: str) -> bool:
        return bool(self.channels[topic].has_sinks())

    def _clients_changed(self, topic: str, n: int) -> None:
        if n > 0:
            self.offer(("refresh", "", b""))  # send the world, plan and goals again
        if self._on_clients is not None:
            self._on_clients(topic, n)

    # -- any thread --------------------------------------------------------------------
    def offer(self, item: tuple[str, str, bytes]) -> None:
        """Queue ``(kind, key, payload)`` for the worker. Kinds: ``put`` (a bus message),
        ``reply`` (a query's, recorded too), ``scene`` (a reply drawn, not recorded),
        ``refresh`` (a client subscribed: send the static scene again)."""
        self._pending.append(item)

    def start(self, drain: Drain) -> None:
        """Start the worker, taking the bus's samples from ``drain`` every :data:`POLL_S`."""
        self._drain = drain
        self._thread = threading.Thread(target=self._work, name="viewer-worker", daemon=True)
        self._thread.start()

    def step(self) -> None:
        """Handle everything queued now: the bus's samples, then the offered items (the
        worker calls it; a test may)."""
        with self._lock:
            for key, payload in self._drain():
                self._handle("put", key, payload)
            pending = self._pending
            while pending:
                self._handle(*pending.popleft())

    def _work(self) -> None:
        while not self._stop.wait(POLL_S):
            try:
                self.step()
            except Exception:  # the viewer goes on; the message's key is in the traceback
                self.errors += 1
                log.exception("viewer worker step failed")

    # -- the worker ----------------------------------------------------------------------
    def _handle(self, kind: str, key: str, payload: bytes) -> None:
        if self._closed:
            return
        core = self.core
        if kind == "refresh":
            self._emit(core.refresh())
            return
        self.received += 1
        t = read_stamp(payload)
        if self.recorder is not None and kind != "scene":
            self.recorder.record(key, payload, t)
        if key == self._clock_key:
            if t is not None:
                core.on_clock(t)
            return
        if (kind == "put" and key == self._pose_key) or not core.needed(key, t):
            return  # not drawn, not due, or nobody takes it: not decoded
        cls = message_type(key)
        if cls is None:
            return
        try:
            msg = cls.decode(payload)
        except ProtocolError as exc:
            n = self.invalid[key] = self.invalid.get(key, 0) + 1
            self._log.warn(key, f"dropped malformed message on {key} ({n} so far): {exc}")
            if n == 1:
                self._emit(core.note(LogLevel.Warning, f"malformed message on {key}: {exc}"))
            return
        try:
            self._emit(core.on_message(key, msg))
        except Exception as exc:  # one message must not stop the viewer: count, report
            self.errors += 1
            self._log.warn(f"error/{key}", f"cannot draw {key}: {type(exc).__name__}: {exc}")
        if self.server is not None:
            now = time.monotonic()
            if now - self._last_time_sent >= TIME_BROADCAST_S:
                self._last_time_sent = now
                self.server.broadcast_time(ns(core.t))

    def _emit(self, out: list[tuple[str, Any, float]]) -> None:
        for topic, message, t in out:
            self.channels[topic].log(message, log_time=ns(t))

    # -- lifecycle -------------------------------------------------------------------------
    def flush(self) -> None:
        """Finish the MCAP file's current chunk (bounded loss on a hard kill)."""
        if self.writer is not None:
            self.writer.flush()

    def close(self, robot: str) -> None:
        """Stop the worker, handle everything queued, then close the file (with its
        summary) and the server."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(10.0)
        self.step()
        with self._lock:
            self._closed = True
        if self.writer is not None:
            if self.recorder is not None:
                meta = {**self.recorder.summary(), "robot": robot}
                meta["invalid"] = str(sum(self.invalid.values()))
                self.writer.write_metadata(METADATA_NAME, meta)
            self.writer.close()
            self.writer = None
            log.info(
                "recorded %d messages on %d keys to %s",
                sum(self.recorder.recorded.values()) if self.recorder else 0,
                len(self.recorder.recorded) if self.recorder else 0,
                self.record_path,
            )
        if self.server is not None:
            self.server.stop()
            self.server = None


def _places_and_start(args: argparse.Namespace) -> dict[str, Any]:
    """ViewerConfig fields from ``--scenario``/``--set`` (places, start pose, radius)."""
    if not args.scenario:
        if args.set:
            raise ValueError("--set needs --scenario")
        return {}
    from sim.scenario import load_scenario, parse_set_args

    sc = load_scenario(args.scenario, parse_set_args(args.set))
    out: dict[str, Any] = {
        "places": {k: (float(v[0]), float(v[1])) for k, v in sc.world.places.items()}
    }
    robot = next((r for r in sc.robots if r.id == args.robot), None)
    if robot is not None:
        out["start"] = tuple(float(v) for v in robot.start)
        out["radius"] = float(robot.params.radius)
    return out


def config_from_args(args: argparse.Namespace) -> ViewerConfig:
    """The viewer's configuration from its command line; ValueError names a bad flag."""
    for flag in ("pose_period", "world_period"):
        value = getattr(args, flag)
        if not (math.isfinite(value) and value > 0):
            name = "--" + flag.replace("_", "-")
            raise ValueError(f"{name} must be a positive number [s], got {value}")
    if not 0 < args.port < 65536:
        raise ValueError(f"--port must be in 1..65535, got {args.port}")
    if args.no_server and args.record is None:
        raise ValueError("--no-server without --record leaves nothing to do")
    if args.record is not None and args.record.is_dir():
        raise ValueError(f"--record {args.record}: expected a file name, got a directory")
    keys.cmd_vel(args.robot)  # InvalidKey (a ValueError) names a bad robot id
    return ViewerConfig(robot=args.robot, **_places_and_start(args))


def state_keys(robot: str) -> list[str]:
    """The keys the viewer always takes (they keep the picture's state): every key it
    draws except those :data:`DEMAND` ties to one topic, the clock (every stamp tells the
    time), the world and the pose (queried)."""
    demand = {fn(robot) for fns in DEMAND.values() for fn in fns}
    skip = demand | {keys.clock(), keys.world(), keys.pose(robot)}
    return sorted(ViewerCore(ViewerConfig(robot=robot)).drawn - skip)


class ViewerSession:
    """The event loop's side of a running viewer: its subscriptions (:class:`Feeds`), the
    world and pose queries, the on-demand probes and the MCAP flushes. ``args`` needs
    ``pose_period`` and ``world_period`` [s of sim time]."""

    def __init__(self, viewer: Viewer, bus: Bus, args: argparse.Namespace) -> None:
        self.viewer, self.bus, self.args = viewer, bus, args
        self.robot = viewer.core.config.robot
        self.queue = bus.queue()
        self.feeds = Feeds(self.queue.add)
        self.recording = viewer.recorder is not None
        self.on_demand = [keys.robot_key(self.robot, leaf) for leaf in sorted(ON_DEMAND)]
        self._tasks: dict[str, asyncio.Task[None]] = {}
        self._next: dict[str, float] = {"pose": -math.inf, "world": -math.inf}
        self._world_t = -math.inf
        self._pose_t = -math.inf

    def start(self) -> None:
        """The subscriptions the viewer always holds."""
        if self.recording:
            for expr in record_patterns():
                self.feeds.hold(expr, "record")
        else:
            for key in state_keys(self.robot):
                self.feeds.hold(key, "state")

    def probe(self) -> None:
        """Recording: hold each of the robot's on-demand keys while another session
        subscribes to it (``bus.matched(key, others=True)``), release it after."""
        if self.recording:
            for key in self.on_demand:
                self.feeds.hold(key, "others", self.bus.matched(key, others=True))

    def clients(self, topic: str, n: int) -> None:
        """``n`` clients take ``topic`` now (on the loop): hold or release its keys."""
        for fn in DEMAND.get(topic, ()):
            key = fn(self.robot)
            if self.recording and key not in self.on_demand:
                continue  # the recorder's own patterns bring it already
            self.feeds.hold(key, f"client:{topic}", n > 0)

    async def run(self) -> None:
        """Housekeeping every :data:`TICK_S` until cancelled."""
        loop = asyncio.get_running_loop()
        next_flush = loop.time() + FLUSH_PERIOD_S
        try:
            while True:
                await asyncio.sleep(TICK_S)
                now = loop.time()
                self.probe()
                if self.viewer.received:
                    self._queries(now)
                if self.viewer.writer is not None and now >= next_flush:
                    next_flush = now + FLUSH_PERIOD_S
                    self.viewer.flush()
        finally:
            for task in self._tasks.values():
                task.cancel()
            for task in self._tasks.values():
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await task

    def _queries(self, now: float) -> None:
        core = self.viewer.core
        busy = {name for name, task in self._tasks.items() if not task.done()}
        moving = core.world is not None and bool(core.world.dynamic)
        world_due = core.world is None or (
            moving and core.t - self._world_t >= self.args.world_period
        )
        if "world" not in busy and world_due and now >= self._next["world"]:
            self._tasks["world"] = asyncio.ensure_future(self._ask_world())
        # each query costs RADIC about 0.6 ms of CPU: ask only while the estimate is drawn
        watched = core.wanted(TF) or core.wanted(PATHS)
        pose_due = watched and core.t - self._pose_t >= self.args.pose_period
        if "pose" not in busy and pose_due and now >= self._next["pose"]:
            self._tasks["pose"] = asyncio.ensure_future(self._ask_pose())

    async def _ask_world(self) -> None:
        viewer = self.viewer
        t = viewer.core.t
        world = await self.bus.request(keys.world(), World, timeout=0.5)
        if world is None:
            self._next["world"] = asyncio.get_running_loop().time() + QUERY_RETRY_S
            return
        self._world_t = t
        first = not viewer.world_recorded
        viewer.world_recorded = True  # only the first reply is recorded
        viewer.offer(("reply" if first else "scene", keys.world(), world.encode()))

    async def _ask_pose(self) -> None:
        self._pose_t = self.viewer.core.t
        pose = await self.bus.request(keys.pose(self.robot), Pose, timeout=0.5)
        if pose is None:
            self._next["pose"] = asyncio.get_running_loop().time() + QUERY_RETRY_S
            return
        self.viewer.offer(("reply", keys.pose(self.robot), pose.encode()))


async def main(bus: Bus, args: argparse.Namespace) -> None:
    """Run the viewer on ``bus`` until cancelled."""
    config = config_from_args(args)
    loop = asyncio.get_running_loop()
    session: ViewerSession | None = None

    def on_clients(topic: str, n: int) -> None:  # a server thread
        if session is not None:
            with contextlib.suppress(RuntimeError):  # the loop is closing
                loop.call_soon_threadsafe(session.clients, topic, n)

    try:
        viewer = Viewer(
            config,
            host=args.host,
            port=None if args.no_server else args.port,
            record=args.record,
            on_clients=on_clients,
        )
    except Exception as exc:  # a port in use, a file that cannot be written
        log.error("cannot start: %s: %s", type(exc).__name__, exc)
        raise SystemExit(2) from None
    session = ViewerSession(viewer, bus, args)
    try:
        session.start()
        viewer.start(session.queue.drain)
        bus.ready()
        where = f"ws://{args.host}:{args.port}" if not args.no_server else "no server"
        log.info(
            "ready: %s, recording %s; subscribed to %s",
            where,
            args.record or "nothing",
            ", ".join(session.feeds.held()),
        )
        await session.run()
    finally:
        viewer.close(config.robot)  # takes what is queued, then the subscriptions go
        session.feeds.close()


def build_parser() -> argparse.ArgumentParser:
    """The viewer's command line."""
    p = argparse.ArgumentParser(
        prog="python -m components.viewer",
        description="radic viewer: serves the run to the Foxglove app (Open connection -> "
        "Foxglove WebSocket -> ws://127.0.0.1:8765) and records it as MCAP with --record.",
    )
    p.add_argument("--host", default="127.0.0.1", help="WebSocket host (default: %(default)s)")
    p.add_argument("--port", type=int, default=8765, help="WebSocket port (default: %(default)s)")
    p.add_argument("--no-server", action="store_true", help="record only: serve nothing")
    p.add_argument(
        "--record",
        type=Path,
        metavar="FILE.mcap",
        help="write every bus message (raw msgpack) and the viewer's channels to FILE.mcap",
    )
    p.add_argument(
        "--scenario",
        default="",
        help="scenario name or TOML file, for the named places and the start pose",
    )
    p.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="scenario override"
    )
    p.add_argument(
        "--pose-period",
        type=float,
        default=0.5,
        metavar="S",
        help="query RADIC's pose every S seconds of sim time (default: %(default)s)",
    )
    p.add_argument(
        "--world-period",
        type=float,
        default=0.5,
        metavar="S",
        help="query the world again every S seconds of sim time while obstacles move "
        "(default: %(default)s)",
    )
    add_bus_args(p)
    return p


def cli(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m components.viewer``."""
    args = build_parser().parse_args(argv)
    try:
        config_from_args(args)
    except ValueError as exc:
        print(f"viewer: {exc}", file=sys.stderr)
        return 2
    return run_node(COMPONENT, args, main)


if __name__ == "__main__":
    sys.exit(cli())
