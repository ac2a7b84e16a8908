"""Seeing a run (issue 15): the viewer over the Foxglove WebSocket protocol, the MCAP
recording, and RADIC re-run alone against the recording.

One real run serves all three (module fixture): radic-only on the square at rtf 8 for
24 s of sim time, with ``--view`` and ``--record run.mcap``, plus a test publisher of
:data:`COUNT` goals, the count on the publisher's side. While it runs, a ``websockets``
client speaks the Foxglove protocol to the viewer, and a bus session of the test's
subscribes to RADIC's compass (an on-demand stream: it exists only while someone asks).
Readiness comes from run_all's "alive:" line and the viewer's advertisements, never from
sleeping; runs are bounded by sim time.

The subprotocol: the Foxglove WebSocket protocol's specification names it
``foxglove.websocket.v1``, but the server of foxglove-sdk 0.30 (pinned in pyproject.toml)
accepts only ``foxglove.sdk.v1`` and answers any other offer with HTTP 400 (its
``handshake.rs``); the Foxglove app offers both. The client here offers the SDK's name, and
a test checks that the specification's name alone is still refused, so that the day the SDK
accepts it this test says so.
"""

from __future__ import annotations

import asyncio
import json
import struct
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import pytest

from components.viewer.core import TOPICS
from protocol import keys
from protocol.bus import ZenohBus
from protocol.messages import CmdVel, Goal
from protocol.replay import read_raw, starting_at
from protocol.schema import message_type
from radic.node import RadicNode, build_parser, configure, node_spec
from tests.conftest import ROOT, free_port, spawn, stop_logged, stop_process

websockets = pytest.importorskip("websockets")

FIXTURES = Path(__file__).resolve().parent / "fixtures"
SUBPROTOCOL = "foxglove.sdk.v1"
"""What foxglove-sdk 0.30's server accepts (see the module docstring)."""
SPEC_SUBPROTOCOL = "foxglove.websocket.v1"
COUNT = 100
RTF = 3.0
"""Slow enough that the run (SIM_LIMIT_S / RTF = 8 s of wall time) outlasts the probe and the
compass watcher on a loaded machine: at rtf 8 the run once ended (3 s) before the recorder
had followed the watcher's subscription."""
SIM_LIMIT_S = 24.0
WALL_TIMEOUT = 180.0
R = keys.DEFAULT_ROBOT
BOUNDS = (-1.5, -2.25, 4.5, 3.75)  # sim/scenarios/square.toml

RADIC_INPUTS = ("reactive/cmd_vel", "encoders", "plan", "scan", "sonar", "sim/clock")


def _launch(tmp: Path) -> Path:
    """radic-only plus the counted publisher (optional, not waited for)."""
    text = (ROOT / "launch" / "radic-only.toml").read_text()
    text += f"""
[[component]]
name = "counted"
command = ["{{python}}", "{FIXTURES / "counted.py"}", "--count", "{COUNT}", "{{bus}}"]
alive = false
optional = true
"""
    path = tmp / "launch.toml"
    path.write_text(text)
    return path


