"""--secure against a real zenoh router: who may connect, and who may drive.

The router is hosted in-process, as run_all.py hosts it, with a fresh ``SecureRun``. Every
"never arrives" is made conclusive by ordering rather than by waiting: after a denied put,
its sender publishes on a key the driver subscribes to, and once that has arrived (the
router handles one session's messages in order, so it has dealt with the denied put), the
driver puts on ``cmd_vel``. The subscriber must then see the driver's put and nothing else.
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator, Callable, Iterator
from functools import partial
from pathlib import Path
from typing import Any, TypeVar

import pytest
import zenoh

from protocol import keys
from protocol.bus import BusError, Fifo, Subscription, ZenohBus, zenoh_config
from protocol.messages import CmdVel, Goal, Message, Plan, Pose
from protocol.router import open_router
from protocol.secure import CREDENTIALS_ENV, LAUNCHER, Credentials, SecureRun
from tests.conftest import free_port

pytestmark = pytest.mark.timeout(120)

R = "r1"
CMD = keys.cmd_vel(R)
TIMEOUT = 15.0
COMPONENTS = ["sim", "reactive", "radic", "planner"]
M = TypeVar("M", bound=Message)


@pytest.fixture
def secure(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[tuple[SecureRun, str]]:
    """A secure run (radic drives, sim actuates) and the endpoint of its router."""
    monkeypatch.delenv(CREDENTIALS_ENV, raising=False)
    run = SecureRun.create(tmp_path / "secure", R, COMPONENTS, ["radic"], actuators=["sim"])
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = open_router([endpoint], run)
    try:
        yield run, endpoint
    finally:
        router.close()


@pytest.fixture
async def buses() -> AsyncIterator[list[ZenohBus]]:
    """Buses to close (before the router) at the end of a test."""
    opened: list[ZenohBus] = []
    try:
        yield opened
    finally:
        for bus in reversed(opened):
            await bus.aclose()


def join(buses: list[ZenohBus], run: SecureRun, endpoint: str, name: str) -> ZenohBus:
    bus = ZenohBus.open(name, R, connect=[endpoint], credentials=run.credentials(name))
    buses.append(bus)
    return bus


async def until(condition: Callable[[], bool], what: str) -> None:
    """Poll ``condition`` (a routing state, not a message) until true, within TIMEOUT."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + TIMEOUT
    while not condition():
        assert loop.time() < deadline, f"not within {TIMEOUT} s: {what}"
        await asyncio.sleep(0.01)


async def first(sub: Subscription[M]) -> M:
    return await asyncio.wait_for(sub.get(), TIMEOUT)


def cmd(t: float) -> CmdVel:
    return CmdVel(t=t, v=0.5, w=0.0)


async def drive_and_collect(driver: ZenohBus, *subs: Subscription[Any]) -> None:
    """The driver's put at t=99 reaches every ``sub`` first and alone."""
    driver.publish(CMD, cmd(99.0))
    for sub in subs:
        got = await first(sub)
        assert got == cmd(99.0), f"{sub.key}: a denied put arrived first: {got}"
        assert sub.pending() == 0 and sub.received == 1


async def test_a_session_without_the_runs_credentials_cannot_connect(
    secure: tuple[SecureRun, str], buses: list[ZenohBus], tmp_path: Path
) -> None:
    run, endpoint = secure
    sim = join(buses, run, endpoint, "sim")
    wheels = sim.subscribe(CMD, CmdVel, Fifo())
    radic = join(buses, run, endpoint, "radic")
    await until(lambda: radic.matched(CMD), "the driver sees the simulator's subscriber")

    # A client (every bus session) is refused in the handshake: zenoh.open fails at once.
    with pytest.raises(BusError, match="Unable to connect"):
        ZenohBus.open("stranger", R, connect=[endpoint])
    with pytest.raises(BusError, match="as user 'radic'"):
        ZenohBus.open("radic", R, connect=[endpoint], credentials=Credentials("radic", "guess"))
    last_run = SecureRun.create(tmp_path / "last-run", R, COMPONENTS, ["radic"])
    with pytest.raises(BusError, match="Unable to connect"):
        ZenohBus.open("radic", R, connect=[endpoint], credentials=last_run.credentials("radic"))

    # A peer's zenoh.open succeeds, but it is connected to nobody and its put goes nowhere.
    peer = zenoh.open(zenoh_config(mode="peer", connect=[endpoint]))
    try:
        assert list(peer.info.routers_zid()) == [] and list(peer.info.peers_zid()) == []
        peer.put(CMD, cmd(1.0).encode())
        await drive_and_collect(radic, wheels)
    finally:
        peer.close()


