"""Hostile payloads for every key of the wire contract, and a flooder that sends them.

``python -m protocol.fuzz --connect tcp/127.0.0.1:7447 --robot r1 --count 10000 --rate 600``
publishes a seeded stream of payloads on every key a component reads, from outside the
run, and prints one JSON line of what it sent. Two families:

* **malformed**: random bytes, truncated or wrong-typed msgpack, missing fields, non-finite
  numbers, integers beyond 64 bits, deep nesting, payloads over the size limit. The codec
  must refuse every one; the receiver counts it and goes on.
* **hostile but well-formed** (on unless ``--no-hostile``): values the codec accepts but a
  careless component would act on: a plan 10 km outside the world, a goal whose place name
  is 100 kB, a scan whose float32 ``bin`` array hides a NaN. Components must refuse them
  with a reason (a plan outside the world's bounds is ``rejected``) and keep the mission.

Well-formed input that a stranger may legitimately send (an in-bounds plan, a ``cmd_vel``)
is left out: keeping strangers off the bus is what ``run_all.py --secure`` is for.
``--spoof`` sends only such input of another kind (stamps far in the past or future,
encoders jumping by 2**31 ticks), to check that no component crashes on it.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import random
import struct
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import msgpack

from protocol import keys
from protocol.messages import (
    MAX_PAYLOAD,
    Clock,
    CmdVel,
    Encoders,
    Goal,
    Message,
    Plan,
    RadicEvent,
    RadicStatus,
    Scan,
    Sonar,
)

FIELDS: dict[str, dict[str, object]] = {
    "clock": {"t": 1.0},
    "cmd_vel": {"t": 1.0, "v": 0.1, "w": 0.0},
    "encoders": {"t": 1.0, "left": 10, "right": 10},
    "scan": {
        "t": 1.0,
        "angle_min": -1.5,
        "angle_increment": 0.1,
        "range_min": 0.02,
        "range_max": 5.0,
        "ranges": [1.0, 2.0],
    },
    "sonar": {
        "t": 1.0,
        "angles": [0.0],
        "ranges": [1.0],
        "fov": 0.5,
        "range_min": 0.1,
        "range_max": 5.0,
    },
    "plan": {"t": 1.0, "plan_id": 5, "points": [[1.0, 1.0]]},
    "goal": {"t": 1.0, "place": "kitchen"},
    "events": {"t": 1.0, "plan_id": 1, "kind": "reached"},
    "status": {"t": 1.0, "plan_id": 1, "remaining": 0, "reached": 0, "skipped": 0},
}
"""A valid-looking field map per kind of key, the base that malformed payloads break."""


def targets(robot: str) -> list[tuple[str, str]]:
    """(key, kind) of every key a component of the contract reads."""
    return [
        (keys.clock(), "clock"),
        (keys.cmd_vel(robot), "cmd_vel"),
        (keys.reactive_cmd_vel(robot), "cmd_vel"),
        (keys.encoders(robot), "encoders"),
        (keys.scan(robot), "scan"),
        (keys.sonar(robot), "sonar"),
        (keys.plan(robot), "plan"),
        (keys.goal(robot), "goal"),
        (keys.radic_events(robot), "events"),
        (keys.nav_events(robot), "events"),
        (keys.radic_status(robot), "status"),
        (keys.truth(robot), "clock"),
        (keys.planner_events(robot), "events"),
    ]


def _nested(depth: int) -> bytes:
    # 0x91 is a one-element fixarray: a bomb for a recursive decoder
    return b"\x91" * depth + b"\xc0"


def malformed(kind: str, rng: random.Random) -> bytes:
    """One payload the codec must refuse, for a key of ``kind``."""
    base = dict(FIELDS[kind])
    name = rng.choice(sorted(base))
    choice = rng.randrange(12)
    if choice == 0:
        return rng.randbytes(rng.randrange(0, 64))
    if choice == 1:
        whole = msgpack.packb(base)
        return whole[: rng.randrange(1, len(whole))]
    if choice == 2:
        return msgpack.packb(rng.choice([[1, 2, 3], 42, "text", None, True, 1.5]))
    if choice == 3:
        del base["t"]  # every message needs its stamp
        return msgpack.packb(base)
    if choice == 4:
        wrong: list[object] = [[1, "a"], {"k": 1}, True, b"\x00\x01\x02"]
        base[name] = rng.choice(wrong if isinstance(base[name], str) else [*wrong, "x"])
        return msgpack.packb(base)
    if choice == 5:
        base[name] = rng.choice([float("nan"), float("inf"), -float("inf")])
        return msgpack.packb(base)
    if choice == 6:
        # one level of nesting too many
        base[name] = [base[name]]
        return msgpack.packb(base)
    if choice == 7:
        return _nested(rng.choice([64, 1000, 100_000]))
    if choice == 8:
        # a map with non-string keys
        return msgpack.packb({1: 2, b"t": 1.0})
    if choice == 9:
        # a float32 bin whose length is not a multiple of 4
        base["ranges" if "ranges" in base else name] = b"\x00\x00\x80"
        return msgpack.packb(base, use_bin_type=True)
    if choice == 10 and rng.random() < 0.02:
        # over the size limit (rarely: it is 4 MB of traffic)
        return b"\xc6" + struct.pack(">I", MAX_PAYLOAD + 1) + bytes(MAX_PAYLOAD + 1)
    return msgpack.packb({"t": "yesterday", **{k: "?" for k in base if k != "t"}})


def hostile(kind: str, robot: str, rng: random.Random) -> tuple[str, bytes] | None:
    """A well-formed but hostile payload (key, bytes) for ``kind``, or None for kinds that
    have none that only a careless receiver would act on."""
    if kind == "plan":
        far = 10_000.0 + rng.random()
        plan = Plan(t=1.0, plan_id=rng.randrange(1000, 10**6), points=((far, far),))
        return keys.plan(robot), plan.encode()
    if kind == "goal":
        return keys.goal(robot), Goal(t=1.0, place="x" * 100_000).encode()
    if kind == "scan":
        data = {**FIELDS["scan"], "ranges": struct.pack("<3f", 1.0, float("nan"), 2.0)}
        return keys.scan(robot), msgpack.packb(data, use_bin_type=True)
    if kind == "sonar":
        data = {**FIELDS["sonar"], "ranges": struct.pack("<1f", float("inf"))}
        return keys.sonar(robot), msgpack.packb(data, use_bin_type=True)
    return None


SPOOFED_KINDS = ("clock", "encoders", "scan", "sonar")


def spoofed(kind: str, robot: str, rng: random.Random) -> tuple[str, bytes] | None:
    """A well-formed payload only ``--secure`` keeps out, for a key of ``kind``: stamps far
    in the past or future and encoders jumping by 2**31 ticks. Components must not crash
    or wedge on them (the mission may suffer: that is what ``--secure`` is for)."""
    t = rng.choice([0.0, -1e9, 1e300, -1e300, 1e-300])
    if kind == "clock":
        return keys.clock(), Clock(t=t).encode()
    if kind == "encoders":
        jump = rng.choice([2**31, -(2**31), 2**62])
        return keys.encoders(robot), Encoders(t=t, left=jump, right=-jump).encode()
    if kind in ("scan", "sonar"):
        key = keys.scan(robot) if kind == "scan" else keys.sonar(robot)
        return key, msgpack.packb({**FIELDS[kind], "t": t})
    return None


@dataclass
class Flood:
    """A seeded stream of hostile payloads over every target key."""

    robot: str
    seed: int = 0
    with_hostile: bool = True
    only_spoofed: bool = False
    sent: dict[str, int] = field(default_factory=dict)

    def payloads(self, count: int) -> Iterator[tuple[str, bytes]]:
        """``count`` (key, payload) pairs, round-robin over the target keys."""
        rng = random.Random(self.seed)
        tgts = targets(self.robot)
        if self.only_spoofed:
            tgts = [(k, kind) for k, kind in tgts if kind in SPOOFED_KINDS]
        for i in range(count):
            key, kind = tgts[i % len(tgts)]
            if self.only_spoofed:
                pair = spoofed(kind, self.robot, rng)
                assert pair is not None
                self.sent["spoofed"] = self.sent.get("spoofed", 0) + 1
                yield pair
                continue
            if self.with_hostile and rng.random() < 0.2:
                pair = hostile(kind, self.robot, rng)
                if pair is not None:
                    self.sent["hostile"] = self.sent.get("hostile", 0) + 1
                    yield pair
                    continue
            self.sent["malformed"] = self.sent.get("malformed", 0) + 1
            yield key, malformed(kind, rng)


def _check_refused() -> None:
    """Self-check: the codec refuses every malformed payload of a sample (so the flood
    is what it says); raises AssertionError naming one it accepted."""
    rng = random.Random(1)
    types: dict[str, type[Message]] = {
        "clock": Clock,
        "cmd_vel": CmdVel,
        "encoders": Encoders,
        "scan": Scan,
        "sonar": Sonar,
        "plan": Plan,
        "goal": Goal,
        "events": RadicEvent,
        "status": RadicStatus,
    }
    for kind, cls in types.items():
        for _ in range(200):
            payload = malformed(kind, rng)
            try:
                cls.decode(payload)
            except Exception:  # noqa: BLE001 - any refusal is the point
                continue
            raise AssertionError(f"{cls.__name__} accepted malformed payload {payload[:40]!r}")


async def flood(
    publish: Callable[[str, bytes], None], payloads: Iterator[tuple[str, bytes]], rate: float
) -> int:
    """Publish every payload at ``rate`` per wall second; returns how many were sent."""
    n = 0
    t0 = time.monotonic()
    for key, payload in payloads:
        publish(key, payload)
        n += 1
        delay = t0 + n / rate - time.monotonic()
        if delay > 0:
            await asyncio.sleep(delay)
    return n


def build_parser() -> argparse.ArgumentParser:
    """The command line."""
    p = argparse.ArgumentParser(
        prog="python -m protocol.fuzz", description=__doc__.split("\n\n")[0]
    )
    p.add_argument("--connect", required=True, metavar="ENDPOINT", help="the run's router")
    p.add_argument("--robot", default=keys.DEFAULT_ROBOT, help="robot id (default: %(default)s)")
    p.add_argument("--count", type=int, default=10_000, help="payloads to send (default: 10000)")
    p.add_argument("--rate", type=float, default=600.0, help="payloads per second (default: 600)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    p.add_argument("--no-hostile", action="store_true", help="only malformed payloads")
    p.add_argument(
        "--spoof",
        action="store_true",
        help="only spoofed well-formed payloads (stamps far off, encoders jumping 2**31): "
        "what only --secure keeps out",
    )
    return p


async def _main(args: argparse.Namespace) -> dict[str, object]:
    from protocol.bus import ZenohBus

    bus = ZenohBus.open("fuzz", args.robot, connect=[args.connect])
    stream = Flood(args.robot, args.seed, not args.no_hostile, args.spoof)
    t0 = time.monotonic()
    try:
        n = await flood(bus.publish_raw, stream.payloads(args.count), args.rate)
    finally:
        await bus.aclose()
    wall = time.monotonic() - t0
    return {"sent": n, **stream.sent, "wall_s": round(wall, 2), "rate": round(n / wall, 1)}


def main(argv: list[str] | None = None) -> int:
    """Entry point: flood, print one JSON line, exit 0 (2 for a bad command line)."""
    args = build_parser().parse_args(argv)
    if args.count < 0 or not args.rate > 0:
        print("fuzz: error: --count must be >= 0 and --rate > 0", file=sys.stderr)
        return 2
    print(json.dumps(asyncio.run(_main(args))), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
