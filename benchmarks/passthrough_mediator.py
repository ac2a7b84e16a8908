"""A pass-through mediator: the transport floor of RADIC's CPU figure.

It reads what RADIC cannot do without (the intercepted ``reactive/cmd_vel`` and the
``encoders``) and forwards every reactive command unchanged to ``cmd_vel``: the same
messages in and out as RADIC's minimum, over the same bus, with no integration at all.
``bench_radic_cpu.py`` swaps it in for RADIC to measure how much of RADIC's CPU is the
Python + zenoh transport rather than RADIC itself.

    python benchmarks/passthrough_mediator.py --connect tcp/127.0.0.1:7447 [--robot r1]
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from protocol import keys  # noqa: E402
from protocol.bus import DropOldest  # noqa: E402
from protocol.messages import CmdVel, Encoders  # noqa: E402
from protocol.node import Input, NodeSpec, Out, Output, add_bus_args, serve  # noqa: E402


class PassThrough:
    """Forwards each reactive command unchanged; reads (and discards) the encoders."""

    def __init__(self, robot: str) -> None:
        """``robot`` id whose keys it bridges."""
        self.k_cmd = keys.cmd_vel(robot)

    def on_reactive(self, cmd: CmdVel) -> Out:
        """One command in, the same command out."""
        return [(self.k_cmd, cmd)]

    def on_encoders(self, _msg: Encoders) -> Out:
        """Nothing to do: RADIC would integrate them."""
        return []

    def stop(self, t: float) -> Out:
        """The safe output: a stop."""
        return [(self.k_cmd, CmdVel(t=t, v=0.0, w=0.0))]


def node_spec(robot: str) -> NodeSpec:
    """The pass-through as data, under RADIC's liveliness name (the launcher waits for it)."""
    node = PassThrough(robot)
    return NodeSpec(
        name="radic",
        robot=robot,
        inputs=[
            Input(keys.reactive_cmd_vel(robot), CmdVel, node.on_reactive, DropOldest(64)),
            Input(keys.encoders(robot), Encoders, node.on_encoders, DropOldest(64)),
        ],
        outputs=[Output(node.k_cmd, CmdVel)],
        safe=node.stop,
        inline=True,
    )


def mediator_main(spec_for: Callable[[str], NodeSpec], doc: str, argv: list[str] | None) -> int:
    """The command line of a benchmark mediator: the launcher's bus flags, plus the
    ``--scenario``/``--set`` its placeholders pass (accepted, unused); runs ``spec_for(robot)``."""
    p = argparse.ArgumentParser(description=doc.splitlines()[0])
    p.add_argument("--scenario", help="accepted for the launcher's placeholders; unused")
    p.add_argument("--set", action="append", default=[], help="accepted; unused")
    add_bus_args(p)
    args = p.parse_args(argv)
    return serve(spec_for(args.robot), args)


def main(argv: list[str] | None = None) -> int:
    """Run the pass-through mediator as component ``radic``."""
    return mediator_main(node_spec, __doc__ or "", argv)


if __name__ == "__main__":
    sys.exit(main())
