"""A deliberative component that takes discrete steps (Fig. 3-B): ``python -m
components.sequencer --script FILE`` or ``--stdin``.

It reads steps in the sequencer language (:mod:`components.sequencer.script`: ``goto``,
``face``, ``wait``, ``seek field``) from a script file, or from stdin one line at a time
as a person would direct the robot in the paper's §5.4 task, and sends them to RADIC on
``robot/<id>/sequencer/steps`` (``Steps``): a script as one message, each stdin line as
its own message appended behind those before. It waits for RADIC's liveliness token
(``--radic``, the component name) first, so that nothing is sent before RADIC listens.
It follows ``robot/<id>/radic/events`` and prints, on stdout, each step's completion
with its sim time; it stamps its messages with the newest ``sim/clock``.

It exits once every message it sent has ended (with stdin: after end of input): 0 when
every step was reached, 1 when one was skipped or a message was rejected, superseded or
cancelled, or RADIC did not come alive within ``--wait-timeout``; 2 for a bad command
line or script (the error names the file, the line and the field). ``--stay`` keeps it
running after that, for a launcher that ends the run itself. A wrong stdin line is
reported (``<stdin>:LINE``) and skipped; the rest goes on.
"""

from __future__ import annotations

import argparse
import logging
import queue
import sys
import threading
from pathlib import Path
from typing import Any

from components.sequencer.core import Follower
from components.sequencer.script import Line, ScriptError, parse_line, parse_script
from protocol import keys
from protocol.bus import Bus, Fifo, Latest
from protocol.messages import Clock, RadicEvent, Steps
from protocol.node import Input, NodeSpec, Out, Output, Timer, add_bus_args, serve

log = logging.getLogger("components.sequencer")

NAME = "sequencer"
"""The liveliness name."""
POLL_S = 0.05
"""[wall s] how often the process looks for new stdin lines and for the end."""


class SequencerProcess:
    """The component's logic: each ``on_*`` returns what to publish (printing progress)."""

    def __init__(
        self,
        *,
        robot: str,
        script: list[Line] | None,
        places: dict[str, tuple[float, float]] | None,
        radic: str = "radic",
        wait_timeout: float = 30.0,
        stay: bool = False,
        out: Any = None,
    ) -> None:
        """``robot`` id; the ``script``'s steps, or None to read stdin; the scenario's
        ``places`` (x, y [m]) or None; the ``radic`` component's liveliness name, waited
        for at most ``wait_timeout`` wall seconds; ``stay`` after the end; ``out``: where
        progress lines go (stdout)."""
        self.robot = robot
        self.script = script
        self.places = places
        self.radic = radic
        self.wait_timeout = wait_timeout
        self.stay = stay
        self.out = out if out is not None else sys.stdout
        self.follower = Follower()
        self.k_steps = keys.sequencer_steps(robot)
        self.t = 0.0  # the newest sim time seen [s]
        self.ready = False  # RADIC alive: steps may go out
        self.fatal: str | None = None
        self.lines: queue.Queue[tuple[int, str] | None] = queue.Queue()
        self.eof = False  # everything there is to send has been sent
        self.bad_lines = 0
        self._said_end = False

    def say(self, text: str) -> None:
        """Print one progress line."""
        print(text, file=self.out, flush=True)

    def on_clock(self, msg: Clock) -> Out:
        """The newest sim time, to stamp our messages with."""
        self.t = max(self.t, msg.t)
        return []

    def on_event(self, msg: RadicEvent) -> Out:
        """RADIC's report: print what it says about our steps."""
        for text in self.follower.on_event(msg):
            self.say(text)
        if self.follower.finished and self.eof:
            self._summary()
        return []

    def _summary(self) -> None:
        f = self.follower
        if not self._said_end:
            self._said_end = True
            verdict = "all done" if not f.failures else f"not all done: {f.failures[0]}"
            self.say(f"{f.steps_reached} of {f.steps_total} steps reached; {verdict}")

    async def start(self, bus: Bus) -> Out:
        """Wait for RADIC, then send the script (or start reading stdin)."""
        try:
            await bus.wait_alive([(self.radic, self.robot)], timeout=self.wait_timeout)
        except TimeoutError:
            self.fatal = f"{self.radic} not alive after {self.wait_timeout:g} s: nothing sent"
            self.say(self.fatal)
            return []
        self.ready = True
        if self.script is None:
            threading.Thread(target=self._read_stdin, name="stdin", daemon=True).start()
            self.say("reading steps from stdin, one per line (end with Ctrl-D)")
            return []
        msg = self.follower.send(self.script, t=self.t, append=False)
        self.eof = True
        self.say(f"sent steps {msg.plan_id}: {len(msg.steps)} steps")
        return [(self.k_steps, msg)]

    def _read_stdin(self) -> None:
        """Thread: stdin lines into the queue (None at the end)."""
        for i, text in enumerate(sys.stdin, start=1):
            self.lines.put((i, text))
        self.lines.put(None)

    def poll(self, now: float) -> tuple[Out, float | None]:
        """Timer (wall clock: reading a person's input is not control logic): send the
        stdin lines that came in; finish when everything sent has ended."""
        out: Out = []
        while True:
            try:
                item = self.lines.get_nowait()
            except queue.Empty:
                break
            if item is None:
                self.eof = True
                if not self.follower.sent:
                    self.say("end of input: no steps were sent")
                else:  # tell a referee the sequence is complete
                    out.append((self.k_steps, self.follower.send([], t=self.t, append=True)))
                continue
            out += self._stdin_line(*item)
        if self.fatal is not None and not self.stay:
            return out, None
        if self.eof and (self.follower.finished or not self.follower.sent):
            if self.follower.finished:
                self._summary()
            if not self.stay:
                return out, None
        return out, now + POLL_S

    def _stdin_line(self, number: int, text: str) -> Out:
        try:
            line = parse_line(text, number, "<stdin>", self.places)
        except ScriptError as exc:
            self.bad_lines += 1
            self.say(f"error: {exc} (line skipped)")
            return []
        if line is None:
            return []
        msg = self.follower.send([line], t=self.t, append=True, more=True)
        self.say(f"sent steps {msg.plan_id}: {line.text}")
        return [(self.k_steps, msg)]

    def exit_code(self) -> int:
        """0: every step reached; 1: not (or nothing could be sent)."""
        f = self.follower
        if self.fatal is not None or f.failures or not f.finished:
            return 1
        return 0


