"""``python -m protocol.tools``: the cores on plain values, then list / echo / hz / pub
against a real router and a running simulator (one of each for the module)."""

from __future__ import annotations

import json
import queue
import subprocess
import sys
from collections.abc import Iterator

import pytest

from protocol import tools
from protocol.bus import encoding_for, schema_of
from protocol.messages import CmdVel, Goal, Scan
from tests.conftest import ROOT, free_port, stop_process

TIMEOUT = 60.0  # wall seconds; generous because the machine is shared


def test_encoding_names_msgpack_and_the_type() -> None:
    assert encoding_for(CmdVel) == "application/msgpack;CmdVel"
    assert schema_of("application/msgpack;Scan") == "Scan"
    assert schema_of("application/msgpack") is None
    assert schema_of("zenoh/bytes") is None
    assert schema_of("application/json;CmdVel") is None


def test_type_of_a_sample_from_encoding_then_key() -> None:
    assert tools.message_type("foo/bar", "application/msgpack;Goal") == (Goal, "encoding")
    assert tools.message_type("robot/r2/scan", "zenoh/bytes") == (Scan, "key")
    assert tools.message_type("foo/bar", "zenoh/bytes") == (None, "?")
    assert tools.resolve_key("cmd_vel", "r7") == "robot/r7/cmd_vel"
    assert tools.resolve_key("robot/**", "r1") == "robot/**"
    with pytest.raises(tools.ToolError, match="KEY"):
        tools.resolve_key("robot//x", "r1")


def test_messages_print_compactly_on_one_line() -> None:
    value = {"t": 12.3456789, "v": 0.2, "w": 0.0, "n": 3, "tiny": 1.5e-5, "ok": True, "s": "a"}
    assert tools.format_value(value) == (
        '{"t": 12.3457, "v": 0.2, "w": 0.0, "n": 3, "tiny": 1.5e-05, "ok": true, "s": "a"}'
    )
    assert tools.format_value([[1.0, 2.5], [3.0, -4.0]]) == "[[1.0, 2.5], [3.0, -4.0]]"


def test_rate_statistics_by_wall_and_by_sim_time() -> None:
    stats = tools.RateStats()
    for i in range(11):
        stats.add(100.0 + 0.05 * i, 2.0 + 0.1 * i)  # 20 Hz wall, 10 Hz sim (rtf 2)
    s = stats.summary()
    assert s["count"] == 11
    assert s["wall"]["rate_hz"] == pytest.approx(20.0)
    assert s["sim"]["rate_hz"] == pytest.approx(10.0)
    assert s["sim"]["min_s"] == pytest.approx(0.1) and s["sim"]["std_s"] == pytest.approx(
        0, abs=1e-9
    )
    windowed = tools.RateStats(window=3)
    for wall in (0.0, 1.0, 2.0, 2.1, 2.2):  # the newest 3 arrivals are 0.1 s apart
        windowed.add(wall, None)
    w = windowed.summary()
    assert w["count"] == 5 and w["window"] == 3 and w["sim"] is None
    assert w["wall"]["max_s"] == pytest.approx(0.1)


def test_pub_refuses_bad_json_naming_the_field() -> None:
    with pytest.raises(tools.ToolError, match="field 'v'"):
        tools.parse_message('{"t": 1, "v": "fast", "w": 0}', CmdVel)
    with pytest.raises(tools.ToolError, match="no field 'vv'"):
        tools.parse_message('{"t": 1, "vv": 1, "w": 0}', CmdVel)
    with pytest.raises(tools.ToolError, match="field 'w'"):
        tools.parse_message('{"t": 1, "v": 1}', CmdVel)
    with pytest.raises(tools.ToolError, match="JSON"):
        tools.parse_message('{"v": 1', CmdVel)
    msg = tools.parse_message('{"v": 0.1, "w": 0}', CmdVel, default_t=4.5)
    assert msg == CmdVel(t=4.5, v=0.1, w=0.0)


def test_bad_input_is_a_clear_error_not_a_traceback(capsys: pytest.CaptureFixture[str]) -> None:
    cases = [
        (["pub", "cmd_vel", '{"v": "fast", "w": 0}'], "field 'v'"),
        (["pub", "foo/bar", "{}"], "--type"),
        (["pub", "cmd_vel", "{}", "--type", "Nope"], "no such message type"),
    ]
    for argv, needle in cases:
        assert tools.main(argv) == 2, argv
        assert needle in capsys.readouterr().err, argv
    # no router to talk to
    assert (
        tools.main(["echo", "cmd_vel", "--n", "1", "--connect", f"tcp/127.0.0.1:{free_port()}"])
        == 2
    )
    assert "cannot open a zenoh session" in capsys.readouterr().err


