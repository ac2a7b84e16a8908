"""A mediator on the node runner that reads every key RADIC reads and forwards each reactive
command, doing nothing else: RADIC's inputs and output through the project's bus, runner
and codec, with none of RADIC's logic. ``bench_radic_cpu.py`` runs it beside RADIC and the
plain-zenoh floor, so RADIC's figure splits into transport, project plumbing and RADIC.

    python benchmarks/runner_mediator.py --connect tcp/127.0.0.1:7447 [--robot r1]
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from protocol import keys  # noqa: E402
from protocol.bus import DropOldest, Fifo, Latest  # noqa: E402
from protocol.messages import CmdVel, Encoders, Message, Plan, Scan, Sonar  # noqa: E402
from protocol.node import Input, NodeSpec, Out, Output  # noqa: E402
from radic.node import SENSOR_DEFER  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from passthrough_mediator import mediator_main  # noqa: E402


def node_spec(robot: str) -> NodeSpec:
    """RADIC's inputs, each decoded (the sensors deferred, as RADIC's); reactive commands
    forwarded, the rest dropped."""
    k_cmd = keys.cmd_vel(robot)

    def forward(cmd: CmdVel) -> Out:
        return [(k_cmd, cmd)]

    def ignore(_msg: Message) -> Out:
        return []

    return NodeSpec(
        name="radic",
        robot=robot,
        inputs=[
            Input(keys.reactive_cmd_vel(robot), CmdVel, forward, DropOldest(64)),
            Input(keys.encoders(robot), Encoders, ignore, DropOldest(64), defer=SENSOR_DEFER),
            Input(keys.plan(robot), Plan, ignore, Fifo()),
            Input(keys.scan(robot), Scan, ignore, Latest(), defer=SENSOR_DEFER),
            Input(keys.sonar(robot), Sonar, ignore, Latest(), defer=SENSOR_DEFER),
        ],
        outputs=[Output(k_cmd, CmdVel)],
        safe=lambda t: [(k_cmd, CmdVel(t=t, v=0.0, w=0.0))],
        inline=True,
    )


def main(argv: list[str] | None = None) -> int:
    """Run it as component ``radic``."""
    return mediator_main(node_spec, __doc__ or "", argv)


if __name__ == "__main__":
    sys.exit(main())
