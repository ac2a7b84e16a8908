"""One run: host the router, start the children, wait for their liveliness, issue the task
over the wire, referee the run, stop everything, and return an honest exit code.

What runs, how the task is handed over and what the referee watches all come from the
launch description (:mod:`launcher.description`): nothing here knows a component by name.
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
import shutil
import signal
import sys
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from experiments import metrics
from launcher.description import Context, Launch, LaunchError, check_runnable, resolve_command
from launcher.referee import Progress
from launcher.supervise import Child, RunLog, Supervisor, make_run_folder, say
from protocol import keys
from protocol.bus import Fifo, Latest, RateLimitedLog, Subscription, ZenohBus
from protocol.durable import CHECKPOINT_ENV
from protocol.messages import (
    Clock,
    Goal,
    Message,
    Plan,
    PlannerEvent,
    Pose,
    RadicEvent,
    RadicStatus,
    Steps,
    Truth,
)

log = logging.getLogger("run_all")

EXIT_MISSION_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_CHILD_DIED = 3
ELSEWHERE_GRACE = 10.0
"""Wall seconds a component run elsewhere (``--only``) may be missing before the run ends
as if one of its own components had died."""
"""Exit codes: 0 the mission succeeded (``ok``), 1 it failed (time limit, points skipped,
contact, nothing done), 2 bad input, 3 a component died; 128 + n when stopped by signal n."""


@dataclass
class Options:
    """Resolved command-line options."""

    launch: Launch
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
    checkpoint_dir: Path | None = None
    secure: bool = False
    only: tuple[str, ...] | None = None
    """``--only``: the components this launcher starts (None: all); the others run
    elsewhere, and the launcher waits for their liveliness all the same."""
    picture: Path | None = None
    """Where the run's picture goes (``--record FILE``: FILE.png); None: the run folder's
    ``run.png`` for a run without ``--json`` (the demo), else no picture."""
    script: Path | None = None
    """``--script FILE``: what the ``{script}`` placeholder stands for (a sequencer's steps)."""
    no_picture: bool = False
    """``--no-picture``: draw no picture at all (batches that draw their own figures)."""


def robot_task(scenario: Any, robot: str | None) -> Any:
    """The task of ``robot`` in ``scenario`` (its own goal or points, if it has them), or
    the scenario's task when ``robot`` is None or not one of the scenario's robots."""
    if robot is not None and any(r.id == robot for r in scenario.robots):
        return scenario.task_for(robot)
    return scenario.task


def task_message(
    launch: Launch, scenario: Any, t: float, robot: str | None = None
) -> tuple[str, Message] | None:
    """What the launcher publishes to hand over ``robot``'s task (the scenario's, or the
    robot's own in a fleet), as (key leaf, message), or None: a goal task (place or x, y)
    or a points task, in the form the launch description asks for (``goal`` or ``plan``
    key). LaunchError if it cannot."""
    if scenario is None:
        return None
    task = robot_task(scenario, robot)
    if task.goal is not None:
        form = launch.task.goal
        if form == "goal":
            goal = task.goal
            if isinstance(goal, str):
                return keys.leaf(keys.goal), Goal(t=t, place=goal, speed=task.speed)
            return keys.leaf(keys.goal), Goal(t=t, x=goal[0], y=goal[1], speed=task.speed)
        if form == "plan":
            point = goal_point(scenario, robot)
            return keys.leaf(keys.plan), Plan(t=t, plan_id=1, points=(point,), speed=task.speed)
        return None
    if task.points:
        form = launch.task.points
        if form == "goal":
            return keys.leaf(keys.goal), Goal(t=t, points=tuple(task.points), speed=task.speed)
        if form == "plan":
            plan = Plan(t=t, plan_id=1, points=tuple(task.points), speed=task.speed)
            return keys.leaf(keys.plan), plan
    return None


def goal_point(scenario: Any, robot: str | None = None) -> tuple[float, float]:
    """The map-frame point [m] of ``robot``'s goal (a place's coordinates, or x, y)."""
    goal = robot_task(scenario, robot).goal
    if isinstance(goal, str):
        places = scenario.world.places
        if goal not in places:
            raise LaunchError(
                f"scenario {scenario.path}: field 'task.goal': no place {goal!r} in "
                f"world.places ({', '.join(sorted(places)) or 'none'})"
            )
        x, y = places[goal]
        return (float(x), float(y))
    return (float(goal[0]), float(goal[1]))


class Launcher:
    """Runs one launch: router, children, readiness, task, monitoring and shutdown."""

    def __init__(self, *, opts: Options, scenario: Any) -> None:
        """``opts`` from the command line; ``scenario`` the loaded scenario, or None."""
        self.opts = opts
        self.launch = opts.launch
        self.scenario = scenario
        endpoint = opts.connect or f"tcp/127.0.0.1:{opts.port}"
        self.ctx = Context(
            python=sys.executable,
            connect=endpoint,
            robot=opts.robot,
            scenario=opts.scenario_name or "",
            sets=opts.sets,
            rtf=opts.rtf,
            seed=scenario.seed if scenario is not None else 0,
            script=str(opts.script) if opts.script is not None else "",
        )
        self.robots = self._robot_ids()
        self.fleet = len(self.robots) > 1
        self.children: list[Child] = []
        self.elsewhere: list[tuple[str, str]] = []
        """(component, robot) of the launch's components that ``--only`` leaves to
        another launcher: their liveliness is awaited, nothing else."""
        only = set(opts.only) if opts.only is not None else None
        names = {c.name for c in self.launch.components}
        unknown = sorted((only or set()) - names)
        if unknown:
            raise LaunchError(
                f"--only {unknown[0]}: no component named {unknown[0]!r} in this launch "
                f"(components: {', '.join(c.name for c in self.launch.components)})"
            )
        for comp in self.launch.components:
            per_robot = self.fleet and comp.scope == "robot"
            for rid in self.robots if per_robot else self.robots[:1]:
                if only is not None and comp.name not in only:
                    if comp.alive:
                        self.elsewhere.append((comp.name, rid))
                    continue
                ctx = replace(self.ctx, robot=rid)
                argv = resolve_command(comp, ctx)
                self.children.append(Child(comp, argv, robot=rid if per_robot else None))
        self.supervisor = Supervisor(self.children, set(opts.restart), set(opts.optional))
        self.referees = {rid: self._referee(rid) for rid in self.robots}
        """One referee per robot; the first robot's is :attr:`progress`."""
        self.progress = self.referees[self.robots[0]]
        self.stop_reason: str | None = None
        self.failed: str | None = None
        self.router: Any = None
        self.secure: Any = None
        self.bus: ZenohBus | None = None
        self.t_ready_sim: float | None = None
        self.wall_ready: float | None = None
        self.wall_end: float | None = None
        """Wall-clock [s, monotonic] when everything was alive and when the run ended: the
        real-time factor achieved is sim time over wall time between the two."""
        self.done_event = asyncio.Event()
        self.run_dir: Path | None = None
        self._warn = RateLimitedLog(log)
        # fail now, before anything starts, if the task cannot be handed over
        for rid in self.robots:
            task_message(self.launch, scenario, 0.0, rid)
        if self.fleet and opts.secure:
            raise LaunchError("--secure runs one robot: its ACL names one robot's keys")

    def _robot_ids(self) -> list[str]:
        """The robots of the run: the scenario's when it has several (a fleet, perhaps
        made by ``--robots N``), else the one of ``--robot``."""
        if self.scenario is not None and len(self.scenario.robots) > 1:
            return [r.id for r in self.scenario.robots]
        return [self.opts.robot]

    def _referee(self, robot: str) -> Progress:
        spec = self.launch.referee
        prog = Progress(by_truth=spec.judge == "truth", wander=spec.wander)
        if self.scenario is not None:
            task = robot_task(self.scenario, robot)
            # each navigator is judged by its own notion of "reached" (the launch says it)
            prog.epsilon = max(float(task.epsilon), spec.epsilon_m or 0.0)
            prog.has_goal = task.goal is not None
            # the task's points until a plan says otherwise; a goal is one point
            if task.goal is not None:
                prog.points = (goal_point(self.scenario, robot),)
            else:
                prog.points = tuple(task.points or ())
            prog.use_field(self.scenario)  # a seek step's point found is judged against it
        return prog

    @property
    def done(self) -> bool:
        """Every robot's task is done."""
        return all(p.done for p in self.referees.values())

    @property
    def rejected(self) -> list[str]:
        """Why the run failed, over every robot (a planner failure, a rejected plan)."""
        if not self.fleet:
            return self.progress.rejected
        return [f"{rid}: {r}" for rid, p in self.referees.items() for r in p.rejected]

    def check(self) -> None:
        """Fail before starting anything if a component cannot run."""
        for child in self.children:
            check_runnable(child.comp, child.argv)

    def open_router(self) -> None:
        """Host the zenoh router in this process, unless ``--connect`` names one; make the
        run's directory (checkpoints, credentials) and give each child its environment."""
        self.run_dir = Path(tempfile.mkdtemp(prefix="radic-run-"))
        self._open_run_folder()
        ckpt = self.opts.checkpoint_dir or self.run_dir / "checkpoints"
        ckpt.mkdir(parents=True, exist_ok=True)
        for child in self.children:
            child.env = {CHECKPOINT_ENV: str(ckpt)}
        if self.opts.secure:
            from protocol.secure import SecureRun

            comps = [c.comp for c in self.children]
            cmd_vel = keys.leaf(keys.cmd_vel)
            self.secure = SecureRun.create(
                self.run_dir,
                self.opts.robot,
                [c.name for c in comps],
                drivers=[c.name for c in comps if c.drives()],
                # who executes cmd_vel: it receives puts on the exact key only
                actuators=[c.name for c in comps if cmd_vel in c.keys_used()[0]],
            )
            for child in self.children:
                child.env = {**child.env, **self.secure.env_for(child.comp.name)}
        if self.opts.connect:
            return
        from protocol.router import open_router

        listen = [self.ctx.connect, *self.opts.listen]
        self.router = open_router(listen, secure=self.secure)

    def cleanup(self) -> None:
        """Close the hosted router and remove the run's directory (checkpoints, unless
        ``--checkpoint-dir`` keeps them elsewhere, and credentials); idempotent."""
        if self.router is not None:
            self.router.close()
            self.router = None
        if self.run_dir is not None:
            shutil.rmtree(self.run_dir, ignore_errors=True)
            self.run_dir = None
        self._close_run_folder()

    def _open_bus(self) -> ZenohBus:
        creds = self.secure.launcher_credentials() if self.secure is not None else None
        return ZenohBus.open(
            "launcher", self.opts.robot, connect=[self.ctx.connect], credentials=creds
        )

    async def run(self) -> int:
        """Run until the task ends, a signal arrives or a child dies; returns the exit code."""
        loop = asyncio.get_running_loop()
        stop = asyncio.Event()

        def on_signal(signum: int) -> None:
            self.stop_reason = signal.Signals(signum).name
            stop.set()

        for signum in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(signum, on_signal, signum)
        self.bus = self._open_bus()
        subs = self._subscribe()
        self.supervisor.start_all(first=True)  # those marked start_first; the rest when alive
        watchers = [
            asyncio.create_task(self._watch_children(stop)),
            asyncio.create_task(self._consume(subs)),
            asyncio.create_task(self._observe_scene()),
        ]
        try:
            ready = asyncio.create_task(self._wait_ready())
            stopper = asyncio.create_task(stop.wait())
            await asyncio.wait({ready, stopper}, return_when=asyncio.FIRST_COMPLETED)
            if not ready.done():
                ready.cancel()
            elif ready.exception() is not None:
                self.failed = self.failed or str(ready.exception())
                say(str(ready.exception()))
                stop.set()
            if not stop.is_set():
                for child in self.children:
                    child.reset_cpu()
                self.t_ready_sim = self.progress.t_sim
                self.wall_ready = time.monotonic()
                self._issue_task()
                await self._monitor(stop)
                self.wall_end = time.monotonic()
            stopper.cancel()
        finally:
            for w in watchers:
                w.cancel()
            self.supervisor.stop_all(self.opts.grace)
        return await self._finish()

    async def _finish(self) -> int:
        summary = self.summary()
        if self.opts.record is not None:
            self._write_record(summary)
        self._finish_run_folder(summary)
        if self.bus is not None:
            await self.bus.aclose()
        self.cleanup()
        if self.opts.json:
            print(json.dumps(summary), flush=True)
        else:
            say(f"summary: {json.dumps(summary)}")
        if self.failed:
            return EXIT_CHILD_DIED
        if self.stop_reason in ("SIGINT", "SIGTERM"):
            return 128 + int(getattr(signal, self.stop_reason))
        return 0 if summary["ok"] else EXIT_MISSION_FAILED

    def summary(self) -> dict[str, Any]:
        """The ``--json`` summary: the referee's fields and ``robots``, a map from robot
        id to that robot's own summary. In a fleet the top level adds the robots' counts
        up (``sim_time_s`` is the longest), and ``ok`` needs every robot's ``ok``."""
        cpu = self._cpu_percent()
        name = self.launch.name
        if not self.fleet:
            one = self.progress.summary(name, cpu, self.failed)
            one["robots"] = {self.robots[0]: dict(one)}
            return {**one, **self._rtf()}
        per: dict[str, dict[str, Any]] = {}
        for rid, prog in self.referees.items():
            own = {c.comp.name: cpu[c.label] for c in self.children if c.robot == rid}
            per[rid] = prog.summary(name, own, self.failed)
        every = list(per.values())
        top: dict[str, Any] = {"ok": all(r["ok"] for r in every), "mode": name}
        for fld in ("reached", "moved", "skipped", "total", "contacts"):
            top[fld] = sum(int(r[fld]) for r in every)
        top["sim_time_s"] = max(float(r["sim_time_s"]) for r in every)
        top["distance_m"] = round(sum(float(r["distance_m"]) for r in every), 3)
        if all("truth_reached" in r for r in every):
            top["truth_reached"] = sum(int(r["truth_reached"]) for r in every)
        top["cpu_percent"] = {k: round(v, 2) for k, v in cpu.items()}
        top["cpu_total_percent"] = round(sum(cpu.values()), 2)
        why = next((f"{rid}: {r['failed']}" for rid, r in per.items() if r["failed"]), None)
        top["failed"] = self.failed or why
        top.update(self._rtf())
        top["robots"] = per
        return top

    def _rtf(self) -> dict[str, float]:
        """``rtf_achieved``: sim seconds per wall second from readiness to the end."""
        if self.wall_ready is None or self.wall_end is None or self.t_ready_sim is None:
            return {}
        wall = self.wall_end - self.wall_ready
        sim = self.progress.t_sim - self.t_ready_sim
        return {"rtf_achieved": round(sim / wall, 3)} if wall > 0 else {}

    def _write_record(self, summary: dict[str, Any]) -> None:
        data = {
            "mode": self.launch.name,
            "scenario": self.opts.scenario_name,
            "sets": list(self.opts.sets),
            "rtf": self.opts.rtf,
            "t_ready": self.t_ready_sim,
            "summary": summary,
            **self.progress.record(),
            **self._scene_record(),
        }
        path = self.opts.record
        assert path is not None
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(path.suffix + ".tmp")
            tmp.write_text(json.dumps(data))
            tmp.replace(path)
        except (OSError, ValueError) as exc:
            say(f"cannot write --record {path}: {exc}")

    def _subscribe(self) -> dict[tuple[str, str], Subscription[Any]]:
        """The referees' inputs, by (robot, name); the clock under robot ``""``."""
        assert self.bus is not None
        spec = self.launch.referee
        subs: dict[tuple[str, str], Subscription[Any]] = {
            ("", "clock"): self.bus.subscribe(keys.clock(), Clock, Latest()),
        }
        for robot in self.robots:
            subs[robot, "truth"] = self.bus.subscribe(keys.truth(robot), Truth, Fifo())
            key = keys.robot_key(robot, spec.events)
            subs[robot, "events"] = self.bus.subscribe(key, RadicEvent, Fifo())
            subs[robot, "plan"] = self.bus.subscribe(keys.plan(robot), Plan, Fifo())
            key = keys.planner_events(robot)
            subs[robot, "planner"] = self.bus.subscribe(key, PlannerEvent, Fifo())
            key = keys.sequencer_steps(robot)
            subs[robot, "steps"] = self.bus.subscribe(key, Steps, Fifo())
            if spec.status:
                key = keys.robot_key(robot, spec.status)
                subs[robot, "status"] = self.bus.subscribe(key, RadicStatus, Latest())
            if spec.estimate:
                key = keys.robot_key(robot, spec.estimate)
                subs[robot, "estimate"] = self.bus.subscribe(key, Pose, Fifo())
        return subs

    async def _consume(self, subs: dict[tuple[str, str], Subscription[Any]]) -> None:
        referees = list(self.referees.values())

        async def pump(robot: str, name: str) -> None:
            prog = self.referees.get(robot, self.progress)
            async for msg in subs[robot, name]:
                if name == "clock":
                    if not self.progress.on_clock(msg.t, time.monotonic(), self.opts.rtf):
                        self._warn.warn("clock", f"implausible sim/clock t={msg.t:.6g} s ignored")
                    for other in referees[1:]:
                        other.t_sim = self.progress.t_sim
                elif name == "truth":
                    prog.on_truth(msg)
                elif name == "events":
                    prog.on_event(msg)
                    if self.done:
                        self.done_event.set()
                elif name == "status":
                    prog.on_status(msg)
                elif name == "planner":
                    prog.on_planner(msg)
                    if prog.rejected:
                        self.done_event.set()
                elif name == "estimate":
                    prog.estimates.append((msg.t, msg.x, msg.y, msg.theta))
                elif name == "plan":
                    prog.on_plan(msg)
                elif name == "steps":
                    prog.on_steps(msg)

        await asyncio.gather(*(pump(r, n) for r, n in subs))

    async def _wait_ready(self) -> None:
        assert self.bus is not None
        first = [
            (c.comp.name, c.robot or self.robots[0])
            for c in self.children
            if c.comp.alive and c.comp.start_first
        ]
        loop = asyncio.get_running_loop()
        deadline = loop.time() + self.opts.wait_timeout
        while first:  # a recorder is listening before anything else starts
            try:
                await self.bus.wait_alive(first, timeout=0.25)
                break
            except TimeoutError:
                # an optional one that has exited is not waited for
                first = [(n, r) for n, r in first if not self._gone_optional(n)]
                if first and loop.time() > deadline:
                    names = ", ".join(f"{n}/{r}" for n, r in first)
                    raise TimeoutError(
                        f"not alive after {self.opts.wait_timeout:.1f} s: {names}"
                    ) from None
        self.supervisor.start_all(first=False)
        want = [
            (c.comp.name, c.robot or self.robots[0])
            for c in self.children
            if c.comp.alive and not self._gone_optional(c.comp.name)
        ]
        if self.elsewhere:
            say(f"waiting for components run elsewhere: {_names(self.elsewhere)}")
        await self.bus.wait_alive([*want, *self.elsewhere], timeout=self.opts.wait_timeout)
        say(f"alive: {', '.join(c.label for c in self.children)}")
        if self.elsewhere:
            say(f"alive elsewhere: {_names(self.elsewhere)}")

    def _gone_optional(self, name: str) -> bool:
        """Whether component ``name`` may end without ending the run and has exited."""
        for c in self.children:
            if c.comp.name == name:
                optional = c.comp.optional or name in self.opts.optional
                return optional and c.proc is not None and c.proc.poll() is not None
        return False

    def _issue_task(self) -> None:
        """Hand each robot's task to the system over the wire, as a user would. With
        ``--only``, the launcher that runs a component reading the task's key sends it
        (the other launchers only referee)."""
        if self.bus is None:
            return
        for robot in self.robots:
            out = task_message(self.launch, self.scenario, self.progress.t_sim, robot)
            if out is None:
                continue
            leaf, msg = out
            if isinstance(msg, Plan):
                self.referees[robot].own(msg.plan_id)
            if self.opts.only is not None and not any(
                leaf in c.comp.keys_used()[0] for c in self.children
            ):
                continue
            who = f"{robot}: " if self.fleet else ""
            if isinstance(msg, Plan):
                say(f"{who}plan sent: {len(msg.points)} points at {msg.speed} m/s")
            else:
                assert isinstance(msg, Goal)
                pts = msg.points
                what = msg.place or (f"{len(pts)} points" if pts else (msg.x, msg.y))
                say(f"{who}goal sent: {what}")
            self.bus.publish(keys.robot_key(robot, leaf), msg)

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
        self.supervisor.sample_cpu()
        for child in self.children:
            self.progress.cpu.setdefault(child.comp.name, []).append(
                (self.progress.t_sim, child.cpu_used())
            )
        wall1, sim1 = time.monotonic(), self.progress.t_sim
        self._status_line((sim1 - sim0) / (wall1 - wall0) if wall1 > wall0 else 0.0)
        if self.done:
            self.stop_reason = "done"
            return False
        if self.rejected:
            self.stop_reason = "task failed"
            say(f"task failed: {self.rejected[-1]}")
            return False
        if limit is not None and self.progress.t_sim - start >= limit:
            self.stop_reason = "time limit"
            say(f"sim-time limit of {limit:g} s reached")
            return False
        return True

    def _status_line(self, rtf: float) -> None:
        assert self.bus is not None
        prog = self.progress
        task = ""
        if self.fleet:
            n = sum(1 for _, r in self.bus.alive() if r in self.referees)
            done = sum(p.done for p in self.referees.values())
            contacts = sum(p.contacts for p in self.referees.values())
            say(
                f"t={prog.t_sim:8.2f} s  rtf={rtf:5.1f}  alive: {n}  robots done "
                f"{done}/{len(self.robots)}  contacts={contacts}"
            )
            return
        alive = sorted(c for c, r in self.bus.alive() if r == self.opts.robot)
        if prog.points:
            task = f"  points {len(prog.reached)}/{len(prog.points)}"
            if prog.skipped:
                task += f" (skipped {len(prog.skipped)})"
        say(
            f"t={prog.t_sim:8.2f} s  rtf={rtf:5.1f}  alive: {' '.join(alive) or '-'}"
            f"{task}  dist={prog.distance:.2f} m  contacts={prog.contacts}"
        )

    async def _watch_children(self, stop: asyncio.Event) -> None:
        lost_since: float | None = None
        while not stop.is_set():
            reason = self.supervisor.poll()
            if reason is None and self.elsewhere and self.wall_ready is not None:
                # a component run elsewhere that loses its liveliness: the run cannot end
                # well, unless its launcher stopped it because the task is done, which
                # this launcher hears about within moments
                alive = set(self.bus.alive()) if self.bus is not None else set()
                lost = [pair for pair in self.elsewhere if pair not in alive]
                if not lost or self.done:
                    lost_since = None
                elif lost_since is None:
                    lost_since = time.monotonic()
                elif time.monotonic() - lost_since > ELSEWHERE_GRACE:
                    reason = f"component run elsewhere is gone: {_names(lost)}"
            if reason is not None:
                self.failed = reason
                say(reason)
                self.stop_reason = "child died"
                stop.set()
                return
            await asyncio.sleep(0.1)

    def _cpu_percent(self) -> dict[str, float]:
        start = self.t_ready_sim
        sim = self.progress.t_sim - start if start is not None else 0.0
        return {
            child.label: metrics.cpu_percent(child.cpu_used(), sim) if sim > 0 else 0.0
            for child in self.children
        }

    # ---- the run's folder (logs, summary, picture) and what the picture needs ----------
    # Issue 15, items 4-5; called from open_router, run, _write_record, _finish, cleanup.

    run_folder: Path | None = None
    """The run's persistent folder: ``<component>.log``, ``console.log``, ``summary.json``
    and, without ``--record``, ``run.png`` (see :func:`launcher.supervise.make_run_folder`)."""
    run_log: RunLog | None = None
    _scene: _Scene | None = None

    def _picture_path(self) -> Path | None:
        """Where this run's picture goes (see :attr:`Options.picture`), or None."""
        if self.opts.no_picture:
            return None
        if self.opts.picture is not None:
            if self.opts.picture == self.opts.record:  # --record run.png: keep the record
                return self.opts.picture.with_name(self.opts.picture.name + ".png")
            return self.opts.picture
        if not self.opts.json and self.run_folder is not None:
            return self.run_folder / "run.png"
        return None

    def _open_run_folder(self) -> None:
        """Make the run's folder and send every child's output through its logs."""
        try:
            self.run_folder = make_run_folder(self.launch.name)
        except OSError as exc:
            say(f"no run folder, logs on the console only: {exc}")
            return
        # the launcher's latest sim/clock; 0 (none yet) prints as "-"
        self.run_log = RunLog(self.run_folder, clock=lambda: self.progress.t_sim or None)
        self.supervisor.attach_log(self.run_log)
        say(f"run folder: {self.run_folder}")
        if self._picture_path() is not None:
            self._scene = _Scene()

    async def _observe_scene(self) -> None:
        """For the picture: where the truth touched something, and the pose estimate of a
        component that serves ``pose`` (RADIC's queryable), asked every 0.5 s of sim
        time (at most 10 times per wall second), so at most 2 queries per sim second."""
        scene, bus = self._scene, self.bus
        if scene is None or bus is None:
            return
        robot = self.opts.robot
        serves_pose = any(keys.leaf(keys.pose) in c.keys_used()[1] for c in self.launch.components)

        async def contacts() -> None:
            last = 0
            async for msg in bus.subscribe(keys.truth(robot), Truth, Fifo()):
                if msg.collisions > last:
                    scene.contacts.append((msg.t, msg.x, msg.y))
                last = max(last, msg.collisions)

        async def poses() -> None:
            asked = -math.inf
            while serves_pose:
                await asyncio.sleep(0.1)
                if self.progress.t_sim - asked < 0.5 or self.t_ready_sim is None:
                    continue
                asked = self.progress.t_sim
                reply = await bus.request(keys.pose(robot), Pose, timeout=0.5)
                if reply is not None and reply.frame == "map":
                    scene.poses.append((reply.t, reply.x, reply.y, reply.theta))

        await asyncio.gather(contacts(), poses())

    def _scene_record(self) -> dict[str, Any]:
        """The picture's extras for the JSON record: the world, the polled estimate, the
        contacts (see :func:`experiments.picture.from_record`)."""
        from experiments.picture import world_dict

        extras: dict[str, Any] = {}
        if self.scenario is not None:
            extras["world"] = world_dict(self.scenario.world)
        if self.launch.referee.estimate:
            extras["estimate_label"] = f"estimate ({self.launch.referee.estimate})"
        if self._scene is not None:
            if self._scene.poses:
                extras["estimates"] = {f"estimate ({keys.leaf(keys.pose)})": self._scene.poses}
            extras["contacts"] = self._scene.contacts
        return {"picture": extras}

    def _finish_run_folder(self, summary: dict[str, Any]) -> None:
        """Write ``summary.json`` into the run folder and draw the picture, if one is
        wanted; a picture that cannot be drawn is reported, never fatal."""
        if self.run_folder is not None:
            try:
                (self.run_folder / "summary.json").write_text(json.dumps(summary) + "\n")
            except OSError as exc:
                say(f"cannot write {self.run_folder / 'summary.json'}: {exc}")
        path = self._picture_path()
        if path is None:
            return
        from experiments.picture import draw, from_record

        record = {
            "mode": self.launch.name,
            "scenario": self.opts.scenario_name,
            "sets": list(self.opts.sets),
            "summary": summary,
            **self.progress.record(),
            **self._scene_record(),
        }
        pic = from_record(record)
        if pic.is_empty():
            if self.opts.picture is not None:  # asked for by --record: say why there is none
                say("no picture: nothing to draw (no world, no trajectory)")
            return
        try:
            draw(pic, path)
        except ImportError as exc:
            say(f"no picture: {exc} (pip install -e '.[experiments]')")
            return
        except Exception as exc:  # noqa: BLE001 - a failed picture must not fail the run
            say(f"no picture: {exc.__class__.__name__}: {exc}")
            return
        say(f"picture: {path}")

    def _close_run_folder(self) -> None:
        """Read the children's output to its end, close the logs, print where they are."""
        if self.run_log is not None:
            say(f"logs: {self.run_folder}")
            self.run_log.close()
            self.run_log = None


def _names(pairs: list[tuple[str, str]]) -> str:
    """``name/robot, ...`` of (component, robot) pairs."""
    return ", ".join(f"{n}/{r}" for n, r in pairs)


@dataclass
class _Scene:
    """What the launcher gathers for the picture beyond the referee's record: estimated
    poses (t, x, y, theta) [s, m, rad] and contacts (t, x, y) [s, m]."""

    poses: list[tuple[float, float, float, float]] = field(default_factory=list)
    contacts: list[tuple[float, float, float]] = field(default_factory=list)
