"""The referee judges a sequencer's steps (Fig. 3-B) from RADIC's events, and a seek step's
point found from ground truth against the scenario's field."""

from __future__ import annotations

import math

import pytest

from launcher.referee import Progress
from protocol.messages import RadicEvent, Step, Steps, Truth
from sim.scenario import ScenarioError, load_scenario

PLANET = load_scenario("planet")
SCRIPT = (
    Step(kind="face", heading=1.57),
    Step(kind="goto", x=2.8, y=4.6),
    Step(kind="seek"),
)


def run(prog: Progress, events: list[RadicEvent], path: list[tuple[float, float, float]]) -> None:
    """Truth samples (t, x, y) interleaved with the events by time."""
    pending = sorted(events, key=lambda e: e.t)
    for t, x, y in path:
        while pending and pending[0].t <= t:
            prog.on_event(pending.pop(0))
        prog.on_truth(Truth(t=t, x=x, y=y, theta=0.0))
    for e in pending:
        prog.on_event(e)


def ev(t: float, kind: str, index: int | None = None, plan_id: int = 1, **kw) -> RadicEvent:  # type: ignore[no-untyped-def]
    return RadicEvent(t=t, plan_id=plan_id, kind=kind, index=index, **kw)


def straight(a: tuple[float, float], b: tuple[float, float], t0: float, t1: float):  # type: ignore[no-untyped-def]
    n = int((t1 - t0) * 20)
    return [
        (t0 + (t1 - t0) * i / n, a[0] + (b[0] - a[0]) * i / n, a[1] + (b[1] - a[1]) * i / n)
        for i in range(n + 1)
    ]


def test_all_steps_done_and_the_seek_point_judged_against_the_field() -> None:
    prog = Progress()
    prog.use_field(PLANET)
    prog.on_steps(Steps(t=0.0, plan_id=1, steps=SCRIPT))
    assert not prog.done
    path = straight((0.8, 0.8), (3.3, 5.2), 0.0, 40.0)
    found_truth = (3.3, 5.2)
    run(
        prog,
        [
            ev(2.0, "reached", 0, reason="facing"),
            ev(20.0, "reached", 1, reason="within"),
            ev(40.0, "reached", 2, reason="strength", x=3.31, y=5.19),
            ev(40.0, "done"),
        ],
        path,
    )
    assert prog.done
    s = prog.summary("sequencer", {}, None)
    assert s["ok"] and (s["reached"], s["skipped"], s["total"]) == (3, 0, 3)
    assert (s["steps_done"], s["steps_total"], s["steps_ended"]) == (3, 3, {"1": "done"})
    (seek,) = s["seek"]
    assert seek["step"] == 2 and seek["estimate"] == [3.31, 5.19]
    assert seek["found"] == pytest.approx(list(found_truth))  # the truth, not RADIC's belief
    assert seek["field_max_place"] == "field-3" and seek["field_max"] == [3.4, 5.3]
    assert seek["field_max_strength"] == 1.0
    assert seek["error_m"] == pytest.approx(math.dist(found_truth, (3.4, 5.3)), abs=1e-3)
    # the field's strength at the point found, as the detector reads it
    assert seek["strength"] == pytest.approx(1.0 - 0.5 * seek["error_m"], abs=1e-3)


