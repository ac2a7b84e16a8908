"""The discrete action sequencer: its language, its bookkeeping, its CLI's errors, and a
run against RADIC's sequencer node on the in-memory bus (no zenoh)."""

from __future__ import annotations

import asyncio
import io
from pathlib import Path

import pytest

from components.sequencer.core import Follower
from components.sequencer.node import (
    SequencerProcess,
    build_parser,
    cli,
    node_spec,
    process_from_args,
)
from components.sequencer.script import ScriptError, parse_line, parse_script
from protocol import keys
from protocol.bus import Fifo, MemoryBus, MemoryNetwork
from protocol.messages import CmdVel, Encoders, RadicEvent, Step, Steps
from protocol.node import run_spec
from radic.sequencer import node as radic_sequencer

ROOT = Path(__file__).resolve().parents[3]
PLACES = {"door": (4.0, 1.0), "field-1": (1.0, 2.0)}


# --- the language -------------------------------------------------------------------


def test_every_step_form_parses_to_its_wire_entry() -> None:
    text = """
    # the planet task
    goto door            # a place
    goto 1.5 -2          # a point
    face 1.57
    face door
    face 2 3
    wait 2.5
    seek field
    seek field 0.8

    """
    lines = parse_script(text, "a.seq", PLACES)
    assert [ln.entry for ln in lines] == [
        {"kind": "goto", "place": "door", "x": 4.0, "y": 1.0},
        {"kind": "goto", "x": 1.5, "y": -2.0},
        {"kind": "face", "heading": 1.57},
        {"kind": "face", "place": "door", "x": 4.0, "y": 1.0},
        {"kind": "face", "x": 2.0, "y": 3.0},
        {"kind": "wait", "seconds": 2.5},
        {"kind": "seek"},
        {"kind": "seek", "strength": 0.8},
    ]
    assert [ln.line for ln in lines] == [3, 4, 5, 6, 7, 8, 9, 10]
    assert lines[0].text == "goto door" and lines[0].source == "a.seq"
    # without the scenario a place goes by name, for RADIC to resolve
    line = parse_line("goto kitchen", places=None)
    assert line is not None and line.entry == {"kind": "goto", "place": "kitchen"}
    assert parse_line("   # only a comment") is None and parse_line("") is None


@pytest.mark.parametrize(
    ("line", "field", "detail"),
    [
        ("jump 3", "kind", "unknown step 'jump'"),
        ("goto", "place", "goto takes a place name or two numbers"),
        ("goto attic", "place", "no place 'attic'"),
        ("goto 1 y", "y", "expected a number, got 'y'"),
        ("goto 1 inf", "y", "finite"),
        ("face", "heading", "face takes"),
        ("wait", "seconds", "one number"),
        ("wait -1", "seconds", "must be > 0"),
        ("wait soon", "seconds", "expected a number"),
        ("seek gold", "target", "'field'"),
        ("seek field lots", "strength", "expected a number"),
        ("seek field 0", "strength", "must be > 0"),
        ("seek field 1 2", "strength", "at most one"),
    ],
)
def test_a_bad_line_names_the_file_the_line_and_the_field(line, field, detail) -> None:
    with pytest.raises(ScriptError) as info:
        parse_script(f"wait 1\n\n{line}\n", "my.seq", PLACES)
    err = info.value
    assert (err.source, err.line, err.field) == ("my.seq", 3, field)
    assert str(err).startswith(f"my.seq:3: field '{field}': ") and detail in str(err)


def test_a_script_without_steps_is_an_error() -> None:
    with pytest.raises(ScriptError, match="no step"):
        parse_script("# nothing\n\n", "e.seq")


def test_the_example_script_parses_against_the_planet_scenario() -> None:
    from sim.scenario import load_scenario

    places = load_scenario("planet").world.places
    path = ROOT / "sim" / "scenarios" / "planet.seq"
    lines = parse_script(path.read_text(), str(path), places)
    assert [ln.entry["kind"] for ln in lines] == ["face", "wait", "goto", "seek"]


# --- the bookkeeping ----------------------------------------------------------------


def ev(plan_id: int, kind: str, index: int | None = None, reason: str = "") -> RadicEvent:
    return RadicEvent(t=3.25, plan_id=plan_id, kind=kind, index=index, reason=reason)


def test_the_follower_reports_each_step_and_finishes_on_the_terminal_event() -> None:
    f = Follower()
    lines = parse_script("face 1\nwait 2\n", "s.seq")
    msg = f.send(lines, t=1.5, append=False)
    assert (msg.t, msg.plan_id, msg.append) == (1.5, 1, False)
    assert msg.steps == (Step(kind="face", heading=1.0), Step(kind="wait", seconds=2.0))
    assert not f.finished
    assert f.on_event(ev(9, "reached", 0)) == []  # another sender's
    (line,) = f.on_event(ev(1, "reached", 0, "facing"))
    assert line.startswith("t=    3.25 s  steps 1 step 1/2 (s.seq:1 face 1): reached")
    f.on_event(ev(1, "reached", 1, "waited 2 s"))
    (line,) = f.on_event(ev(1, "done"))
    assert "done, 2 of 2 steps reached" in line
    assert f.finished and not f.failures and f.steps_reached == f.steps_total == 2
    assert f.on_event(ev(1, "done")) == []  # one terminal event per message