def build_parser() -> argparse.ArgumentParser:
    """The component's CLI."""
    p = argparse.ArgumentParser(
        prog="python -m components.sequencer",
        description="A discrete action sequencer (Kramer & Scheutz, Fig. 3-B): sends goto, "
        "face, wait and seek steps to RADIC and prints each step's completion.",
        epilog="Script lines: 'goto PLACE' | 'goto X Y' [m], 'face HEADING' [rad] | "
        "'face PLACE' | 'face X Y', 'wait SECONDS' [s], 'seek field [S]'; '#' comments.",
    )
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--script", type=Path, metavar="FILE", help="read the steps from FILE")
    src.add_argument(
        "--stdin", action="store_true", help="read steps from stdin, one per line, as typed"
    )
    p.add_argument(
        "--scenario",
        help="scenario name or TOML path: its places are checked and sent as coordinates "
        "(without it, place names go to RADIC as they are)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="scenario override, repeatable",
    )
    p.add_argument(
        "--radic",
        default="radic",
        metavar="NAME",
        help="RADIC's component (liveliness) name to wait for (default: %(default)s)",
    )
    p.add_argument(
        "--wait-timeout",
        type=float,
        default=30.0,
        metavar="S",
        help="wall seconds to wait for RADIC (default: %(default)s)",
    )
    p.add_argument(
        "--stay",
        action="store_true",
        help="keep running after every step has ended (a launcher ends the run)",
    )
    add_bus_args(p)
    return p


def process_from_args(args: argparse.Namespace, out: Any = None) -> SequencerProcess:
    """The process the command line describes; raises ScriptError or ValueError."""
    if not args.wait_timeout > 0:
        raise ValueError(f"--wait-timeout must be > 0 s, got {args.wait_timeout}")
    places = None
    if args.scenario:
        from sim.scenario import load_scenario, parse_set_args

        places = dict(load_scenario(args.scenario, parse_set_args(args.set)).world.places)
    elif args.set:
        raise ValueError("--set needs --scenario")
    script = None
    if args.script is not None:
        try:
            text = args.script.read_text(encoding="utf-8")
        except OSError as exc:
            raise ValueError(f"{args.script}: cannot read: {exc.strerror}") from None
        except UnicodeDecodeError:
            raise ValueError(f"{args.script}: not UTF-8 text") from None
        script = parse_script(text, str(args.script), places)
    return SequencerProcess(
        robot=args.robot,
        script=script,
        places=places,
        radic=args.radic,
        wait_timeout=args.wait_timeout,
        stay=args.stay,
        out=out,
    )


def node_spec(proc: SequencerProcess) -> NodeSpec:
    """The component as data: it reads RADIC's events and the clock, writes steps."""
    r = proc.robot
    return NodeSpec(
        name=NAME,
        robot=r,
        inputs=[
            Input(keys.radic_events(r), RadicEvent, proc.on_event, Fifo()),
            Input(keys.clock(), Clock, proc.on_clock, Latest()),
        ],
        outputs=[Output(proc.k_steps, Steps)],
        timers=[Timer(proc.poll)],
        start=proc.start,
    )


def spec_from_args(args: argparse.Namespace) -> NodeSpec:
    """The node spec the command line describes; ScriptError or ValueError names the
    problem."""
    return node_spec(process_from_args(args))


def cli(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m components.sequencer``."""
    args = build_parser().parse_args(argv)
    try:
        proc = process_from_args(args)
    except ValueError as exc:  # ScriptError and ScenarioError included
        print(f"sequencer: error: {exc}", file=sys.stderr)
        return 2
    code = serve(node_spec(proc), args)
    if code:
        return code
    return proc.exit_code()


if __name__ == "__main__":
    sys.exit(cli())
