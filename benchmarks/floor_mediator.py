"""A floor mediator: the least a Python mediator on zenoh can cost, with no project code.

It uses plain ``zenoh`` only (no ``protocol``, no ``radic``, no asyncio, no msgpack). It
subscribes to the keys RADIC reads (``robot/<id>/reactive/cmd_vel``, ``encoders``,
``plan``, ``scan`` and ``sonar``) with callbacks run directly on zenoh's threads, decodes
nothing, and re-publishes each reactive command's payload, as received, on
``robot/<id>/cmd_vel`` from inside the zenoh callback through a declared express publisher.
It keeps the sonar subscription for the whole run, as the issue that asked for this floor
defines it (every key RADIC reads). RADIC itself pauses its sonar subscription while the
laser is fresh (``protocol.node.Input.pause``) and declares it again when the laser goes
stale, so beside a laser RADIC receives one stream fewer than this floor. It declares the
liveliness token ``@alive/radic/<id>``, so ``run_all.py`` waits for it as for RADIC, and it
closes its session on SIGINT or SIGTERM. ``bench_radic_cpu.py`` swaps it in for RADIC:

    python run_all.py --mode radic-only --scenario square \\
        --swap "radic={python} benchmarks/floor_mediator.py {bus}"

    python benchmarks/floor_mediator.py --connect tcp/127.0.0.1:7447 [--robot r1]
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
from typing import Any

import zenoh

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
COMPONENT = "radic"
STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}

log = logging.getLogger("floor_mediator")


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    """The launcher's arguments: ``{bus}`` gives --connect, --robot and --remap."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", help="accepted for the launcher's placeholders; unused")
    p.add_argument("--set", action="append", default=[], help="accepted; unused")
    p.add_argument("--robot", default="r1", help="robot id (default: %(default)s)")
    p.add_argument(
        "--connect",
        action="append",
        metavar="ENDPOINT",
        help=f"zenoh endpoint to connect to, repeatable (default: {DEFAULT_ENDPOINT})",
    )
    p.add_argument(
        "--listen",
        action="append",
        metavar="ENDPOINT",
        help="zenoh endpoint to listen on (peer mode only; none by default)",
    )
    p.add_argument(
        "--mode",
        choices=("client", "peer"),
        default="client",
        help="zenoh session mode (default: %(default)s)",
    )
    p.add_argument(
        "--remap",
        action="append",
        default=[],
        metavar="FROM=TO",
        help="use key TO wherever this component uses FROM; a bare leaf applies "
        "to robot/<id>/ keys (repeatable)",
    )
    p.add_argument(
        "--log-level",
        default="INFO",
        choices=("DEBUG", "INFO", "WARNING", "ERROR"),
        help="logging level (default: %(default)s)",
    )
    return p.parse_args(argv)


def parse_remaps(items: list[str]) -> dict[str, str]:
    """``FROM=TO`` items as a dict; raises ValueError naming a bad one."""
    out: dict[str, str] = {}
    for item in items:
        src, sep, dst = item.partition("=")
        if not sep or not src.strip() or not dst.strip() or "*" in item or " " in item:
            raise ValueError(f"--remap {item!r}: expected FROM=TO with two key expressions")
        out[src.strip().strip("/")] = dst.strip().strip("/")
    return out


def remapped(robot: str, leaf: str, remaps: dict[str, str]) -> str:
    """The key for ``robot/<robot>/<leaf>`` after the remaps (whole key, or its leaf)."""
    key = f"robot/{robot}/{leaf}"
    if key in remaps:
        return remaps[key]
    if leaf in remaps:
        return f"robot/{robot}/{remaps[leaf]}"
    return key


def zenoh_config(connect: list[str] | None, listen: list[str] | None, mode: str) -> Any:
    """Client mode by default, multicast scouting off, the given endpoints."""
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("connect/endpoints", json.dumps(list(connect or [DEFAULT_ENDPOINT])))
    if listen:
        conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return conf


def direct(callback: Any) -> Any:
    """Run ``callback`` on zenoh's own thread (no relay thread between)."""
    return zenoh.handlers.Callback(callback, indirect=False)


def main(argv: list[str] | None = None) -> int:
    """Run until SIGINT or SIGTERM; returns the exit code."""
    args = parse_args(argv)
    logging.basicConfig(
        level=getattr(logging, args.log_level, logging.INFO),
        format="%(asctime)s floor %(levelname)s %(name)s: %(message)s",
        stream=sys.stderr,
    )
    try:
        remaps = parse_remaps(args.remap)
    except ValueError as exc:
        log.error("%s", exc)
        return 2
    robot = args.robot

    def key(leaf: str) -> str:
        return remapped(robot, leaf, remaps)

    # Block the stop signals before zenoh starts its threads (they inherit the mask), so
    # the main thread alone takes them, with sigwait: nothing runs in Python while idle.
    # A handler first, as asyncio's add_signal_handler does: a SIGINT ignored by a
    # non-interactive shell's ``&`` would otherwise be discarded rather than left pending.
    for signum in STOP_SIGNALS:
        signal.signal(signum, lambda *_: None)
    signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    mode = "peer" if args.listen else args.mode
    try:
        session = zenoh.open(zenoh_config(args.connect, args.listen, mode))
    except Exception as exc:  # zenoh raises ZError without a stable subclass
        where = ", ".join(args.connect or [DEFAULT_ENDPOINT])
        log.error("cannot open a zenoh session to %s: %s", where, exc)
        return 2
    counts = dict.fromkeys(("reactive/cmd_vel", "encoders", "plan", "scan", "sonar"), 0)
    try:
        out = session.declare_publisher(
            key("cmd_vel"), express=True, congestion_control=zenoh.CongestionControl.DROP
        )
        put = out.put

        def on_reactive(sample: Any) -> None:
            counts["reactive/cmd_vel"] += 1
            put(sample.payload)

        def on_encoders(sample: Any) -> None:
            counts["encoders"] += 1

        def on_plan(sample: Any) -> None:
            counts["plan"] += 1

        def on_sonar(sample: Any) -> None:
            counts["sonar"] += 1

        subs = {
            "reactive/cmd_vel": session.declare_subscriber(
                key("reactive/cmd_vel"), direct(on_reactive)
            ),
            "encoders": session.declare_subscriber(key("encoders"), direct(on_encoders)),
            "plan": session.declare_subscriber(key("plan"), direct(on_plan)),
            "sonar": session.declare_subscriber(key("sonar"), direct(on_sonar)),
        }

        def on_scan(sample: Any) -> None:
            counts["scan"] += 1

        subs["scan"] = session.declare_subscriber(key("scan"), direct(on_scan))
        token = session.liveliness().declare_token(f"@alive/{COMPONENT}/{robot}")
        log.info(
            "ready: robot %s, forwarding %s -> %s", robot, key("reactive/cmd_vel"), key("cmd_vel")
        )
        signum = signal.sigwait(STOP_SIGNALS)
        log.info(
            "stopping on %s; received %s",
            signal.Signals(signum).name,
            ", ".join(f"{k} {n}" for k, n in counts.items()),
        )
        token.undeclare()
        for sub in list(subs.values()):
            sub.undeclare()
        out.undeclare()
    finally:
        session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
