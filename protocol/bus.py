"""The bus: an asyncio face over one zenoh session, and an in-memory twin for tests.

Both :class:`ZenohBus` and :class:`MemoryBus` offer the same face:

* ``bus.publish(key, msg)`` sends a typed message (synchronous; zenoh's put does not block).
  ``bus.matched(key)`` tells whether anyone subscribes to ``key`` right now;
  ``bus.matched(key, others=True)`` counts only other sessions' subscribers (for a passive
  observer, whose own subscription must not count as demand).
* ``bus.subscribe(key, MsgType, policy)`` returns a :class:`Subscription`, an async iterator of
  decoded messages. The zenoh callback only hands the raw bytes to the event loop with
  ``call_soon_threadsafe``; decoding, validation and queueing happen on the loop. A payload
  that fails to decode is logged (rate-limited per key), counted in ``sub.invalid`` and never
  raised into the component's loop.
* Queueing follows the subscription's policy: :class:`Latest` keeps only the newest message
  (sensor streams a controller samples), :class:`DropOldest` keeps a bounded window, and
  :class:`Fifo` is lossless (plans, goals, events). Every drop is counted in ``sub.dropped``.
* ``bus.queue()`` returns a :class:`SampleQueue`: raw samples on any number of key
  expressions, held inside the transport until the owner drains them in a batch, from a
  thread of its own (a recorder's path: no Python call per sample on zenoh's threads).
* ``bus.serve(key, handler)`` answers queries: ``handler(payload_bytes_or_None) -> Message``
  runs on the loop. ``await bus.request(key, ReplyType, timeout=s)`` returns the first valid
  reply or None.
* ``bus.ready()`` declares the component's liveliness token ``@alive/<component>/<robot>``;
  ``await bus.wait_alive([(component, robot), ...], timeout=s)`` waits for others' tokens.
* ``await bus.aclose()`` undeclares everything and closes the session; ``async with`` works too.

Sessions are zenoh clients of the launcher's router (``tcp/127.0.0.1:7447``) with multicast
scouting off, so nothing leaves loopback unless the user passes other endpoints.

Every sample :meth:`ZenohBus.publish` sends, and every query reply, carries the zenoh
encoding ``application/msgpack;<Type>`` (:func:`encoding_for`), naming the codec and the
message class, so that generic zenoh tools (and ``python -m protocol.tools``) can tell what a
payload is. The payload itself stays plain msgpack: a client that ignores encodings loses
nothing. The encoding is set once per publisher, not per put.
"""

from __future__ import annotations

import asyncio
import collections
import logging
import time
from collections.abc import AsyncIterator, Callable, Iterable
from dataclasses import dataclass
from typing import Any, Generic, Protocol, TypeVar, runtime_checkable

from protocol import keys
from protocol.errors import ProtocolError
from protocol.messages import Message
from protocol.secure import CREDENTIALS_ENV, Credentials, CredentialsError

log = logging.getLogger("protocol.bus")

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
"""Where the launcher's router listens by default."""

EXPRESS_DROPPABLE = False
"""Whether droppable (CongestionControl.DROP) publishers are express. An express sample
takes a whole batch of the link's transmission queue, which holds 2 batches per priority:
a burst (a simulator tick's clock, encoders, sonar, scan) then waits for the first to be
written, and after ``wait_before_drop`` (1 ms) is dropped. On this project's loaded 2-core
machine express publishers lost up to 18 % of a 5000-sample burst, and recorders missed
1-2 % of sim/clock and encoder ticks in real runs. Not express, a burst shares one batch at
every hop (publisher, router, subscriber): the same bursts and runs lose nothing, the CPU of
every component is the same or lower (fewer wake-ups), and zenoh still sends a lone sample
at once (it holds samples back only while the link is busy, and at most 1 ms), so the
latency at this bus's rates is the same. Larger queues (16 batches) did not help express
samples; a 10 ms ``wait_before_drop`` helped but still lost some and blocks publishers."""

MSGPACK_ENCODING = "application/msgpack"
"""The media type of every payload on the bus; the zenoh encoding's schema names the type."""

M = TypeVar("M", bound=Message)
R = TypeVar("R", bound=Message)
Handler = Callable[[bytes | None], Message]
RawCallback = Callable[[str, bytes], None]
"""``callback(key, payload)``: one raw sample, as :meth:`ZenohBus.listen` delivers it."""


class SampleQueue(Protocol):
    """Raw samples on the key expressions added to it, kept in arrival order until
    :meth:`drain`. ``add`` and the undeclare it returns may run on one thread while
    ``drain`` runs on another."""

    def add(self, key: str) -> Callable[[], None]:
        """Queue the samples on ``key`` (a key expression) from now on; returns the call
        that stops it."""
        ...

    def drain(self) -> list[tuple[str, bytes]]:
        """Every ``(key, payload)`` queued since the last drain, oldest first."""
        ...


