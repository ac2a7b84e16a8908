"""A zenoh router on loopback: ``python -m protocol.router --port 7447``.

``run_all.py`` hosts the same router in-process; this command is for running components
by hand or from tests without the launcher. With ``--secure``, the launcher passes
``open_router`` a :class:`protocol.secure.SecureRun`: the router then admits only the run's
users and applies its ACL (see ``protocol.secure``).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import signal
import sys
from typing import TYPE_CHECKING

from protocol.bus import BusError, zenoh_config
from protocol.secure import SecureRun

if TYPE_CHECKING:  # zenoh is imported lazily at run time (see open_router)
    import zenoh


def open_router(listen: list[str], secure: SecureRun | None = None) -> zenoh.Session:
    """Open a zenoh session in router mode listening on ``listen`` endpoints; with
    ``secure``, requiring its users' passwords and enforcing its ACL."""
    import zenoh

    try:
        conf = zenoh_config(mode="router", listen=listen)
        if secure is not None:
            secure.apply(conf)
        return zenoh.open(conf)
    except Exception as exc:  # zenoh raises ZError; turn it into ours
        raise BusError(f"cannot start a zenoh router on {', '.join(listen)}: {exc}") from exc


def endpoints(port: int, listen: list[str] | None) -> list[str]:
    """The router's endpoints: loopback on ``port`` unless ``listen`` names others."""
    if not 0 < port < 65536:
        raise ValueError(f"--port must be in 1..65535, got {port}")
    return listen or [f"tcp/127.0.0.1:{port}"]


async def _wait_for_signal() -> None:
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(signum, stop.set)
    await stop.wait()


def main(argv: list[str] | None = None) -> int:
    """Run the router until SIGINT or SIGTERM."""
    parser = argparse.ArgumentParser(prog="python -m protocol.router", description=__doc__)
    parser.add_argument("--port", type=int, default=7447, help="TCP port on 127.0.0.1")
    parser.add_argument(
        "--listen",
        action="append",
        metavar="ENDPOINT",
        help="listen on these endpoints instead (e.g. tcp/0.0.0.0:7447)",
    )
    args = parser.parse_args(argv)
    try:
        router = open_router(endpoints(args.port, args.listen))
    except (BusError, ValueError) as exc:
        print(f"router: {exc}", file=sys.stderr)
        return 2
    print(f"router listening on {', '.join(endpoints(args.port, args.listen))}", flush=True)
    try:
        with contextlib.suppress(KeyboardInterrupt):
            asyncio.run(_wait_for_signal())
    finally:
        router.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
