"""The raw half of an MCAP recording: every bus message as it came, labelled from the wire
contract.

A :class:`RawRecorder` logs each payload unchanged on a channel named by its zenoh key,
through the same Foxglove context (and so into the same MCAP file) as the viewer's own
channels. The layout (also in ``docs/PROTOCOL.md``, "Recordings"):

* channel topic: the zenoh key (``robot/r1/scan``, ``sim/clock``); message encoding
  ``msgpack``; channel metadata ``source`` = ``put`` (a bus message) or ``query`` (a
  queryable's reply the recorder asked for: ``sim/world`` once at the start, and RADIC's
  ``robot/<id>/pose`` as the viewer polls it), and ``message_type``;
* schema: name = the message class (``Scan``), encoding ``jsonschema``, data = the JSON
  Schema :func:`protocol.schema.json_schema` builds from the class; a key the contract
  does not name gets the schema ``Unknown`` (any payload);
* log_time = publish_time = the payload's ``t`` in ns of sim time (a payload without a
  readable ``t`` gets the newest sim time seen, and is counted); the file order (read with
  ``log_time_order=False``) is the order the recorder received the messages in;
* a metadata record ``radic.recording`` at the end: the robot id, the wall start and end
  time [s since the epoch], and per key the messages recorded and those without a stamp.

What is recorded (:func:`record_patterns`, :data:`protocol.schema.ON_DEMAND`): ``sim/**``
and every key under ``robot/<id>/`` that the wire contract gives a robot, and any other key
there of one chunk (``robot/<id>/<leaf>``) or under a prefix of the contract's
(``robot/<id>/reactive/...``, ``planner/``, ``baseline/``, ``localizer/``). RADIC's
on-demand streams (compass, field, obstacles, memory, vectors) are computed only while
someone subscribes, so a recorder that subscribed to them would change the run it records:
the process subscribes to its robot's on-demand keys only while another session does (or
its own viewer's client asks for them), and records them then. Keys outside these
namespaces (a key ``robot/<id>/foo/bar`` under a prefix the contract does not name, or a
top-level ``foo/...``) are not recorded: zenoh key expressions cannot say "everything but
the on-demand keys".
"""

from __future__ import annotations

import json
import time
from typing import Any

import foxglove
from foxglove import Channel, Context, Schema
from foxglove.mcap import MCAPWriteOptions

from components.viewer.convert import ns
from protocol.schema import (
    ON_DEMAND,
    QUERY_REPLIES,
    ROBOT_TOPICS,
    is_query_reply,
    json_schema,
    message_type,
    read_stamp,
)

RAW_ENCODING = "msgpack"
SCHEMA_ENCODING = "jsonschema"
METADATA_NAME = "radic.recording"
UNKNOWN_SCHEMA = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "Unknown",
    "description": "a key the wire contract does not name: the raw payload, as it came",
}


def record_patterns(robot: str = "*") -> list[str]:
    """The key expressions the recorder always subscribes to (see the module docstring):
    none of them intersects an on-demand key of :data:`protocol.schema.ON_DEMAND`, and no
    two of them intersect (a sample is delivered once). ``robot``: an id, or ``*`` for
    every robot."""
    base = f"robot/{robot}"
    out = ["sim/**", f"{base}/*"]
    leaves = sorted(leaf for leaf in ROBOT_TOPICS if "/" in leaf and leaf not in QUERY_REPLIES)
    for prefix in sorted({leaf.split("/", 1)[0] for leaf in leaves}):
        under = [leaf for leaf in leaves if leaf.startswith(prefix + "/")]
        if any(leaf.startswith(prefix + "/") for leaf in ON_DEMAND):
            out += [f"{base}/{leaf}" for leaf in under if leaf not in ON_DEMAND]
        else:
            out.append(f"{base}/{prefix}/*/**")
    return out


def raw_schema(key: str) -> tuple[Schema, str]:
    """The MCAP schema for the raw payloads on ``key`` and the message type's name."""
    cls = message_type(key)
    data = json_schema(cls) if cls is not None else UNKNOWN_SCHEMA
    name = cls.__name__ if cls is not None else "Unknown"
    return Schema(name=name, encoding=SCHEMA_ENCODING, data=json.dumps(data).encode()), name


class RawRecorder:
    """Raw bus payloads onto channels of ``context`` (see the module docstring). Not
    thread-safe: one thread records. Counters per key: ``recorded``, ``unstamped``."""

    def __init__(self, context: Context) -> None:
        self.context = context
        self.recorded: dict[str, int] = {}
        self.unstamped: dict[str, int] = {}
        self.t = 0.0
        """The newest sim time [s] of a recorded payload."""
        self.started = time.time()
        self._channels: dict[str, Channel] = {}

    def _channel(self, key: str) -> Channel:
        schema, name = raw_schema(key)
        source = "query" if is_query_reply(key) else "put"
        ch = Channel(
            key,
            schema=schema,
            message_encoding=RAW_ENCODING,
            context=self.context,
            metadata={"source": source, "message_type": name},
        )
        self._channels[key] = ch
        self.recorded[key] = 0
        self.unstamped[key] = 0
        return ch

    def record(self, key: str, payload: bytes, t: float | None = None) -> float:
        """Log ``payload`` on ``key``'s channel at its sim stamp ``t`` [s] (read from the
        payload if None); returns the stamp it was logged at."""
        ch = self._channels.get(key) or self._channel(key)
        if t is None:
            t = read_stamp(payload)
        if t is None:
            self.unstamped[key] += 1
            t = self.t
        elif t > self.t:
            self.t = t
        ch.log(payload, log_time=ns(t))
        self.recorded[key] += 1
        return t

    def summary(self) -> dict[str, str]:
        """The ``radic.recording`` metadata: strings only, as MCAP metadata wants."""
        return {
            "started": f"{self.started:.3f}",
            "ended": f"{time.time():.3f}",
            "order": "file order is the recorder's receive order",
            "recorded": json.dumps(self.recorded, sort_keys=True),
            "unstamped": json.dumps(self.unstamped, sort_keys=True),
        }


def open_mcap(path: str, context: Context) -> Any:
    """An MCAP writer on ``path`` (replaced if it exists) for everything logged on
    ``context``; zstd-compressed chunks of 1 MiB, compressed on the logging thread (a
    worker pool per chunk costs more than it saves at a run's few tens of kB/s)."""
    options = MCAPWriteOptions(compression_threads=0)
    return foxglove.open_mcap(path, allow_overwrite=True, context=context, writer_options=options)