class BusError(RuntimeError):
    """The bus cannot do what was asked (closed, cannot connect, ...)."""


@dataclass(frozen=True)
class Latest:
    """Keep only the newest message; older unread ones count as dropped."""

    def limit(self) -> int | None:
        """Queue bound (messages)."""
        return 1


@dataclass(frozen=True)
class DropOldest:
    """Keep at most ``maxlen`` messages, dropping the oldest when full."""

    maxlen: int = 16

    def __post_init__(self) -> None:
        if self.maxlen < 1:
            raise ValueError(f"DropOldest.maxlen must be >= 1, got {self.maxlen}")

    def limit(self) -> int | None:
        """Queue bound (messages)."""
        return self.maxlen


@dataclass(frozen=True)
class Fifo:
    """Lossless first-in first-out queue (unbounded)."""

    def limit(self) -> int | None:
        """Queue bound (messages); None is unbounded."""
        return None


Policy = Latest | DropOldest | Fifo


class RateLimitedLog:
    """Logs a warning per key at most once per ``interval`` seconds, counting the rest."""

    def __init__(self, logger: logging.Logger, *, interval: float = 5.0) -> None:
        self._log = logger
        self._interval = interval
        self._last: dict[str, float] = {}
        self._suppressed: collections.Counter[str] = collections.Counter()

    def warn(self, key: str, text: str) -> None:
        """Log ``text`` for ``key`` unless one was logged within the interval."""
        # Wall clock is right here: this limits log volume for humans, it is not control logic.
        now = time.monotonic()
        last = self._last.get(key)
        if last is not None and now - last < self._interval:
            self._suppressed[key] += 1
            return
        extra = self._suppressed.pop(key, 0)
        suffix = f" ({extra} similar suppressed)" if extra else ""
        self._log.warning("%s%s", text, suffix)
        self._last[key] = now


