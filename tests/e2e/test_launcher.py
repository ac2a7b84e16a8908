"""run_all.py end to end: real router, real component processes, signals and failures."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from protocol import keys
from tests.conftest import ROOT, free_port, stop_process

FIXTURES = Path(__file__).resolve().parent / "fixtures"
TIMEOUT = 60.0  # wall seconds; generous because the machine is shared


def write_launch(tmp_path: Path, out: Path) -> Path:
    launch = tmp_path / "launch.toml"
    launch.write_text(
        f"""
[[component]]
name = "talker"
command = ["{{python}}", "{FIXTURES / "talker.py"}", "{{bus}}"]

[[component]]
name = "listener"
command = ["{{python}}", "{FIXTURES / "listener.py"}", "--out", "{out}", "{{bus}}"]
"""
    )
    return launch


def start(args: list[str]) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "run_all.py", "--port", str(free_port()), *args],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def read_until(proc: subprocess.Popen[str], needle: str, timeout: float = TIMEOUT) -> list[str]:
    """Read run_all's stderr lines until one contains ``needle``."""
    assert proc.stderr is not None
    lines: list[str] = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if not line:
            raise AssertionError(f"run_all ended before {needle!r}:\n" + "".join(lines))
        lines.append(line)
        if needle in line:
            return lines
    raise AssertionError(f"no {needle!r} within {timeout} s:\n" + "".join(lines))


def pids(lines: list[str]) -> dict[str, int]:
    out = {}
    for line in lines:
        if line.startswith("[run_all] started "):
            name = line.split()[2]
            out[name] = int(line.split("(pid ")[1].split(")")[0])
    return out


def gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


def wait_for_lines(path: Path, count: int, timeout: float = TIMEOUT) -> list[str]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists():
            lines = path.read_text().splitlines()
            if len(lines) >= count:
                return lines
        time.sleep(0.05)  # polling a file for progress, not synchronising on a sleep
    raise AssertionError(f"{path} has fewer than {count} lines after {timeout} s")


def test_delivery_liveliness_and_ctrl_c(tmp_path: Path) -> None:
    out = tmp_path / "received.txt"
    proc = start(["--launch", str(write_launch(tmp_path, out)), "--json"])
    try:
        lines = read_until(proc, "alive: talker, listener")
        children = pids(lines)
        assert set(children) == {"talker", "listener"}
        received = wait_for_lines(out, 20)
        assert received[0] == "ready listener"
        stamps = [float(x.split()[1]) for x in received[1:]]
        assert stamps == sorted(stamps)
        proc.send_signal(signal.SIGINT)
        stdout, _ = proc.communicate(timeout=TIMEOUT)
    finally:
        stop_process(proc)
    assert proc.returncode == 128 + signal.SIGINT
    summary = json.loads(stdout.strip().splitlines()[-1])
    assert set(summary["cpu_percent"]) == {"talker", "listener"}
    assert all(gone(pid) for pid in children.values())


def test_swap_replaces_a_components_process(tmp_path: Path) -> None:
    out = tmp_path / "received.txt"
    swap = (
        f"listener={sys.executable} {FIXTURES / 'listener.py'} --out {out} --name listener "
        "--connect {connect} --robot {robot}"
    )
    proc = start(["--launch", str(write_launch(tmp_path, tmp_path / "unused.txt")), "--swap", swap])
    try:
        lines = read_until(proc, "alive: talker, listener")
        started = [x for x in lines if x.startswith("[run_all] started listener")]
        assert str(out) in started[0] and "unused.txt" not in started[0]
        wait_for_lines(out, 5)
        assert not (tmp_path / "unused.txt").exists()
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=TIMEOUT)
    finally:
        stop_process(proc)


def test_sigkilled_child_makes_run_all_fail_naming_it(tmp_path: Path) -> None:
    out = tmp_path / "received.txt"
    proc = start(["--launch", str(write_launch(tmp_path, out))])
    try:
        lines = read_until(proc, "alive: talker, listener")
        children = pids(lines)
        os.kill(children["talker"], signal.SIGKILL)
        _, stderr = proc.communicate(timeout=TIMEOUT)
    finally:
        stop_process(proc)
    assert proc.returncode == 3
    assert "component 'talker' exited unexpectedly with code -9" in stderr
    assert gone(children["listener"])


def test_restart_brings_a_dead_child_back(tmp_path: Path) -> None:
    out = tmp_path / "received.txt"
    proc = start(["--launch", str(write_launch(tmp_path, out)), "--restart", "listener"])
    try:
        lines = read_until(proc, "alive: talker, listener")
        os.kill(pids(lines)["listener"], signal.SIGKILL)
        lines = read_until(proc, "started listener")
        new_pid = pids(lines)["listener"]
        deadline = time.monotonic() + TIMEOUT
        while out.read_text().count("ready listener") < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert out.read_text().count("ready listener") == 2
        assert proc.poll() is None
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=TIMEOUT)
    finally:
        stop_process(proc)
    assert gone(new_pid)


