"""The reactive layer's process: MemoryBus node tests and a real run with the simulator."""

from __future__ import annotations

import asyncio
import math
import re
from pathlib import Path

import pytest

from components.reactive.node import ReactiveNode, build_parser, cli, configure, main
from components.reactive.schemas import ReactiveConfig
from protocol import keys
from protocol.bus import Fifo, Latest, MemoryBus, MemoryNetwork, ZenohBus
from protocol.messages import CmdVel, Scan, Sonar, Truth
from tests.conftest import spawn, stop_logged

ROOT = Path(__file__).resolve().parents[2]


def scan(t: float, near: float | None = None) -> Scan:
    ranges = [8.0] * 181
    if near is not None:
        ranges[90] = near
    return Scan(
        t=t,
        angle_min=-math.pi / 2,
        angle_increment=math.pi / 180,
        range_min=0.02,
        range_max=8.0,
        ranges=tuple(ranges),
    )


def sonar(t: float) -> Sonar:
    return Sonar(t=t, angles=(0.5, -0.5), ranges=(5.0, 5.0), fov=0.3, range_min=0.1, range_max=5.0)


def test_node_answers_each_reading_with_one_command_stamped_with_its_time():
    node = ReactiveNode(robot="r7", config=ReactiveConfig(sonar_commands=True), seed=1)
    out = node.on_reading(scan(3.25))
    assert len(out) == 1
    key, cmd = out[0]
    assert key == keys.cmd_vel("r7") and isinstance(cmd, CmdVel) and cmd.t == 3.25
    assert node.on_reading(sonar(3.3))[0][1].t == 3.3
    off = ReactiveNode(robot="r1", config=ReactiveConfig(use_sonar=False))
    assert off.on_reading(sonar(1.0)) == []
    sonar_only = ReactiveNode(robot="r1", config=ReactiveConfig(use_laser=False))
    assert sonar_only.on_reading(sonar(1.0))[0][1].t == 1.0


def near_sonar(t: float, r: float) -> Sonar:
    return Sonar(t=t, angles=(0.0,), ranges=(r,), fov=0.3, range_min=0.1, range_max=5.0)


def test_a_sonar_reading_is_fused_into_the_next_scan_while_the_laser_is_fresh():
    node = ReactiveNode(robot="r1", config=ReactiveConfig(), seed=1)
    age = node.layer.config.percept_max_age
    assert node.on_reading(sonar(0.0))[0][1].t == 0.0  # no laser yet: it commands
    ((_, free),) = node.on_reading(scan(0.0))
    assert free.v > 0.2  # nothing near
    # the second tick: both sensors' intervals (0.1 s) known from now on
    assert len(node.on_reading(sonar(0.1))) == 1
    assert len(node.on_reading(scan(0.1))) == 1 and node.fused == 0
    # a tick: the sonar sees something close ahead that the laser (a glass pane) does not
    assert node.on_reading(near_sonar(0.2, 0.36)) == [] and node.fused == 1
    ((_, cmd),) = node.on_reading(scan(0.2))
    assert cmd.t == 0.2 and cmd.v < 0.05  # the scan's command used the fused sonar
    assert node.commands == 5
    # the laser silent for longer than percept_max_age: every sonar reading commands
    late = 0.2 + age + 0.05
    ((_, cmd),) = node.on_reading(near_sonar(late, 0.36))
    assert cmd.t == pytest.approx(late) and node.fused == 1


def test_a_sonar_faster_than_the_laser_commands_between_scans():
    node = ReactiveNode(robot="r1", config=ReactiveConfig(), seed=1)
    answered = []
    for k in range(5):  # laser at 5 Hz, sonar at 10 Hz, the sonar first in a tick
        t = 0.1 * k
        answered.append(len(node.on_reading(sonar(t))))
        if k % 2 == 0:
            assert len(node.on_reading(scan(t))) == 1
    assert answered[2:] == [1, 1, 1]  # once both intervals are known, no sonar is fused
    ((_, cmd),) = node.on_reading(near_sonar(0.5, 0.36))
    assert cmd.t == pytest.approx(0.5) and cmd.v < 0.05


async def _run_node_on(bus: MemoryBus, args, probe: MemoryBus, out_key: str) -> list[CmdVel]:
    cmds = probe.subscribe(out_key, CmdVel, Fifo())
    task = asyncio.ensure_future(main(bus, args))
    try:
        await asyncio.wait_for(probe.wait_alive([("reactive", "r1")], timeout=5), 5)
        for i in range(5):
            probe.publish(keys.scan("r1"), scan(0.1 * i, near=0.36 if i == 4 else None))
            await asyncio.sleep(0)
        got = [await asyncio.wait_for(cmds.get(), 5) for _ in range(5)]
    finally:
        task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await task
    return got


async def test_main_publishes_on_cmd_vel_and_obeys_the_bus_remap():
    args = build_parser().parse_args(
        ["--robot", "r1", "--wander-gain", "0", "--move-ahead-gain", "1"]
    )
    net = MemoryNetwork()
    got = await _run_node_on(
        MemoryBus("reactive", "r1", network=net),
        args,
        MemoryBus("probe", "r1", network=net),
        keys.cmd_vel("r1"),
    )
    assert [c.t for c in got] == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4])
    assert got[0].v == pytest.approx(0.3)
    assert got[-1].v == 0.0  # obstacle 0.36 m dead ahead: no forward motion

    net = MemoryNetwork()
    remapped = MemoryBus("reactive", "r1", network=net, remaps={"cmd_vel": "reactive/cmd_vel"})
    got = await _run_node_on(
        remapped, args, MemoryBus("probe", "r1", network=net), keys.reactive_cmd_vel("r1")
    )
    assert len(got) == 5


