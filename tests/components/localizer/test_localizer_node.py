"""The localizer's node: its messages, its checkpoint (a restart loses nothing), its spec
on the runner with bad input, and its command line. Plain messages, no zenoh."""

from __future__ import annotations

import asyncio
import json
import logging
import math
from pathlib import Path

import pytest

from components.localizer.node import (
    CHECKPOINT_PERIOD,
    LocalizerNode,
    build_parser,
    cli,
    node_from_args,
    node_spec,
)
from geometry.odometry import metres_per_count
from protocol import keys
from protocol.bus import Fifo, MemoryBus, MemoryNetwork
from protocol.durable import CHECKPOINT_ENV, CheckpointFile
from protocol.messages import Encoders, Pose, Scan
from protocol.node import Runner

TICKS_PER_M = 1.0 / metres_per_count(wheel_diameter=0.195, gear_ratio=19.7, counts_per_rev=500.0)


def make_node(monkeypatch, ckpt_dir: Path | None = None, *argv: str) -> LocalizerNode:
    """The node for ``--scenario square`` (start (0, 0, 0)), keeping its checkpoint in
    ``ckpt_dir`` when given."""
    if ckpt_dir is None:
        monkeypatch.delenv(CHECKPOINT_ENV, raising=False)
    else:
        monkeypatch.setenv(CHECKPOINT_ENV, str(ckpt_dir))
    return node_from_args(build_parser().parse_args(["--scenario", "square", *argv]))


def blind_scan(t: float) -> Scan:
    """A scan with no echo: the filter moves its particles but weighs nothing."""
    return Scan(
        t=t, angle_min=-1.5, angle_increment=0.1, range_min=0.05, range_max=8.0, ranges=(8.0,) * 31
    )


def drive(node: LocalizerNode, t0: float, t1: float, ticks0: int) -> tuple[int, list[Pose]]:
    """Straight ahead at 0.2 m/s from sim time ``t0`` to ``t1`` [s] at 10 Hz, both wheels
    from ``ticks0``; returns the last ticks and the poses published."""
    poses, ticks = [], ticks0
    for i in range(round((t1 - t0) * 10) + 1):
        t = t0 + 0.1 * i
        ticks = ticks0 + round(0.2 * 0.1 * i * TICKS_PER_M)
        assert node.on_encoders(Encoders(t=t, left=ticks, right=ticks)) == []
        ((key, pose),) = node.on_scan(blind_scan(t))
        assert key == keys.localizer_pose("r1") and isinstance(pose, Pose)
        poses.append(pose)
    return ticks, poses


def test_every_scan_gets_a_map_frame_pose_stamped_with_its_time(monkeypatch) -> None:
    node = make_node(monkeypatch)
    _, poses = drive(node, 0.0, 2.0, 0)
    assert [p.t for p in poses] == pytest.approx([0.1 * i for i in range(21)])
    assert all(p.frame == "map" for p in poses)
    assert (poses[-1].x, poses[-1].y) == pytest.approx((0.4, 0.0), abs=0.02)
    assert node.core.updates >= 3  # 0.4 m, a filter run every 0.1 m


def test_a_restarted_localizer_resumes_where_the_robot_is(monkeypatch, tmp_path) -> None:
    first = make_node(monkeypatch, tmp_path)
    ticks, poses = drive(first, 0.0, 3.0, 0)
    path = tmp_path / "localizer-r1.ckpt"
    saved = json.loads(path.read_text())
    assert saved["format"] == "radic-localizer-checkpoint/1" and saved["robot"] == "r1"
    assert saved["t"] >= 3.0 - CHECKPOINT_PERIOD - 1e-9
    assert first.checkpoint is not None and first.checkpoint.saves >= 3.0 / CHECKPOINT_PERIOD
    # killed; the robot drives on for 2 s (0.4 m) while nobody localizes
    second = make_node(monkeypatch, tmp_path)
    assert second.restored
    _, resumed = drive(second, 5.0, 6.0, ticks + round(0.4 * TICKS_PER_M))
    assert resumed[0].x == pytest.approx(poses[-1].x + 0.4, abs=0.03)
    assert resumed[-1].x == pytest.approx(1.2, abs=0.05)


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"robot": "r2"}, "robot"),
        ({"fingerprint": "0123456789abcdef"}, "fingerprint"),
        ({"format": "radic-localizer-checkpoint/0"}, "format"),
        ({"pose": [99.0, 0.0, 0.0]}, "pose"),
        ({"pose": [0.0, "x", 0.0]}, "pose[1]"),
        ({"ticks": [1.5, 2]}, "ticks[0]"),
        ({"ticks": [1]}, "ticks"),
        ({"t": None}, "t"),
    ],
)
def test_a_checkpoint_it_cannot_use_is_reported_and_ignored(
    monkeypatch, tmp_path, caplog, change, field
) -> None:
    node = make_node(monkeypatch, tmp_path)
    drive(node, 0.0, 1.0, 0)
    path = tmp_path / "localizer-r1.ckpt"
    data = json.loads(path.read_text())
    data.update(change)
    path.write_text(json.dumps(data))
    with caplog.at_level(logging.ERROR, logger="components.localizer"):
        fresh = make_node(monkeypatch, tmp_path)
    assert not fresh.restored and fresh.core.pose == (0.0, 0.0, 0.0)
    assert str(path) in caplog.text and f"field {field!r}" in caplog.text