def run_quick(args: list[str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "run_all.py", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
    )


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        ("[[component]]\nname = 'x'\n", "field 'component[0].command'"),
        ("[[component]\nname=", "not valid TOML"),
        ("name = 'no components'\n", "field 'component'"),
        ("[[component]]\nname = 'a/b'\ncommand = 'true'\n", "field 'component[0].name'"),
        ("[[component]]\nname = 'x'\ncommand = 'true'\ncolour = 1\n", "component[0].colour"),
        ("title = 'x'\n[[component]]\nname = 'x'\ncommand = 'true'\n", "field 'title'"),
        ("[task]\npoints = 'fax'\n[[component]]\nname = 'x'\ncommand = 'true'\n", "task.points"),
        ("[referee]\njudge = 'me'\n[[component]]\nname = 'x'\ncommand = 'true'\n", "judge"),
        ("[referee]\nevents = 'a/*'\n[[component]]\nname = 'x'\ncommand = 'true'\n", "events"),
    ],
)
def test_malformed_launch_file_starts_nothing(tmp_path: Path, content: str, needle: str) -> None:
    launch = tmp_path / "bad.toml"
    launch.write_text(content)
    result = run_quick(["--launch", str(launch)])
    assert result.returncode == 2
    assert str(launch) in result.stderr and needle in result.stderr
    assert "started" not in result.stderr


def test_missing_component_program_starts_nothing(tmp_path: Path) -> None:
    launch = tmp_path / "l.toml"
    launch.write_text("[[component]]\nname = 'ghost'\ncommand = ['{python}', '-m', 'no.such']\n")
    result = run_quick(["--launch", str(launch)])
    assert result.returncode == 2 and "'no.such'" in result.stderr
    assert "started" not in result.stderr


def test_list_prints_the_resolved_plan(tmp_path: Path) -> None:
    launch = tmp_path / "modes.toml"
    # a mode's components may not all exist yet; --list on a launch file of existing programs
    launch.write_text(
        "[[component]]\nname = 'sim'\ncommand = ['{python}', '-m', 'protocol.router']\n"
        "remaps = { cmd_vel = 'reactive/cmd_vel' }\n"
    )
    result = run_quick(
        ["--launch", str(launch), "--scenario", "square", "--list", "--set", "speed=0.05"]
    )
    assert result.returncode == 0, result.stderr
    plan = json.loads(result.stdout)
    (comp,) = plan["components"]
    assert comp["remaps"] == {"cmd_vel": "reactive/cmd_vel"}
    assert comp["argv"][1:] == ["-m", "protocol.router"]


def test_modes_resolve_to_the_design_components() -> None:
    from launcher import description as run_all

    def mode_components(mode: str) -> tuple[run_all.Component, ...]:
        return run_all.load_mode(mode).components

    names = {m: [c.name for c in mode_components(m)] for m in run_all.builtin_modes()}
    assert names == {
        "hybrid": ["sim", "reactive", "planner", "radic"],
        "hybrid-localized": ["sim", "reactive", "planner", "localizer", "radic"],
        "radic-only": ["sim", "reactive", "radic"],
        "reactive": ["sim", "reactive"],
        "baseline": ["sim", "baseline"],
        "sequencer": ["sim", "reactive", "radic", "sequencer"],
    }
    hybrid = {c.name: c for c in mode_components("hybrid")}
    assert hybrid["reactive"].remaps == {"cmd_vel": "reactive/cmd_vel"}
    reactive = {c.name: c for c in mode_components("reactive")}
    assert reactive["reactive"].remaps == {}
    ctx = run_all.Context(
        python="py",
        connect="tcp/127.0.0.1:1",
        robot="r2",
        scenario="square",
        sets=("speed=0.05",),
        rtf=10.0,
        seed=7,
    )
    argv = run_all.resolve_command(hybrid["reactive"], ctx)
    assert argv[-2:] == ["--remap", "cmd_vel=reactive/cmd_vel"]
    assert argv[argv.index("--seed") + 1] == "7"  # the scenario's seed drives the wander
    assert run_all.resolve_command(hybrid["radic"], ctx)[3:7] == [
        "--scenario",
        "square",
        "--set",
        "speed=0.05",
    ]


def test_bad_arguments_are_clear_errors() -> None:
    result = run_quick(["--swap", "nobody=true", "--mode", "reactive"])
    assert result.returncode == 2 and "no component named 'nobody'" in result.stderr
    result = run_quick(["--mode", "reactive", "--set", "speed=fast"])
    assert result.returncode == 2 and "speed" in result.stderr
    result = run_quick(["--mode", "reactive", "--record", "."])
    assert result.returncode == 2 and "--record" in result.stderr and "directory" in result.stderr
    result = run_quick(["--mode", "reactive", "--swap", "reactive={python.x} {bus}"])
    assert result.returncode == 2 and "bad placeholder" in result.stderr
    result = run_quick(["--mode", "reactive", "--secure", "--connect", "tcp/127.0.0.1:1"])
    assert result.returncode == 2 and "--secure" in result.stderr and "--connect" in result.stderr


