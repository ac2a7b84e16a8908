#!/usr/bin/env python3
"""Launch the radic system: a zenoh router and one process per component.

``python run_all.py`` runs the default demo: hybrid mode (simulator, reactive layer, planner
and RADIC) on the office map, driving to a named place. Other modes::

    python run_all.py --mode radic-only --scenario square --set speed=0.05
    python run_all.py --mode reactive --scenario planet --set time_limit=120
    python run_all.py --mode baseline --scenario obstruct --json

The launch description is data: a mode names components from :data:`COMPONENTS`, or
``--launch FILE`` reads a TOML file of ``[[component]]`` tables (``name``, ``command``,
optional ``remaps`` and ``alive``). Commands may use these placeholders: ``{python}`` (this
interpreter), ``{bus}`` (``--connect``, ``--robot`` and the component's ``--remap`` flags),
``{scenario}``, ``{sets}`` (the ``--set`` flags), ``{rtf}``, ``{robot}``, ``{connect}``,
``{seed}`` (the scenario's seed after ``--set``).

The launcher hosts the router on ``tcp/127.0.0.1:<port>`` (or uses ``--connect``), starts each
component in its own process group, waits for every liveliness token, prints a status line
per second on stderr, issues the scenario's task (a plan in radic-only and baseline modes, a
goal in hybrid mode), and stops everything when the task ends (``done``, or the scenario's
sim-time limit), on Ctrl-C or SIGTERM, or when a component dies (exit code 3, naming it,
unless ``--restart NAME``). ``--json`` prints a one-line summary as the last line of stdout.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import importlib.util
import json
import logging
import math
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from experiments import metrics
from protocol import keys
from protocol.bus import DEFAULT_ENDPOINT, BusError, Fifo, Latest, ZenohBus
from protocol.messages import (
    Clock,
    Goal,
    Plan,
    PlannerEvent,
    Pose,
    RadicEvent,
    RadicStatus,
    Truth,
)

log = logging.getLogger("run_all")

ROOT = Path(__file__).resolve().parent
EXIT_CHILD_DIED = 3
EXIT_BAD_INPUT = 2
EXIT_MISSION_FAILED = 1
"""Exit codes: 0 the mission succeeded (``ok``), 1 it failed (time limit, points skipped,
contact, nothing done), 2 bad input, 3 a component died; 128 + n when stopped by signal n."""

MIN_MOTION_M = 0.05
"""A run whose robot travelled less than this [m] (ground truth) did nothing: not ok."""


class LaunchError(ValueError):
    """A launch description, mode or argument is wrong; nothing was started."""


@dataclass(frozen=True)
class Component:
    """One process of the launch: its ``name`` (also its liveliness name), command, remaps.

    ``alive`` says whether the launcher waits for its ``@alive/<name>/<robot>`` token.
    ``reads`` and ``writes`` list the robot key leaves (``cmd_vel``, ``radic/events``, ...) it
    uses, before remapping: documentation as data, checked by the tests for every mode.
    """

    name: str
    command: tuple[str, ...]
    remaps: dict[str, str] = field(default_factory=dict)
    alive: bool = True
    reads: tuple[str, ...] = ()
    writes: tuple[str, ...] = ()

    def keys_used(self) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """(reads, writes) after this component's remaps."""

        def remapped(leaves: tuple[str, ...]) -> tuple[str, ...]:
            return tuple(self.remaps.get(leaf, leaf) for leaf in leaves)

        return remapped(self.reads), remapped(self.writes)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (the shape of a ``[[component]]`` table)."""
        return {
            "name": self.name,
            "command": list(self.command),
            "remaps": dict(self.remaps),
            "alive": self.alive,
            "reads": list(self.reads),
            "writes": list(self.writes),
        }


_SCENARIO_ARGS = ("--scenario", "{scenario}", "{sets}")
L = keys.leaf
INTERCEPT = {L(keys.cmd_vel): L(keys.reactive_cmd_vel)}
"""The remap that puts RADIC between the reactive layer and the base (I1)."""

COMPONENTS: dict[str, Component] = {
    "sim": Component(
        "sim",
        ("{python}", "-m", "sim", *_SCENARIO_ARGS, "--rtf", "{rtf}", "{bus}"),
        reads=(L(keys.cmd_vel),),
        writes=(L(keys.encoders), L(keys.sonar), L(keys.scan), L(keys.truth), L(keys.faults)),
    ),
    "reactive": Component(
        "reactive",
        # the scenario's seed drives the wander schema, as it drives the simulator's noise
        ("{python}", "-m", "components.reactive", "--seed", "{seed}", "{bus}"),
        reads=(L(keys.sonar), L(keys.scan)),
        writes=(L(keys.cmd_vel), L(keys.faults)),
    ),
    "planner": Component(
        "planner",
        ("{python}", "-m", "components.planner", *_SCENARIO_ARGS, "{fixed}", "{bus}"),
        reads=(L(keys.goal), L(keys.pose)),
        writes=(L(keys.plan), L(keys.planner_events), L(keys.faults)),
    ),
    "radic": Component(
        "radic",
        ("{python}", "-m", "radic", *_SCENARIO_ARGS, "{bus}"),
        reads=(
            L(keys.reactive_cmd_vel),
            L(keys.encoders),
            L(keys.plan),
            L(keys.scan),
            L(keys.sonar),
        ),
        writes=(
            L(keys.cmd_vel),
            L(keys.pose),
            L(keys.radic_status),
            L(keys.radic_events),
            L(keys.compass),
            L(keys.field),
            L(keys.faults),
        ),
    ),
    "baseline": Component(
        "baseline",
        ("{python}", "-m", "components.baseline", *_SCENARIO_ARGS, "{bus}"),
        reads=(L(keys.scan), L(keys.encoders), L(keys.plan), L(keys.goal)),
        writes=(L(keys.cmd_vel), L(keys.baseline_pose), L(keys.nav_events), L(keys.faults)),
    ),
}
"""Every built-in component, its command and the robot keys it reads and writes."""

LAUNCHER_WRITES = (L(keys.goal), L(keys.plan))
"""The launcher issues the scenario's task: a goal, or a plan when no planner runs."""