def _wait_for_line(log: Path, needle: str, proc: subprocess.Popen[Any], timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if needle in log.read_text():
            return
        if proc.poll() is not None:
            raise AssertionError(f"run_all ended before {needle!r}:\n{log.read_text()[-4000:]}")
        time.sleep(0.05)
    raise AssertionError(f"no {needle!r} within {timeout} s:\n{log.read_text()[-4000:]}")


def _fields(buf: bytes) -> list[tuple[int, int, Any]]:
    """A protobuf message's (field number, wire type, value) triples (enough for tests)."""
    out, i = [], 0
    while i < len(buf):
        key, i = _varint(buf, i)
        num, wire = key >> 3, key & 7
        if wire == 0:
            value, i = _varint(buf, i)
        elif wire == 1:
            value, i = buf[i : i + 8], i + 8
        elif wire == 2:
            n, i = _varint(buf, i)
            value, i = buf[i : i + n], i + n
        elif wire == 5:
            value, i = buf[i : i + 4], i + 4
        else:
            raise ValueError(f"wire type {wire}")
        out.append((num, wire, value))
    return out


def _varint(buf: bytes, i: int) -> tuple[int, int]:
    shift = value = 0
    while True:
        b = buf[i]
        i += 1
        value |= (b & 0x7F) << shift
        shift += 7
        if not b & 0x80:
            return value, i


def _truth_xy(payload: bytes) -> tuple[float, float] | None:
    """(x, y) of the map -> truth transform in a foxglove.FrameTransforms payload."""
    for num, _, tf in _fields(payload):
        if num != 1:
            continue
        f = {n: v for n, _, v in _fields(tf)}
        if f.get(3) == b"truth":
            v = {n: struct.unpack("<d", b)[0] for n, _, b in _fields(f.get(4, b""))}
            return v.get(1, 0.0), v.get(2, 0.0)
    return None


async def _refused(port: int, subprotocol: str) -> int | None:
    """The HTTP status with which the server refuses ``subprotocol``, or None if it takes
    it."""
    try:
        async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[subprotocol]):
            return None
    except websockets.InvalidStatus as exc:
        return int(exc.response.status_code)


async def _probe(port: int, timeout: float = 60.0) -> dict[str, Any]:
    """Speak the Foxglove WebSocket protocol (subprotocol :data:`SUBPROTOCOL`) to the
    viewer: collect its advertised channels, subscribe to /tf, /scan, /world and /field
    (RADIC's vectors, an on-demand stream), and keep the first messages of each."""
    want = {"/tf", "/scan", "/world", "/field"}
    channels: dict[str, dict[str, Any]] = {}
    got: dict[str, list[tuple[int, bytes]]] = {t: [] for t in want}
    deadline = asyncio.get_running_loop().time() + timeout
    refused = await _refused(port, SPEC_SUBPROTOCOL)
    async with websockets.connect(
        f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], max_size=None
    ) as ws:
        assert ws.subprotocol == SUBPROTOCOL
        subs: dict[int, str] = {}
        while True:
            left = deadline - asyncio.get_running_loop().time()
            assert left > 0, f"no messages on every topic in time: {channels.keys()}, {got}"
            frame = await asyncio.wait_for(ws.recv(), left)
            if isinstance(frame, str):
                op = json.loads(frame)
                if op.get("op") == "advertise":
                    for ch in op["channels"]:
                        channels[ch["topic"]] = ch
                    for topic in sorted(want - set(subs.values())):
                        if topic in channels:
                            sub_id = len(subs) + 1
                            subs[sub_id] = topic
                            item = {"id": sub_id, "channelId": channels[topic]["id"]}
                            await ws.send(json.dumps({"op": "subscribe", "subscriptions": [item]}))
                continue
            if frame[0] == 1:  # message data: sub id, log time [ns], payload
                sub_id, stamp = struct.unpack_from("<IQ", frame, 1)
                topic = subs.get(sub_id)
                if topic is not None:
                    got[topic].append((stamp, bytes(frame[13:])))
            truth = [m for m in got["/tf"] if _truth_xy(m[1]) is not None]
            if truth and all(got.values()):
                return {"channels": channels, "got": got, "truth": truth, "refused": refused}


async def _watch(port: int, run_port: int, run: subprocess.Popen[Any]) -> dict[str, Any]:
    """While the probe runs, a session of the test's subscribes to RADIC's compass (as any
    user's tool may): the recorder must record it then, and only then. Fails at once,
    saying so, if the run (``run``) ends first."""
    bus = ZenohBus.open("compass-watcher", R, connect=[f"tcp/127.0.0.1:{run_port}"])
    heard: list[bytes] = []
    try:
        bus.listen(keys.compass(R), lambda k, p: heard.append(p))
        probe = await _probe(port)
        # Readiness, not a fixed wait: the recorder follows another session's subscription
        # by polling, so stay subscribed until its own subscriber to the compass shows (a
        # matching subscriber other than ours) and some compass messages have gone out
        # since, which it then has recorded.
        loop = asyncio.get_running_loop()
        deadline = loop.time() + 60.0
        key = keys.compass(R)
        ended = "the run ended before the recorder had recorded the compass; lower RTF"
        while not bus.matched(key, others=True):
            assert run.poll() is None, ended
            assert loop.time() < deadline, "the recorder never subscribed to the compass"
            await asyncio.sleep(0.05)
        joined = len(heard)
        while len(heard) < joined + 5:
            assert run.poll() is None, ended
            assert loop.time() < deadline, "no compass messages after the recorder joined"
            await asyncio.sleep(0.05)
        return {**probe, "compass_heard": len(heard)}
    finally:
        await bus.aclose()