@pytest.fixture(scope="module")
def sim_endpoint(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """A router and a simulator (square, rtf 4) on a free port; yields the endpoint once the
    simulator's clock is seen on the bus (through the tool itself: readiness, no sleep)."""
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    log = tmp_path_factory.mktemp("tools") / "sim.log"
    router = subprocess.Popen(
        [sys.executable, "-m", "protocol.router", "--port", str(port)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    sim = None
    try:
        assert router.stdout is not None
        assert "listening" in router.stdout.readline()
        with log.open("w") as fh:
            sim = subprocess.Popen(
                [sys.executable, "-m", "sim", "--scenario", "square", "--rtf", "4"]
                + ["--connect", endpoint],
                cwd=ROOT,
                stdout=fh,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        code = tools.main(
            ["echo", "sim/clock", "--n", "1", "--duration", "30", "--connect", endpoint]
        )
        assert code == 0, log.read_text()
        yield endpoint
    finally:
        if sim is not None:
            stop_process(sim)
        stop_process(router)
        if router.stdout:
            router.stdout.close()


def test_echo_prints_decoded_messages_one_per_line(sim_endpoint: str) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "protocol.tools", "echo", "truth", "--n", "3"]
        + ["--duration", "30", "--connect", sim_endpoint],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
    )
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 3
    msgs = [json.loads(line) for line in lines]
    assert {"t", "x", "y", "theta", "collisions"} <= set(msgs[0])
    assert msgs[0]["t"] < msgs[1]["t"] < msgs[2]["t"]


def test_hz_times_the_scan_by_wall_and_sim_clock(
    sim_endpoint: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code = tools.main(
        ["hz", "scan", "--n", "12", "--duration", "30", "--json", "--connect", sim_endpoint]
    )
    assert code == 0
    s = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert s["key"] == "robot/r1/scan" and s["count"] == 12
    assert s["sim"]["rate_hz"] == pytest.approx(10.0, rel=0.25)  # 10 Hz of sim time
    assert s["wall"]["rate_hz"] > 5.0  # about 40 Hz at rtf 4, less on a busy machine
    assert 0.0 < s["sim"]["min_s"] <= s["sim"]["max_s"]


def test_list_shows_keys_types_from_the_encoding_and_tokens(
    sim_endpoint: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert tools.main(["list", "--duration", "1", "--json", "--connect", sim_endpoint]) == 0
    out = json.loads(capsys.readouterr().out)
    rows = {r["key"]: r for r in out["keys"]}
    assert rows["sim/clock"]["type"] == "Clock"
    assert rows["sim/clock"]["type_from"] == "encoding"
    assert rows["sim/clock"]["encoding"] == "application/msgpack;Clock"
    assert rows["robot/r1/scan"]["type"] == "Scan" and rows["robot/r1/scan"]["rate_hz"] > 0
    assert "@alive/sim/r1" in out["alive"]


def test_pub_sends_a_validated_message_stamped_with_sim_time(
    sim_endpoint: str, capsys: pytest.CaptureFixture[str]
) -> None:
    import zenoh

    from protocol.bus import zenoh_config

    got: queue.SimpleQueue[tuple[str, bytes]] = queue.SimpleQueue()
    session = zenoh.open(zenoh_config(connect=[sim_endpoint]))
    try:
        session.declare_subscriber(
            "robot/r1/goal", lambda s: got.put((str(s.encoding), s.payload.to_bytes()))
        )
        # pub waits (up to --wait) until a subscriber matches: no sleep here
        code = tools.main(
            ["pub", "goal", '{"place": "kitchen"}', "--wait", "30", "--connect", sim_endpoint]
        )
        assert code == 0, capsys.readouterr().err
        encoding, payload = got.get(timeout=TIMEOUT)
    finally:
        session.close()
    assert encoding == "application/msgpack;Goal"
    goal = Goal.decode(payload)
    assert goal.place == "kitchen"
    assert goal.t > 0.0  # stamped from sim/clock, since the JSON had no t