MODES: dict[str, tuple[tuple[str, dict[str, str]], ...]] = {
    "hybrid": (("sim", {}), ("reactive", INTERCEPT), ("planner", {}), ("radic", {})),
    "radic-only": (("sim", {}), ("reactive", INTERCEPT), ("radic", {})),
    "reactive": (("sim", {}), ("reactive", {})),
    "baseline": (("sim", {}), ("baseline", {})),
}
"""Each mode's components and their remaps (DESIGN.md, "Launch")."""

DEFAULT_SCENARIO = {
    "hybrid": "office",
    "radic-only": "square",
    "reactive": "planet",
    "baseline": "square",
}


def mode_components(mode: str) -> list[Component]:
    """The launch description of a built-in mode."""
    if mode not in MODES:
        raise LaunchError(f"unknown mode {mode!r}; choose one of {', '.join(MODES)}")
    return [replace(COMPONENTS[name], remaps=dict(remaps)) for name, remaps in MODES[mode]]


def load_launch_file(path: Path) -> list[Component]:
    """Read a TOML launch description; raises LaunchError naming the file and the field."""
    try:
        data = tomllib.loads(path.read_text())
    except OSError as exc:
        raise LaunchError(f"{path}: cannot read: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        from sim.scenario import decode_error_at

        raise LaunchError(f"{path}: not UTF-8 text: {decode_error_at(exc)}") from None
    except tomllib.TOMLDecodeError as exc:
        raise LaunchError(f"{path}: not valid TOML: {exc}") from None
    tables = data.get("component")
    if not isinstance(tables, list) or not tables:
        raise LaunchError(f"{path}: field 'component': expected one or more [[component]] tables")
    out: list[Component] = []
    for i, tbl in enumerate(tables):
        where = f"{path}: field 'component[{i}]"
        if not isinstance(tbl, dict):
            raise LaunchError(f"{where}': expected a table")
        unknown = set(tbl) - {"name", "command", "remaps", "alive", "reads", "writes"}
        if unknown:
            raise LaunchError(f"{where}.{sorted(unknown)[0]}': unknown field")
        name = tbl.get("name")
        if not isinstance(name, str) or not name:
            raise LaunchError(f"{where}.name': expected a non-empty string")
        try:
            keys.alive(name)
        except ValueError as exc:
            raise LaunchError(f"{where}.name': {exc}") from None
        command = tbl.get("command")
        if isinstance(command, str):
            command = shlex.split(command)
        if (
            not isinstance(command, list)
            or not command
            or not all(isinstance(c, str) for c in command)
        ):
            raise LaunchError(f"{where}.command': expected a string or a list of strings")
        remaps = tbl.get("remaps", {})
        if not isinstance(remaps, dict) or not all(
            isinstance(k, str) and isinstance(v, str) for k, v in remaps.items()
        ):
            raise LaunchError(f'{where}.remaps\': expected a table of FROM = "TO" strings')
        alive = tbl.get("alive", True)
        if not isinstance(alive, bool):
            raise LaunchError(f"{where}.alive': expected true or false")
        leaves = {}
        for fld in ("reads", "writes"):
            value = tbl.get(fld, [])
            if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
                raise LaunchError(f"{where}.{fld}': expected a list of key leaves (strings)")
            leaves[fld] = tuple(value)
        out.append(Component(name, tuple(command), dict(remaps), alive, **leaves))
    names = [c.name for c in out]
    dupes = {n for n in names if names.count(n) > 1}
    if dupes:
        raise LaunchError(f"{path}: field 'component.name': duplicate name {sorted(dupes)[0]!r}")
    return out


def apply_swaps(components: list[Component], swaps: list[str]) -> list[Component]:
    """Replace components' commands from ``NAME=COMMAND`` strings."""
    by_name = {c.name: c for c in components}
    for item in swaps:
        name, sep, command = item.partition("=")
        name = name.strip()
        if not sep or not command.strip():
            raise LaunchError(f"--swap {item!r}: expected NAME='COMMAND ...'")
        if name not in by_name:
            raise LaunchError(
                f"--swap {name}: no component named {name!r} in this launch "
                f"(components: {', '.join(by_name)})"
            )
        try:
            argv = tuple(shlex.split(command))
        except ValueError as exc:
            raise LaunchError(f"--swap {name}: cannot parse the command: {exc}") from None
        by_name[name] = replace(by_name[name], command=argv)
    return [by_name[c.name] for c in components]


@dataclass(frozen=True)
class Context:
    """Values substituted into command placeholders."""

    python: str
    connect: str
    robot: str
    scenario: str
    sets: tuple[str, ...]
    rtf: float
    fixed: bool = False
    seed: int = 0


def resolve_command(comp: Component, ctx: Context) -> list[str]:
    """Expand a component's placeholders into a concrete argv."""
    bus = ["--connect", ctx.connect, "--robot", ctx.robot]
    for src, dst in comp.remaps.items():
        bus += ["--remap", f"{src}={dst}"]
    sets: list[str] = []
    for item in ctx.sets:
        sets += ["--set", item]
    # {fixed}: the planner sends the scenario's own points (its fixed-points mode) when the
    # task is a list of points rather than a goal
    lists = {"{bus}": bus, "{sets}": sets, "{fixed}": ["--fixed"] if ctx.fixed else []}
    scalars = {
        "python": ctx.python,
        "connect": ctx.connect,
        "robot": ctx.robot,
        "scenario": ctx.scenario,
        "rtf": f"{ctx.rtf:g}",
        "seed": str(ctx.seed),
    }
    argv: list[str] = []
    for part in comp.command:
        if part in lists:
            argv += lists[part]
            continue
        try:
            argv.append(part.format(**scalars))
        except (KeyError, IndexError, ValueError, AttributeError) as exc:
            raise LaunchError(
                f"component {comp.name}: bad placeholder in {part!r}: {exc}"
            ) from None
    return _absolute_script(argv)


def _absolute_script(argv: list[str]) -> list[str]:
    """Make a relative script or program path absolute against the launcher's working
    directory: children run with the repository as their working directory, and a user's
    ``--swap "reactive={python} my_layer.py {bus}"`` means the file beside the user."""
    out = list(argv)
    i = 1 if len(out) >= 2 and out[0] == sys.executable else 0
    if i < len(out) and not out[i].startswith("-"):
        path = Path(out[i])
        if not path.is_absolute() and (i == 1 or "/" in out[i]) and path.exists():
            out[i] = str(path.resolve())
    return out


def check_runnable(comp: Component, argv: list[str]) -> None:
    """Raise LaunchError if the component's program or module does not exist."""
    if len(argv) >= 3 and argv[0] == sys.executable and argv[1] == "-m":
        module = argv[2]
        try:
            spec = importlib.util.find_spec(module)
            if spec is not None and spec.submodule_search_locations is not None:
                spec = importlib.util.find_spec(f"{module}.__main__")  # a package needs one
            found = spec is not None
        except (ImportError, ValueError):
            found = False
        if not found:
            raise LaunchError(
                f"component {comp.name!r} needs module {module!r}, which does not exist "
                "(not implemented yet, or not installed)"
            )
        return
    if len(argv) >= 2 and argv[0] == sys.executable:
        script = Path(argv[1])
        if not script.is_file() and not argv[1].startswith("-"):
            raise LaunchError(f"component {comp.name!r}: script {argv[1]!r} does not exist")
        return
    if shutil.which(argv[0]) is None:
        raise LaunchError(f"component {comp.name!r}: program {argv[0]!r} not found")


# --- processes ---------------------------------------------------------------------------

_CLK_TCK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


def cpu_seconds(pid: int) -> float | None:
    """User + system CPU seconds of a live process (from /proc), or None."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            stat = f.read()
    except OSError:
        return None
    fields = stat.rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / _CLK_TCK


@dataclass
class Child:
    """A running component process."""

    comp: Component
    argv: list[str]
    proc: subprocess.Popen[bytes] | None = None
    restarts: int = 0
    ended: bool = False
    cpu_base: float = 0.0
    cpu_last: float = 0.0

    def start(self) -> None:
        """Start the process in its own process group, its stdout joined to our stderr.

        The child's environment names this launcher (``protocol.node.PARENT_ENV``), so a
        component run through ``run_node``/``serve`` dies with it, ``kill -9`` included. The
        Linux parent-death signal it arms fires when the *thread* that spawned it exits:
        call this only from the launcher's main thread (the event loop's), as ``run`` and
        ``_watch_children`` do.
        """
        from protocol.node import PARENT_ENV

        self.proc = subprocess.Popen(
            self.argv,
            cwd=ROOT,
            stdout=sys.stderr,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            env={**os.environ, PARENT_ENV: str(os.getpid())},
        )
        self.cpu_base = 0.0
        self.cpu_last = 0.0
        print(
            f"[run_all] started {self.comp.name} (pid {self.proc.pid}): {shlex.join(self.argv)}",
            file=sys.stderr,
            flush=True,
        )

    def sample_cpu(self) -> None:
        """Remember the latest CPU reading (so it survives the process's exit)."""
        if self.proc is not None:
            cpu = cpu_seconds(self.proc.pid)
            if cpu is not None:
                self.cpu_last = cpu

    def signal(self, signum: int) -> None:
        """Send ``signum`` to the process group."""
        if self.proc is not None and self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(self.proc.pid, signum)


def stop_children(children: list[Child], grace: float) -> None:
    """SIGTERM every child's group, then SIGKILL what is left after ``grace`` seconds."""
    for child in children:
        child.sample_cpu()
        child.signal(signal.SIGTERM)
    deadline = time.monotonic() + grace
    for child in children:
        if child.proc is None:
            continue
        try:
            child.proc.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            print(f"[run_all] {child.comp.name} ignored SIGTERM; killing it", file=sys.stderr)
            child.signal(signal.SIGKILL)
            child.proc.wait()
        # the group may hold grandchildren
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(child.proc.pid, signal.SIGKILL)


# --- the task and its summary ------------------------------------------------------------
# The metrics themselves are experiments.metrics (numpy only, unit-tested): one implementation
# for the --json summary and the experiments' tables.


def _samples(samples: list[tuple[float, float, float, float]]) -> np.ndarray:
    """(t, x, y, theta) pose samples as an (n, 4) array (empty: shape (0, 4))."""
    return np.asarray(samples, dtype=float).reshape(-1, 4)


def _xy(samples: list[tuple[float, float, float, float]]) -> np.ndarray:
    """The (x, y) columns of (t, x, y, theta) samples, as an (n, 2) array."""
    return _samples(samples)[:, 1:3]


@dataclass
class Progress:
    """What the launcher observes of a run (ground truth, navigator events, sim time)."""

    start: tuple[float, float] | None = None
    t_sim: float = 0.0
    t_motion: float | None = None
    t_end: float | None = None
    i_motion: int | None = None
    """Index in ``trajectory`` of the last sample before the first motion."""
    i_end: int | None = None
    """Length of ``trajectory`` when the plan's ``done`` arrived (samples after it not counted)."""
    contacts: int = 0
    plan_id: int | None = None
    points: tuple[tuple[float, float], ...] = ()
    has_goal: bool = False
    """Whether the task is a goal (a place or x, y) rather than points or nothing."""
    reached: set[int] = field(default_factory=set)
    skipped: set[int] = field(default_factory=set)
    done: bool = False
    status: RadicStatus | None = None
    rejected: list[str] = field(default_factory=list)
    """Why the run failed: a planner failure, or the navigator rejecting one of our plans."""
    ours: set[int] = field(default_factory=set)
    """Plan ids the launcher sent or the planner announced (``planned``)."""
    foreign_rejected: list[tuple[int, str]] = field(default_factory=list)
    """(plan id, reason) of rejected events for plans not (yet) known as ours: they do
    not fail the run (a malformed foreign payload has plan id -1) unless the id is
    announced later (the planner's event may arrive after the navigator's answer)."""
    ended: dict[int, str] = field(default_factory=dict)
    """Plan id -> ``superseded`` or ``cancelled`` with its reason, for our plans."""
    trajectory: list[tuple[float, float, float, float]] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)
    estimates: list[tuple[float, float, float, float]] = field(default_factory=list)
    cpu: dict[str, list[tuple[float, float]]] = field(default_factory=dict)
    epsilon: float = 0.15

    MOTION_THRESHOLD = 0.005
    """Displacement from the start [m] that counts as the first motion."""

    def on_truth(self, msg: Truth) -> None:
        """Record the ground truth; mark the first motion (where distance starts)."""
        xy = (msg.x, msg.y)
        self.trajectory.append((msg.t, msg.x, msg.y, msg.theta))
        self.contacts = max(self.contacts, msg.collisions)
        if self.start is None:
            self.start = xy
        if self.t_motion is None and math.dist(xy, self.start) >= self.MOTION_THRESHOLD:
            # motion (time and distance) counts from the last sample at rest; the start
            # sample never moves, so there is one before this
            self.i_motion = len(self.trajectory) - 2
            self.t_motion = self.trajectory[self.i_motion][0]

    @property
    def distance(self) -> float:
        """Distance travelled [m]: the truth path from the first motion to ``done``."""
        if self.i_motion is None:
            return 0.0
        return metrics.path_length(_xy(self.trajectory[self.i_motion : self.i_end]))

    def own(self, plan_id: int) -> None:
        """``plan_id`` was sent by the launcher or announced by the planner: progress
        follows it (the newest), and a rejection of it fails the run."""
        self.ours.add(plan_id)
        self._follow(plan_id)
        for pid, reason in list(self.foreign_rejected):
            if pid == plan_id:
                self.foreign_rejected.remove((pid, reason))
                self.rejected.append(reason)

    def _follow(self, plan_id: int) -> None:
        if plan_id != self.plan_id:
            self.plan_id = plan_id
            self.reached.clear()
            self.skipped.clear()

    def on_plan(self, msg: Plan) -> None:
        """A plan seen on the plan key: progress follows it (its id and points)."""
        self._follow(msg.plan_id)
        self.points = msg.points

    def on_event(self, msg: RadicEvent) -> None:
        """Track reached / skipped / done for the current plan. A rejection fails the
        run only for one of our plans (:meth:`own`); superseded and cancelled end one of
        our plans without failing (a newer plan is followed, or the run is not done)."""
        self.events.append(msg.to_dict())
        if msg.kind == "rejected":
            if msg.plan_id in self.ours:
                self.rejected.append(msg.reason)
            else:
                self.foreign_rejected.append((msg.plan_id, msg.reason))
            return
        if msg.kind in ("superseded", "cancelled"):
            if msg.plan_id in self.ours or msg.plan_id == self.plan_id:
                self.ended[msg.plan_id] = f"plan {msg.plan_id} {msg.kind}: {msg.reason}"
            return
        if self.plan_id is not None and msg.plan_id != self.plan_id:
            return
        if msg.kind == "reached" and msg.index is not None:
            self.reached.add(msg.index)
        elif msg.kind == "skipped" and msg.index is not None:
            self.skipped.add(msg.index)
        elif msg.kind == "done":
            self.done = True
            self.t_end = msg.t
            if self.i_end is None:
                self.i_end = len(self.trajectory)

    def summary(self, mode: str, cpu: dict[str, float], failed: str | None) -> dict[str, Any]:
        """The ``--json`` summary fields."""
        total = len(self.points)
        if self.status is not None and self.status.plan_id == self.plan_id:
            total = max(total, self.status.reached + self.status.skipped + self.status.remaining)
        end = self.t_end if self.t_end is not None else self.t_sim
        start = self.t_motion if self.t_motion is not None else end
        moving = [(x, y) for t, x, y, _ in self.trajectory if start <= t <= end]
        extra: dict[str, Any] = {}
        if self.points and self.start is not None:
            ideal = [self.start, *self.points]
            rms, mx = metrics.cross_track_error(moving or [self.start], ideal)
            extra["truth_reached"] = metrics.points_reached_in_order(
                moving, self.points, self.epsilon
            )
            extra["truth_epsilon_m"] = self.epsilon
            extra["cte_rms_m"] = round(rms, 4)
            extra["cte_max_m"] = round(mx, 4)
            end_error = metrics.end_point_error(_xy(self.trajectory), self.points[-1])
            extra["end_error_m"] = round(end_error, 4)
        if self.estimates and self.trajectory:
            extra["loc_error_m"] = round(self.localization_error(), 4)
        reached, done = len(self.reached), self.done
        if mode == "reactive" and self.points and "truth_reached" in extra:
            # no navigator reports progress: the ground-truth referee is all there is
            reached = extra["truth_reached"]
            done = reached == len(self.points)
        # A run is ok when nothing failed, nothing touched anything, the robot moved, and
        # every point was reached. Only a task without points or a goal (wandering) may
        # have no points to count; with a task and nothing counted, nothing was done.
        wandering = mode == "reactive" and not self.points and not self.has_goal
        ok = (
            failed is None
            and not self.rejected
            and self.contacts == 0
            and self.distance >= MIN_MOTION_M
            and (done and not self.skipped if total else wandering)
        )
        return {
            "ok": bool(ok),
            "mode": mode,
            "reached": reached,
            "skipped": len(self.skipped),
            "total": total,
            "sim_time_s": round(max(0.0, end - start), 3),
            "distance_m": round(self.distance, 3),
            "contacts": self.contacts,
            "cpu_percent": {k: round(v, 2) for k, v in cpu.items()},
            **extra,
            "failed": failed or (self.rejected[-1] if self.rejected else None) or self._ended(),
        }

    def _ended(self) -> str | None:
        """Why the followed plan stopped short (cancelled or superseded), if it did and
        the run is not done."""
        if self.done or self.plan_id is None:
            return None
        return self.ended.get(self.plan_id)

    def localization_error(self) -> float:
        """Mean distance [m] between the navigator's pose estimates and the truth at that time."""
        return metrics.localization_error(
            _samples(self.estimates)[:, :3], _samples(self.trajectory)[:, :3]
        )

    def record(self) -> dict[str, Any]:
        """Everything observed, for ``--record`` (trajectory, events, estimates, CPU series)."""
        return {
            "trajectory": self.trajectory,
            "plan": {"plan_id": self.plan_id, "points": self.points},
            "events": self.events,
            "estimates": self.estimates,
            "cpu": self.cpu,
            "t_motion": self.t_motion,
            "t_end": self.t_end,
        }


