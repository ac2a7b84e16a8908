"""How a component process runs: a declarative node spec, one runner, and the CLI plumbing.

Every built-in process is a pure handler class plus a :class:`NodeSpec` that names its
inputs (key, message type, policy, handler), outputs, queryables and periodic work;
:func:`run_spec` wires the spec to a bus, and :func:`serve` runs it as a process::

    class Echo:
        def on_scan(self, scan: Scan) -> Out:
            return [(keys.cmd_vel("r1"), CmdVel(t=scan.t, v=0.1, w=0.0))]

    spec = NodeSpec(
        name="echo",
        inputs=[Input(keys.scan("r1"), Scan, Echo().on_scan, Latest())],
        outputs=[Output(keys.cmd_vel("r1"), CmdVel)],
        safe=lambda t: [(keys.cmd_vel("r1"), CmdVel(t=t, v=0.0, w=0.0))],
    )

A user's component may instead write its own ``main(bus, args)`` loop over
``bus.subscribe(...)`` and run it with :func:`run_node` (the README's example).

Threading model
---------------
The runner has one rule: **a node's handlers never run concurrently**, so a handler class
needs no locks. They run on whichever thread holds the node's dispatch lock:

* *Inputs* (the default, and the hot path) run on the node's **dispatch thread**. Zenoh
  calls the runner on its own receive thread; the runner only appends the raw payload to
  one queue and, if the dispatch thread sleeps, wakes it. The dispatch thread takes the
  lock and drains the queue: decode, handler, publish, for every queued sample in arrival
  order, so a burst (a simulator tick's encoders, scan and sonar) costs one wake-up and no
  event-loop round trip. The policy is applied at drain time: a :class:`Latest` or
  :class:`DropOldest` input skips samples that newer ones have superseded while a handler
  ran; :class:`Fifo` handles every one.
* A spec with ``inline=True`` skips the dispatch thread: the zenoh thread that brings a
  sample takes the lock (without waiting) and drains the queue itself; a thread that
  finds the lock taken leaves its sample to the holder, which looks at the queue again
  after releasing (whatever it held the lock for: a drain, a query, a timer).
  This saves a thread hand-off per sample, but zenoh delivers one subscription's samples
  on one thread, so a slow handler then delays the next sample instead of letting the
  policy skip it: only for nodes whose handlers are short.
* A *deferred* input (``Input(..., defer=N)``) only queues its sample: it is handled in
  the next drain that something else starts (a sample of an undeferred input, a query, a
  timer, shutdown) or when N of its samples wait. On a shared machine the first code a
  woken thread runs is several times slower than the same code run warm (its caches are
  cold), so handling a simulator tick's sensor readings in the same drain as the command
  that follows them costs less than a wake-up for each.
* A *paused* input (``Input(..., pause=fn)``): ``fn()`` is asked under the lock after
  every drain; the undeclaring of the subscription, and its declaring again, run on the
  event loop, outside the lock, never on the zenoh thread that delivered the sample.
* *Queryables* are answered on zenoh's thread, under the same lock, after the deferred
  samples waiting.
* *Timers* (wall-clock periodic work, only the simulator's stepping) and *sim-time
  periodic work* run under the lock too: timers from the event loop, sim-time work right
  after the input whose stamp made it due.
* *Loop inputs* (``Input(..., on_loop=True)``) take an ``async`` handler that may await
  (a query, a liveliness wait); they run one at a time, in arrival order, on the event
  loop, and not under the lock: a node must not share mutable state between its loop
  handlers and its inline ones (the planner has only loop inputs).

A handler may read and change its own object's state, compute, log, and return the
``(key, message)`` pairs to publish. It may not block (no sleeps, no waiting on I/O), call
the bus itself, or keep a reference to the bus. A handler that raises is logged
(rate-limited) and counted; after ``NodeSpec.max_failures`` failures in a row the node
publishes ``NodeSpec.safe(t)`` (a producer of motor commands: a stop) and a
:class:`protocol.messages.Fault` on ``robot/<id>/faults``, and keeps sending the safe output
on every further failure until a handler succeeds again. A payload that fails to decode
is counted as invalid, logged (rate-limited) and, if the input has ``on_invalid``,
answered with what that returns; it never counts as a handler failure.

``run_node`` and ``serve`` open the zenoh session, stop on SIGINT or SIGTERM, and close
the session in a ``finally`` so the process exits promptly. A process that ``run_all.py``
started (``RADIC_PARENT_PID`` in its environment) also stops when the launcher dies, however
it dies: see :func:`die_with_parent`.
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import contextlib
import functools
import gc
import inspect
import itertools
import logging
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Awaitable, Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar, cast

from protocol import keys
from protocol.bus import (
    DEFAULT_ENDPOINT,
    Bus,
    BusError,
    DropOldest,
    Fifo,
    Latest,
    Policy,
    RateLimitedLog,
    ZenohBus,
)
from protocol.errors import ProtocolError
from protocol.messages import Fault, Message

__all__ = [
    "DropOldest",
    "Fifo",
    "Input",
    "Latest",
    "NodeSpec",
    "Out",
    "Output",
    "Periodic",
    "Queryable",
    "Runner",
    "Timer",
    "add_bus_args",
    "run_node",
    "run_spec",
    "serve",
]

log = logging.getLogger("protocol.node")

Main = Callable[[Bus, argparse.Namespace], Awaitable[None]]
Out = list[tuple[str, Message]]
"""What a handler returns: ``(key, message)`` pairs to publish, in order."""

M = TypeVar("M", bound=Message)


@dataclass(frozen=True)
class Input(Generic[M]):
    """One input of a node: messages of ``msg_type`` on ``key`` go to ``handler``.

    ``policy`` says which samples are handled when they arrive faster than the handler
    runs (see the threading model). ``on_invalid(key, error)`` answers a payload the codec
    refused. ``on_loop`` marks an ``async`` handler ``handler(msg, bus)`` run on the event
    loop, which may await the bus's queries and liveliness waits. ``wanted()``, if given,
    is asked (under the lock, like a handler) before a sample is decoded: while it returns
    False the node has no use for the input, and its samples are counted as ``skipped``
    without being decoded (RADIC's sonar while the laser is fresh).

    ``defer`` (a count, 0 = off) lets samples wait: a sample of a deferred input is queued
    but does not by itself start a drain until ``defer`` samples of that input wait. The
    waiting samples are handled, in arrival order and under the input's policy, before
    anything else the node does next: the next sample of an input that is not deferred, a
    query, a timer, or shutdown. For sensor inputs whose state only a later input's handler
    uses (RADIC's encoders and ranges, used by the reactive command that follows): the
    burst is then handled in one go, on warm caches, instead of one wake-up per sample
    (see the threading model). Side outputs of a deferred handler (a status, a watchdog
    stop) go out up to ``defer - 1`` of the input's periods later while nothing else
    arrives.

    ``pause()``, if given, is asked after every drain (under the lock, like a handler):
    once it has returned True for ``pause_after`` [s of sim time, by the inputs' stamps]
    without a break, the runner undeclares the input's subscription, so the transport
    stops delivering samples the node would only skip (the per-sample cost of a
    subscription is most of a light node's CPU); the first False declares it again, at
    once. Samples published while it is paused are not received (they are not counted
    anywhere); ``stats()`` counts the pauses. For a sensor another one makes redundant
    while it is fresh (RADIC's sonar beside a fresh laser); ``pause()`` must be cheap and
    must not change state.
    """

    key: str
    msg_type: type[M]
    handler: Callable[[M], Any]
    policy: Policy = field(default_factory=Fifo)
    on_invalid: Callable[[str, ProtocolError], Out] | None = None
    on_loop: bool = False
    wanted: Callable[[], bool] | None = None
    defer: int = 0
    pause: Callable[[], bool] | None = None
    pause_after: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.defer, int) or self.defer < 0:
            raise ValueError(f"Input {self.key}: defer must be a count >= 0, got {self.defer!r}")
        if self.defer and self.on_loop:
            raise ValueError(f"Input {self.key}: a loop input cannot be deferred")
        if self.pause is not None and self.on_loop:
            raise ValueError(f"Input {self.key}: a loop input cannot be paused")
        if not (math.isfinite(self.pause_after) and self.pause_after >= 0.0):
            raise ValueError(
                f"Input {self.key}: pause_after must be a finite number of seconds >= 0, "
                f"got {self.pause_after!r}"
            )


@dataclass(frozen=True)
class Output:
    """A key the node publishes on, and the message type it carries there."""

    key: str
    msg_type: type[Message]


@dataclass(frozen=True)
class Queryable:
    """A key the node answers queries on: ``handler(payload) -> reply_type``."""

    key: str
    reply_type: type[Message]
    handler: Callable[[bytes | None], Message]


@dataclass(frozen=True)
class Periodic:
    """Work due every ``period`` [s of sim time], judged by the inputs' stamps:
    ``handler(t)`` runs after the first input stamped at or past the due time."""

    period: float
    handler: Callable[[float], Out]

    def __post_init__(self) -> None:
        if not (math.isfinite(self.period) and self.period > 0):
            raise ValueError(f"Periodic.period must be a positive finite number, got {self.period}")


@dataclass(frozen=True)
class Timer:
    """Wall-clock work (the simulator's pacing): ``handler(now)`` gets the monotonic wall
    time [s] and returns what to publish and the wall time at which to run next, or None
    to finish the node."""

    handler: Callable[[float], tuple[Out, float | None]]


@dataclass(frozen=True)
class NodeSpec:
    """A node as data: its liveliness ``name``, robot id, inputs, declared outputs,
    queryables, periodic work and its safe output.

    ``start(bus)`` (optional, async) runs as a task on the loop once the node is ready and
    returns outputs to publish, e.g. a plan sent once another component is alive; it may
    await the bus's waits and queries. ``stop`` runs at shutdown (a summary log line).
    """

    name: str
    robot: str
    inputs: Sequence[Input[Any]] = ()
    outputs: Sequence[Output] = ()
    queryables: Sequence[Queryable] = ()
    queries: Sequence[str] = ()
    """Keys whose queryables the node asks (from its loop handlers or ``start``)."""
    periodic: Sequence[Periodic] = ()
    timers: Sequence[Timer] = ()
    safe: Callable[[float], Out] | None = None
    max_failures: int = 3
    inline: bool = False
    """Run the inputs' handlers on zenoh's own thread instead of the dispatch thread: no
    thread hand-off per sample, for a node whose handlers are short next to the gap
    between its inputs (RADIC's are tens of microseconds)."""
    start: Callable[[Bus], Awaitable[Out]] | None = None
    stop: Callable[[], None] | None = None

    def __post_init__(self) -> None:
        if self.max_failures < 1:
            raise ValueError(f"NodeSpec.max_failures must be >= 1, got {self.max_failures}")
        for inp in self.inputs:
            if inp.on_loop != inspect.iscoroutinefunction(inp.handler):
                raise ValueError(
                    f"{self.name}: input {inp.key}: on_loop={inp.on_loop} but the handler is "
                    f"{'not ' if inp.on_loop else ''}a coroutine function"
                )
            if inp.on_loop and inp.wanted is not None:
                raise ValueError(f"{self.name}: input {inp.key}: a loop input takes no wanted()")

    def reads(self) -> set[str]:
        """Every key this node subscribes to or queries."""
        return {i.key for i in self.inputs} | set(self.queries)

    def writes(self) -> set[str]:
        """Every key this node publishes on or answers queries on (its faults report
        included)."""
        return (
            {o.key for o in self.outputs}
            | {q.key for q in self.queryables}
            | {keys.faults(self.robot)}
        )


class _Slot:
    """Runtime state of one inline input."""

    __slots__ = (
        "inp",
        "limit",
        "defer",
        "seq",
        "latest",
        "taken",
        "received",
        "dropped",
        "invalid",
        "skipped",
        "undeclare",
        "paused",
        "switching",
        "idle_since",
        "pauses",
    )

    def __init__(self, inp: Input[Any]) -> None:
        self.inp = inp
        policy = inp.policy
        self.limit = policy.limit()
        self.defer = inp.defer
        self.seq = itertools.count(1)
        self.latest = 0  # the newest sample's sequence number
        self.taken = 0  # the sequence number of the last sample taken off the queue
        self.received = 0
        self.dropped = 0
        self.invalid = 0
        self.skipped = 0
        self.undeclare: Callable[[], None] | None = None  # the live subscription's undo
        self.paused = False  # the subscription is undeclared (Input.pause)
        self.switching = False  # a pause or resume is on its way to the loop
        self.idle_since: float | None = None  # sim time [s] pause() began to hold
        self.pauses = 0


class Runner:
    """Runs one :class:`NodeSpec` on a bus; see the module docstring for the threading model.

    Counters: per input ``received``/``dropped``/``invalid`` (:meth:`stats`), ``errors``
    (handler exceptions), ``faults`` (times the safe output was sent), ``published``.
    """

    def __init__(self, bus: Bus, spec: NodeSpec) -> None:
        self.bus = bus
        self.spec = spec
        self.errors = 0
        self.faults = 0
        self.published = 0
        self._failing = 0
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._sleeping = False
        self._stopping = False
        self._thread: threading.Thread | None = None
        self._pending: collections.deque[tuple[_Slot, int, str, bytes]] = collections.deque()
        self._slots = [_Slot(i) for i in spec.inputs]
        self._inline = [s for s in self._slots if not s.inp.on_loop]
        self._pausable = [s for s in self._slots if s.inp.pause is not None]
        self._writes = spec.writes()
        self._log = RateLimitedLog(log)
        self._t = -math.inf
        self._due = [-math.inf] * len(spec.periodic)
        self._loop_inbox: asyncio.Queue[tuple[_Slot, str, bytes]] | None = None
        self._loop: asyncio.AbstractEventLoop | None = None

    # -- hot path ------------------------------------------------------------------------
    def _offer(self, slot: _Slot, key: str, payload: bytes) -> None:
        # On zenoh's thread: queue and return at once, so zenoh keeps delivering while a
        # handler runs and the policy can skip what newer samples supersede. The dispatch
        # thread is woken only when it sleeps: a burst costs one wake-up.
        seq = slot.latest = next(slot.seq)
        self._pending.append((slot, seq, key, payload))
        if seq - slot.taken < slot.defer:
            return  # it waits for the next undeferred sample (or for defer of its own)
        if self._thread is None:
            self._drain_here()
        elif self._sleeping:
            self._wake.set()

    def _drain_here(self) -> None:
        # A bus that delivers on the caller's thread (MemoryBus) is drained right there; a
        # handler's output that loops back to this node is taken by the outer drain. A
        # thread that finds the lock taken leaves its sample to the holder, and every holder
        # looks at the queue again after releasing (here, and in _held): a sample queued
        # between a drain's last look and its release would otherwise wait for the next one.
        lock, pending = self._lock, self._pending
        while pending:
            if not lock.acquire(blocking=False):
                return
            try:
                self._drain_pending()
            finally:
                lock.release()

    @contextlib.contextmanager
    def _held(self) -> Iterator[None]:
        """The dispatch lock, for work other than a drain (a query, a timer, a loop
        handler's outputs); in inline mode, samples queued meanwhile are drained after."""
        with self._lock:
            yield
        if self._thread is None and self._pending:
            self._drain_here()

    def _drain_pending(self) -> None:
        pending = self._pending
        while pending:
            slot, seq, key, payload = pending.popleft()
            slot.taken = seq
            if slot.limit is not None and slot.latest - seq >= slot.limit:
                slot.dropped += 1
                continue
            self._handle(slot, key, payload)
        if self._pausable:
            self._check_pauses()

    # -- paused subscriptions (Input.pause) ---------------------------------------------
    def _check_pauses(self) -> None:
        # Under the lock. The (un)declaring itself goes to the event loop: zenoh is not
        # asked to drop a subscription from inside one of its own callbacks.
        t = self._t
        for slot in self._pausable:
            if not self._idle(slot):
                slot.idle_since = None
                if slot.paused and not slot.switching:
                    self._switch(slot, resume=True)
            elif not slot.paused and not slot.switching and math.isfinite(t):
                # (no wait starts before the first stamped input: pause_after is sim time)
                if slot.idle_since is None:
                    slot.idle_since = t
                elif t - slot.idle_since >= slot.inp.pause_after:
                    self._switch(slot, resume=False)

    def _idle(self, slot: _Slot) -> bool:
        """``slot``'s ``pause()``, under the lock; one that raises counts as a failure and
        as False (the subscription stays)."""
        pause = slot.inp.pause
        assert pause is not None
        try:
            return bool(pause())
        except Exception as exc:
            self._failed(f"pause {slot.inp.key}", exc)
            return False

    def _switch(self, slot: _Slot, *, resume: bool) -> None:
        loop = self._loop
        if loop is None or self._stopping:
            return
        slot.switching = True
        try:
            loop.call_soon_threadsafe(self._apply_switch, slot, resume)
        except RuntimeError:  # the loop is closing
            slot.switching = False

    def _apply_switch(self, slot: _Slot, resume: bool) -> None:
        # On the loop thread. The bus is called outside the dispatch lock (a query waiting
        # for the lock on zenoh's thread must not wait on a declaration too).
        key = slot.inp.key
        if self._stopping:
            return
        if resume:
            try:
                undeclare = self.bus.listen(key, functools.partial(self._offer, slot))
            except Exception as exc:
                with self._held():
                    slot.switching = False
                    self._log.warn(f"resume/{key}", f"cannot subscribe to {key} again: {exc}")
                return
            with self._held():
                slot.undeclare, slot.paused, slot.switching = undeclare, False, False
            log.debug("%s: %s resumed", self.spec.name, key)
            return
        with self._held():
            undo, slot.undeclare = slot.undeclare, None
        failed: Exception | None = None
        if undo is not None:
            try:
                undo()
            except Exception as exc:
                failed = exc
        with self._held():
            slot.switching = False
            if failed is not None:  # still subscribed: say so, and wait afresh
                slot.undeclare, slot.idle_since = undo, None
                self._log.warn(
                    f"pause/{key}", f"cannot unsubscribe from {key} ({failed}); it stays"
                )
                return
            slot.paused = True
            slot.pauses += 1
            # pause() may have turned False while this was on its way to the loop (that
            # drain saw a switch under way and left it): then resume at once
            idle = self._idle(slot)
        log.debug("%s: %s paused (%d so far)", self.spec.name, key, slot.pauses)
        if not idle and not self._stopping:
            slot.switching = True
            self._apply_switch(slot, True)

    def _dispatch(self) -> None:
        # The dispatch thread. The flag is raised before the last look at the queue, so a
        # sample queued after that look sees it raised and sets the event.
        pending, wake = self._pending, self._wake
        while not self._stopping:
            if not pending:
                self._sleeping = True
                if not pending and not self._stopping:
                    wake.wait()
                self._sleeping = False
                wake.clear()
            with self._lock:
                self._drain_pending()

    def _handle(self, slot: _Slot, key: str, payload: bytes) -> None:
        inp = slot.inp
        if inp.wanted is not None and not inp.wanted():
            slot.skipped += 1
            return
        try:
            msg = inp.msg_type.decode(payload)
        except ProtocolError as exc:
            self._invalid(slot, key, exc)
            return
        slot.received += 1
        t = getattr(msg, "t", -math.inf)
        advanced = t > self._t
        if advanced:
            self._t = t
        self._run(key, inp.handler, msg)
        if advanced and self.spec.periodic:
            self._periodic(t)

    def _invalid(self, slot: _Slot, key: str, exc: ProtocolError) -> None:
        slot.invalid += 1
        self.bus.invalid += 1
        self._log.warn(key, f"dropped malformed message on {key}: {exc}")
        if slot.inp.on_invalid is not None:
            self._run(key, slot.inp.on_invalid, key, exc)

    def _run(self, what: str, fn: Callable[..., Any], *args: Any) -> None:
        try:
            outs = fn(*args)
        except Exception as exc:  # one bad message must not stop the node: count, report
            self._failed(what, exc)
            return
        self._emit(what, outs)

    def _emit(self, what: str, outs: Out | None) -> None:
        """Publish a handler's outputs; a bad output counts as that handler's failure."""
        try:
            if outs:
                self._publish(outs)
        except Exception as exc:
            self._failed(what, exc)
            return
        self._failing = 0

    def _periodic(self, t: float) -> None:
        for i, p in enumerate(self.spec.periodic):
            if t >= self._due[i]:
                self._due[i] = t + p.period
                self._run(f"periodic {p.period:g} s", p.handler, t)

    def _publish(self, outs: Out) -> None:
        publish = self.bus.publish
        for key, msg in outs:
            if key not in self._writes:
                raise BusError(f"{self.spec.name}: {key} is not among the spec's outputs")
            publish(key, msg)
            self.published += 1

    def _failed(self, what: str, exc: Exception) -> None:
        self.errors += 1
        self._failing += 1
        self._log.warn(
            f"error/{what}",
            f"{self.spec.name}: handler for {what} raised {type(exc).__name__}: {exc} "
            f"({self._failing} in a row, {self.errors} in all)",
        )
        if log.isEnabledFor(logging.DEBUG):
            log.debug("traceback", exc_info=exc)
        if self._failing < self.spec.max_failures:
            return
        t = self._t if math.isfinite(self._t) else 0.0
        outs: Out = []
        if self.spec.safe is not None:
            try:
                outs = list(self.spec.safe(t))
            except Exception:  # the safe output itself failing leaves only the report
                log.exception("%s: safe output failed", self.spec.name)
        if self._failing == self.spec.max_failures:
            self.faults += 1
            log.error(
                "%s: %d handler failures in a row (last on %s: %s); sending the safe output",
                self.spec.name,
                self._failing,
                what,
                exc,
            )
            outs.append(
                (
                    keys.faults(self.spec.robot),
                    Fault(
                        t=t,
                        component=self.spec.name,
                        input=what,
                        failures=self._failing,
                        reason=f"{type(exc).__name__}: {exc}"[:500],
                    ),
                )
            )
        for key, msg in outs:
            self.bus.publish(key, msg)

    def _locked(self, fn: Callable[..., Any]) -> Callable[..., Any]:
        def call(*args: Any) -> Any:
            with self._held():
                self._drain_pending()  # deferred samples first: the reply reflects them
                return fn(*args)

        return call

    def _note_time(self, t: float) -> None:
        if t > self._t:
            self._t = t

    # -- loop side ----------------------------------------------------------------------
    def _offer_loop(self, slot: _Slot, key: str, payload: bytes) -> None:
        loop, inbox = self._loop, self._loop_inbox
        assert loop is not None and inbox is not None
        with contextlib.suppress(RuntimeError):  # the loop is closing
            loop.call_soon_threadsafe(inbox.put_nowait, (slot, key, payload))

    async def _loop_worker(self) -> None:
        assert self._loop_inbox is not None
        while True:
            slot, key, payload = await self._loop_inbox.get()
            try:
                msg = slot.inp.msg_type.decode(payload)
            except ProtocolError as exc:
                with self._held():
                    self._invalid(slot, key, exc)
                continue
            slot.received += 1
            try:
                handler = cast(Callable[[Any, Bus], Awaitable[Out]], slot.inp.handler)
                outs = await handler(msg, self.bus)
            except Exception as exc:
                with self._held():
                    self._failed(key, exc)
                continue
            with self._held():
                self._note_time(getattr(msg, "t", -math.inf))
                self._emit(key, outs)

    async def _start(self, start: Callable[[Bus], Awaitable[Out]]) -> None:
        try:
            outs = await start(self.bus)
        except Exception as exc:
            with self._held():
                self._failed("start", exc)
            return
        with self._held():
            self._emit("start", outs)

    async def _timer(self, timer: Timer) -> None:
        while True:
            with self._held():
                self._drain_pending()
                try:
                    outs, next_at = timer.handler(time.monotonic())
                    if outs:
                        self._note_time(getattr(outs[-1][1], "t", -math.inf))
                        self._publish(outs)
                except Exception as exc:
                    self._failed("timer", exc)
                    next_at = time.monotonic() + 0.01
            if next_at is None:
                return
            await asyncio.sleep(max(0.0, next_at - time.monotonic()))

    async def run(self) -> None:
        """Declare everything, go live, and run until cancelled (or a timer finishes)."""
        spec, bus = self.spec, self.bus
        self._loop = asyncio.get_running_loop()
        for q in spec.queryables:
            bus.serve(q.key, self._locked(q.handler), direct=True)
        tasks: list[asyncio.Future[Any]] = []
        try:
            if len(self._inline) < len(self._slots):
                self._loop_inbox = asyncio.Queue()
                tasks.append(asyncio.ensure_future(self._loop_worker()))
            if self._inline and bus.threaded and not spec.inline:
                self._thread = threading.Thread(
                    target=self._dispatch, name=f"{spec.name}-dispatch", daemon=True
                )
                self._thread.start()
            for slot in self._slots:
                offer = self._offer_loop if slot.inp.on_loop else self._offer
                slot.undeclare = bus.listen(slot.inp.key, functools.partial(offer, slot))
            bus.ready()
            if spec.start is not None:
                tasks.append(asyncio.ensure_future(self._start(spec.start)))
            timers = [asyncio.ensure_future(self._timer(t)) for t in spec.timers]
            tasks += timers
            if timers:
                await asyncio.gather(*timers)
            else:
                await asyncio.Event().wait()
        finally:
            self._stopping = True  # before the undeclaring: no pause or resume after it
            for slot in self._slots:
                undo, slot.undeclare = slot.undeclare, None
                if undo is not None:
                    with contextlib.suppress(Exception):
                        undo()
            self._wake.set()
            if self._thread is not None:
                # Bounded: a handler is short by contract; a stuck one must not hang exit.
                await asyncio.get_running_loop().run_in_executor(None, self._thread.join, 1.0)
            if self._pending and self._lock.acquire(timeout=1.0):
                try:  # what was accepted is handled (deferred samples), not lost
                    self._drain_pending()
                finally:
                    self._lock.release()
            for task in tasks:
                task.cancel()
            for task in tasks:
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await task
            if spec.stop is not None:
                spec.stop()

    def stats(self) -> dict[str, Any]:
        """Counters per input, plus handler errors and faults."""
        out: dict[str, Any] = {
            s.inp.key: {
                "received": s.received,
                "dropped": s.dropped,
                "invalid": s.invalid,
                "skipped": s.skipped,
                **({"pauses": s.pauses, "paused": s.paused} if s.inp.pause is not None else {}),
            }
            for s in self._slots
        }
        out["errors"] = self.errors
        out["faults"] = self.faults
        return out


async def run_spec(bus: Bus, spec: NodeSpec) -> Runner:
    """Run ``spec`` on ``bus`` until cancelled (or its timers finish); returns the runner."""
    runner = Runner(bus, spec)
    await runner.run()
    return runner


def add_bus_args(parser: argparse.ArgumentParser) -> None:
    """Add ``--robot``, ``--connect``, ``--listen``, ``--mode`` and ``--log-level``."""
    group = parser.add_argument_group("bus")
    group.add_argument(
        "--robot", default=keys.DEFAULT_ROBOT, help="robot id (default: %(default)s)"
    )
    group.add_argument(
        "--connect",
        action="append",
        metavar="ENDPOINT",
        help=f"zenoh endpoint to connect to, repeatable (default: {DEFAULT_ENDPOINT})",
    )
    group.add_argument(
        "--listen",
        action="append",
        metavar="ENDPOINT",
        help="zenoh endpoint to listen on (peer mode only; none by default)",
    )
    group.add_argument(
        "--mode",
        choices=("client", "peer"),
        default="client",
        help="zenoh session mode (default: %(default)s)",
    )
    group.add_argument(
        "--remap",
        action="append",
        default=[],
        metavar="FROM=TO",
        help="use key TO wherever this component uses FROM; a bare leaf such as "
        "cmd_vel=reactive/cmd_vel applies to robot/<id>/ keys (repeatable)",
    )
    group.add_argument(
        "--log-level",
        default="INFO",
        choices=("DEBUG", "INFO", "WARNING", "ERROR"),
        help="logging level (default: %(default)s)",
    )


def parse_remaps(items: list[str]) -> dict[str, str]:
    """Parse ``FROM=TO`` remap arguments; raises ValueError naming the bad one."""
    out: dict[str, str] = {}
    for item in items:
        src, sep, dst = item.partition("=")
        if not sep or not src.strip() or not dst.strip() or "*" in item or " " in item:
            raise ValueError(f"--remap {item!r}: expected FROM=TO with two key expressions")
        out[src.strip().strip("/")] = dst.strip().strip("/")
    return out


def setup_logging(level: str, component: str) -> None:
    """Log to stderr with the component's name on each line."""
    logging.basicConfig(
        level=getattr(logging, level, logging.INFO),
        format=f"%(asctime)s {component} %(levelname)s %(name)s: %(message)s",
        stream=sys.stderr,
    )


PARENT_ENV = "RADIC_PARENT_PID"
"""Environment variable ``run_all.py`` sets in its children's environment: its own pid."""

PARENT_POLL_S = 0.5
"""How often [wall s] the portable fallback looks whether the launcher is gone."""

ORPHAN_EXIT_S = 1.0
"""The wall seconds a stopping node whose launcher is gone has to shut down cleanly before
it ends itself with ``os._exit``: nothing else is left to kill it."""

_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def _pid_alive(pid: int) -> bool:
    """Whether process ``pid`` exists and is not a zombie (a dead launcher not yet reaped)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            stat = fh.read()
    except OSError:
        # gone since os.kill, or no /proc (not Linux): os.kill's answer is all there is
        return not os.path.isdir("/proc/self")
    state = stat[stat.rindex(b")") + 2 :][:1]  # the field after "(comm)"
    return state not in (b"Z", b"X")


def _set_pdeathsig(signum: int) -> bool:
    """Ask Linux to send ``signum`` to this process when its parent dies; False if it can't."""
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        # prctl is variadic: pass the arguments as the unsigned longs the kernel reads
        args = (ctypes.c_ulong(signum), ctypes.c_ulong(0), ctypes.c_ulong(0), ctypes.c_ulong(0))
        if libc.prctl(ctypes.c_int(_PR_SET_PDEATHSIG), *args) != 0:
            log.warning("prctl(PR_SET_PDEATHSIG): %s", os.strerror(ctypes.get_errno()))
            return False
    except (OSError, AttributeError) as exc:
        log.warning("prctl(PR_SET_PDEATHSIG) unavailable: %s", exc)
        return False
    return True


def die_with_parent() -> Callable[[], bool] | None:
    """Make this process die with the launcher that started it; returns a test for "the
    launcher is gone" (for :func:`_serve`'s fallback watcher), or None if there is none.

    Armed only when ``RADIC_PARENT_PID`` names the launcher (``run_all.py`` sets it for its
    children): a component started by hand from a shell keeps running when the shell exits.

    On Linux the kernel sends SIGTERM when the parent dies (``PR_SET_PDEATHSIG``), and the
    SIGTERM handler stops the node as usual. The signal fires when the parent *thread* that
    spawned this process exits, not the parent process: ``run_all.py`` spawns its children
    from its main thread (the event loop's), which lives as long as the launcher. (A killed
    launcher's threads exit one by one: the signal may come before the others have, while
    ``os.getppid()`` still names the launcher.) The parent may die before the ``prctl``:
    the parent is looked at again after it. The portable fallback is the returned test,
    polled by :func:`_serve`: the parent pid changes when the process is re-parented (to
    init or a subreaper). When something sits between the launcher and this process (a
    wrapper shell, a component's own helper), no parent-death signal is armed and the test
    is whether the launcher's pid is still alive.

    Raises SystemExit if the launcher is already gone.
    """
    raw = os.environ.get(PARENT_ENV)
    if not raw:
        return None
    try:
        launcher = int(raw)
    except ValueError:
        log.warning("ignoring %s=%r: not a process id", PARENT_ENV, raw)
        return None
    if launcher <= 1:
        return None

    def launcher_dead() -> bool:
        return not _pid_alive(launcher)

    def reparented() -> bool:
        return os.getppid() != launcher

    if reparented():
        if launcher_dead():
            log.warning("parent gone (launcher pid %d): exiting", launcher)
            raise SystemExit(0)
        return launcher_dead  # not the launcher's own child: watch the launcher's pid
    if sys.platform.startswith("linux") and _set_pdeathsig(signal.SIGTERM) and reparented():
        log.warning("parent gone (launcher pid %d): exiting", launcher)
        raise SystemExit(0)  # it died between the first look and the prctl
    return reparented


def settle_heap() -> None:
    """Collect once, then move every object alive to the collector's permanent generation
    (``gc.freeze``): what the imports, the configuration and the session made, tens of
    thousands of objects, is then never traversed again. A process's handlers otherwise
    stall for a full collection now and then (13 ms in RADIC's, measured with
    ``gc.callbacks`` in ``bench_radic.py --process``). Objects made later are collected
    as usual. For a process's start-up, not for a test process hosting many nodes."""
    gc.collect()
    gc.freeze()


def _exit_when_orphaned(gone: Callable[[], bool], delay: float) -> None:
    """From ``delay`` s on, end the process with ``os._exit`` as soon as ``gone()``: once
    the launcher is gone nothing is left to SIGKILL a shutdown that hangs (a live launcher
    does, after its own grace). A daemon thread, so a clean exit never waits for it; it
    polls the wall clock, which is right for process supervision."""

    def run() -> None:
        time.sleep(delay)
        while not gone():
            time.sleep(0.1)
        log.error("still running %.1f s after stopping, the launcher gone: exiting hard", delay)
        os._exit(1)

    threading.Thread(target=run, name="orphan-exit", daemon=True).start()


async def _serve(
    component: str,
    args: argparse.Namespace,
    main: Main,
    parent_gone: Callable[[], bool] | None = None,
) -> int:
    loop = asyncio.get_running_loop()
    task = asyncio.current_task()
    assert task is not None
    stop_reason: list[str] = []

    def stop(reason: str) -> None:
        if not stop_reason and parent_gone is not None:
            # The parent-death SIGTERM may come while the launcher is still dying (it fires
            # when the spawning thread exits, before the rest of the process): whether the
            # launcher is gone is known for sure only later, so the guard looks again.
            if reason != "parent gone" and parent_gone():
                reason += " (parent gone)"
            _exit_when_orphaned(parent_gone, ORPHAN_EXIT_S)
        stop_reason.append(reason)
        task.cancel()

    for signum in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(signum, stop, signal.Signals(signum).name)

    async def watch_parent(gone: Callable[[], bool]) -> None:
        # The portable fallback for the parent-death signal. Wall-clock polling is right
        # here: this is process supervision (is the launcher still there?), not control
        # logic that must follow sim time.
        while not gone():
            await asyncio.sleep(PARENT_POLL_S)
        if not stop_reason:
            stop("parent gone")

    try:
        bus = ZenohBus.open(
            component,
            args.robot,
            connect=args.connect,
            listen=args.listen,
            mode="peer" if args.listen else args.mode,
            remaps=parse_remaps(getattr(args, "remap", []) or []),
        )
    except (BusError, ValueError) as exc:
        log.error("%s", exc)
        return 2
    watcher = asyncio.create_task(watch_parent(parent_gone)) if parent_gone else None
    settle_heap()
    try:
        await main(bus, args)
    except asyncio.CancelledError:
        if not stop_reason:
            raise
        log.info("stopping on %s", stop_reason[0])
    finally:
        if watcher is not None:
            watcher.cancel()
        await bus.aclose()
    return 0


def serve(spec: NodeSpec, args: argparse.Namespace) -> int:
    """Run the node ``spec`` as a process on the bus the CLI ``args`` name (see
    :func:`add_bus_args`); returns the exit code."""

    async def main(bus: Bus, _args: argparse.Namespace) -> None:
        await run_spec(bus, spec)

    return run_node(spec.name, args, main)


def run_node(component: str, args: argparse.Namespace, main: Main) -> int:
    """Run ``main(bus, args)`` as component ``component``; returns the exit code."""
    setup_logging(getattr(args, "log_level", "INFO"), component)
    try:
        parent_gone = die_with_parent()
    except SystemExit as exc:
        return int(exc.code or 0)
    try:
        return asyncio.run(_serve(component, args, main, parent_gone))
    except KeyboardInterrupt:
        return 0
