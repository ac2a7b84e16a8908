"""A scenario's world with its robots' sensors and output schedule (pure core).

:class:`Simulation` is what the node drives: ``command(robot, v, w)`` when a cmd_vel
arrives, ``step()`` once per physics step; each step returns the outputs that fall due at
the new sim time, as plain :class:`Output` records the node turns into messages. Rates are in
Hz of sim time and are rounded to whole physics steps.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from sim.robot import CommandResult
from sim.scenario import Scenario
from sim.sensors import Laser, LaserConfig, SonarConfig, SonarRing
from sim.world import DT, SimRobot, World


@dataclass(frozen=True)
class Rates:
    """Output rates [Hz of sim time]: clock, encoders, truth. Sonar and laser rates come from
    their configs (10 Hz).

    Encoders go out at 10 Hz because a Pioneer 2's controller sends its server information
    packet (encoder counts included) every 100 ms by default (ActivMedia Pioneer 2 Operations
    Manual, "SIP cycle"); consumers integrate cumulative ticks, so a lower rate loses nothing.
    """

    clock: float = 50.0
    encoders: float = 10.0
    truth: float = 20.0


@dataclass(frozen=True)
class Output:
    """One thing to publish: ``kind`` (clock, encoders, sonar, scan, truth), the ``robot`` id
    (None for clock), sim time ``t`` [s] and the ``data`` fields."""

    kind: str
    robot: str | None
    t: float
    data: dict[str, Any]


def _period(rate: float, dt: float) -> int:
    if rate <= 0:
        raise ValueError(f"rates must be > 0 Hz, got {rate}")
    return max(1, int(round(1.0 / (rate * dt))))


class Simulation:
    """World + sensors + schedule for one scenario."""

    def __init__(
        self,
        *,
        scenario: Scenario,
        dt: float = DT,
        rates: Rates | None = None,
        sonar: SonarConfig | None = None,
        laser: LaserConfig | None = None,
    ) -> None:
        """scenario: what to simulate; dt [s]: physics step; rates: output rates; sonar/laser:
        sensor configs (P2-DX ring and LMS200-like laser by default)."""
        self.scenario = scenario
        self.world = World.from_scenario(scenario, dt=dt)
        self.rates = rates or Rates()
        self.sonar_config = sonar or SonarConfig()
        self.laser_config = laser or LaserConfig()
        self.sonars: dict[str, SonarRing] = {}
        self.lasers: dict[str, Laser] = {}
        for i, spec in enumerate(scenario.robots):
            if spec.sensors.sonar:
                self.sonars[spec.id] = SonarRing(
                    config=self.sonar_config,
                    radius=spec.params.radius,
                    rng=np.random.default_rng([scenario.seed, i, 2]),
                )
            if spec.sensors.laser:
                self.lasers[spec.id] = Laser(
                    config=self.laser_config, rng=np.random.default_rng([scenario.seed, i, 3])
                )
        self._periods = {
            "clock": _period(self.rates.clock, dt),
            "encoders": _period(self.rates.encoders, dt),
            "truth": _period(self.rates.truth, dt),
            "sonar": _period(self.sonar_config.rate, dt),
            "scan": _period(self.laser_config.rate, dt),
        }

    @property
    def t(self) -> float:
        """Sim time [s]."""
        return self.world.t

    @property
    def robots(self) -> dict[str, SimRobot]:
        """Robots by id."""
        return self.world.robots

    def command(self, robot: str, v: float, w: float) -> CommandResult:
        """Hand a motor command (v [m/s], w [rad/s]) to a robot at the current sim time."""
        return self.world.robots[robot].drive.command(v, w, self.world.t)

    def outputs_now(self, kinds: set[str] | None = None) -> list[Output]:
        """Every output at the current sim time (or just ``kinds``), due or not."""
        t = self.world.t
        out: list[Output] = []
        want = kinds or {"clock", "encoders", "truth", "sonar", "scan"}
        if "clock" in want:
            out.append(Output("clock", None, t, {}))
        for rid, robot in self.world.robots.items():
            if "encoders" in want:
                left, right = robot.drive.encoders
                out.append(Output("encoders", rid, t, {"left": left, "right": right}))
            if "truth" in want:
                x, y, th = robot.pose
                out.append(
                    Output(
                        "truth",
                        rid,
                        t,
                        {"x": x, "y": y, "theta": th, "collisions": robot.collisions},
                    )
                )
            if "sonar" in want and rid in self.sonars:
                ring = self.sonars[rid]
                lo, hi = ring.limits()  # from the robot's centre, as the ranges are
                out.append(
                    Output(
                        "sonar",
                        rid,
                        t,
                        {
                            "angles": ring.config.angles,
                            "ranges": ring.read(self.world, robot),
                            "fov": ring.config.fov,
                            "range_min": lo,
                            "range_max": hi,
                        },
                    )
                )
            if "scan" in want and rid in self.lasers:
                c = self.laser_config
                out.append(
                    Output(
                        "scan",
                        rid,
                        t,
                        {
                            "angle_min": c.angle_min,
                            "angle_increment": c.angle_increment,
                            "range_min": c.range_min,
                            "range_max": c.range_max,
                            "ranges": self.lasers[rid].read(self.world, robot),
                        },
                    )
                )
        return out

    def step(self) -> list[Output]:
        """Advance one physics step; return the outputs due at the new sim time."""
        self.world.step()
        n = self.world.steps
        due = {k for k, p in self._periods.items() if n % p == 0}
        return self.outputs_now(due) if due else []
