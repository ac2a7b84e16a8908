"""Launch descriptions: data that says which processes run, how the task is handed over,
and what the referee watches.

A launch file is TOML::

    name = "hybrid"                      # optional: the run's mode label ("custom" if absent)
    description = "..."                  # optional
    default_scenario = "office"          # optional: the scenario when --scenario is not given

    [task]                               # optional: how the launcher issues the scenario's task
    points = "goal"                      # a points task: "goal", "plan" or "none" (default)
    goal = "goal"                        # a goal task (place or x, y): likewise

    [referee]                            # optional: what the launcher's referee watches
    events = "radic/events"              # key leaf of the navigator's progress events
    status = "radic/status"              # key leaf of its status ("" for none)
    estimate = ""                        # key leaf of its pose estimate ("" for none)
    epsilon_m = 0.4                      # judge truth with at least this radius [m]
    judge = "events"                     # "events" (the navigator's) or "truth" (ground truth)
    wander = false                       # with no task, moving without contact is ok

    [[component]]                        # one or more
    name = "radic"
    command = ["{python}", "-m", "radic", "{bus}"]   # or one string, split like a shell
    remaps = { cmd_vel = "reactive/cmd_vel" }
    alive = true                         # wait for its liveliness token
    reads = ["encoders"]                 # robot key leaves it uses (documentation as data)
    writes = ["cmd_vel"]
    optional = false                     # true: its death does not end the run
    start_first = false                  # true: started and alive before the others, and
                                         # stopped after them (a recorder sees everything)
    scope = "robot"                      # "robot": one process per robot of the scenario
                                         # (a fleet); "world": one for the whole run (the
                                         # simulator, a viewer)

The built-in modes are the files in ``launch/`` at the repository's root. Commands may use
the placeholders ``{python}``, ``{bus}``, ``{scenario}``, ``{sets}``, ``{rtf}``, ``{robot}``,
``{connect}``, ``{seed}`` and ``{script}`` (the file ``run_all.py --script`` names; a launch
that uses it needs one) (:func:`resolve_command`).

An *extra* is a launch fragment in ``launch/extras/`` (only ``[[component]]`` tables) that
the launcher adds to any mode on request (:func:`load_extra`, :func:`add_components`):
``run_all.py --view`` and ``--record FILE.mcap`` add ``launch/extras/viewer.toml``.
"""

from __future__ import annotations

import importlib.util
import shlex
import shutil
import sys
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from protocol import keys

ROOT = Path(__file__).resolve().parent.parent
LAUNCH_DIR = ROOT / "launch"
"""Where the built-in modes' launch files live."""
EXTRAS_DIR = LAUNCH_DIR / "extras"
"""Where the launch fragments that can be added to any mode live."""

TASK_FORMS = ("goal", "plan", "none")
SCOPES = ("robot", "world")
JUDGES = ("events", "truth")

LAUNCHER_WRITES = (keys.leaf(keys.goal), keys.leaf(keys.plan))
"""The launcher issues the scenario's task: a goal, or a plan when no planner runs."""


class LaunchError(ValueError):
    """A launch description, mode or argument is wrong; nothing was started."""