def test_configure_precedence_file_then_flags(tmp_path):
    f = tmp_path / "r.toml"
    f.write_text("[reactive]\nmax_speed = 0.2\nsectors = 12\nuse_sonar = false\n")
    args = build_parser().parse_args(["--config", str(f), "--sectors", "8"])
    cfg = configure(args)
    assert cfg.max_speed == 0.2 and cfg.sectors == 8 and cfg.use_sonar is False
    flat = tmp_path / "flat.toml"
    flat.write_text("avoid_gain = 2\n")
    assert configure(build_parser().parse_args(["--config", str(flat)])).avoid_gain == 2.0


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("max_speed = 'fast'\n", "max_speed: expected a number"),
        ("bogus = 1\n", "unknown parameter"),
        ("max_speed = \n", "not valid TOML"),
        ("reactive = 3\n", "field 'reactive'"),
    ],
)
def test_bad_config_file_is_a_clear_error_naming_file_and_field(tmp_path, capsys, text, match):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    assert cli(["--config", str(f)]) == 2
    err = capsys.readouterr().err
    assert str(f) in err and match in err


def test_missing_config_file_and_bad_flag_value(capsys, tmp_path):
    assert cli(["--config", str(tmp_path / "nope.toml")]) == 2
    assert "cannot read" in capsys.readouterr().err
    assert cli(["--avoid-margin", "3"]) == 2
    assert "avoid_margin" in capsys.readouterr().err


def test_non_utf8_config_file_is_a_clear_error_naming_the_file(tmp_path, capsys):
    f = tmp_path / "latin1.toml"
    f.write_bytes(b"# r\xe9glage\nmax_speed = 0.2\n")
    with pytest.raises(ValueError, match="not UTF-8.*offset 3"):
        configure(build_parser().parse_args(["--config", str(f)]))
    assert cli(["--config", str(f)]) == 2
    err = capsys.readouterr().err
    assert str(f) in err and "not UTF-8" in err and "codec" not in err


# ------------------------------------------------------------------ processes


@pytest.mark.timeout(240)
async def test_reactive_alone_with_the_simulator_wanders_the_planet_room_without_contact(
    router: str, tmp_path: Path
):
    """120 s of sim time at 20x real time; the reactive layer drives the base directly."""
    sim_log, reactive_log = tmp_path / "sim.log", tmp_path / "reactive.log"
    sim = spawn(sim_log, "-m", "sim", "--scenario", "planet", "--rtf", "20", "--connect", router)
    reactive = spawn(reactive_log, "-m", "components.reactive", "--seed", "3", "--connect", router)
    bus = ZenohBus.open("reactive-test", "r1", connect=[router])
    try:
        truth = bus.subscribe(keys.truth("r1"), Truth, Latest())
        cmds = bus.subscribe(keys.cmd_vel("r1"), CmdVel, Fifo())
        await bus.wait_alive([("sim", "r1"), ("reactive", "r1")], timeout=60)
        first = await asyncio.wait_for(cmds.get(), 30)  # the layer is driving
        last = await asyncio.wait_for(truth.get(), 30)
        t_end = first.t + 120.0
        path, cells = 0.0, set()
        while last.t < t_end:
            m = await asyncio.wait_for(truth.get(), 30)
            path += math.hypot(m.x - last.x, m.y - last.y)
            cells.add((int(m.x), int(m.y)))
            last = m
            assert sim.poll() is None and reactive.poll() is None
        assert last.collisions == 0
        assert path > 5.0, f"only {path:.1f} m wandered"
        assert len(cells) >= 4
        # With the simulator stopped no reading arrives, so the layer falls quiet; wait
        # for the count to settle before stopping the layer.
        stop_logged(sim, sim_log)
        settled = -1
        for _ in range(100):
            if cmds.received == settled:
                break
            settled = cmds.received
            await asyncio.sleep(0.05)
        stop_logged(reactive, reactive_log)
        received = cmds.received
    finally:
        await bus.aclose()
        err_r = stop_logged(reactive, reactive_log)
        err_s = stop_logged(sim, sim_log)
    assert reactive.returncode == 0, err_r
    assert sim.returncode == 0, err_s
    # One command per sensor reading it processed, every one of them delivered: under load
    # the Latest policy skips readings that were already stale, and how many depends on
    # the machine, so the count to match is the layer's own (its last log line).
    sent = int(re.search(r"stopping after (\d+) commands", err_r).group(1))
    assert sent >= received >= 0.95 * sent, err_r  # cmd_vel is best effort (DROP)
    assert received >= 0.25 * 20 * 120, err_r  # sonar + laser at 10 Hz each: it kept up


def test_shipped_defaults_file_matches_the_code():
    path = ROOT / "components" / "reactive" / "defaults.toml"
    cfg = configure(build_parser().parse_args(["--config", str(path)]))
    assert cfg == ReactiveConfig()
