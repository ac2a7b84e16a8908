"""The mediator node on an in-memory bus (no zenoh), driven by scripted messages."""

from __future__ import annotations

import asyncio
import contextlib
import math
from dataclasses import replace

import msgpack
import pytest

from protocol import keys
from protocol.bus import Fifo, MemoryBus, MemoryNetwork
from protocol.messages import (
    CmdVel,
    Compass,
    Encoders,
    FieldStrength,
    Plan,
    Pose,
    RadicEvent,
    RadicStatus,
    Scan,
    Sonar,
)
from radic.navigation import NavConfig
from radic.node import RadicNode, build_parser, configure, main, node_spec

R = "r1"


class Harness:
    """A radic node task plus a 'world' bus that plays sim, reactive layer and planner."""

    def __init__(self, argv):
        self.net = MemoryNetwork()
        self.world = MemoryBus("world", R, network=self.net)
        self.radic_bus = MemoryBus("radic", R, network=self.net)
        self.args = build_parser().parse_args(argv)
        self.node = RadicNode(**configure(self.args))
        self.cmd = self.world.subscribe(keys.cmd_vel(R), CmdVel, Fifo())
        self.events = self.world.subscribe(keys.radic_events(R), RadicEvent, Fifo())
        self.status = self.world.subscribe(keys.radic_status(R), RadicStatus, Fifo())
        self.compass = self.world.subscribe(keys.compass(R), Compass, Fifo())
        self.field = self.world.subscribe(keys.field(R), FieldStrength, Fifo())

    async def __aenter__(self):
        self.task = asyncio.ensure_future(main(self.radic_bus, self.args, self.node))
        await self.world.wait_alive([("radic", R)], timeout=5.0)
        return self

    async def __aexit__(self, *exc):
        self.task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await self.task

    async def settle(self):
        for _ in range(5):
            await asyncio.sleep(0)

    async def send(self, key, msg):
        self.world.publish(key, msg)
        await self.settle()

    async def flush(self):
        """Have the sensor readings that wait for the next reactive command handled now:
        a pose query takes them first (the sensor inputs are deferred)."""
        assert await self.world.request(keys.pose(R), Pose) is not None

    def drain(self, sub):
        out = []
        while (m := sub.get_nowait()) is not None:
            out.append(m)
        return out


async def test_pass_through_without_plan_one_cmd_per_command():
    async with Harness(["--start", "0,0,0"]) as h:
        await h.send(keys.encoders(R), Encoders(t=0.0, left=0, right=0))
        for i, (v, w) in enumerate([(0.3, 0.1), (0.25, -0.2), (0.0, 0.4)]):
            await h.send(keys.reactive_cmd_vel(R), CmdVel(t=0.1 * (i + 1), v=v, w=w))
        cmds = h.drain(h.cmd)
        assert [(c.t, c.v, c.w) for c in cmds] == [
            (0.1, 0.3, 0.1),
            (pytest.approx(0.2), 0.25, -0.2),
            (pytest.approx(0.3), 0.0, 0.4),
        ]
        assert h.drain(h.compass)[0].theta == pytest.approx(0.0)


async def test_plan_steers_and_events_and_status_and_pose():
    async with Harness(["--start", "1,2,1.5707963267948966", "--speed", "0.2"]) as h:
        await h.send(keys.encoders(R), Encoders(t=0.0, left=0, right=0))
        # goal 1 m to the robot's right (map -x... robot faces +y: right is +x)
        await h.send(keys.plan(R), Plan(t=0.0, plan_id=4, points=((2.0, 2.0),)))
        await h.send(keys.reactive_cmd_vel(R), CmdVel(t=0.1, v=0.3, w=0.0))
        (cmd,) = h.drain(h.cmd)
        assert cmd.t == 0.1 and cmd.v == 0.0 and cmd.w < 0  # turns right on the spot
        st = h.drain(h.status)
        assert st and st[0].plan_id == 0  # first periodic status came before the plan
        pose = await h.world.request(keys.pose(R), Pose)
        assert (pose.x, pose.y, pose.theta, pose.frame) == pytest.approx(
            (1.0, 2.0, math.pi / 2, "map")
        )
        # drive 1 m along +x of the map: the robot has turned (simulate by ticks) --
        # instead feed a plan point we are within: a new plan replaces the old one
        await h.send(keys.plan(R), Plan(t=0.2, plan_id=5, points=((1.05, 2.0), (5.0, 5.0))))
        await h.send(keys.reactive_cmd_vel(R), CmdVel(t=0.3, v=0.3, w=0.0))
        ev = h.drain(h.events)
        assert [(e.plan_id, e.kind, e.index) for e in ev] == [
            (4, "superseded", None),
            (5, "reached", 0),
        ]
        assert "superseded by plan 5" in ev[0].reason
        st = h.drain(h.status)[-1]
        assert (st.plan_id, st.active, st.remaining, st.reached) == (5, 1, 1, 1)