def test_a_checkpoint_that_is_not_json_is_reported(monkeypatch, tmp_path, caplog) -> None:
    (tmp_path / "localizer-r1.ckpt").write_text("{not json")
    with caplog.at_level(logging.ERROR, logger="components.localizer"):
        node = make_node(monkeypatch, tmp_path)
    assert not node.restored and "not JSON" in caplog.text


def test_a_checkpoint_that_cannot_be_written_is_logged_not_raised(monkeypatch, tmp_path) -> None:
    node = make_node(monkeypatch)
    blocker = tmp_path / "file"
    blocker.write_text("")
    node.checkpoint = CheckpointFile(blocker / "sub" / "localizer-r1.ckpt")  # under a file
    drive(node, 0.0, 1.0, 0)  # no exception


async def test_on_the_runner_bad_input_is_counted_and_the_pose_goes_on(monkeypatch) -> None:
    node = make_node(monkeypatch)
    net = MemoryNetwork()
    bus, peer = MemoryBus("localizer", network=net), MemoryBus("sim", network=net)
    poses = peer.subscribe(keys.localizer_pose("r1"), Pose, Fifo())
    runner = Runner(bus, node_spec(node))
    task = asyncio.create_task(runner.run())
    try:
        await peer.wait_alive([("localizer", "r1")], timeout=10.0)
        step = round(0.02 * TICKS_PER_M)
        peer.publish(keys.encoders("r1"), Encoders(t=0.0, left=0, right=0))
        peer.publish(keys.encoders("r1"), Encoders(t=0.1, left=step, right=step))
        peer.publish(keys.encoders("r1"), Encoders(t=0.2, left=2**31, right=2**31))  # a jump
        peer.publish_raw(keys.scan("r1"), b"\x93\x01\x02")  # not a scan
        peer.publish(keys.encoders("r1"), Encoders(t=0.3, left=2**31 + step, right=2**31 + step))
        peer.publish(keys.scan("r1"), blind_scan(0.3))
        pose = await asyncio.wait_for(poses.get(), timeout=10.0)
    finally:
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)
    assert pose.t == 0.3 and pose.frame == "map"
    assert pose.x == pytest.approx(0.04, abs=1e-3)  # the jump was not integrated
    stats = runner.stats()
    assert runner.errors == 1 and node.core.rejected == 1
    assert stats[keys.scan("r1")]["invalid"] == 1


def test_its_spec_reads_scan_and_encoders_and_writes_its_pose(monkeypatch) -> None:
    spec = node_spec(make_node(monkeypatch))
    assert spec.name == "localizer" and spec.safe is None
    assert spec.reads() == {keys.scan("r1"), keys.encoders("r1")}
    assert spec.writes() == {keys.localizer_pose("r1"), keys.faults("r1")}


def test_the_command_line(capsys) -> None:
    text = build_parser().format_help()
    assert "--particles" in text and "--update-distance" in text and "[m]" in text
    assert cli(["--print-config", "--particles", "70"]) == 0
    assert json.loads(capsys.readouterr().out)["particles"] == 70
    assert cli(["--scenario", "square", "--particles", "0"]) == 2
    assert "particles" in capsys.readouterr().err
    assert cli(["--scenario", "square", "--robot", "r9"]) == 2
    assert "r9" in capsys.readouterr().err
    assert cli(["--scenario", "no-such-scenario"]) == 2
    assert cli(["--scenario", "square", "--resolution", "0"]) == 2
    assert math.isfinite(build_parser().parse_args([]).update_angle)
