"""The reactive layer's process: sensor readings in, motor commands out.

Reads ``robot/<id>/sonar`` and/or ``robot/<id>/scan`` (Latest: a late reading is worth
nothing) and publishes one ``CmdVel`` on ``keys.cmd_vel(robot)`` per laser scan, stamped
with that reading's ``t``, and one per sonar reading when the laser is not used, comes less
often than the sonar, or has been silent for more than ``percept_max_age`` (else a sonar
reading is fused into the next scan's command: see :meth:`ReactiveLayer.commands_on`;
``--sonar-commands`` sends one per reading). It knows nothing of plans or RADIC: in hybrid
mode the launcher passes ``--remap cmd_vel=reactive/cmd_vel`` (handled by the bus, see
``protocol.node``) and RADIC intercepts the commands (I1).

Parameters (:class:`components.reactive.schemas.ReactiveConfig`, defaults documented
there) come from, in increasing precedence: the defaults, a TOML file (``--config FILE``,
keys at top level or in a ``[reactive]`` table) and one flag per parameter
(``--max-speed 0.2``, ``--no-use-sonar`` ...). A bad file or value is a clear error naming
the file and the field, and the process exits with status 2 before opening the bus.

Run alone with the simulator: ``python -m sim --scenario planet`` and
``python -m components.reactive``. ``components/reactive/defaults.toml`` lists every parameter
with its default, as a starting point for ``--config``.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import sys
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from components.reactive.schemas import (
    PARAM_HELP,
    ReactiveConfig,
    ReactiveConfigError,
    ReactiveLayer,
)
from protocol import keys
from protocol.bus import Bus, Latest
from protocol.messages import CmdVel, Scan, Sonar
from protocol.node import Input, NodeSpec, Out, Output, add_bus_args, run_spec, serve

log = logging.getLogger("components.reactive")

COMPONENT = "reactive"
"""Liveliness name of this process (``@alive/reactive/<id>``)."""


class ReactiveNode:
    """The process logic without I/O: ``on_reading(msg)`` returns what to publish."""

    def __init__(self, *, robot: str, config: ReactiveConfig, seed: int = 0) -> None:
        """``robot`` id; layer ``config``; ``seed`` for the wander schema's random headings."""
        self.robot = robot
        self.errors = 0  # readings whose handling raised (logged, then skipped)
        self.layer = ReactiveLayer(config=config, rng=np.random.default_rng(seed))
        self.k_cmd = keys.cmd_vel(robot)
        self.commands = 0
        self.fused = 0  # sonar readings fused into the laser's next command

    def on_reading(self, msg: Sonar | Scan) -> Out:
        """One sonar cycle or laser scan -> a CmdVel stamped with the reading's time, or
        nothing for a sonar reading fused into the next scan's command."""
        if not self.layer.accepts(msg):
            return []
        if not self.layer.commands_on(msg):
            self.layer.observe(msg)
            self.fused += 1
            return []
        v, w = self.layer.step(msg)
        self.commands += 1
        return [(self.k_cmd, CmdVel(t=msg.t, v=v, w=w))]

    def stop(self, t: float) -> Out:
        """The safe output: a stop at sim time t [s]."""
        return [(self.k_cmd, CmdVel(t=t, v=0.0, w=0.0))]


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def build_parser() -> argparse.ArgumentParser:
    """The node's CLI: ``--config``, ``--seed``, one flag per ReactiveConfig field, bus flags."""
    p = argparse.ArgumentParser(
        prog="python -m components.reactive",
        description="Schema-based reactive layer (Arkin's AuRA motor schemas): avoid-obstacle "
        "and wander from sonar and/or laser; publishes cmd_vel.",
    )
    p.add_argument(
        "--config",
        type=Path,
        metavar="FILE",
        help="TOML file of parameters (top level or a [reactive] table)",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of the wander schema's random headings (default: %(default)s)",
    )
    g = p.add_argument_group("parameters (default: --config, else the documented defaults)")
    defaults = ReactiveConfig()
    for f in dataclasses.fields(ReactiveConfig):
        default = getattr(defaults, f.name)
        if f.type in ("bool", bool):
            g.add_argument(
                _flag(f.name),
                dest=f.name,
                action=argparse.BooleanOptionalAction,
                default=None,
                help=f"{PARAM_HELP[f.name]} (default: {str(default).lower()})",
            )
        else:
            kind = int if f.type in ("int", int) else float
            g.add_argument(
                _flag(f.name),
                dest=f.name,
                type=kind,
                default=None,
                metavar="N" if kind is int else "X",
                help=f"{PARAM_HELP[f.name]} (default: {default})",
            )
    add_bus_args(p)
    return p


