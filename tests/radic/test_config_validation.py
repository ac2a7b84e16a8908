"""Configuration is validated at start: NavConfig rejects, naming the parameter and its
allowed range, every value the handler could not run with; every shipped scenario and
the defaults still configure; boundary-valid configs run without raising."""

from __future__ import annotations

import math
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from components.reactive.schemas import ReactiveLayer
from protocol.messages import CmdVel, Encoders, Scan, Sonar
from radic.dead_reckoning import WheelGeometry
from radic.navigation import NAV_MAX_GAIN, NAV_MAX_REACH, NAV_MIN_RATIO, NavConfig, NavigationRadic
from radic.node import RadicNode, build_parser, cli, configure
from sim.scenario import load_scenario
from sim.simulation import Simulation

SCENARIOS = sorted(
    p.stem for p in (Path(__file__).resolve().parents[2] / "sim" / "scenarios").glob("*.toml")
)

REJECTED = [
    # the issue's three: each divides by zero in the handler
    ({"guard_slow": 0.08, "guard_stop": 0.08}, "guard_slow"),
    ({"guard_min_ratio": 0.0}, "guard_min_ratio"),
    ({"avoid_past_decay": 0.0}, "avoid_past_decay"),
    # guard: slow <= stop (negative or zero divisor), slow too far to sample
    ({"guard_slow": 0.05, "guard_stop": 0.08}, "guard_slow"),
    ({"guard_slow": NAV_MAX_REACH * 1.01}, "guard_slow"),
    ({"guard_min_ratio": NAV_MIN_RATIO / 2}, "guard_min_ratio"),  # 1/q^2 -> huge/inf
    ({"guard_min_ratio": 1e-200}, "guard_min_ratio"),  # q*q underflows to 0
    ({"guard_min_ratio": 1.5}, "guard_min_ratio"),
    # gains: vector lengths must stay finite (inf * 0 = NaN)
    ({"goal_gain": 1e300}, "goal_gain"),
    ({"reactive_gain": 1e308}, "reactive_gain"),
    ({"reactive_urgency": NAV_MAX_GAIN * 2}, "reactive_urgency"),
    ({"reactive_range": 0.0}, "reactive_range"),  # the reactive vector would vanish
    ({"reactive_range": -1.0}, "reactive_range"),
    ({"avoid_past_gain": 1e300}, "avoid_past_gain"),
    # avoid-past
    ({"avoid_past_decay": -1.0}, "avoid_past_decay"),
    ({"avoid_past_min_strength": 0.0}, "avoid_past_min_strength"),  # never removed
    ({"avoid_past_min_strength": 1.0}, "avoid_past_min_strength"),
    # goal moving: the search runs goal_max_move / 0.05 m steps per update
    ({"goal_max_move": 1e9}, "goal_max_move"),
    ({"goal_max_move": -0.1}, "goal_max_move"),
    # plan defaults
    ({"epsilon": 0.0}, "epsilon"),
    ({"epsilon": 0.3}, "floating_epsilon"),  # eps' (0.2) must exceed eps
    ({"floating_epsilon": 0.15}, "floating_epsilon"),
    ({"speed": 0.0}, "speed"),
    ({"goal_timeout": 0.0}, "goal_timeout"),
    ({"goal_timeout": math.inf}, "goal_timeout"),
    ({"max_plan_points": 0}, "max_plan_points"),
    ({"max_plan_points": 2.5}, "max_plan_points"),
    ({"max_plan_points": True}, "max_plan_points"),
    # types and non-finite values, any field
    ({"range_guard": "no"}, "range_guard"),
    ({"avoid_past": 1}, "avoid_past"),
    ({"heading_gain": "1.5"}, "heading_gain"),
    ({"guard_decel": True}, "guard_decel"),
    ({"guard_stop": math.nan}, "guard_stop"),
    ({"reactive_horizon": math.inf}, "reactive_horizon"),
    ({"guard_half_width": -0.1}, "guard_half_width"),
    ({"floating_lookahead": -1.0}, "floating_lookahead"),
]


@pytest.mark.parametrize(("kw", "name"), REJECTED, ids=[f"{n}={kw}" for kw, n in REJECTED])
def test_rejected_configs_name_the_parameter(kw, name):
    with pytest.raises(ValueError, match=rf"NavConfig\.{name}\b"):
        NavConfig(**kw)
    with pytest.raises(ValueError, match=rf"NavConfig\.{name}\b"):
        NavConfig.from_dict({**NavConfig().to_dict(), **kw})


