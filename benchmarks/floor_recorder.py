"""A floor recorder: the least a Python MCAP recorder of this bus can cost, no project code.

Plain ``zenoh`` and the ``mcap`` package's writer only (no ``protocol``, no ``foxglove``, no
asyncio, no msgpack): one subscriber per key expression given with ``--keys`` (default
``**``, everything), its callback run directly on zenoh's thread, writing each payload as
it came onto a channel named by the sample's key (one schemaless channel per key, message
encoding ``msgpack``, log time = the wall clock in ns: the stamp is not read), in
zstd-compressed chunks of 1 MiB. It declares the liveliness token
``@alive/floor-recorder/<id>`` so that ``run_all.py`` waits for it, and on SIGINT or
SIGTERM it finishes the file and closes its session. ``bench_viewer.py`` adds it to a run
beside the project's recorder to measure the floor:

    python benchmarks/floor_recorder.py --out run.mcap [--keys 'sim/**,robot/r1/**']
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time
from typing import Any

import zenoh
from mcap.writer import CompressionType, Writer

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
COMPONENT = "floor-recorder"
STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    """The launcher's arguments (``{bus}`` gives --connect, --robot, --remap) and --out."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True, help="the MCAP file to write")
    p.add_argument(
        "--keys", default="**", help="comma-separated key expressions (default: %(default)s)"
    )
    p.add_argument("--robot", default="r1", help="robot id of the liveliness token")
    p.add_argument("--connect", action="append", metavar="ENDPOINT", help="zenoh endpoint")
    p.add_argument("--remap", action="append", default=[], help="accepted; unused")
    p.add_argument("--log-level", default="INFO", help="accepted; unused")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Record until SIGINT or SIGTERM; returns the exit code."""
    args = parse_args(argv)
    # the main thread alone takes the stop signals (sigwait), as in floor_mediator.py
    for signum in STOP_SIGNALS:
        signal.signal(signum, lambda *_: None)
    signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps(args.connect or [DEFAULT_ENDPOINT]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(conf)
    fh = open(args.out, "wb")  # noqa: SIM115 - closed in the finally below
    writer = Writer(fh, chunk_size=1 << 20, compression=CompressionType.ZSTD)
    writer.start(profile="", library="floor_recorder")
    channels: dict[str, int] = {}
    lock = threading.Lock()  # zenoh may call back on more than one thread
    counts = [0]

    def on_sample(sample: Any) -> None:
        key = str(sample.key_expr)
        now = time.time_ns()
        with lock:
            ch = channels.get(key)
            if ch is None:
                ch = channels[key] = writer.register_channel(key, "msgpack", 0)
            writer.add_message(ch, now, sample.payload.to_bytes(), now)
            counts[0] += 1

    subs = []
    try:
        for expr in args.keys.split(","):
            cb = zenoh.handlers.Callback(on_sample, indirect=False)
            subs.append(session.declare_subscriber(expr.strip(), cb))
        token = session.liveliness().declare_token(f"@alive/{COMPONENT}/{args.robot}")
        print(f"floor recorder ready: {args.keys} -> {args.out}", file=sys.stderr, flush=True)
        signal.sigwait(STOP_SIGNALS)
        token.undeclare()
        for sub in subs:
            sub.undeclare()
    finally:
        session.close()
        with lock:
            writer.finish()
            fh.close()
    print(f"floor recorder: {counts[0]} messages on {len(channels)} keys", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