async def test_rejected_plans_name_the_reason_and_keep_current():
    async with Harness(["--start", "0,0,0", "--max-plan-points", "3"]) as h:
        await h.send(keys.plan(R), Plan(t=0.0, plan_id=1, points=((2.0, 0.0),)))
        await h.send(keys.reactive_cmd_vel(R), CmdVel(t=0.1, v=0.3, w=0.0))
        await h.send(keys.plan(R), Plan(t=0.2, plan_id=2, points=((0.0, 0.0),) * 5))
        await h.send(keys.plan(R), Plan(t=0.3, plan_id=3, points=((0.0, 0.0),) * 4))
        # what the codec refuses (NaN from a foreign client, garbage) is counted and
        # answered with a rejected event that names the field
        nan_plan = msgpack.packb(
            {"t": 0.35, "plan_id": 4, "frame": "map", "points": [[float("nan"), 0.0]]}
        )
        h.world.publish_raw(keys.plan(R), nan_plan)
        h.world.publish_raw(keys.plan(R), b"\x93\x01\x02")
        await h.settle()
        ev = h.drain(h.events)
        assert [(e.plan_id, e.kind) for e in ev] == [
            (2, "rejected"),
            (3, "rejected"),
            (-1, "rejected"),
            (-1, "rejected"),
        ]
        assert "max_plan_points" in ev[0].reason and "max_plan_points" in ev[1].reason
        assert "points" in ev[2].reason and "finite" in ev[2].reason
        # stamped with the newest sim time of the simulator's and reactive layer's streams
        # (the reactive command's 0.1 s): a plan's stamp is its sender's clock
        assert "not valid msgpack" in ev[3].reason and ev[3].t == pytest.approx(0.1)
        assert h.radic_bus.invalid == 2
        await h.send(keys.reactive_cmd_vel(R), CmdVel(t=0.4, v=0.3, w=0.0))
        assert h.node.nav.status()["plan_id"] == 1 and h.node.nav.status()["active"] == 0


async def test_stop_when_reactive_layer_is_silent():
    async with Harness(["--start", "0,0,0"]) as h:
        await h.send(keys.encoders(R), Encoders(t=0.0, left=0, right=0))
        await h.send(keys.reactive_cmd_vel(R), CmdVel(t=0.0, v=0.3, w=0.0))
        h.drain(h.cmd)
        for k in range(1, 13):  # 1.2 s of encoder stamps, no reactive command
            await h.send(keys.encoders(R), Encoders(t=0.1 * k, left=0, right=0))
        stops = h.drain(h.cmd)
        assert [c.v for c in stops] == [0.0, 0.0] and [c.w for c in stops] == [0.0, 0.0]
        assert stops[0].t == pytest.approx(0.6)  # first stamp more than 0.5 s after
        assert stops[1].t == pytest.approx(1.1)
        await h.send(keys.reactive_cmd_vel(R), CmdVel(t=1.2, v=0.3, w=0.0))
        assert [c.v for c in h.drain(h.cmd)] == [0.3]


async def test_field_detector_publishes_when_configured():
    async with Harness(["--start", "0,0,0", "--field", "3,4,1.0", "--field-falloff", "0.1"]) as h:
        await h.send(keys.encoders(R), Encoders(t=0.0, left=0, right=0))
        assert h.drain(h.field) == []  # deferred: waits for a command, a query or another
        await h.flush()
        (f,) = h.drain(h.field)
        assert f.distance == pytest.approx(5.0) and f.strength == pytest.approx(0.5)