async def test_only_the_driver_puts_on_cmd_vel(
    secure: tuple[SecureRun, str], buses: list[ZenohBus], monkeypatch: pytest.MonkeyPatch
) -> None:
    run, endpoint = secure
    sim = join(buses, run, endpoint, "sim")
    wheels = sim.subscribe(CMD, CmdVel, Fifo())
    launcher = join(buses, run, endpoint, LAUNCHER)  # an observer: not an actuator
    watched = launcher.subscribe(CMD, CmdVel, Fifo())
    radic = join(buses, run, endpoint, "radic")
    plans = radic.subscribe(keys.plan(R), Plan, Fifo())
    goals = radic.subscribe(keys.goal(R), Goal, Fifo())
    # the planner finds its credentials as a component does: through the environment
    monkeypatch.setenv(CREDENTIALS_ENV, run.env_for("planner")[CREDENTIALS_ENV])
    planner = ZenohBus.open("planner", R, connect=[endpoint])
    buses.append(planner)
    monkeypatch.delenv(CREDENTIALS_ENV)
    reactive = join(buses, run, endpoint, "reactive")
    for bus in [radic, planner, reactive]:
        await until(partial(bus.matched, CMD), f"{bus.component} sees cmd_vel's subscribers")
    for bus, key in [(planner, keys.plan(R)), (reactive, keys.goal(R))]:
        await until(partial(bus.matched, key), f"{bus.component} sees radic on {key}")

    planner.publish(CMD, cmd(1.0))
    reactive.publish(CMD, cmd(2.0))
    raw = zenoh.open(zenoh_config(connect=[endpoint], credentials=run.credentials("reactive")))
    try:
        raw.delete(CMD)  # a delete would reach the subscriber as an (invalid) empty sample
        raw.put(keys.goal(R), Goal(t=3.0, place="fence").encode())
        # Non-drivers' puts on other keys arrive (and fence their denied ones, see above).
        planner.publish(keys.plan(R), Plan(t=3.0, plan_id=7, points=((1.0, 2.0),)))
        reactive.publish(keys.goal(R), Goal(t=3.0, place="kitchen"))
        assert (await first(plans)).plan_id == 7
        # two sessions of the reactive user: each fences its own denied put
        assert {(await first(goals)).place for _ in range(2)} == {"fence", "kitchen"}
    finally:
        raw.close()

    await drive_and_collect(radic, wheels, watched)
    assert sim.invalid == 0 and launcher.invalid == 0  # no delete got through either


async def test_a_wildcard_put_cannot_reach_the_actuator(
    secure: tuple[SecureRun, str], buses: list[ZenohBus]
) -> None:
    """zenoh's ACL matches rules by inclusion, so the deny on robot/r1/cmd_vel does not
    cover a put on robot/*/cmd_vel; the actuator receives exact cmd_vel keys only."""
    run, endpoint = secure
    sim = join(buses, run, endpoint, "sim")
    wheels = sim.subscribe(CMD, CmdVel, Fifo())
    launcher = join(buses, run, endpoint, LAUNCHER)
    watched = launcher.subscribe(CMD, CmdVel, Fifo())
    radic = join(buses, run, endpoint, "radic")
    goals = radic.subscribe(keys.goal(R), Goal, Fifo())
    reactive = join(buses, run, endpoint, "reactive")
    await until(lambda: radic.matched(CMD), "radic sees cmd_vel's subscribers")
    await until(lambda: reactive.matched(keys.goal(R)), "reactive sees radic on goal")

    for wildcard in [CMD.replace(f"/{R}/", "/*/"), "robot/**", "**"]:
        reactive.publish_raw(wildcard, cmd(1.0).encode())
    reactive.publish(keys.goal(R), Goal(t=1.0, place="fence"))
    assert (await first(goals)).place == "fence"
    radic.publish(CMD, cmd(99.0))

    assert await first(wheels) == cmd(99.0) and wheels.pending() == 0
    # An observer does see them (documented in docs/security.md): nothing moves, though.
    seen = [await first(watched) for _ in range(4)]
    assert seen.count(cmd(1.0)) == 3 and seen[-1] == cmd(99.0)


async def test_liveliness_and_queries_pass_the_acl(
    secure: tuple[SecureRun, str], buses: list[ZenohBus]
) -> None:
    run, endpoint = secure
    radic = join(buses, run, endpoint, "radic")
    planner = join(buses, run, endpoint, "planner")
    launcher = join(buses, run, endpoint, LAUNCHER)
    radic.serve(keys.pose(R), lambda _: Pose(t=1.0, x=2.0, y=3.0, theta=0.5))
    radic.ready()
    await launcher.wait_alive([("radic", R)], timeout=TIMEOUT)
    assert await planner.request(keys.pose(R), Pose, timeout=TIMEOUT) == Pose(
        t=1.0, x=2.0, y=3.0, theta=0.5
    )


def test_a_secure_launch_completes_its_mission_and_refuses_a_stranger(tmp_path: Path) -> None:
    """run_all.py --secure end to end: every component authenticates with its own
    credentials (none on a command line), the driver drives, the mission succeeds, and a
    client without credentials cannot join the run."""
    from experiments.faults import Run

    run = Run(
        tmp_path / "run_all.log",
        ("--mode", "radic-only", "--scenario", "square", "--rtf", "8", "--secure"),
    ).start()
    try:
        run.ready({"sim", "reactive", "radic"})
        text = run.text()
        assert "password" not in text.lower()  # no credential on any logged command line
        with pytest.raises(BusError):
            ZenohBus.open("stranger", R, connect=[f"tcp/127.0.0.1:{run.port}"])
        code, summary = run.finish(timeout=240.0)
    finally:
        run.stop()
    assert code == 0 and summary["ok"], (summary, run.text()[-3000:])