# --- the launcher ------------------------------------------------------------------------


@dataclass
class Options:
    """Resolved command-line options."""

    mode: str
    components: list[Component]
    scenario_name: str | None
    sets: tuple[str, ...]
    rtf: float
    port: int
    connect: str | None
    listen: list[str]
    restart: set[str]
    optional: set[str]
    json: bool
    robot: str
    wait_timeout: float
    grace: float
    time_limit: float | None
    record: Path | None = None


class Launcher:
    """Runs one launch: router, children, readiness, task, monitoring and shutdown."""

    def __init__(self, *, opts: Options, scenario: Any) -> None:
        """``opts`` from the command line; ``scenario`` the loaded scenario, or None."""
        self.opts = opts
        self.scenario = scenario
        endpoint = opts.connect or f"tcp/127.0.0.1:{opts.port}"
        self.ctx = Context(
            python=sys.executable,
            connect=endpoint,
            robot=opts.robot,
            scenario=opts.scenario_name or "",
            sets=opts.sets,
            rtf=opts.rtf,
            fixed=scenario is not None
            and scenario.task.goal is None
            and bool(scenario.task.points),
            seed=scenario.seed if scenario is not None else 0,
        )
        self.children = [Child(c, resolve_command(c, self.ctx)) for c in opts.components]
        self.progress = Progress()
        if scenario is not None:
            self.progress.epsilon = float(scenario.task.epsilon)
            if opts.mode == "baseline":
                # The referee judges each navigator by its own notion of "reached": the
                # CARMEN-style one counts a goal within goal_size (0.4 m), not the task's
                # epsilon, so with the task's 0.15 m it would never pass a point.
                from components.baseline.navigator import NavigatorConfig

                self.progress.epsilon = max(self.progress.epsilon, NavigatorConfig().goal_size)
            # the task's points until a plan says otherwise (reactive mode never gets a plan)
            self.progress.points = tuple(scenario.task.points or ())
            self.progress.has_goal = scenario.task.goal is not None
        self.stop_reason: str | None = None
        self.failed: str | None = None
        self.router: Any = None
        self.bus: ZenohBus | None = None
        self.t_ready_sim: float | None = None
        self.done_event = asyncio.Event()

    def check(self) -> None:
        """Fail before starting anything if a component cannot run."""
        for child in self.children:
            check_runnable(child.comp, child.argv)

    def open_router(self) -> None:
        """Host the zenoh router in this process, unless ``--connect`` names one."""
        if self.opts.connect:
            return
        from protocol.router import open_router

        listen = [self.ctx.connect, *self.opts.listen]
        self.router = open_router(listen)

    async def run(self) -> int:
        """Run until the task ends, a signal arrives or a child dies; returns the exit code."""
        loop = asyncio.get_running_loop()
        stop = asyncio.Event()

        def on_signal(signum: int) -> None:
            self.stop_reason = signal.Signals(signum).name
            stop.set()

        for signum in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(signum, on_signal, signum)
        self.bus = ZenohBus.open("launcher", self.opts.robot, connect=[self.ctx.connect])
        subs = self._subscribe()
        for child in self.children:
            child.start()
        watchers = [
            asyncio.create_task(self._watch_children(stop)),
            asyncio.create_task(self._consume(subs)),
        ]
        try:
            ready = asyncio.create_task(self._wait_ready())
            stopper = asyncio.create_task(stop.wait())
            await asyncio.wait({ready, stopper}, return_when=asyncio.FIRST_COMPLETED)
            if not ready.done():
                ready.cancel()
            elif ready.exception() is not None:
                self.failed = self.failed or str(ready.exception())
                print(f"[run_all] {ready.exception()}", file=sys.stderr)
                stop.set()
            if not stop.is_set():
                for child in self.children:
                    child.sample_cpu()
                    child.cpu_base = child.cpu_last
                self.t_ready_sim = self.progress.t_sim
                self._issue_task()
                await self._monitor(stop)
            stopper.cancel()
        finally:
            for w in watchers:
                w.cancel()
            stop_children(self.children, self.opts.grace)
        summary = self.progress.summary(self.opts.mode, self._cpu_percent(), self.failed)
        if self.opts.record is not None:
            self._write_record(summary)
        if self.bus is not None:
            await self.bus.aclose()
        if self.router is not None:
            self.router.close()
        if self.opts.json:
            print(json.dumps(summary), flush=True)
        else:
            print(f"[run_all] summary: {json.dumps(summary)}", file=sys.stderr)
        if self.failed:
            return EXIT_CHILD_DIED
        if self.stop_reason in ("SIGINT", "SIGTERM"):
            return 128 + int(getattr(signal, self.stop_reason))
        return 0 if summary["ok"] else EXIT_MISSION_FAILED

    def _write_record(self, summary: dict[str, Any]) -> None:
        data = {
            "mode": self.opts.mode,
            "scenario": self.opts.scenario_name,
            "sets": list(self.opts.sets),
            "rtf": self.opts.rtf,
            "t_ready": self.t_ready_sim,
            "summary": summary,
            **self.progress.record(),
        }
        path = self.opts.record
        assert path is not None
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(path.suffix + ".tmp")
            tmp.write_text(json.dumps(data))
            tmp.replace(path)
        except (OSError, ValueError) as exc:
            print(f"[run_all] cannot write --record {path}: {exc}", file=sys.stderr)

    def _subscribe(self) -> dict[str, Any]:
        assert self.bus is not None
        robot = self.opts.robot
        event_key = (
            keys.nav_events(robot) if self.opts.mode == "baseline" else keys.radic_events(robot)
        )
        return {
            "clock": self.bus.subscribe(keys.clock(), Clock, Latest()),
            "truth": self.bus.subscribe(keys.truth(robot), Truth, Fifo()),
            "events": self.bus.subscribe(event_key, RadicEvent, Fifo()),
            "status": self.bus.subscribe(keys.radic_status(robot), RadicStatus, Latest()),
            "plan": self.bus.subscribe(keys.plan(robot), Plan, Fifo()),
            "estimate": self.bus.subscribe(keys.baseline_pose(robot), Pose, Fifo()),
            "planner": self.bus.subscribe(keys.planner_events(robot), PlannerEvent, Fifo()),
        }

    async def _consume(self, subs: dict[str, Any]) -> None:
        prog = self.progress

        async def pump(name: str) -> None:
            async for msg in subs[name]:
                if name == "clock":
                    prog.t_sim = msg.t
                elif name == "truth":
                    prog.on_truth(msg)
                elif name == "events":
                    prog.on_event(msg)
                    if prog.done:
                        self.done_event.set()
                elif name == "status":
                    prog.status = msg
                elif name == "planner":
                    prog.events.append(msg.to_dict())
                    if msg.kind == "planned" and msg.plan_id is not None:
                        prog.own(msg.plan_id)
                    if msg.kind == "failed":
                        prog.rejected.append(f"planner: {msg.reason}")
                        self.done_event.set()
                elif name == "estimate":
                    prog.estimates.append((msg.t, msg.x, msg.y, msg.theta))
                elif name == "plan":
                    prog.on_plan(msg)

        await asyncio.gather(*(pump(n) for n in subs))

    async def _wait_ready(self) -> None:
        assert self.bus is not None
        want = [(c.comp.name, self.opts.robot) for c in self.children if c.comp.alive]
        await self.bus.wait_alive(want, timeout=self.opts.wait_timeout)
        names = ", ".join(c.comp.name for c in self.children)
        print(f"[run_all] alive: {names}", file=sys.stderr, flush=True)

    def _issue_task(self) -> None:
        """Hand the scenario's task to the system, as a user or a sequencer would."""
        if self.scenario is None or self.bus is None:
            return
        task = self.scenario.task
        robot = self.opts.robot
        names = {c.comp.name for c in self.children}
        t = self.progress.t_sim
        if "planner" in names:
            if task.goal is None:
                return  # the planner sends the scenario's points itself ({fixed})
            goal = task.goal
            msg = (
                Goal(t=t, place=goal) if isinstance(goal, str) else Goal(t=t, x=goal[0], y=goal[1])
            )
            self.bus.publish(keys.goal(robot), msg)
            print(f"[run_all] goal sent: {goal}", file=sys.stderr, flush=True)
        elif ("radic" in names or "baseline" in names) and task.points:
            plan = Plan(t=t, plan_id=1, points=task.points, speed=task.speed)
            self.progress.own(plan.plan_id)
            self.bus.publish(keys.plan(robot), plan)
            print(
                f"[run_all] plan sent: {len(task.points)} points at {task.speed} m/s",
                file=sys.stderr,
                flush=True,
            )

    def _time_limit(self) -> float | None:
        if self.opts.time_limit is not None:
            return self.opts.time_limit
        if self.scenario is not None:
            return float(self.scenario.task.time_limit)
        return None

    async def _monitor(self, stop: asyncio.Event) -> None:
        limit = self._time_limit()
        start = self.t_ready_sim or 0.0
        wall0, sim0 = time.monotonic(), self.progress.t_sim
        wake = {asyncio.ensure_future(stop.wait()), asyncio.ensure_future(self.done_event.wait())}
        try:
            while not stop.is_set():
                # one status line per wall second, or at once when the task ends
                await asyncio.wait(wake, timeout=1.0, return_when=asyncio.FIRST_COMPLETED)
                if not self._tick(limit, start, wall0, sim0):
                    break
                wall0, sim0 = time.monotonic(), self.progress.t_sim
        finally:
            for w in wake:
                w.cancel()

    def _tick(self, limit: float | None, start: float, wall0: float, sim0: float) -> bool:
        """Sample CPU and print the status line; False once the run should end."""
        for child in self.children:
            child.sample_cpu()
            self.progress.cpu.setdefault(child.comp.name, []).append(
                (self.progress.t_sim, child.cpu_last - child.cpu_base)
            )
        wall1, sim1 = time.monotonic(), self.progress.t_sim
        self._status_line((sim1 - sim0) / (wall1 - wall0) if wall1 > wall0 else 0.0)
        if self.progress.done:
            self.stop_reason = "done"
            return False
        if self.progress.rejected:
            self.stop_reason = "task failed"
            print(f"[run_all] task failed: {self.progress.rejected[-1]}", file=sys.stderr)
            return False
        if limit is not None and self.progress.t_sim - start >= limit:
            self.stop_reason = "time limit"
            print(f"[run_all] sim-time limit of {limit:g} s reached", file=sys.stderr)
            return False
        return True

    def _status_line(self, rtf: float) -> None:
        assert self.bus is not None
        alive = sorted(c for c, r in self.bus.alive() if r == self.opts.robot)
        prog = self.progress
        task = ""
        if prog.points:
            task = f"  points {len(prog.reached)}/{len(prog.points)}"
            if prog.skipped:
                task += f" (skipped {len(prog.skipped)})"
        print(
            f"[run_all] t={prog.t_sim:8.2f} s  rtf={rtf:5.1f}  alive: {' '.join(alive) or '-'}"
            f"{task}  dist={prog.distance:.2f} m  contacts={prog.contacts}",
            file=sys.stderr,
            flush=True,
        )

    async def _watch_children(self, stop: asyncio.Event) -> None:
        while not stop.is_set():
            for child in self.children:
                proc = child.proc
                if proc is None or child.ended or proc.poll() is None:
                    continue
                code = proc.returncode
                name = child.comp.name
                if name in self.opts.optional:
                    child.ended = True
                    print(
                        f"[run_all] optional component {name!r} exited with code {code}; "
                        "carrying on",
                        file=sys.stderr,
                        flush=True,
                    )
                    continue
                if name in self.opts.restart and child.restarts < 10:
                    child.restarts += 1
                    print(
                        f"[run_all] {name} exited with code {code}; restarting ({child.restarts})",
                        file=sys.stderr,
                        flush=True,
                    )
                    child.start()
                    continue
                self.failed = f"component {name!r} exited unexpectedly with code {code}"
                print(f"[run_all] {self.failed}", file=sys.stderr, flush=True)
                self.stop_reason = "child died"
                stop.set()
                return
            await asyncio.sleep(0.1)

    def _cpu_percent(self) -> dict[str, float]:
        start = self.t_ready_sim
        sim = self.progress.t_sim - start if start is not None else 0.0
        out: dict[str, float] = {}
        for child in self.children:
            used = child.cpu_last - child.cpu_base
            # CPU s per sim s x 100 (the counters only grow; max() is a guard, not a clamp)
            out[child.comp.name] = metrics.cpu_percent(max(0.0, used), sim) if sim > 0 else 0.0
        return out


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    """The command line."""
    p = argparse.ArgumentParser(
        prog="run_all.py",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="Modes: "
        + ", ".join(f"{m} ({' + '.join(n for n, _ in c)})" for m, c in MODES.items()),
    )
    p.add_argument(
        "--mode",
        default="hybrid",
        choices=list(MODES),
        help="which components to run (default: %(default)s)",
    )
    p.add_argument(
        "--scenario",
        help="scenario name (sim/scenarios) or TOML file "
        "(default per mode: " + ", ".join(f"{k}: {v}" for k, v in DEFAULT_SCENARIO.items()) + ")",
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
        help="restart component NAME if it dies (repeatable)",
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
    p.add_argument("--robot", default=keys.DEFAULT_ROBOT, help="robot id (default: %(default)s)")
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
        help="write the run (truth trajectory, events, CPU series, summary) as JSON",
    )
    p.add_argument("--list", action="store_true", help="print the resolved launch plan and exit")
    p.add_argument(
        "--json",
        action="store_true",
        help="print a one-line JSON summary as the last line of stdout",
    )
    return p.parse_args(argv)