class Subscription(Generic[M]):
    """An async iterator of decoded messages on one key, queued by a policy.

    Counters: ``received`` (valid messages), ``dropped`` (discarded by the policy) and
    ``invalid`` (payloads that failed to decode or validate).
    """

    def __init__(
        self,
        key: str,
        msg_type: type[M],
        policy: Policy,
        on_invalid: Callable[[str, ProtocolError], None],
        notify: Callable[[str, ProtocolError], None] | None = None,
    ) -> None:
        self.key = key
        self.msg_type = msg_type
        self.policy = policy
        self.received = 0
        self.dropped = 0
        self.invalid = 0
        self._queue: collections.deque[M] = collections.deque()
        self._limit = policy.limit()
        self._waiter: asyncio.Future[None] | None = None
        self._closed = False
        self._on_invalid = on_invalid
        self._notify = notify
        self._undeclare: Callable[[], None] | None = None

    def attach(self, undeclare: Callable[[], None]) -> None:
        """Give the subscription the bus's undeclare call, run once by :meth:`close`."""
        self._undeclare = undeclare

    def feed(self, key: str, payload: bytes) -> None:
        """Decode one raw payload received on ``key`` and queue it (on the loop's thread)."""
        if self._closed:
            return
        try:
            msg = self.msg_type.decode(payload)
        except ProtocolError as exc:
            self.invalid += 1
            self._on_invalid(key, exc)
            if self._notify is not None:
                try:
                    self._notify(key, exc)
                except Exception:  # the component's hook must not break delivery
                    log.exception("on_invalid hook for %s failed", key)
            return
        self._push(msg)

    def _push(self, msg: M) -> None:
        self.received += 1
        self._queue.append(msg)
        if self._limit is not None:
            while len(self._queue) > self._limit:
                self._queue.popleft()
                self.dropped += 1
        self._wake()

    def _wake(self) -> None:
        if self._waiter is not None and not self._waiter.done():
            self._waiter.set_result(None)

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` was called (queued messages may still be read)."""
        return self._closed

    def get_nowait(self) -> M | None:
        """The next queued message, or None if the queue is empty."""
        return self._queue.popleft() if self._queue else None

    def pending(self) -> int:
        """How many messages are queued."""
        return len(self._queue)

    async def get(self) -> M:
        """Wait for the next message; raises StopAsyncIteration once the subscription closes."""
        while not self._queue:
            if self._closed:
                raise StopAsyncIteration
            self._waiter = asyncio.get_running_loop().create_future()
            try:
                await self._waiter
            finally:
                self._waiter = None
        return self._queue.popleft()

    def __aiter__(self) -> AsyncIterator[M]:
        return self

    async def __anext__(self) -> M:
        return await self.get()

    def close(self) -> None:
        """Stop receiving; a waiting iterator ends after the queued messages."""
        if self._closed:
            return
        self._closed = True
        if self._undeclare is not None:
            try:
                self._undeclare()
            except Exception:  # undeclaring on a closing session may fail; nothing to recover
                log.debug("undeclare failed for %s", self.key, exc_info=True)
        self._wake()


class _BusBase:
    """What both buses share: subscriptions, invalid-payload accounting, liveliness waits."""

    def __init__(self, component: str, robot: str, remaps: dict[str, str] | None = None) -> None:
        self.component = component
        self.robot = robot
        self.remaps = dict(remaps or {})
        self._remapped: dict[str, str] = {}
        self.invalid = 0
        self._subs: list[Subscription[Any]] = []
        self._bad_log = RateLimitedLog(log)
        self._closed = False
        self._alive: set[tuple[str, str]] = set()
        self._alive_changed: asyncio.Event | None = None

    def remap(self, key: str) -> str:
        """The key actually used for ``key`` after this bus's remaps (as ROS launch remaps).

        A remap ``FROM=TO`` matches a whole key, or the leaf of a ``robot/<id>/<leaf>`` key.
        """
        done = self._remapped.get(key)
        if done is not None:
            return done
        out = key
        if key in self.remaps:
            out = self.remaps[key]
        else:
            split = keys.robot_leaf(key)
            if split is not None and split[1] in self.remaps:
                out = keys.robot_key(split[0], self.remaps[split[1]])
        self._remapped[key] = out
        return out

    def _on_invalid(self, key: str, exc: ProtocolError) -> None:
        self.invalid += 1
        self._bad_log.warn(key, f"dropped malformed message on {key}: {exc}")

    def _new_sub(
        self,
        key: str,
        msg_type: type[M],
        policy: Policy,
        on_invalid: Callable[[str, ProtocolError], None] | None = None,
    ) -> Subscription[M]:
        if self._closed:
            raise BusError("bus is closed")
        sub: Subscription[M] = Subscription(key, msg_type, policy, self._on_invalid, on_invalid)
        self._subs.append(sub)
        return sub

    def stats(self) -> dict[str, Any]:
        """Counters per subscription: received, dropped, invalid."""
        return {
            s.key: {"received": s.received, "dropped": s.dropped, "invalid": s.invalid}
            for s in self._subs
        }

    def _set_alive(self, component: str, robot: str, alive: bool) -> None:
        if alive:
            self._alive.add((component, robot))
        else:
            self._alive.discard((component, robot))
        if self._alive_changed is not None:
            self._alive_changed.set()

    def alive(self) -> set[tuple[str, str]]:
        """The (component, robot) pairs whose liveliness tokens are currently seen."""
        return set(self._alive)

    async def wait_alive(
        self, components: Iterable[tuple[str, str]], *, timeout: float = 10.0
    ) -> None:
        """Wait until every (component, robot) is alive; raises TimeoutError naming the missing."""
        want = set(components)
        self._watch_liveliness()
        if self._alive_changed is None:
            self._alive_changed = asyncio.Event()
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout
        while not want <= self._alive:
            remaining = deadline - loop.time()
            if remaining <= 0:
                missing = ", ".join(f"{c}/{r}" for c, r in sorted(want - self._alive))
                raise TimeoutError(f"not alive after {timeout:.1f} s: {missing}")
            self._alive_changed.clear()
            try:
                await asyncio.wait_for(self._alive_changed.wait(), remaining)
            except TimeoutError:
                continue

    def _watch_liveliness(self) -> None:
        raise NotImplementedError

    async def __aenter__(self) -> _BusBase:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.aclose()

    async def aclose(self) -> None:
        """Close every subscription."""
        self._closed = True
        for sub in self._subs:
            sub.close()


def encoding_for(msg_type: type[Message]) -> str:
    """The zenoh encoding of ``msg_type``'s samples: ``application/msgpack;CmdVel``."""
    return f"{MSGPACK_ENCODING};{msg_type.__name__}"


def schema_of(encoding: object) -> str | None:
    """The message type named by a zenoh encoding (a string or ``zenoh.Encoding``) of the
    form ``application/msgpack;<Type>``, or None for any other encoding."""
    text = str(encoding)
    media, sep, schema = text.partition(";")
    if media != MSGPACK_ENCODING or not sep or not schema:
        return None
    return schema


def _direct(callback: Callable[[Any], None]) -> Any:
    """Wrap a callback so zenoh calls it on its own thread, with no relay thread between."""
    import zenoh

    return zenoh.handlers.Callback(callback, indirect=False)


def zenoh_config(
    *,
    connect: Iterable[str] | None = None,
    listen: Iterable[str] | None = None,
    mode: str = "client",
    credentials: Credentials | None = None,
) -> Any:
    """A zenoh Config: ``mode`` client by default, multicast scouting off, given endpoints,
    authenticating with ``credentials`` if given."""
    import json

    import zenoh

    if mode not in ("client", "peer", "router"):
        raise BusError(f"zenoh mode must be client, peer or router, got {mode!r}")
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    connect = list(connect or ([] if mode == "router" else [DEFAULT_ENDPOINT]))
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps(connect))
    if listen:
        conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
    conf.insert_json5("scouting/multicast/enabled", "false")
    if credentials is not None:
        credentials.apply(conf)
    return conf


class ZenohBus(_BusBase):
    """The bus over a real zenoh session. Create with :meth:`ZenohBus.open` inside a loop."""

    threaded = True
    """Listeners are called on zenoh's threads."""

    def __init__(
        self, session: Any, component: str, robot: str, remaps: dict[str, str] | None = None
    ) -> None:
        super().__init__(component, robot, remaps)
        self._session = session
        self._loop = asyncio.get_running_loop()
        self._publishers: dict[tuple[str, type[Message] | None], Any] = {}
        self._declared: list[Any] = []
        self._token: Any = None
        self._live_sub: Any = None
        self._handoff: collections.deque[tuple[Callable[..., None], tuple[Any, ...]]] = (
            collections.deque()
        )
        self._drain_scheduled = False
        self._matching: dict[tuple[str, bool], list[bool]] = {}

    @classmethod
    def open(
        cls,
        component: str,
        robot: str = keys.DEFAULT_ROBOT,
        *,
        connect: Iterable[str] | None = None,
        listen: Iterable[str] | None = None,
        mode: str = "client",
        remaps: dict[str, str] | None = None,
        credentials: Credentials | None = None,
    ) -> ZenohBus:
        """Open a zenoh session (client of the router at ``connect`` by default).

        A router run with ``--secure`` wants a user and password: ``credentials``, else
        those in the file the environment variable ``RADIC_ZENOH_CREDENTIALS`` names (see
        ``protocol.secure``), else none."""
        import zenoh

        keys.alive(component, robot)  # validates both as key chunks before connecting
        try:
            creds = credentials if credentials is not None else Credentials.from_env()
        except CredentialsError as exc:
            raise BusError(f"{exc} (from {CREDENTIALS_ENV})") from exc
        conf = zenoh_config(connect=connect, listen=listen, mode=mode, credentials=creds)
        try:
            session = zenoh.open(conf)
        except Exception as exc:  # zenoh raises ZError without a stable subclass
            where = ", ".join(connect or [DEFAULT_ENDPOINT])
            who = f" as user {creds.user!r}" if creds is not None else ""
            raise BusError(f"cannot open a zenoh session to {where}{who}: {exc}") from exc
        return cls(session, component, robot, remaps)

    def _threadsafe(self, fn: Callable[..., None], *args: Any) -> None:
        # Called from zenoh's threads: queue the call for the loop and do nothing else here.
        # Calls that arrive while a drain is already scheduled ride along with it, so a burst
        # (a simulator tick's encoders, scan and sonar) wakes the loop once, not per message:
        # on a virtual machine each cross-thread wake-up costs more than decoding the message.
        # Safe without a lock: deque appends are atomic, and the drain clears the flag before
        # it empties the queue, so a call queued after that either sees the flag cleared and
        # schedules a new drain, or is taken by the running one.
        self._handoff.append((fn, args))
        if not self._drain_scheduled:
            self._drain_scheduled = True
            try:
                self._loop.call_soon_threadsafe(self._drain)
            except RuntimeError:  # the loop is already closed at shutdown
                self._drain_scheduled = False

    def _drain(self) -> None:
        self._drain_scheduled = False
        queue = self._handoff
        while queue:
            fn, args = queue.popleft()
            try:
                fn(*args)
            except Exception:  # one bad hand-off must not lose the rest of the burst
                log.exception("bus callback %s failed", getattr(fn, "__qualname__", fn))

    def _publisher(self, key: str, msg_type: type[Message] | None) -> Any:
        """The publisher of ``msg_type`` on ``key`` (declared once, with its encoding);
        ``msg_type`` None is a typeless, droppable one (for :meth:`matched`)."""
        pub = self._publishers.get((key, msg_type))
        if pub is None:
            import zenoh

            reliable = msg_type is not None and msg_type.__reliable__
            extra = {} if msg_type is None else {"encoding": zenoh.Encoding(encoding_for(msg_type))}
            # Plans, goals and events block rather than drop when the network is congested,
            # and go express (each in a batch of its own, at once). Droppable streams are not
            # express (see EXPRESS_DROPPABLE): zenoh batches them only when samples queue up.
            pub = self._session.declare_publisher(
                key,
                express=True if reliable else EXPRESS_DROPPABLE,
                congestion_control=zenoh.CongestionControl.BLOCK
                if reliable
                else zenoh.CongestionControl.DROP,
                **extra,
            )
            self._publishers[(key, msg_type)] = pub
        return pub

    def publish(self, key: str, msg: Message) -> None:
        """Publish ``msg`` on ``key`` (encoding ``application/msgpack;<Type>``)."""
        if self._closed:
            raise BusError("bus is closed")
        self._publisher(self.remap(key), type(msg)).put(msg.encode())

    def matched(self, key: str, *, others: bool = False) -> bool:
        """Whether any subscriber anywhere currently matches ``key`` (zenoh's matching
        status; it follows a new subscriber within milliseconds). A producer of an optional
        stream can skip computing and sending it while nobody listens. With ``others``,
        only subscribers of other sessions count (a probe publisher that may send to remote
        sessions only), so that this session's own subscription to ``key`` does not."""
        if self._closed:
            return False
        key = self.remap(key)
        state = self._matching.get((key, others))
        if state is None:
            if others:
                import zenoh

                pub = self._session.declare_publisher(
                    key, allowed_destination=zenoh.Locality.REMOTE
                )
                self._declared.append(pub)
            else:
                pub = self._publisher(key, None)
            state = self._matching[(key, others)] = [False]

            def update(status: Any) -> None:
                # Runs on a zenoh thread; replacing a list item is atomic under the GIL.
                state[0] = bool(status.matching)

            # A listener keeps the answer current, so asking costs a dict lookup rather
            # than a call into zenoh's routing tables on every sample.
            self._declared.append(pub.declare_matching_listener(_direct(update)))
            state[0] = bool(pub.matching_status.matching)
        return state[0]

    def publish_raw(self, key: str, payload: bytes) -> None:
        """Publish raw bytes (for tools and tests that send foreign or malformed payloads)."""
        self._session.put(self.remap(key), payload)

    def subscribe(
        self,
        key: str,
        msg_type: type[M],
        policy: Policy | None = None,
        *,
        on_invalid: Callable[[str, ProtocolError], None] | None = None,
    ) -> Subscription[M]:
        """Subscribe to ``key``; messages are decoded as ``msg_type``. ``on_invalid(key,
        error)``, if given, runs on the loop after a malformed payload is logged and
        counted (for a component that answers bad input with an event)."""
        key = self.remap(key)
        sub = self._new_sub(key, msg_type, policy or Latest(), on_invalid)

        def callback(sample: Any) -> None:
            self._threadsafe(sub.feed, key, sample.payload.to_bytes())

        zsub = self._session.declare_subscriber(key, _direct(callback))
        sub.attach(zsub.undeclare)
        return sub

    def listen(self, key: str, callback: RawCallback) -> Callable[[], None]:
        """Call ``callback(key, payload)`` for every sample on ``key``, directly on zenoh's
        thread (no hop to the loop, no decoding); returns the undeclare call. This is the
        node runner's hot path: the callback must be quick and thread-safe. For a key
        expression with wildcards (``robot/r1/**``) the callback gets each sample's own key,
        as :class:`MemoryBus` gives it."""
        if self._closed:
            raise BusError("bus is closed")
        key = self.remap(key)

        if "*" in key:

            def on_sample(sample: Any) -> None:
                callback(str(sample.key_expr), sample.payload.to_bytes())

        else:

            def on_sample(sample: Any) -> None:
                callback(key, sample.payload.to_bytes())

        zsub = self._session.declare_subscriber(key, _direct(on_sample))
        declared = self._declared
        declared.append(zsub)

        def undeclare() -> None:
            # Forgotten here too: a node that pauses and resumes a subscription (the node
            # runner's Input.pause) must not grow the list for ever.
            if zsub in declared:
                zsub.undeclare()  # if it raises, the subscriber stays listed for aclose
                declared.remove(zsub)

        return undeclare

    def queue(self, capacity: int = 65536) -> SampleQueue:
        """A :class:`SampleQueue` whose samples wait in zenoh (up to ``capacity`` per key
        expression; then zenoh's receive thread waits) until drained."""
        if self._closed:
            raise BusError("bus is closed")
        q = _ZenohSampleQueue(self._session, self.remap, capacity)
        self._declared.append(q)
        return q

    def serve(self, key: str, handler: Handler, *, direct: bool = False) -> None:
        """Answer queries on ``key`` with ``handler(payload)``: on the event loop, or with
        ``direct`` on zenoh's thread (the handler is then the caller's to serialise)."""
        key = self.remap(key)

        def answer(query: Any) -> None:
            try:
                payload = query.payload.to_bytes() if query.payload is not None else None
                reply = handler(payload)
                query.reply(key, reply.encode(), encoding=encoding_for(type(reply)))
            except ProtocolError as exc:
                self._on_invalid(key, exc)
            except Exception:
                log.exception("query handler for %s failed", key)
            finally:
                query.drop()

        def callback(query: Any) -> None:
            self._threadsafe(answer, query)

        self._declared.append(
            self._session.declare_queryable(key, _direct(answer) if direct else callback)
        )

    async def request(
        self,
        key: str,
        reply_type: type[R],
        *,
        payload: Message | None = None,
        timeout: float = 1.0,
    ) -> R | None:
        """Query ``key`` and return the first valid reply, or None after ``timeout`` [s]."""
        import zenoh

        if self._closed:
            raise BusError("bus is closed")
        key = self.remap(key)
        fut: asyncio.Future[R | None] = self._loop.create_future()

        def settle(value: R | None) -> None:
            if not fut.done():
                fut.set_result(value)

        def on_reply(reply: Any) -> None:
            if reply.ok is None:
                return
            data = reply.ok.payload.to_bytes()
            try:
                msg = reply_type.decode(data)
            except ProtocolError as exc:
                self._threadsafe(self._on_invalid, key, exc)
                return
            self._threadsafe(settle, msg)

        def on_done() -> None:
            self._threadsafe(settle, None)

        self._session.get(
            key,
            zenoh.handlers.Callback(on_reply, on_done),
            payload=payload.encode() if payload is not None else None,
            timeout=timeout,
        )
        try:
            return await asyncio.wait_for(fut, timeout + 0.5)
        except TimeoutError:
            return None

    def ready(self) -> None:
        """Declare this component's liveliness token."""
        if self._token is None:
            self._token = self._session.liveliness().declare_token(
                keys.alive(self.component, self.robot)
            )

    def _watch_liveliness(self) -> None:
        if self._live_sub is not None:
            return
        import zenoh

        def apply(key: str, alive: bool) -> None:
            parsed = keys.parse_alive(key)
            if parsed is not None:
                self._set_alive(parsed[0], parsed[1], alive)

        def callback(sample: Any) -> None:
            self._threadsafe(apply, str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)

        self._live_sub = self._session.liveliness().declare_subscriber(
            keys.alive_all(), callback, history=True
        )

    async def aclose(self) -> None:
        """Undeclare everything and close the session (idempotent)."""
        if self._closed and self._session is None:
            return
        await super().aclose()
        session, self._session = self._session, None
        if session is None:
            return
        try:
            for entity in [
                self._token,
                self._live_sub,
                *self._declared,
                *self._publishers.values(),
            ]:
                if entity is not None:
                    try:
                        entity.undeclare()
                    except Exception:
                        log.debug("undeclare failed", exc_info=True)
        finally:
            session.close()


class _ZenohSampleQueue:
    """A :class:`SampleQueue` over zenoh FIFO-channel subscribers (one per key expression).
    Samples routed through a router carry its timestamp (routers stamp by default), so a
    drain merges the subscribers' queues into the order the router received the samples
    in; unstamped samples keep their subscriber's order."""

    def __init__(self, session: Any, remap: Callable[[str], str], capacity: int) -> None:
        self._session = session
        self._remap = remap
        self._capacity = capacity
        self._subs: dict[int, Any] = {}
        self._ids = 0

    def add(self, key: str) -> Callable[[], None]:
        """Queue ``key``'s samples; returns the undeclare call."""
        import zenoh

        zsub = self._session.declare_subscriber(
            self._remap(key), zenoh.handlers.FifoChannel(self._capacity)
        )
        self._ids += 1
        sub_id = self._ids
        self._subs[sub_id] = zsub

        def undeclare() -> None:
            if self._subs.pop(sub_id, None) is not None:
                zsub.undeclare()

        return undeclare

    def drain(self) -> list[tuple[str, bytes]]:
        """Every queued sample, in the router's order (see the class docstring)."""
        got: list[Any] = []
        for zsub in list(self._subs.values()):
            try:
                while (sample := zsub.try_recv()) is not None:
                    got.append(sample)
            except Exception:  # undeclared meanwhile: its channel is closed
                continue
        if len(got) > 1 and len(self._subs) > 1:

            def stamp(sample: Any) -> int:
                ts = sample.timestamp
                return ts.get_time_as_ntp64() if ts is not None else 0

            got.sort(key=stamp)
        return [(str(x.key_expr), x.payload.to_bytes()) for x in got]

    def undeclare(self) -> None:
        """Undeclare every subscriber (the bus does it on close)."""
        for zsub in list(self._subs.values()):
            try:
                zsub.undeclare()
            except Exception:
                log.debug("undeclare failed", exc_info=True)
        self._subs.clear()


def key_matches(pattern: str, key: str) -> bool:
    """Whether ``key`` matches the key expression ``pattern`` (``*`` one chunk, ``**`` any)."""
    pat, parts = pattern.split("/"), key.split("/")

    def match(i: int, j: int) -> bool:
        if i == len(pat):
            return j == len(parts)
        if pat[i] == "**":
            return any(match(i + 1, k) for k in range(j, len(parts) + 1))
        if j == len(parts) or pat[i] not in ("*", parts[j]):
            return False
        return match(i + 1, j + 1)

    return match(0, 0)


class MemoryBus(_BusBase):
    """An in-process bus with the same face as :class:`ZenohBus`, for tests without zenoh.

    Published messages go through the real codec (encode, then decode at each subscriber)
    and are recorded in ``published`` as ``(key, message)`` pairs. Several components can
    share one network by passing the same :class:`MemoryNetwork`, which holds every
    listener and queryable; delivery is synchronous, inside ``publish``.
    """

    threaded = False
    """Listeners are called on the publisher's thread, inside ``publish``."""

    def __init__(
        self,
        component: str = "test",
        robot: str = keys.DEFAULT_ROBOT,
        *,
        network: MemoryNetwork | None = None,
        remaps: dict[str, str] | None = None,
    ) -> None:
        super().__init__(component, robot, remaps)
        self.network = network or MemoryNetwork()
        self.published: list[tuple[str, Message]] = []
        self._undeclares: list[Callable[[], None]] = []
        self.network.join(self._set_alive)

    def publish(self, key: str, msg: Message) -> None:
        """Publish ``msg`` on ``key`` to every matching listener of the network."""
        if self._closed:
            raise BusError("bus is closed")
        key = self.remap(key)
        self.published.append((key, msg))
        self.network.deliver(key, msg.encode())

    def publish_raw(self, key: str, payload: bytes) -> None:
        """Deliver raw bytes (malformed payloads included) to matching listeners."""
        self.network.deliver(self.remap(key), payload)

    def matched(self, key: str, *, others: bool = False) -> bool:
        """Whether any listener of the network matches ``key`` (``others``: any listener
        of another bus of the network)."""
        return self.network.matched(self.remap(key), exclude=self if others else None)

    def listen(self, key: str, callback: RawCallback) -> Callable[[], None]:
        """Call ``callback(key, payload)`` for every payload published on ``key``."""
        if self._closed:
            raise BusError("bus is closed")
        remove = self.network.add_listener(self.remap(key), callback, owner=self)
        undeclares = self._undeclares

        def undeclare() -> None:
            remove()
            if undeclare in undeclares:  # a paused and resumed input must not grow the list
                undeclares.remove(undeclare)

        undeclares.append(undeclare)
        return undeclare

    def subscribe(
        self,
        key: str,
        msg_type: type[M],
        policy: Policy | None = None,
        *,
        on_invalid: Callable[[str, ProtocolError], None] | None = None,
    ) -> Subscription[M]:
        """Subscribe to ``key``; messages are decoded as ``msg_type`` (``on_invalid`` as
        for :meth:`ZenohBus.subscribe`)."""
        key = self.remap(key)
        sub = self._new_sub(key, msg_type, policy or Latest(), on_invalid)
        sub.attach(self.network.add_listener(key, sub.feed, owner=self))
        return sub

    def queue(self, capacity: int = 65536) -> SampleQueue:
        """A :class:`SampleQueue` fed by this network's deliveries (``capacity`` unused:
        delivery is synchronous)."""
        if self._closed:
            raise BusError("bus is closed")
        return _MemorySampleQueue(self)

    def serve(self, key: str, handler: Handler, *, direct: bool = False) -> None:
        """Answer queries on ``key`` with ``handler(payload)`` (``direct`` changes nothing
        here: every call is on the caller's thread)."""
        self._undeclares.append(self.network.add_queryable(self.remap(key), handler))

    async def request(
        self,
        key: str,
        reply_type: type[R],
        *,
        payload: Message | None = None,
        timeout: float = 1.0,
    ) -> R | None:
        """Ask the first queryable of the network that serves ``key``; None if none does."""
        key = self.remap(key)
        handler = self.network.queryable(key)
        if handler is None:
            await asyncio.sleep(0)
            return None
        reply = handler(payload.encode() if payload is not None else None)
        try:
            return reply_type.decode(reply.encode())
        except ProtocolError as exc:
            self._on_invalid(key, exc)
            return None

    def ready(self) -> None:
        """Declare this component alive on the network."""
        self.network.set_alive(self.component, self.robot, True)

    def _watch_liveliness(self) -> None:
        for component, robot in self.network.alive:
            self._set_alive(component, robot, True)

    async def aclose(self) -> None:
        """Close subscriptions and withdraw this component's liveliness."""
        if (self.component, self.robot) in self.network.alive:
            self.network.set_alive(self.component, self.robot, False)
        for undeclare in list(self._undeclares):  # (a listener's undo removes itself)
            undeclare()
        self._undeclares.clear()
        self.network.leave(self._set_alive)
        await super().aclose()


T = TypeVar("T")


def _register(registry: list[T], entry: T) -> Callable[[], None]:
    """Append ``entry`` to ``registry``; returns the call that removes it (idempotent)."""
    registry.append(entry)

    def undeclare() -> None:
        if entry in registry:
            registry.remove(entry)

    return undeclare


class _MemorySampleQueue:
    """A :class:`SampleQueue` on a :class:`MemoryBus`: listeners that append to a list."""

    def __init__(self, bus: MemoryBus) -> None:
        self._bus = bus
        self._items: collections.deque[tuple[str, bytes]] = collections.deque()

    def add(self, key: str) -> Callable[[], None]:
        """Queue ``key``'s payloads; returns the undo."""
        return self._bus.listen(key, lambda k, p: self._items.append((k, p)))

    def drain(self) -> list[tuple[str, bytes]]:
        """Everything delivered since the last drain."""
        out = []
        while self._items:
            out.append(self._items.popleft())
        return out


class MemoryNetwork:
    """The shared medium of several :class:`MemoryBus` instances: their listeners,
    queryables and liveliness tokens."""

    def __init__(self) -> None:
        self.alive: set[tuple[str, str]] = set()
        self._listeners: list[tuple[str, RawCallback, object]] = []
        self._queryables: list[tuple[str, Handler]] = []
        self._watchers: list[Callable[[str, str, bool], None]] = []

    def join(self, watcher: Callable[[str, str, bool], None]) -> None:
        """Register a bus's liveliness watcher ``watcher(component, robot, alive)``."""
        self._watchers.append(watcher)

    def leave(self, watcher: Callable[[str, str, bool], None]) -> None:
        """Withdraw a watcher registered with :meth:`join`."""
        if watcher in self._watchers:
            self._watchers.remove(watcher)

    def set_alive(self, component: str, robot: str, alive: bool) -> None:
        """Declare or withdraw a liveliness token and tell every bus."""
        if alive:
            self.alive.add((component, robot))
        else:
            self.alive.discard((component, robot))
        for watcher in list(self._watchers):
            watcher(component, robot, alive)

    def add_listener(
        self, pattern: str, callback: RawCallback, owner: object = None
    ) -> Callable[[], None]:
        """Deliver payloads on keys matching ``pattern`` to ``callback`` (registered by
        ``owner``, a bus); returns the undo."""
        return _register(self._listeners, (pattern, callback, owner))

    def add_queryable(self, pattern: str, handler: Handler) -> Callable[[], None]:
        """Answer queries matching ``pattern`` with ``handler``; returns the undo."""
        return _register(self._queryables, (pattern, handler))

    def matched(self, key: str, exclude: object = None) -> bool:
        """Whether any listener matches ``key`` (not counting those of ``exclude``)."""
        return any(
            key_matches(pattern, key)
            for pattern, _, owner in self._listeners
            if exclude is None or owner is not exclude
        )

    def deliver(self, key: str, payload: bytes) -> None:
        """Hand ``payload`` to every listener matching ``key``."""
        for pattern, callback, _ in list(self._listeners):
            if key_matches(pattern, key):
                callback(key, payload)

    def queryable(self, key: str) -> Handler | None:
        """The first query handler whose pattern and ``key`` intersect, or None."""
        for pattern, handler in self._queryables:
            if key_matches(pattern, key) or key_matches(key, pattern):
                return handler
        return None


@runtime_checkable
class Bus(Protocol):
    """The face every component is written against; :class:`ZenohBus` and
    :class:`MemoryBus` both satisfy it (a test checks this)."""

    component: str
    robot: str
    invalid: int
    threaded: bool
    """Whether listeners are called on the transport's own threads (else inside publish)."""

    def remap(self, key: str) -> str:
        """The key actually used for ``key`` after this bus's remaps."""
        ...

    def publish(self, key: str, msg: Message) -> None:
        """Publish ``msg`` on ``key``."""
        ...

    def publish_raw(self, key: str, payload: bytes) -> None:
        """Publish raw bytes on ``key``."""
        ...

    def matched(self, key: str, *, others: bool = False) -> bool:
        """Whether anyone (``others``: any other session) subscribes to ``key`` right now."""
        ...

    def listen(self, key: str, callback: RawCallback) -> Callable[[], None]:
        """Raw samples on ``key`` to ``callback`` on the transport's thread."""
        ...

    def subscribe(
        self,
        key: str,
        msg_type: type[M],
        policy: Policy | None = None,
        *,
        on_invalid: Callable[[str, ProtocolError], None] | None = None,
    ) -> Subscription[M]:
        """An async iterator of decoded messages on ``key``."""
        ...

    def queue(self, capacity: int = 65536) -> SampleQueue:
        """Raw samples held until drained, for a consumer with a thread of its own."""
        ...

    def serve(self, key: str, handler: Handler, *, direct: bool = False) -> None:
        """Answer queries on ``key``."""
        ...

    async def request(
        self,
        key: str,
        reply_type: type[R],
        *,
        payload: Message | None = None,
        timeout: float = 1.0,
    ) -> R | None:
        """The first valid reply to a query on ``key``, or None."""
        ...

    def ready(self) -> None:
        """Declare this component's liveliness token."""
        ...

    def alive(self) -> set[tuple[str, str]]:
        """The (component, robot) pairs alive now."""
        ...

    async def wait_alive(
        self, components: Iterable[tuple[str, str]], *, timeout: float = 10.0
    ) -> None:
        """Wait until every (component, robot) is alive."""
        ...

    def stats(self) -> dict[str, Any]:
        """Counters per subscription."""
        ...

    async def aclose(self) -> None:
        """Undeclare everything and close."""
        ...