@dataclass(frozen=True)
class Component:
    """One process of the launch: its ``name`` (also its liveliness name), command, remaps.

    ``alive`` says whether the launcher waits for its ``@alive/<name>/<robot>`` token.
    ``reads`` and ``writes`` list the robot key leaves (``cmd_vel``, ``radic/events``, ...) it
    uses, before remapping: documentation as data, checked by the tests for every mode.
    ``optional``: its death does not end the run (as ``--optional NAME``). ``start_first``:
    it is started, and its liveliness awaited, before the other components, and stopped
    after them, so that it sees every message of the run (a recorder). ``scope``:
    ``robot`` runs one process per robot of the scenario (each with its own ``--robot``),
    ``world`` one for the whole run, given the first robot's id (the simulator, which
    simulates every robot of the scenario; a viewer).
    """

    name: str
    command: tuple[str, ...]
    remaps: dict[str, str] = field(default_factory=dict)
    alive: bool = True
    reads: tuple[str, ...] = ()
    writes: tuple[str, ...] = ()
    optional: bool = False
    start_first: bool = False
    scope: str = "robot"

    def keys_used(self) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """(reads, writes) after this component's remaps."""

        def remapped(leaves: tuple[str, ...]) -> tuple[str, ...]:
            return tuple(self.remaps.get(leaf, leaf) for leaf in leaves)

        return remapped(self.reads), remapped(self.writes)

    def drives(self) -> bool:
        """Whether it writes the base's motor command (``cmd_vel`` after its remaps)."""
        return keys.leaf(keys.cmd_vel) in self.keys_used()[1]

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (the shape of a ``[[component]]`` table)."""
        return {
            "name": self.name,
            "command": list(self.command),
            "remaps": dict(self.remaps),
            "alive": self.alive,
            "reads": list(self.reads),
            "writes": list(self.writes),
            "optional": self.optional,
            "start_first": self.start_first,
            "scope": self.scope,
        }


@dataclass(frozen=True)
class TaskForms:
    """How the launcher hands over each form of the scenario's task: on the ``goal`` key,
    on the ``plan`` key, or ``none`` (the referee still judges it from ground truth)."""

    points: str = "none"
    goal: str = "none"


@dataclass(frozen=True)
class RefereeSpec:
    """What the referee watches: the navigator's ``events``, ``status`` and ``estimate``
    key leaves (``""`` for none), the least truth radius ``epsilon_m`` [m] (None: the
    task's epsilon), who ``judge``s progress (``events`` or ``truth``), and whether a run
    with no task is ok when it moved without contact (``wander``)."""

    events: str = keys.leaf(keys.radic_events)
    status: str = keys.leaf(keys.radic_status)
    estimate: str = ""
    epsilon_m: float | None = None
    judge: str = "events"
    wander: bool = False


@dataclass(frozen=True)
class Launch:
    """A whole launch description."""

    name: str
    components: tuple[Component, ...]
    description: str = ""
    default_scenario: str | None = None
    task: TaskForms = TaskForms()
    referee: RefereeSpec = RefereeSpec()

    def component(self, name: str) -> Component:
        """The component called ``name`` (KeyError if none)."""
        for comp in self.components:
            if comp.name == name:
                return comp
        raise KeyError(name)


def builtin_modes() -> dict[str, Path]:
    """The built-in modes, by name, and their launch files."""
    return {p.stem: p for p in sorted(LAUNCH_DIR.glob("*.toml"))}


def load_mode(mode: str) -> Launch:
    """The launch description of a built-in mode."""
    modes = builtin_modes()
    if mode not in modes:
        raise LaunchError(f"unknown mode {mode!r}; choose one of {', '.join(modes)}")
    return load_launch_file(modes[mode])


def load_launch_file(path: Path) -> Launch:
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
    return parse_launch(data, str(path))


def parse_launch(data: dict[str, Any], where: str) -> Launch:
    """Validate a TOML-shaped launch description; errors name ``where`` and the field."""
    unknown = set(data) - {
        "name",
        "description",
        "default_scenario",
        "task",
        "referee",
        "component",
    }
    if unknown:
        raise LaunchError(f"{where}: field {sorted(unknown)[0]!r}: unknown field")
    name = _string(data, "name", where, "custom")
    if not name:
        raise LaunchError(f"{where}: field 'name': expected a non-empty string")
    description = _string(data, "description", where, "")
    default = data.get("default_scenario")
    if default is not None and (not isinstance(default, str) or not default):
        raise LaunchError(f"{where}: field 'default_scenario': expected a scenario name")
    return Launch(
        name=name,
        components=_components(data.get("component"), where),
        description=description,
        default_scenario=default,
        task=_task(data.get("task", {}), where),
        referee=_referee(data.get("referee", {}), where),
    )


def _string(tbl: dict[str, Any], key: str, where: str, default: str) -> str:
    value = tbl.get(key, default)
    if not isinstance(value, str):
        raise LaunchError(f"{where}: field {key!r}: expected a string")
    return value


def _table(value: Any, fld: str, where: str, allowed: set[str]) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise LaunchError(f"{where}: field {fld!r}: expected a table")
    unknown = set(value) - allowed
    if unknown:
        raise LaunchError(f"{where}: field '{fld}.{sorted(unknown)[0]}': unknown field")
    return value


def _task(value: Any, where: str) -> TaskForms:
    tbl = _table(value, "task", where, {"points", "goal"})
    forms = {}
    for key in ("points", "goal"):
        form = tbl.get(key, "none")
        if form not in TASK_FORMS:
            raise LaunchError(
                f"{where}: field 'task.{key}': expected one of {', '.join(TASK_FORMS)}, "
                f"got {form!r}"
            )
        forms[key] = form
    return TaskForms(**forms)


def _leaf(tbl: dict[str, Any], key: str, where: str, default: str) -> str:
    value = _string(tbl, key, f"{where}: field 'referee.{key}'", default)
    if value:
        try:
            keys.robot_key(keys.DEFAULT_ROBOT, value)
        except ValueError as exc:
            raise LaunchError(f"{where}: field 'referee.{key}': {exc}") from None
        if any(c in value for c in "*$?# "):
            raise LaunchError(f"{where}: field 'referee.{key}': not a key leaf: {value!r}")
    return value


def _referee(value: Any, where: str) -> RefereeSpec:
    tbl = _table(
        value, "referee", where, {"events", "status", "estimate", "epsilon_m", "judge", "wander"}
    )
    default = RefereeSpec()
    eps = tbl.get("epsilon_m")
    if eps is not None and (
        not isinstance(eps, int | float) or isinstance(eps, bool) or not 0 < eps < 1e3
    ):
        raise LaunchError(f"{where}: field 'referee.epsilon_m': expected a positive number [m]")
    judge = tbl.get("judge", "events")
    if judge not in JUDGES:
        raise LaunchError(
            f"{where}: field 'referee.judge': expected one of {', '.join(JUDGES)}, got {judge!r}"
        )
    wander = tbl.get("wander", False)
    if not isinstance(wander, bool):
        raise LaunchError(f"{where}: field 'referee.wander': expected true or false")
    return RefereeSpec(
        events=_leaf(tbl, "events", where, default.events),
        status=_leaf(tbl, "status", where, default.status),
        estimate=_leaf(tbl, "estimate", where, default.estimate),
        epsilon_m=float(eps) if eps is not None else None,
        judge=judge,
        wander=wander,
    )


def _components(tables: Any, path: str) -> tuple[Component, ...]:
    if not isinstance(tables, list) or not tables:
        raise LaunchError(f"{path}: field 'component': expected one or more [[component]] tables")
    out: list[Component] = []
    for i, tbl in enumerate(tables):
        where = f"{path}: field 'component[{i}]"
        if not isinstance(tbl, dict):
            raise LaunchError(f"{where}': expected a table")
        unknown = set(tbl) - {
            "name",
            "command",
            "remaps",
            "alive",
            "reads",
            "writes",
            "optional",
            "start_first",
            "scope",
        }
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
            try:
                command = shlex.split(command)
            except ValueError as exc:
                raise LaunchError(f"{where}.command': cannot parse: {exc}") from None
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
        flags: dict[str, bool] = {}
        for fld, default in (("alive", True), ("optional", False), ("start_first", False)):
            flags[fld] = tbl.get(fld, default)
            if not isinstance(flags[fld], bool):
                raise LaunchError(f"{where}.{fld}': expected true or false")
        scope = tbl.get("scope", "robot")
        if scope not in SCOPES:
            raise LaunchError(f"{where}.scope': expected one of {', '.join(SCOPES)}, got {scope!r}")
        leaves: dict[str, tuple[str, ...]] = {}
        for fld in ("reads", "writes"):
            value = tbl.get(fld, [])
            if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
                raise LaunchError(f"{where}.{fld}': expected a list of key leaves (strings)")
            leaves[fld] = tuple(value)
        out.append(
            Component(
                name,
                tuple(command),
                dict(remaps),
                alive=flags["alive"],
                reads=leaves["reads"],
                writes=leaves["writes"],
                optional=flags["optional"],
                start_first=flags["start_first"],
                scope=scope,
            )
        )
    names = [c.name for c in out]
    dupes = {n for n in names if names.count(n) > 1}
    if dupes:
        raise LaunchError(f"{path}: field 'component.name': duplicate name {sorted(dupes)[0]!r}")
    return tuple(out)


def load_extra(name: str) -> tuple[Component, ...]:
    """The components of the launch fragment ``launch/extras/<name>.toml``."""
    path = EXTRAS_DIR / f"{name}.toml"
    if not path.is_file():
        raise LaunchError(f"no launch fragment {name!r} ({path} does not exist)")
    return load_launch_file(path).components


def add_components(launch: Launch, extra: tuple[Component, ...]) -> Launch:
    """``launch`` with the components ``extra`` appended; LaunchError on a name clash."""
    names = {c.name for c in launch.components}
    for comp in extra:
        if comp.name in names:
            raise LaunchError(f"component {comp.name!r} is already in this launch")
    return replace(launch, components=(*launch.components, *extra))


def apply_swaps(launch: Launch, swaps: list[str]) -> Launch:
    """Replace components' commands from ``NAME=COMMAND`` strings."""
    by_name = {c.name: c for c in launch.components}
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
    return replace(launch, components=tuple(by_name[c.name] for c in launch.components))


@dataclass(frozen=True)
class Context:
    """Values substituted into command placeholders."""

    python: str
    connect: str
    robot: str
    scenario: str
    sets: tuple[str, ...]
    rtf: float
    seed: int = 0
    script: str = ""


def uses_placeholder(launch: Launch, name: str) -> bool:
    """Whether any component's command uses the placeholder ``{name}``."""
    return any("{" + name + "}" in part for c in launch.components for part in c.command)


def resolve_command(comp: Component, ctx: Context) -> list[str]:
    """Expand a component's placeholders into a concrete argv."""
    bus = ["--connect", ctx.connect, "--robot", ctx.robot]
    for src, dst in comp.remaps.items():
        bus += ["--remap", f"{src}={dst}"]
    sets: list[str] = []
    for item in ctx.sets:
        sets += ["--set", item]
    lists = {"{bus}": bus, "{sets}": sets}
    scalars = {
        "python": ctx.python,
        "connect": ctx.connect,
        "robot": ctx.robot,
        "scenario": ctx.scenario,
        "rtf": f"{ctx.rtf:g}",
        "seed": str(ctx.seed),
        "script": ctx.script,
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