def test_the_issue_cases_say_value_and_range():
    with pytest.raises(ValueError) as e:
        NavConfig(guard_slow=0.08)
    assert str(e.value) == "NavConfig.guard_slow (0.08 m) must be greater than guard_stop (0.08 m)"
    with pytest.raises(ValueError, match=r"guard_min_ratio \(0\) must be in \[1e-06, 1\]"):
        NavConfig(guard_min_ratio=0)
    with pytest.raises(ValueError, match=r"avoid_past_decay \(0 s\) must be greater than 0 s"):
        NavConfig(avoid_past_decay=0)


def _unchecked(**kw):
    """A NavConfig with ``kw`` that skipped validation (what the codec used to let in)."""
    cfg = object.__new__(NavConfig)
    for f in fields(NavConfig):
        object.__setattr__(cfg, f.name, kw.get(f.name, getattr(NavConfig(), f.name)))
    return cfg


@pytest.mark.parametrize(
    "kw",
    [{"guard_slow": 0.08}, {"guard_min_ratio": 0.0}, {"avoid_past": True, "avoid_past_decay": 0.0}],
)
def test_without_validation_the_issue_cases_crash_the_handler(kw):
    # Why they are rejected: each one raises on the first command near an obstacle.
    nav = NavigationRadic(config=_unchecked(**kw), geometry=WheelGeometry(), start_pose=(0, 0, 0))
    nav.on_encoders(0.0, 0, 0)
    nav.submit_plan(t=0.0, plan_id=1, points=((3.0, 0.0),))
    nav.on_ranges(0.0, "laser", np.array([[0.3, 0.0]]))
    with pytest.raises(ZeroDivisionError):
        for i in range(3):
            nav.on_reactive(t=0.1 * i, v=0.3, w=0.0)