@pytest.fixture(scope="module")
def recorded_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The run: its summary, the WebSocket probe's findings and the recording's path."""
    tmp = tmp_path_factory.mktemp("recorded")
    log = tmp / "run_all.log"
    mcap = tmp / "run.mcap"
    view = free_port()
    run_port = free_port()
    argv = [
        sys.executable,
        "run_all.py",
        "--launch",
        str(_launch(tmp)),
        "--scenario",
        "square",
        "--set",
        "speed=0.2",
        "--rtf",
        f"{RTF:g}",
        "--time-limit",
        f"{SIM_LIMIT_S:g}",
        "--json",
        "--port",
        str(run_port),
        "--view",
        "--view-port",
        str(view),
        "--record",
        str(mcap),
    ]
    with log.open("w") as err:
        proc = subprocess.Popen(
            argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=err, text=True, start_new_session=True
        )
    try:
        _wait_for_line(log, "[run_all] alive:", proc, WALL_TIMEOUT)
        probe = asyncio.run(_watch(view, run_port, proc))
        stdout, _ = proc.communicate(timeout=WALL_TIMEOUT)
    finally:
        stop_process(proc)
        if proc.stdout is not None:
            proc.stdout.close()
    text = log.read_text()
    assert stdout.strip(), text[-4000:]
    summary = json.loads(stdout.strip().splitlines()[-1])
    assert "Traceback" not in text, text[-4000:]
    return {"summary": summary, "probe": probe, "mcap": mcap, "log": text}


def test_the_viewer_serves_its_channels_over_the_foxglove_protocol(
    recorded_run: dict[str, Any],
) -> None:
    probe = recorded_run["probe"]
    channels = probe["channels"]
    for topic, schema in TOPICS.items():
        assert topic in channels, f"{topic} not advertised: {sorted(channels)}"
        assert channels[topic]["schemaName"] == f"foxglove.{schema}"
        assert channels[topic]["encoding"] == "protobuf"
    assert not [t for t, c in channels.items() if c["encoding"] == "msgpack"]  # file only
    # stamped with sim time (ns since sim start), not the wall clock
    limit_ns = (SIM_LIMIT_S + 60.0) * 1e9
    for topic, msgs in probe["got"].items():
        assert msgs and all(0 <= stamp < limit_ns for stamp, _ in msgs), topic
    x, y = _truth_xy(probe["truth"][0][1])  # type: ignore[misc]
    assert BOUNDS[0] < x < BOUNDS[2] and BOUNDS[1] < y < BOUNDS[3]
    assert b"base" in probe["got"]["/scan"][0][1]  # the laser in the estimate's frame
    assert b"field" in probe["got"]["/field"][0][1]  # asked for, so RADIC computed it


def test_the_sdk_server_refuses_the_specifications_subprotocol_name(
    recorded_run: dict[str, Any],
) -> None:
    """foxglove-sdk 0.30 accepts only ``foxglove.sdk.v1`` (see the module docstring); when
    this fails, the pinned SDK accepts ``foxglove.websocket.v1``: offer that instead."""
    assert recorded_run["probe"]["refused"] == 400


def test_the_recording_holds_every_message_and_decodes(recorded_run: dict[str, Any]) -> None:
    from mcap.reader import make_reader

    path: Path = recorded_run["mcap"]
    with path.open("rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    topics = {c.topic: c for c in summary.channels.values()}
    counts = {
        c.topic: summary.statistics.channel_message_counts.get(i, 0)
        for i, c in summary.channels.items()
    }
    raw = [
        keys.clock(),
        keys.world(),
        *(
            keys.robot_key(R, leaf)
            for leaf in (
                "encoders",
                "sonar",
                "scan",
                "truth",
                "reactive/cmd_vel",
                "cmd_vel",
                "plan",
                "goal",
                "pose",
                "radic/status",
                "radic/compass",  # on demand: the test's own session asked for it
                "radic/vectors",  # on demand: the WebSocket client asked for /field
            )
        ),
    ]
    for key in raw:
        assert key in topics, f"no channel {key}: {sorted(topics)}"
        ch = topics[key]
        assert ch.message_encoding == "msgpack"
        schema = summary.schemas[ch.schema_id]
        cls = message_type(key)
        assert cls is not None and schema.name == cls.__name__ and schema.encoding == "jsonschema"
        assert json.loads(schema.data)["title"] == cls.__name__
    assert recorded_run["probe"]["compass_heard"] > 0
    # on-demand streams nobody asked for were not computed at all: the recorder's own
    # subscriptions do not count as asking
    for leaf in ("radic/memory", "radic/obstacles", "radic/field"):
        assert keys.robot_key(R, leaf) not in topics, leaf
    on_demand_topics = {"/memory", "/sensed"}  # fed by those streams only
    for topic in set(TOPICS) - on_demand_topics:
        assert topic in topics and counts[topic] > 0, topic
    assert counts[keys.world()] == 1 and topics[keys.world()].metadata["source"] == "query"
    # every raw message decodes, at its own stamp
    n = Counter()
    for msg in read_raw(path):
        cls = message_type(msg.key)
        assert cls is not None, msg.key
        decoded = cls.decode(msg.payload)
        assert msg.t == pytest.approx(decoded.t, abs=1e-9), msg.key
        n[msg.key] += 1
    assert dict(n) == {k: v for k, v in counts.items() if topics[k].message_encoding == "msgpack"}
    # what the publisher sent, all of it, in order
    goals = [Goal.decode(m.payload).place for m in read_raw(path, [keys.goal(R)])]
    assert goals == [f"counted-{i}" for i in range(COUNT)]
    recorded = json.loads(meta["radic.recording"]["recorded"])
    assert recorded[keys.goal(R)] == COUNT and meta["radic.recording"]["robot"] == R


def _fed_in_process(path: Path, t0: float) -> list[CmdVel]:
    """RADIC's logic (:class:`radic.node.RadicNode`, as the spawned process configures it)
    fed the recording's inputs from ``t0`` on, in the recording's order, with nobody
    listening to its optional streams: the cmd_vel it answers."""
    node = RadicNode(
        **configure(build_parser().parse_args(["--scenario", "square", "--set", "speed=0.2"]))
    )
    node.listening = lambda key: False
    spec = node_spec(node)
    inputs = {i.key: i for i in spec.inputs}
    out: list[CmdVel] = []
    for msg in starting_at(read_raw(path, list(inputs)), t0):
        i = inputs[msg.key]
        for key, sent in i.handler(i.msg_type.decode(msg.payload)) or []:
            if key == node.k_cmd:
                out.append(sent)
    return out


async def test_radic_replayed_alone_reproduces_its_commands(
    recorded_run: dict[str, Any], router: str, tmp_path: Path
) -> None:
    """Determinism: RADIC's outputs are a function of its inputs' sim stamps, so RADIC fed
    the recording's inputs sends the same cmd_vel at the same stamps."""
    path: Path = recorded_run["mcap"]
    live = [CmdVel.decode(m.payload) for m in read_raw(path, [keys.cmd_vel(R)])]
    assert live, "RADIC sent nothing in the recorded run"
    # RADIC was up from its first command on, and from the plan on (the launcher sends it
    # once every component is alive); before it answered, nothing moved the robot. A
    # reactive command stamped before t0 that came late (recorded after later stamps) had
    # not reached RADIC either: --start leaves it out.
    plan = next(iter(read_raw(path, [keys.plan(R)])))
    t0 = min(live[0].t, plan.t)
    radic = spawn(
        tmp_path / "radic.log",
        "-m",
        "radic",
        "--scenario",
        "square",
        "--set",
        "speed=0.2",
        "--connect",
        router,
    )
    bus = ZenohBus.open("determinism", R, connect=[router])
    replayed: list[CmdVel] = []
    try:
        bus.listen(keys.cmd_vel(R), lambda k, p: replayed.append(CmdVel.decode(p)))
        await bus.wait_alive([("radic", R)], timeout=60.0)
        only = ",".join(RADIC_INPUTS)
        result = await asyncio.to_thread(
            subprocess.run,
            [
                sys.executable,
                "-m",
                "protocol.replay",
                str(path),
                "--rate",
                f"{2 * RTF:g}",
                "--start",
                repr(t0),
                "--only",
                only,
                "--wait",
                "radic",
                "--connect",
                router,
            ],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=WALL_TIMEOUT,
        )
        assert result.returncode == 0, result.stderr[-3000:]
        # RADIC answers every reactive command once: wait for as many answers (bounded;
        # a quiet second ends the wait early when some answer never comes)
        expected = sum(1 for m in starting_at(read_raw(path, [keys.reactive_cmd_vel(R)]), t0))
        deadline = time.monotonic() + 30.0
        seen, quiet_since = -1, time.monotonic()
        while len(replayed) < expected and time.monotonic() < deadline:
            if len(replayed) != seen:
                seen, quiet_since = len(replayed), time.monotonic()
            elif time.monotonic() - quiet_since > 1.0:
                break
            await asyncio.sleep(0.05)
    finally:
        await bus.aclose()
        radic_log = stop_logged(radic, tmp_path / "radic.log")
    assert replayed, radic_log[-3000:]

    def by_stamp(cmds: list[CmdVel]) -> dict[float, list[tuple[float, float]]]:
        out: dict[float, list[tuple[float, float]]] = {}
        for c in cmds:
            if c.t >= t0:
                out.setdefault(round(c.t, 6), []).append((c.v, c.w))
        return out

    a, b = by_stamp(live), by_stamp(replayed)
    fed = _fed_in_process(path, t0)
    # Determinism proper, where the order of the inputs is fixed: the node's logic fed the
    # recording's inputs in the recording's order answers the same, to the bit, twice.
    assert fed == _fed_in_process(path, t0)
    c = by_stamp(fed)
    assert fed, "RADIC's logic answered nothing in process"

    def differing(
        ref: dict[float, list[tuple[float, float]]],
        got: dict[float, list[tuple[float, float]]],
        stamps: list[float],
    ) -> list[tuple[Any, ...]]:
        out = []
        # every reference command at t has its twin among the other's at t (the recording
        # may lack one of a pair the live RADIC sent, the replay a stop it did not)
        for t in stamps:
            for v1, w1 in ref[t]:
                if not any(abs(v1 - v2) <= 0.01 and abs(w1 - w2) <= 0.05 for v2, w2 in got[t]):
                    out.append((t, ref[t], got[t]))
                    break
        return out

    common = [t for t in a if t in b]
    close = differing(a, b, common)
    fed_common = [t for t in a if t in c]
    fed_close = differing(a, c, fed_common)
    report = (
        f"live stamps {len(a)}, replayed {len(b)}, {len(common)} in both, "
        f"differences over 0.01 m/s or 0.05 rad/s {len(close)}: {close[:3]}; "
        f"fed in process {len(c)}, {len(fed_common)} in both with live, "
        f"differences {len(fed_close)}: {fed_close[:3]}"
    )
    # Close, not exact, to the live run: the live RADIC and the recorder are two
    # subscribers, and neither sees exactly what the other does. Samples of two publishers
    # that meet at the router within microseconds can reach them in other orders, and a
    # subscriber that falls behind skips scans (Latest) that the other keeps. Each such
    # difference moves the commands by some 1e-4 to 1e-3 (seen in loaded full-suite runs),
    # for the rest of the run when it shifts the dead-reckoned pose. A real dependence on
    # anything but the inputs (the wall clock, a thread's timing) shows far above 0.01.
    assert len(fed_common) >= 0.9 * len(a) and len(fed_close) <= 0.05 * len(fed_common), report
    assert len(common) >= 0.9 * len(a) and len(close) <= 0.05 * len(common), report