def test_configure_from_scenario_and_flags():
    args = build_parser().parse_args(
        [
            "--scenario",
            "triangle",
            "--set",
            "speed=0.05",
            "--set",
            "floating_points=true",
            "--goal-timeout",
            "30",
            "--epsilon",
            "0.2",
        ]
    )
    kw = configure(args)
    cfg = kw["nav_config"]
    assert cfg.speed == 0.05 and cfg.floating_points and cfg.goal_timeout == 30.0
    assert cfg.epsilon == 0.2 and cfg.floating_epsilon > cfg.epsilon
    assert kw["geometry"].counts_per_rev > 0
    with pytest.raises(ValueError, match="scenario"):
        configure(build_parser().parse_args(["--set", "speed=1"]))
    with pytest.raises(ValueError):
        configure(build_parser().parse_args(["--scenario", "no-such-scenario"]))


def test_help_works(capsys):
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(["--help"])
    assert e.value.code == 0
    assert "--scenario" in capsys.readouterr().out


async def test_range_data_feeds_the_guard():
    # An obstacle 0.3-0.35 m ahead of the robot's centre, first seen by the sonar ring
    # alone, then by the laser: the plan's goal is behind it, the reactive layer
    # cruises, RADIC must not drive on.
    def sonar(t, ranges):
        return Sonar(
            t=t, angles=(0.0, math.pi / 2), ranges=ranges, fov=0.26, range_min=0.02, range_max=5.0
        )

    n = 61
    angles = [-0.5 + i / (n - 1) for i in range(n)]
    ranges = [min(4.0, 0.35 / math.cos(a)) for a in angles]
    scan = Scan(
        t=0.3,
        angle_min=-0.5,
        angle_increment=1.0 / (n - 1),
        range_min=0.02,
        range_max=8.0,
        ranges=tuple(ranges),
    )
    async with Harness(["--start", "0,0,0", "--speed", "0.2"]) as h:
        await h.send(keys.encoders(R), Encoders(t=0.0, left=0, right=0))
        await h.send(keys.plan(R), Plan(t=0.0, plan_id=1, points=((3.0, 0.0),)))
        await h.send(keys.reactive_cmd_vel(R), CmdVel(t=0.05, v=0.3, w=0.0))
        free = h.drain(h.cmd)[-1]
        assert free.v == pytest.approx(0.2)
        # the sonar: an echo 0.3 m dead ahead (and one 0.6 m to the left, off the path)
        await h.send(keys.sonar(R), sonar(0.1, (0.3, 0.6)))
        await h.send(keys.reactive_cmd_vel(R), CmdVel(t=0.15, v=0.3, w=0.0))
        assert h.drain(h.cmd)[-1].v < 0.05
        # the next cycle hears the obstacle 2 m ahead: clear again at the plan's speed
        await h.send(keys.sonar(R), sonar(0.2, (2.0, 0.6)))
        await h.send(keys.reactive_cmd_vel(R), CmdVel(t=0.25, v=0.3, w=0.0))
        assert h.drain(h.cmd)[-1].v == pytest.approx(0.2)
        # the laser (which replaces the sonar for the guard) sees the wall 0.35 m ahead
        await h.send(keys.scan(R), scan)
        await h.send(keys.reactive_cmd_vel(R), CmdVel(t=0.35, v=0.3, w=0.0))
        blocked = h.drain(h.cmd)[-1]
        assert blocked.v < 0.05


def test_range_guard_flags():
    kw = configure(build_parser().parse_args(["--no-range-guard", "--goal-clearance", "0"]))
    assert not kw["nav_config"].range_guard and kw["nav_config"].goal_clearance == 0.0
    assert configure(build_parser().parse_args([]))["nav_config"].range_guard


def test_reactive_range_flag_sets_the_range_and_0_turns_it_off():
    def cfg(*argv):
        return configure(build_parser().parse_args(list(argv)))["nav_config"]

    assert cfg().reactive_range == NavConfig().reactive_range is not None
    assert cfg("--reactive-range", "1.5").reactive_range == 1.5
    assert cfg("--reactive-range", "0").reactive_range is None