def test_a_skipped_step_a_rejection_or_a_contact_is_not_ok() -> None:
    def judged(events, collisions=0):  # type: ignore[no-untyped-def]
        prog = Progress()
        prog.on_steps(Steps(t=0.0, plan_id=1, steps=SCRIPT))
        run(prog, events, straight((0.8, 0.8), (2.0, 2.0), 0.0, 10.0))
        prog.on_truth(Truth(t=10.1, x=2.0, y=2.0, theta=0.0, collisions=collisions))
        return prog, prog.summary("sequencer", {}, None)

    everything = [ev(1.0, "reached", 0), ev(2.0, "reached", 1), ev(3.0, "reached", 2)]
    prog, s = judged([*everything, ev(3.0, "done")])
    assert s["ok"] and prog.done
    prog, s = judged([*everything[:2], ev(3.0, "skipped", 2, reason="exhausted"), ev(3.0, "done")])
    assert prog.done and not s["ok"] and s["skipped"] == 1 and s["seek"] == []
    prog, s = judged([ev(0.5, "rejected", reason="steps[1]: field 'args'")])
    assert prog.done and not s["ok"] and "rejected" in s["failed"]
    prog, s = judged([ev(0.5, "cancelled", reason="cancelled by steps 2")])
    assert not s["ok"]
    prog, s = judged([*everything, ev(3.0, "done")], collisions=1)
    assert not s["ok"] and s["contacts"] == 1


def test_a_message_replaced_by_a_later_one_that_is_done_is_ok() -> None:
    prog = Progress()
    prog.on_steps(Steps(t=0.0, plan_id=1, steps=SCRIPT))
    prog.on_event(ev(1.0, "reached", 0))
    prog.on_steps(Steps(t=1.5, plan_id=2, steps=(Step(kind="wait", seconds=1.0),)))
    assert not prog.done
    prog.on_event(ev(2.0, "superseded"))
    assert not prog.done  # steps 2 is still under way
    prog.on_truth(Truth(t=2.0, x=0.8, y=0.8, theta=0.0))
    prog.on_event(ev(3.0, "reached", 0, plan_id=2))
    prog.on_event(ev(3.0, "done", plan_id=2))
    s = prog.summary("sequencer", {}, None)
    assert prog.done and s["ok"] and s["steps_done"] == 2 and s["steps_total"] == 4


def test_events_of_plans_are_judged_as_before_beside_steps() -> None:
    prog = Progress(points=((1.0, 0.0),))
    prog.own(5)
    prog.on_event(ev(1.0, "reached", 0, plan_id=5))
    prog.on_event(ev(1.0, "done", plan_id=5))
    assert prog.done and prog.reached == {0} and not prog.steps


def test_a_scenarios_field_table_is_validated_and_used(tmp_path) -> None:  # type: ignore[no-untyped-def]
    scenario = tmp_path / "s.toml"
    head = (
        "[world]\nbounds = [0, 0, 2, 2]\n[world.places]\nfield-1 = [1, 1]\n"
        "[[robots]]\nid = 'r1'\nstart = [0.5, 0.5, 0]\n"
    )
    scenario.write_text(head + "[field]\nstrength = { field-2 = 1 }\n")
    with pytest.raises(ScenarioError, match=r"field 'field.strength.field-2': no field point"):
        load_scenario(str(scenario))
    scenario.write_text(head + "[field]\nfalloff = 0\n")
    with pytest.raises(ScenarioError, match=r"field 'field.falloff'"):
        load_scenario(str(scenario))
    scenario.write_text(head + "[field]\nfalloff = 0.25\nstrength = { field-1 = 0.7 }\n")
    prog = Progress()
    prog.use_field(load_scenario(str(scenario)))
    assert prog.field_spec is not None and prog.field_spec.falloff == 0.25
    assert prog.field_spec.strength_at(1.0, 1.0) == pytest.approx(0.7)


def test_steps_typed_by_a_person_are_done_only_after_the_end_of_input() -> None:
    prog = Progress()
    prog.on_steps(Steps(t=0.0, plan_id=1, steps=SCRIPT[:1], append=True, more=True))
    prog.on_event(ev(1.0, "reached", 0))
    prog.on_event(ev(1.0, "done"))
    assert not prog.done  # every line so far is done, but the person may type more
    prog.on_steps(Steps(t=2.0, plan_id=2, steps=(), append=True))  # end of input
    assert not prog.done
    prog.on_event(ev(2.0, "done", plan_id=2))
    assert prog.done and prog.steps_summary()["steps_done"] == 1