# --- through the command line: python -m radic --scenario square --<flag> ... ------


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--speed", "0"], "NavConfig.speed (0 m/s) must be greater than 0 m/s"),
        (["--epsilon", "0"], "NavConfig.epsilon (0 m) must be greater than 0 m"),
        (["--epsilon", "-1"], "NavConfig.epsilon must be a finite number >= 0 m"),
        (["--floating-epsilon", "0.1"], "NavConfig.floating_epsilon (0.1 m) must be greater"),
        (["--floating-lookahead", "nan"], "NavConfig.floating_lookahead"),
        (["--goal-gain", "1e300"], "NavConfig.goal_gain (1e+300) must be at most 1e+06"),
        (["--goal-gain", "inf"], "NavConfig.goal_gain"),
        (["--goal-clearance", "-1"], "NavConfig.goal_clearance"),
        (["--reactive-range", "-1"], "--reactive-range must be >= 0 m"),
        (["--reactive-range", "nan"], "--reactive-range must be >= 0 m"),
        (["--max-plan-points", "0"], "NavConfig.max_plan_points"),
        (["--goal-timeout", "-1"], "--goal-timeout"),
        (["--silence-timeout", "0"], "--silence-timeout"),
        (["--status-period", "inf"], "--status-period"),
        (["--sensor-period", "-1"], "--sensor-period"),
        (["--field-falloff", "nan"], "--field-falloff"),
        (["--set", "speed=0"], "task.speed"),
        (["--set", "epsilon=-1"], "task.epsilon"),
    ],
)
def test_cli_reports_bad_values_and_exits_2(argv, needle, capsys):
    assert cli(["--scenario", "square", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("radic: ") and needle in err, err


def test_default_config_is_valid():
    assert NavConfig() == NavConfig.from_dict(NavConfig().to_dict())
    kw = configure(build_parser().parse_args([]))
    RadicNode(**kw)


@pytest.mark.parametrize("name", SCENARIOS)
def test_shipped_scenarios_configure(name):
    sc = load_scenario(name)
    for robot in sc.robots:
        kw = configure(build_parser().parse_args(["--scenario", name, "--robot", robot.id]))
        node = RadicNode(**kw)
        cfg = node.nav.config
        assert (cfg.speed, cfg.epsilon) == (sc.task.speed, sc.task.epsilon)
        assert cfg.floating_points == sc.task.floating_points
        assert cfg.avoid_past == sc.task.avoid_past


def test_scenario_switches_configure_too():
    # the task keys --set maps, at values the scenario accepts
    for sets in (
        ["avoid_past=true", "floating_points=true", "goal_timeout=0.5"],
        ["epsilon=1.0", "speed=0.01"],  # eps' follows a large eps
    ):
        argv = ["--scenario", "square"]
        for s in sets:
            argv += ["--set", s]
        RadicNode(**configure(build_parser().parse_args(argv)))


# --- boundary-valid configs run ------------------------------------------------------

BOUNDARY = {
    "slow-just-above-stop": {"guard_stop": 0.08, "guard_slow": math.nextafter(0.08, 1.0)},
    "stop-0-slow-max": {"guard_stop": 0.0, "guard_slow": NAV_MAX_REACH},
    "min-ratio-floor": {"guard_min_ratio": NAV_MIN_RATIO},
    "min-ratio-1": {"guard_min_ratio": 1.0},
    "max-gains": {
        "goal_gain": NAV_MAX_GAIN,
        "reactive_gain": NAV_MAX_GAIN,
        "reactive_urgency": NAV_MAX_GAIN,
        "avoid_past_gain": NAV_MAX_GAIN,
        "guard_min_ratio": NAV_MIN_RATIO,
        "avoid_past": True,
    },
    "avoid-past-fast-decay": {
        "avoid_past": True,
        "avoid_past_decay": 1e-9,
        "avoid_past_spacing": 0.0,
        "avoid_past_min_strength": 1e-300,
    },
    "avoid-past-slow-decay": {
        "avoid_past": True,
        "avoid_past_decay": 1e6,
        "avoid_past_min_strength": 1.0 - 1e-9,
        "avoid_past_radius": 0.0,
    },
    "max-goal-move": {"goal_max_move": NAV_MAX_REACH, "goal_clearance": 1.0},
    "zeros": {
        "guard_half_width": 0.0,
        "guard_decel": 0.0,
        "guard_max_speed": 0.0,
        "guard_max_age": 0.0,
        "reactive_horizon": 0.0,
        "reactive_gain": 0.0,
        "reactive_urgency": 0.0,
        "heading_gain": 0.0,
        "max_turn_rate": 0.0,
        "turn_in_place_angle": 0.0,
        "goal_gain": 0.0,
        "goal_blocked": 0.0,
        "goal_clearance": 0.0,
        "goal_max_move": 0.0,
        "floating_c": 0.0,
        "floating_lookahead": 0.0,
        "avoid_past_spacing": 0.0,
        "avoid_past_radius": 0.0,
        "avoid_past_gain": 0.0,
        "guard_stop": 0.0,
    },
    "floating-everything": {
        "floating_points": True,
        "floating_type2": True,
        "reactive_invert": True,
        "follow_reactive_speed": True,
        "goal_timeout": 1e-9,
        "epsilon": 1e-9,
        "floating_epsilon": 2e-9,
        "speed": 1e-6,
    },
}


@pytest.mark.parametrize("kw", BOUNDARY.values(), ids=BOUNDARY.keys())
def test_boundary_configs_run_closed_loop_without_raising(kw):
    # The §5.3 box on the path: the guard, the reactive weight and goal moving all act.
    # Warnings are errors (pyproject), so a NaN numpy noticed fails the test too.
    sc = load_scenario("obstruct")
    sim = Simulation(scenario=sc)
    spec, task = sc.robots[0], sc.task
    cfg = NavConfig(**{"speed": task.speed, "epsilon": task.epsilon, **kw})
    node = RadicNode(
        robot=spec.id,
        nav_config=cfg,
        geometry=WheelGeometry.from_params(spec.params.to_dict()),
        start_pose=spec.start,
    )
    # (1.55, 0) lies in the box: the goal is moved clear of it
    plan = ((1.0, 0.3), (1.55, 0.0), *task.points, (0.0, 0.0))
    node.nav.submit_plan(t=0.0, plan_id=1, points=plan)
    reactive = ReactiveLayer(rng=np.random.default_rng(0))
    sent = 0
    while sim.t < 15.0:
        for o in sim.step():
            if o.kind == "encoders":
                out = node.on_encoders(Encoders(t=o.t, left=o.data["left"], right=o.data["right"]))
            elif o.kind in ("sonar", "scan"):
                msg = Sonar(t=o.t, **o.data) if o.kind == "sonar" else Scan(t=o.t, **o.data)
                (node.on_sonar if o.kind == "sonar" else node.on_scan)(msg)
                rv, rw = reactive.step(msg)
                out = node.on_reactive(CmdVel(t=o.t, v=rv, w=rw))
                sent += 1
            else:
                continue
            for key, m in out:
                if key == node.k_cmd:
                    assert math.isfinite(m.v) and math.isfinite(m.w), (m, kw)
                    sim.command(spec.id, m.v, m.w)
    assert sent > 50 and node.commands == sent
    # also the guard's helpers on points right at the robot, ahead and behind
    pts = np.array([[0.0, 0.0], [0.081, 0.0], [0.5, 0.1], [-0.3, 0.0]])
    node.nav.on_ranges(sim.t, "laser", pts, (-math.pi / 2, math.pi / 2))
    for v, w in ((0.3, 0.0), (0.0, 1.0), (-0.1, 0.5), (0.0, 0.0), (0.2, -3.0)):
        cv, cw, _ = node.nav.on_reactive(t=sim.t, v=v, w=w)
        assert math.isfinite(cv) and math.isfinite(cw)