def resolve(args: argparse.Namespace) -> tuple[Options, Any]:
    """Turn arguments into options and the loaded scenario; raises LaunchError."""
    if args.rtf <= 0 or not math.isfinite(args.rtf):
        raise LaunchError(f"--rtf must be a positive number, got {args.rtf}")
    if args.time_limit is not None and not (args.time_limit > 0 and math.isfinite(args.time_limit)):
        raise LaunchError(f"--time-limit must be a positive number, got {args.time_limit}")
    for flag in ("wait_timeout", "grace"):
        value = getattr(args, flag)
        if not (math.isfinite(value) and value > 0):
            raise LaunchError(
                f"--{flag.replace('_', '-')} must be a positive number of seconds, got {value}"
            )
    if not 0 < args.port < 65536:
        raise LaunchError(f"--port must be in 1..65535, got {args.port}")
    try:
        keys.cmd_vel(args.robot)
    except ValueError as exc:
        raise LaunchError(f"--robot: {exc}") from None
    if args.record is not None and (args.record.is_dir() or args.record.name in ("", ".", "..")):
        raise LaunchError(f"--record {args.record}: expected a file name, got a directory")
    if args.launch is not None:
        components = load_launch_file(args.launch)
        mode = "custom"
        scenario_name = args.scenario
    else:
        components = mode_components(args.mode)
        mode = args.mode
        scenario_name = args.scenario or DEFAULT_SCENARIO[args.mode]
    components = apply_swaps(components, args.swap)
    names = {c.name for c in components}
    for flag, given in (("--restart", args.restart), ("--optional", args.optional)):
        for name in given:
            if name not in names:
                raise LaunchError(f"{flag} {name}: no component named {name!r} in this launch")
    scenario = None
    if scenario_name:
        from sim.scenario import ScenarioError, load_scenario, parse_set_args

        try:
            overrides = parse_set_args(args.sets)
            scenario = load_scenario(scenario_name, overrides)
        except ScenarioError as exc:
            raise LaunchError(str(exc)) from None
    elif args.sets:
        raise LaunchError("--set needs a scenario (--scenario NAME)")
    opts = Options(
        mode=mode,
        components=components,
        scenario_name=scenario_name,
        sets=tuple(args.sets),
        rtf=args.rtf,
        port=args.port,
        connect=args.connect,
        listen=list(args.listen),
        restart=set(args.restart),
        optional=set(args.optional),
        json=args.json,
        robot=args.robot,
        wait_timeout=args.wait_timeout,
        grace=args.grace,
        time_limit=args.time_limit,
        record=args.record,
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
            "mode": opts.mode,
            "scenario": opts.scenario_name,
            "router": launcher.ctx.connect if opts.connect else f"hosted on {launcher.ctx.connect}",
            "components": [{**c.comp.to_dict(), "argv": c.argv} for c in launcher.children],
        }
        print(json.dumps(plan, indent=2))
        return 0
    try:
        launcher.open_router()
    except BusError as exc:
        print(f"run_all: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        return asyncio.run(launcher.run())
    except BusError as exc:
        print(f"run_all: error: {exc}", file=sys.stderr)
        if launcher.router is not None:
            launcher.router.close()
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