def test_bad_process_settings_are_rejected_naming_the_flag():
    import subprocess
    import sys

    from tests.conftest import ROOT

    for argv, needle in (
        (["--silence-timeout", "-1"], "--silence-timeout"),
        (["--status-period", "nan"], "--status-period"),
        (["--goal-timeout", "-1"], "--goal-timeout"),
        (["--max-plan-points", "0"], "max_plan_points"),
    ):
        proc = subprocess.run(
            [sys.executable, "-m", "radic", "--connect", "tcp/127.0.0.1:1", *argv],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert proc.returncode == 2, (argv, proc.stderr)
        assert needle in proc.stderr, (argv, proc.stderr)


async def test_compass_only_while_someone_listens():
    async with Harness(["--start", "0,0,0"]) as h:
        await h.send(keys.encoders(R), Encoders(t=0.0, left=0, right=0))
        await h.flush()
        assert len(h.drain(h.compass)) == 1
        h.compass.close()
        before = len(h.radic_bus.published)
        await h.send(keys.encoders(R), Encoders(t=0.2, left=0, right=0))
        await h.flush()
        assert h.node.nav.odom.pose.t == pytest.approx(0.2)  # handled, and no compass
        sent = [k for k, _ in h.radic_bus.published[before:]]
        assert keys.compass(R) not in sent


def test_a_compass_read_after_nobody_listened_gives_the_heading_now():
    """The compass is read only for a listener; a turn made meanwhile is not lost: the
    first reading for a new listener is the dead-reckoned heading at that time."""
    node = RadicNode(**configure(build_parser().parse_args(["--start", "1,2,0.5"])))
    listeners: set[str] = set()
    node.listening = lambda key: key in listeners

    def compass(t: float, left: int, right: int) -> list[float]:
        outs = node.on_encoders(Encoders(t=t, left=left, right=right))
        return [m.theta for k, m in outs if k == node.k_compass]

    reads = []
    read = node.compass.read
    node.compass.read = lambda t: reads.append(t) or read(t)
    assert compass(0.0, 0, 0) == []
    # turn in place: the right wheel forward, the left back, over 2 s of nobody listening
    for i in range(1, 21):
        assert compass(0.1 * i, -40 * i, 40 * i) == []
    assert reads == []  # nobody listened: no updateRADIC of the compass core
    listeners.add(node.k_compass)
    (theta,) = compass(2.1, -800, 800)
    assert reads == [2.1]
    _, _, _, heading = node.nav.pose_map()
    assert abs(heading - 0.5) > 0.3  # it did turn
    assert theta == pytest.approx(math.remainder(heading, 2 * math.pi), abs=1e-9)


def _clear_scan(t: float) -> Scan:
    """Three laser beams at t [s], nothing within 4 m."""
    return Scan(
        t=t,
        angle_min=-0.5,
        angle_increment=0.5,
        range_min=0.02,
        range_max=8.0,
        ranges=(4.0, 4.0, 4.0),
    )


async def test_a_fresh_laser_replaces_the_sonar_and_a_stale_one_falls_back_to_it():
    sonar = Sonar(t=0.1, angles=(0.0,), ranges=(0.3,), fov=0.26, range_min=0.02, range_max=5.0)
    scan = _clear_scan(0.2)
    async with Harness(["--start", "0,0,0"]) as h:
        age = h.node.nav.config.guard_max_age
        await h.send(keys.sonar(R), sonar)
        await h.flush()
        assert h.node.nav._ranges["sonar"][0] == 0.1
        await h.send(keys.scan(R), scan)
        await h.send(keys.sonar(R), replace(sonar, t=0.3))
        await h.flush()
        assert h.node.nav._ranges["sonar"][0] == 0.1  # laser fresh: sonar not processed
        assert h.node.sonar_skipped == 1
        late = 0.2 + age + 0.1
        # RADIC's clock moves with the encoders (as in any run): by it the laser is stale
        await h.send(keys.encoders(R), Encoders(t=late, left=0, right=0))
        await h.send(keys.sonar(R), replace(sonar, t=late))  # laser stale: sonar again
        await h.flush()
        assert h.node.nav._ranges["sonar"][0] == pytest.approx(late)
        await h.send(keys.scan(R), replace(scan, t=late + 0.05))
        await h.send(keys.encoders(R), Encoders(t=late + 0.1, left=0, right=0))
        await h.send(keys.sonar(R), replace(sonar, t=late + 0.1))
        await h.flush()
        assert h.node.nav._ranges["sonar"][0] == pytest.approx(late)  # laser back
        assert h.node.sonar_skipped == 2


def test_the_sonar_is_not_decoded_while_the_laser_is_fresh():
    """The sonar input's wanted(): refused (so left undecoded) while the laser is fresh
    at RADIC's newest sim time, wanted once that time passes the laser by more than the
    guard's age limit; before any laser, always wanted."""
    node = RadicNode(**configure(build_parser().parse_args(["--start", "0,0,0"])))
    sonar_in = next(i for i in node_spec(node).inputs if i.key == keys.sonar(R))
    assert sonar_in.wanted is not None and sonar_in.wanted()
    node.on_encoders(Encoders(t=1.0, left=0, right=0))
    node.on_scan(_clear_scan(1.0))
    assert not sonar_in.wanted()
    assert node.sonar_skipped == 1
    age = node.nav.config.guard_max_age
    node.on_encoders(Encoders(t=1.0 + age + 0.05, left=0, right=0))
    assert sonar_in.wanted()
    assert node.sonar_skipped == 1


async def test_the_sonar_subscription_pauses_beside_a_fresh_laser_and_comes_back_without_it():
    """Once the laser has been fresh for SONAR_PAUSE_AFTER, RADIC drops its sonar
    subscription (nothing is delivered to it); when the laser goes stale it subscribes
    again, and the next sonar cycle reaches the range guard."""
    from radic.node import SONAR_PAUSE_AFTER

    sonar = Sonar(t=0.0, angles=(0.0,), ranges=(0.3,), fov=0.26, range_min=0.02, range_max=5.0)
    k = keys.sonar(R)
    async with Harness(["--start", "0,0,0"]) as h:

        def subscribed() -> bool:
            return h.net.matched(k, exclude=h.world)

        t = 0.0
        assert subscribed()
        while t < SONAR_PAUSE_AFTER + 0.25:  # a 10 Hz tick: encoders, scan, sonar, command
            if t < SONAR_PAUSE_AFTER:  # the laser not yet fresh for long enough
                assert subscribed(), t
            await h.send(keys.encoders(R), Encoders(t=t, left=0, right=0))
            await h.send(keys.scan(R), _clear_scan(t))
            if subscribed():
                await h.send(k, replace(sonar, t=t))
            await h.send(keys.reactive_cmd_vel(R), CmdVel(t=t + 0.02, v=0.2, w=0.0))
            t = round(t + 0.1, 9)
        assert not subscribed()
        assert "sonar" not in h.node.nav._ranges  # every cycle came beside a fresh laser
        # the laser stops: once RADIC's clock passes its age limit, the sonar is back
        age = h.node.nav.config.guard_max_age
        stale = t + age + 0.05
        await h.send(keys.encoders(R), Encoders(t=stale, left=0, right=0))
        await h.flush()
        await h.settle()
        assert subscribed()
        await h.send(k, replace(sonar, t=stale))
        await h.flush()
        assert h.node.nav._ranges["sonar"][0] == pytest.approx(stale)


def _watchdog_run(reactive):
    """Encoders every 0.1 s for 2 s of sim time with a reactive command 0.05 s after each
    (``reactive``: None = silent, else a RadicNode handler whose exceptions are
    swallowed as the node runner does); the stamps of the silence stops sent."""
    node = RadicNode(**configure(build_parser().parse_args(["--start", "0,0,0"])))
    handler = None if reactive is None else reactive(node)
    stops = []
    for i in range(21):
        t = round(0.1 * i, 9)
        for key, m in node.on_encoders(Encoders(t=t, left=0, right=0)):
            if key == node.k_cmd:
                stops.append(m.t)
        if handler is not None:
            with contextlib.suppress(RuntimeError):
                handler(CmdVel(t=t + 0.05, v=0.3, w=0.0))
    return node, stops


def test_watchdog_counts_a_command_only_once_sent(monkeypatch):
    def failing(node):
        def boom(**kw):
            raise RuntimeError("handler failed")

        monkeypatch.setattr(node.nav, "on_reactive", boom)
        return node.on_reactive

    _, silent = _watchdog_run(None)
    node, failed = _watchdog_run(failing)
    # silence_timeout 0.5 s after the first encoder reading, repeated every timeout
    assert silent == pytest.approx([0.6, 1.1, 1.6])
    assert failed == silent  # no command went out: as silent as no reactive layer
    assert node.commands == 0 and node.stops == 3
    _, working = _watchdog_run(lambda node: node.on_reactive)
    assert working == []
