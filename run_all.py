#!/usr/bin/env python3
"""Launch the radic system: a zenoh router and one process per component.

``python run_all.py`` runs the default demo: hybrid mode (simulator, reactive layer, planner
and RADIC) on the office map, driving to a named place. Other modes::

    python run_all.py --mode radic-only --scenario square --set speed=0.05
    python run_all.py --mode reactive --scenario planet --set time_limit=120
    python run_all.py --mode baseline --scenario obstruct --json

A mode is a launch file in ``launch/`` (``--mode NAME`` reads ``launch/NAME.toml``), and
``--launch FILE`` reads your own in the same format (:mod:`launcher.description`): which
components run, with which command and remaps, how the scenario's task is handed over
(on ``robot/<id>/goal`` or ``robot/<id>/plan``) and what the referee watches.

The launcher hosts the router on ``tcp/127.0.0.1:<port>`` (or uses ``--connect``), starts each
component in its own process group, waits for every liveliness token, prints a status line
per second on stderr, publishes the scenario's task, and stops everything when the task ends
(``done``, or the scenario's sim-time limit), on Ctrl-C or SIGTERM, or when a component dies
(exit code 3, naming it, unless ``--restart NAME``). ``--json`` prints a one-line summary as
the last line of stdout. Exit codes: 0 ok, 1 the mission failed, 2 bad input, 3 a component
died, 128 + n when stopped by signal n.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import math
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from launcher.description import (
    LaunchError,
    add_components,
    apply_swaps,
    builtin_modes,
    load_extra,
    load_launch_file,
    load_mode,
    uses_placeholder,
)
from launcher.run import EXIT_BAD_INPUT, Launcher, Options
from protocol import keys
from protocol.bus import DEFAULT_ENDPOINT, BusError


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    """The command line."""
    modes = builtin_modes()
    p = argparse.ArgumentParser(
        prog="run_all.py",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="Modes (launch/*.toml): " + ", ".join(modes),
    )
    p.add_argument(
        "--mode",
        default="hybrid",
        choices=list(modes),
        help="which built-in launch to run (default: %(default)s)",
    )
    p.add_argument(
        "--scenario",
        help="scenario name (sim/scenarios) or TOML file (default: the launch file's "
        "default_scenario)",
    )
    p.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario parameter, e.g. speed=0.05 (repeatable)",
    )
    p.add_argument("--launch", type=Path, help="a TOML launch description instead of --mode")
    p.add_argument(
        "--swap",
        action="append",
        default=[],
        metavar="NAME='COMMAND ...'",
        help="run your own process for component NAME (placeholders allowed)",
    )
    p.add_argument(
        "--restart",
        action="append",
        default=[],
        metavar="NAME",
        help="restart component NAME if it dies (repeatable; 'all' for every component)",
    )
    p.add_argument(
        "--optional",
        action="append",
        default=[],
        metavar="NAME",
        help="let component NAME exit without ending the run (repeatable)",
    )
    p.add_argument(
        "--rtf", type=float, default=1.0, help="simulator real-time factor (default: %(default)s)"
    )
    p.add_argument(
        "--time-limit",
        type=float,
        metavar="S",
        help="stop after this many seconds of sim time (default: the scenario's)",
    )
    p.add_argument(
        "--script",
        type=Path,
        metavar="FILE",
        help="a sequencer's steps (goto, face, wait, seek field), for a launch whose "
        "commands use {script}, e.g. --mode sequencer",
    )
    p.add_argument("--robot", default=keys.DEFAULT_ROBOT, help="robot id (default: %(default)s)")
    p.add_argument(
        "--robots",
        type=int,
        metavar="N",
        help="a fleet: replicate the scenario's robot N times with spread-out starts and "
        "goals (as --set robots=N); each robot gets its own robot-scoped components",
    )
    p.add_argument(
        "--only",
        metavar="NAMES",
        help="start only these components (comma-separated), hosting the router or with "
        "--connect; wait for the others' liveliness, which another launcher provides",
    )
    p.add_argument(
        "--port",
        type=int,
        default=7447,
        help="port of the hosted router on 127.0.0.1 (default: %(default)s)",
    )
    p.add_argument(
        "--connect",
        metavar="ENDPOINT",
        help=f"use this router instead of hosting one (e.g. {DEFAULT_ENDPOINT})",
    )
    p.add_argument(
        "--listen",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="also let the hosted router listen here (e.g. tcp/0.0.0.0:7447)",
    )
    p.add_argument(
        "--secure",
        action="store_true",
        help="require per-component zenoh credentials (fresh each run) and let only the "
        "driving component put on robot/<id>/cmd_vel (docs/security.md)",
    )
    p.add_argument(
        "--checkpoint-dir",
        type=Path,
        metavar="DIR",
        help="where components keep durable state for restarts (default: a fresh "
        "directory per run, removed at the end)",
    )
    p.add_argument(
        "--wait-timeout",
        type=float,
        default=60.0,
        metavar="S",
        help="wall seconds to wait for every component's liveliness (default: 60)",
    )
    p.add_argument(
        "--grace",
        type=float,
        default=3.0,
        metavar="S",
        help="wall seconds between SIGTERM and SIGKILL at shutdown (default: 3)",
    )
    p.add_argument(
        "--record",
        type=Path,
        metavar="FILE",
        help="FILE.mcap: record every bus message and the viewer's Foxglove channels as MCAP "
        "(adds the viewer, serving only with --view); any other name (FILE.json): write the "
        "run (truth trajectory, events, CPU series, summary) as JSON",
    )
    p.add_argument(
        "--view",
        action="store_true",
        help="add the viewer: a Foxglove WebSocket server on 127.0.0.1 (open "
        "ws://127.0.0.1:8765 in the Foxglove app; layout: components/viewer/layout.json)",
    )
    p.add_argument(
        "--view-port",
        type=int,
        default=8765,
        metavar="PORT",
        help="the viewer's WebSocket port (default: %(default)s)",
    )
    p.add_argument("--list", action="store_true", help="print the resolved launch plan and exit")
    p.add_argument(
        "--json",
        action="store_true",
        help="print a one-line JSON summary as the last line of stdout",
    )
    p.add_argument(
        "--no-picture",
        action="store_true",
        help="draw no picture of the run (by default: FILE.png beside --record FILE, or "
        "run.png in the run folder without --json)",
    )
    return p.parse_args(argv)


def _positive(value: float, flag: str, unit: str = "") -> None:
    if not (math.isfinite(value) and value > 0):
        raise LaunchError(f"{flag} must be a positive number{unit}, got {value}")


def viewer_components(args: argparse.Namespace, mcap: bool) -> tuple[Any, ...]:
    """The viewer fragment (``launch/extras/viewer.toml``) with the flags ``--view``,
    ``--view-port`` and ``--record FILE.mcap`` ask of it."""
    if not 0 < args.view_port < 65536:
        raise LaunchError(f"--view-port must be in 1..65535, got {args.view_port}")
    extra = ["--port", str(args.view_port)] if args.view else ["--no-server"]
    if mcap:
        extra += ["--record", str(args.record.resolve())]  # children run in the repo root
    return tuple(replace(c, command=(*c.command, *extra)) for c in load_extra("viewer"))


def resolve(args: argparse.Namespace) -> tuple[Options, Any]:
    """Turn arguments into options and the loaded scenario; raises LaunchError."""
    _positive(args.rtf, "--rtf")
    if args.time_limit is not None:
        _positive(args.time_limit, "--time-limit")
    _positive(args.wait_timeout, "--wait-timeout", " of seconds")
    _positive(args.grace, "--grace", " of seconds")
    if not 0 < args.port < 65536:
        raise LaunchError(f"--port must be in 1..65535, got {args.port}")
    try:
        keys.cmd_vel(args.robot)
    except ValueError as exc:
        raise LaunchError(f"--robot: {exc}") from None
    if args.record is not None and (args.record.is_dir() or args.record.name in ("", ".", "..")):
        raise LaunchError(f"--record {args.record}: expected a file name, got a directory")
    if args.secure and args.connect:
        raise LaunchError("--secure makes the run's own router: it cannot be used with --connect")
    if args.secure and args.only is not None:
        raise LaunchError("--secure gives credentials to its own children only: not with --only")
    only = None
    if args.only is not None:
        only = tuple(n.strip() for n in args.only.split(",") if n.strip())
        if not only:
            raise LaunchError("--only: expected one or more component names, comma-separated")
    sets = list(args.sets)
    if args.robots is not None:
        if not 1 <= args.robots <= 64:
            raise LaunchError(f"--robots must be in 1..64, got {args.robots}")
        if any(item.partition("=")[0].strip() in ("robots", "task.robots") for item in sets):
            raise LaunchError("--robots and --set robots=...: give one of them")
        sets.append(f"robots={args.robots}")
    ckpt = args.checkpoint_dir
    if ckpt is not None and ckpt.exists() and not ckpt.is_dir():
        raise LaunchError(f"--checkpoint-dir {args.checkpoint_dir}: not a directory")
    launch = load_launch_file(args.launch) if args.launch is not None else load_mode(args.mode)
    launch = apply_swaps(launch, args.swap)
    started = launch
    if only is not None:  # the components run elsewhere need nothing of this launcher
        started = replace(launch, components=tuple(c for c in launch.components if c.name in only))
    if uses_placeholder(started, "script"):
        if args.script is None:
            raise LaunchError(f"mode {launch.name!r} needs --script FILE (its steps)")
        if not args.script.is_file():
            raise LaunchError(f"--script {args.script}: no such file")
    mcap = args.record is not None and args.record.suffix.lower() == ".mcap"
    if args.view or mcap:
        launch = add_components(launch, viewer_components(args, mcap))
    names = [c.name for c in launch.components]
    restart = set(names) if "all" in args.restart else set(args.restart)
    for flag, given in (("--restart", args.restart), ("--optional", args.optional)):
        for name in given:
            if name not in names and not (flag == "--restart" and name == "all"):
                raise LaunchError(f"{flag} {name}: no component named {name!r} in this launch")
    scenario_name = args.scenario or launch.default_scenario
    scenario = None
    if scenario_name:
        from sim.scenario import ScenarioError, load_scenario, parse_set_args, scenario_path

        try:
            scenario = load_scenario(scenario_name, parse_set_args(sets))
        except ScenarioError as exc:
            raise LaunchError(str(exc)) from None
        # Children run in the repo root: a file named relative to the caller's directory
        # must reach them as an absolute path.
        path = scenario_path(scenario_name)
        if path != scenario_path(path.stem):
            scenario_name = str(path.resolve())
    elif sets:
        raise LaunchError("--set and --robots need a scenario (--scenario NAME)")
    opts = Options(
        launch=launch,
        scenario_name=scenario_name,
        sets=tuple(sets),
        only=only,
        rtf=args.rtf,
        port=args.port,
        connect=args.connect,
        listen=list(args.listen),
        restart=restart,
        optional=set(args.optional),
        json=args.json,
        robot=args.robot,
        wait_timeout=args.wait_timeout,
        grace=args.grace,
        time_limit=args.time_limit,
        record=None if mcap else args.record,
        picture=args.record.with_suffix(".png") if args.record is not None else None,
        checkpoint_dir=args.checkpoint_dir,
        secure=args.secure,
        script=args.script.resolve() if args.script is not None else None,
        no_picture=args.no_picture,
    )
    return opts, scenario


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the process exit code."""
    logging.basicConfig(
        level=logging.WARNING,
        stream=sys.stderr,
        format="%(asctime)s run_all %(levelname)s %(name)s: %(message)s",
    )
    args = parse_args(argv)
    try:
        opts, scenario = resolve(args)
        launcher = Launcher(opts=opts, scenario=scenario)
        launcher.check()
    except LaunchError as exc:
        print(f"run_all: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.list:
        plan = {
            "mode": opts.launch.name,
            "scenario": opts.scenario_name,
            "router": launcher.ctx.connect if opts.connect else f"hosted on {launcher.ctx.connect}",
            "task": vars(opts.launch.task),
            "referee": vars(opts.launch.referee),
            "robots": launcher.robots,
            "components": [
                {**c.comp.to_dict(), "label": c.label, "argv": c.argv} for c in launcher.children
            ],
            "elsewhere": [{"name": n, "robot": r} for n, r in launcher.elsewhere],
        }
        print(json.dumps(plan, indent=2))
        return 0
    try:
        launcher.open_router()
        return asyncio.run(launcher.run())
    except BusError as exc:
        print(f"run_all: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    finally:
        launcher.cleanup()


if __name__ == "__main__":
    sys.exit(main())