def test_a_skipped_step_or_an_unfinished_message_is_a_failure() -> None:
    f = Follower()
    f.send(parse_script("seek field\n"), t=0.0, append=False)
    f.on_event(ev(1, "skipped", 0, "exhausted"))
    f.on_event(ev(1, "done"))
    assert f.finished and "skipped: exhausted" in f.failures[0]
    g = Follower()
    g.send(parse_script("wait 1\n"), t=0.0, append=False)
    g.on_event(ev(1, "rejected", reason="steps[0]: field 'kind'"))
    assert g.finished and "rejected" in g.failures[0]


# --- the process ---------------------------------------------------------------------


def test_bad_command_lines_and_scripts_exit_2_naming_the_problem(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.seq"
    bad.write_text("wait 1\nface nowhere\n")
    assert cli(["--script", str(bad), "--scenario", "planet"]) == 2
    assert f"{bad}:2: field 'place': no place 'nowhere'" in capsys.readouterr().err
    assert cli(["--script", str(tmp_path / "missing.seq")]) == 2
    assert "cannot read" in capsys.readouterr().err
    assert cli(["--script", str(bad), "--set", "speed=0.1"]) == 2
    assert "--set needs --scenario" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        build_parser().parse_args(["--script", "a", "--stdin"])
    assert info.value.code == 2  # one source at a time


def test_stdin_lines_go_out_one_message_each_and_bad_ones_are_skipped() -> None:
    out = io.StringIO()
    proc = SequencerProcess(robot="r1", script=None, places=PLACES, out=out)
    proc.ready = True
    for item in [(1, "face door\n"), (2, "fly\n"), (3, "# hm\n"), (4, "wait 1\n"), None]:
        proc.lines.put(item)
    sent, next_at = proc.poll(100.0)
    msgs = [m for _, m in sent]
    assert [(m.plan_id, m.append, m.more, m.steps) for m in msgs] == [
        (1, True, True, (Step(kind="face", place="door", x=4.0, y=1.0),)),
        (2, True, True, (Step(kind="wait", seconds=1.0),)),
        (3, True, False, ()),  # the end of input: the sequence is complete
    ]
    assert proc.bad_lines == 1 and "<stdin>:2: field 'kind'" in out.getvalue()
    assert next_at is not None  # end of input, but the steps are not done yet
    for m in msgs:
        if m.steps:
            proc.on_event(RadicEvent(t=5.0, plan_id=m.plan_id, kind="reached", index=0))
        proc.on_event(RadicEvent(t=5.0, plan_id=m.plan_id, kind="done"))
    assert proc.poll(100.1) == ([], None)  # finished
    assert proc.exit_code() == 0 and "2 of 2 steps reached; all done" in out.getvalue()


async def test_a_script_runs_against_radic_s_sequencer_node_on_the_memory_bus(
    tmp_path: Path,
) -> None:
    """The sequencer waits for RADIC, sends its script, follows RADIC's events and ends
    when the steps are done; RADIC is the real sequencer node, fed plain messages."""
    script = tmp_path / "s.seq"
    script.write_text("face 0.0\nwait 0.5\n")
    net = MemoryNetwork()
    radic = radic_sequencer.SequencerNode(
        **radic_sequencer.configure(
            radic_sequencer.build_parser().parse_args(["--scenario", "planet", "--start", "1,1,0"])
        )
    )
    radic_bus = MemoryBus("radic", "r1", network=net)
    out = io.StringIO()
    args = build_parser().parse_args(["--script", str(script), "--wait-timeout", "5"])
    proc = process_from_args(args, out=out)
    driver = MemoryBus("test", "r1", network=net)
    cmds = driver.subscribe(keys.cmd_vel("r1"), CmdVel, Fifo())
    steps = driver.subscribe(keys.sequencer_steps("r1"), Steps, Fifo())
    rad_task = asyncio.ensure_future(run_spec(radic_bus, radic_sequencer.node_spec(radic)))
    seq_task = asyncio.ensure_future(
        run_spec(MemoryBus("sequencer", "r1", network=net), node_spec(proc))
    )
    try:
        sent = await asyncio.wait_for(steps.get(), 5)
        assert sent.steps == (Step(kind="face", heading=0.0), Step(kind="wait", seconds=0.5))
        t = 0.0
        # the reactive layer and the encoders, by hand; the memory bus delivers at once,
        # so the sequencer has read RADIC's events when publish returns
        while not proc.follower.finished and t < 5.0:
            driver.publish(keys.encoders("r1"), Encoders(t=t, left=0, right=0))
            driver.publish(keys.reactive_cmd_vel("r1"), CmdVel(t=t, v=0.1, w=0.0))
            await asyncio.wait_for(cmds.get(), 5)
            t += 0.1
        await asyncio.wait_for(seq_task, 5)  # its timer sees the end and finishes the node
    finally:
        rad_task.cancel()
        seq_task.cancel()
    text = out.getvalue()
    assert "step 1/2" in text and "(facing" in text and "step 2/2" in text
    assert "done, 2 of 2 steps reached" in text and proc.exit_code() == 0
    # the wait became active at the face's end (t = 0) and held for 0.5 s of sim time
    assert t == pytest.approx(0.6)


def test_radic_not_alive_is_reported_and_exits_1() -> None:
    out = io.StringIO()
    proc = SequencerProcess(
        robot="r1", script=parse_script("wait 1\n"), places=None, wait_timeout=0.1, out=out
    )
    asyncio.run(asyncio.wait_for(run_spec(MemoryBus("sequencer", "r1"), node_spec(proc)), 10))
    assert "radic not alive after 0.1 s: nothing sent" in out.getvalue()
    assert proc.exit_code() == 1