def load_config_file(path: Path) -> dict[str, Any]:
    """Parameters from a TOML file; ValueError naming the file on any problem."""
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ValueError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:  # TOML is UTF-8
        raise ValueError(
            f"{path}: not UTF-8 text: invalid byte 0x{exc.object[exc.start : exc.start + 1].hex()} "
            f"at byte offset {exc.start}"
        ) from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from None
    if "reactive" in data:
        table = data["reactive"]
        if not isinstance(table, dict):
            raise ValueError(f"{path}: field 'reactive': expected a table")
        return dict(table)
    return data


def configure(args: argparse.Namespace) -> ReactiveConfig:
    """ReactiveConfig from defaults < ``--config`` file < flags; ValueError names the field."""
    values: dict[str, Any] = {}
    source = "command line"
    if args.config is not None:
        values.update(load_config_file(args.config))
        source = str(args.config)
    for f in dataclasses.fields(ReactiveConfig):
        flag_value = getattr(args, f.name, None)
        if flag_value is not None:
            values[f.name] = flag_value
    try:
        return ReactiveConfig.from_dict(values)
    except ReactiveConfigError as exc:
        raise ValueError(f"{source}: {exc}") from None


def node_spec(node: ReactiveNode) -> NodeSpec:
    """The reactive layer as data: its sensors in, its motor command out, a stop as safe."""
    cfg = node.layer.config
    r = node.robot
    inputs: list[Input[Any]] = []
    if cfg.use_sonar:
        inputs.append(Input(keys.sonar(r), Sonar, node.on_reading, Latest()))
    if cfg.use_laser:
        inputs.append(Input(keys.scan(r), Scan, node.on_reading, Latest()))

    async def start(bus: Bus) -> Out:
        log.info(
            "ready: robot %s, sensors %s, publishing on %s, %s",
            r,
            "+".join(n for n, on in (("sonar", cfg.use_sonar), ("laser", cfg.use_laser)) if on),
            bus.remap(node.k_cmd),
            cfg.to_dict(),
        )
        return []

    return NodeSpec(
        name=COMPONENT,
        robot=r,
        inputs=inputs,
        outputs=[Output(node.k_cmd, CmdVel)],
        safe=node.stop,
        start=start,
        stop=lambda: log.info(
            "stopping after %d commands (%d sonar readings fused into the laser's)",
            node.commands,
            node.fused,
        ),
    )


def spec_from_args(args: argparse.Namespace) -> NodeSpec:
    """The node spec the command line describes; ValueError names a bad flag or field."""
    return node_spec(ReactiveNode(robot=args.robot, config=configure(args), seed=args.seed))


async def main(bus: Bus, args: argparse.Namespace, node: ReactiveNode | None = None) -> None:
    """Run the reactive layer on ``bus`` until cancelled."""
    if node is None:
        node = ReactiveNode(robot=args.robot, config=configure(args), seed=args.seed)
    await run_spec(bus, node_spec(node))


def cli(argv: list[str] | None = None) -> int:
    """Entry point: parse, validate the configuration, run the node; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.seed < 0:
        print(f"{parser.prog}: error: --seed must be >= 0, got {args.seed}", file=sys.stderr)
        return 2
    try:
        spec = spec_from_args(args)
    except ValueError as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2
    return serve(spec, args)


if __name__ == "__main__":
    sys.exit(cli())
