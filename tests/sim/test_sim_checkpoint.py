"""The world survives a restart of its simulator: snapshot, restore, and the node's resume."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sim import checkpoint as ckpt
from sim.node import SimNode
from sim.scenario import load_scenario
from sim.simulation import Simulation


def _sim(name: str = "crossing") -> Simulation:
    # crossing has a moving box, so obstacle state is covered too
    return Simulation(scenario=load_scenario(name, {"odometry_error": "false"}))


def _drive(sim: Simulation, steps: int) -> None:
    for i in range(steps):
        if i % 10 == 0:
            sim.command("r1", 0.2, 0.3)
        sim.step()


def _state(sim: Simulation) -> tuple[object, ...]:
    r = sim.robots["r1"]
    return (
        sim.t,
        tuple(round(v, 9) for v in r.pose),
        r.drive.encoders,
        tuple(tuple(round(c, 9) for c in p) for m in sim.world.moving for p in m.polygon()),
    )


def test_a_restored_world_goes_on_exactly_as_the_original() -> None:
    original = _sim()
    _drive(original, 200)
    data = json.loads(json.dumps(ckpt.snapshot(original)))  # through the file format
    _drive(original, 150)
    resumed = _sim()
    ckpt.restore(resumed, data)
    assert resumed.t == pytest.approx(200 * resumed.world.dt)
    _drive(resumed, 150)
    assert _state(resumed) == _state(original)


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda d: d.update(version=99), "version"),
        (lambda d: d.update(scenario="square"), "scenario"),
        (lambda d: d.update(steps=-1), "steps"),
        (lambda d: d["robots"].pop("r1"), "robots"),
        (lambda d: d["robots"]["r1"].update(position=["a", 1]), "robots.r1"),
        (lambda d: d["robots"]["r1"]["drive"].update(ticks=[float("nan"), 0]), "robots.r1"),
        (lambda d: d["moving"][0].update(next=99), "moving[0]"),
    ],
)
def test_a_bad_checkpoint_is_refused_naming_the_field_and_changes_nothing(edit, field) -> None:
    sim = _sim()
    _drive(sim, 50)
    data = ckpt.snapshot(sim)
    edit(data)
    fresh = _sim()
    before = _state(fresh)
    with pytest.raises(ckpt.CheckpointError, match=field.replace("[", r"\[")):
        ckpt.restore(fresh, data, "f.ckpt")
    assert _state(fresh) == before


def test_the_node_checkpoints_and_a_new_node_resumes_from_it(tmp_path: Path) -> None:
    path = tmp_path / "sim.ckpt"
    node = SimNode(sim=_sim(), rtf=1.0, checkpoint=path)
    wall = 0.0
    node.tick(wall)
    node.sim.command("r1", 0.2, 0.0)
    while node.sim.t < 1.0:
        wall += 0.02
        node.tick(wall)
    saved = json.loads(path.read_text())
    assert saved["steps"] * node.sim.world.dt >= 1.0 - ckpt.PERIOD_S - 1e-9
    again = SimNode(sim=_sim(), rtf=1.0, checkpoint=path)
    assert again.resumed and again.sim.t == pytest.approx(saved["steps"] * again.sim.world.dt)
    assert again.sim.robots["r1"].pose[0] > _sim().robots["r1"].pose[0]  # it had moved
    out, _ = again.tick(100.0)  # the first tick publishes the resumed state
    assert any(getattr(m, "t", None) == again.sim.t for _, m in out)


def test_a_corrupt_checkpoint_file_starts_the_scenario_afresh(tmp_path: Path) -> None:
    path = tmp_path / "sim.ckpt"
    path.write_text("{not json")
    node = SimNode(sim=_sim(), rtf=1.0, checkpoint=path)
    assert not node.resumed and node.checkpoint_errors == 1 and node.sim.t == 0.0