def test_launch_file_that_is_not_utf8_is_a_clear_error(tmp_path: Path) -> None:
    bad = tmp_path / "launch.toml"
    bad.write_bytes(b'[[component]]\nname = "x\xff"\n')
    result = run_quick(["--launch", str(bad)])
    assert result.returncode == 2 and str(bad) in result.stderr and "UTF-8" in result.stderr
    assert "Traceback" not in result.stderr


def test_a_swapped_script_is_found_beside_the_user(tmp_path: Path) -> None:
    script = tmp_path / "my_layer.py"
    script.write_text("print('hi')\n")
    result = subprocess.run(
        [
            sys.executable,
            str(ROOT / "run_all.py"),
            "--mode",
            "reactive",
            "--list",
            "--swap",
            "reactive={python} my_layer.py {bus}",
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
    )
    assert result.returncode == 0, result.stderr
    plan = json.loads(result.stdout)
    argv = next(c["argv"] for c in plan["components"] if c["name"] == "reactive")
    assert argv[1] == str(script.resolve())


def test_record_file_is_written(tmp_path: Path) -> None:
    out = tmp_path / "received.txt"
    record = tmp_path / "rec" / "run.json"
    proc = start(["--launch", str(write_launch(tmp_path, out)), "--record", str(record)])
    try:
        read_until(proc, "alive: talker, listener")
        wait_for_lines(out, 3)
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=TIMEOUT)
    finally:
        stop_process(proc)
    data = json.loads(record.read_text())
    assert data["mode"] == "custom"
    assert set(data["summary"]["cpu_percent"]) == {"talker", "listener"}
    assert {"trajectory", "events", "cpu", "plan"} <= set(data)


def test_every_key_a_mode_reads_has_a_writer_and_the_base_has_one_driver() -> None:
    from launcher import description as run_all

    for mode in run_all.builtin_modes():
        comps = run_all.load_mode(mode).components
        reads: dict[str, list[str]] = {}
        writers: dict[str, list[str]] = {leaf: ["launcher"] for leaf in run_all.LAUNCHER_WRITES}
        for comp in comps:
            r, w = comp.keys_used()
            for leaf in r:
                reads.setdefault(leaf, []).append(comp.name)
            for leaf in w:
                writers.setdefault(leaf, []).append(comp.name)
        missing = {k: v for k, v in reads.items() if k not in writers}
        assert not missing, f"{mode}: read but never written: {missing}"
        drivers = writers["cmd_vel"]
        assert len(drivers) == 1, f"{mode}: cmd_vel written by {drivers}"
        expected = {
            "hybrid": "radic",
            "hybrid-localized": "radic",
            "radic-only": "radic",
            "reactive": "reactive",
            "baseline": "baseline",
            "sequencer": "radic",
        }[mode]
        assert drivers == [expected]


@pytest.mark.parametrize(
    "mode", ["hybrid", "hybrid-localized", "radic-only", "reactive", "baseline", "sequencer"]
)
def test_each_components_spec_reads_and_writes_what_its_launch_description_says(mode) -> None:
    """The process graph is data on both sides: every built-in component's node spec, built
    from the very command line the mode launches it with, declares exactly the robot keys
    its launch description lists (before remaps, which the bus applies)."""
    import importlib
    import sys

    from launcher import description as run_all

    launch = run_all.load_mode(mode)
    assert launch.default_scenario is not None
    ctx = run_all.Context(
        python=sys.executable,
        connect="tcp/127.0.0.1:1",
        robot="r1",
        scenario=launch.default_scenario,
        sets=(),
        rtf=1.0,
        script=str(ROOT / "sim" / "scenarios" / "planet.seq"),  # the sequencer mode's steps
    )
    for comp in launch.components:
        argv = run_all.resolve_command(comp, ctx)
        assert argv[1] == "-m", argv
        module = importlib.import_module(f"{argv[2]}.node")
        args = module.build_parser().parse_args(argv[3:])
        spec = module.spec_from_args(args)
        assert spec.name == comp.name

        def leaves(found: set[str]) -> set[str]:
            return {split[1] for k in found if (split := keys.robot_leaf(k)) is not None}

        assert leaves(spec.reads()) == set(comp.reads), (mode, comp.name)
        assert leaves(spec.writes()) == set(comp.writes), (mode, comp.name)


def test_a_failed_mission_exits_1_with_ok_false(tmp_path: Path) -> None:
    """Stopped by its sim-time limit with points left, the run failed: exit 1, not 0."""
    port = free_port()
    result = subprocess.run(
        [
            sys.executable,
            "run_all.py",
            "--mode",
            "radic-only",
            "--scenario",
            "square",
            "--rtf",
            "5",
            "--time-limit",
            "3",
            "--port",
            str(port),
            "--json",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
    )
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert summary["ok"] is False and summary["reached"] < summary["total"], summary
    assert result.returncode == 1, result.stderr[-3000:]
