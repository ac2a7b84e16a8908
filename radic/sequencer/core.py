"""The sequencer adapter (Fig. 3-B): RADIC between a sequencer of discrete steps and the
reactive layer, on the same core (:mod:`radic.core`).

A deliberative component sends symbolic steps (``goto``, ``face``, ``wait``, ``seek``;
:class:`Step`); this adapter maps each to a continuous goal for the reactive layer
(F2 of the paper: discrete actions to continuous motion) with a goal condition of its
own kind. The five functions:

* ``convert_goal``: the steps of one message -> one goal each, in M in order (the
  ordered strategy, :class:`radic.core.OrderedBlocking`: B_Gi = {G_j | j < i}, so one
  step acts at a time; a message appended queues its goals behind, one that replaces
  retires the goals before it). C_G by kind:

  ==========  ==========================================================================
  goto        within: the navigator (below) reports the place reached, i.e. within(ε)
              of it (the navigation adapter's own condition, ε the task's epsilon); it
              may report a point it moved clear of an obstacle (§5.3) or, with a goal
              timeout, skip it (condition ``unreachable``)
  face        facing: the heading error is within δ (``face_tolerance`` [rad])
  wait        waited: T seconds of sim time (RADIC's clock) have passed since the goal
              became active
  seek        strength: the field detector reads >= s; or ``exhausted``: the search
              (:mod:`radic.sequencer.search`) swept the whole area without such a
              reading (the step is then skipped)
  ==========  ==========================================================================

* ``update_state``: currentState is S-change as the process sees it: RADIC's clock, the
  map-frame pose (dead reckoning, §4.3.1), the field detector's reading at that pose
  (§5.4: itself a RADIC on the same core, :class:`radic.virtual_sensors.FieldRadic`)
  and what the navigator reported in the previous update.
* ``default_action``: the reactive command, passed through unless a goal acts.
* ``update_goal``: the active goal's activation time; for goto and seek the point to
  drive to (seek: the search's next target, from the field reading at the current
  pose), for face the heading error.
* ``choose_action``: what the active goal makes of the reactive command (a
  :class:`SeqAction`): ``nav`` (drive to a point), ``turn`` (turn on the spot by the
  heading error) or ``hold`` (stand still).

**Driving to a point reuses the navigation RADIC.** :class:`SequencerRadic` holds a
:class:`radic.navigation.NavigationRadic` (dead reckoning, range guard, blocked goals,
stall monitoring) and gives it a one-point plan for the point a ``nav`` action names:
the intercepted reactive command is combined with the goal's pull there exactly as in
§4 (the reactive layer still avoids obstacles; its range guard caps the speed). A
``turn`` sweeps nothing, so it needs no guard: v = 0, w = clip(heading_gain·error,
±max_turn_rate) with the navigation config's gains; ``hold`` sends v = w = 0. When the
reactive layer backs away from something (v < 0) its command passes in both, so a
moving obstacle can still be avoided.

**Step lifecycle** (as plans' in :meth:`radic.navigation.NavigationRadic.submit_plan`):
every accepted steps message gets exactly one terminal event, ``done`` (all its steps
reached or skipped), ``superseded`` (a message that replaces it) or ``cancelled`` (a
message with no steps and ``append`` false); an invalid message gets ``rejected`` naming
``steps[i]`` and the field, and changes nothing. Per step: ``reached`` (the condition
held: within, facing, waited, strength), ``skipped`` (unreachable, exhausted),
``stalled`` (the navigator made no progress towards a goto's place for a while), each
with the step's index and the robot's map-frame position.
"""

from __future__ import annotations

import itertools
import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple, Protocol

from geometry.angles import wrap_angle
from radic.core import Goal, GoalStrategy, OrderedBlocking, Radic
from radic.dead_reckoning import OdomPose, WheelGeometry
from radic.navigation import NavConfig, NavEvent, NavigationRadic
from radic.sequencer.search import FieldSearch, SeekConfig
from radic.virtual_sensors import FieldPoint, FieldRadic, FieldReading

__all__ = [
    "STEP_KINDS",
    "Arrived",
    "Exhausted",
    "Facing",
    "SeqAction",
    "SeqConfig",
    "SeqState",
    "SequencerAdapter",
    "SequencerRadic",
    "Step",
    "StepGoal",
    "StepBatch",
    "StepLike",
    "StepRejected",
    "Strong",
    "Unreachable",
    "Waited",
    "parse_steps",
]

STEP_KINDS = ("goto", "face", "wait", "seek")
"""The kinds of step, in the order the wire contract names them."""
NEAR_POINT = 0.05
"""[m] a face step towards a point the robot stands this near to has nothing to face."""


class StepRejected(ValueError):
    """A steps message failed validation; the text names ``steps[i]`` and the field."""


@dataclass(frozen=True)
class SeqConfig:
    """The sequencer adapter's parameters: face_tolerance δ [rad] of the facing
    condition; seek, the seek step's search (:class:`~radic.sequencer.search.SeekConfig`);
    max_steps, the most steps one message may carry."""

    face_tolerance: float = 0.05
    seek: SeekConfig = field(default_factory=SeekConfig)
    max_steps: int = 1000

    def __post_init__(self) -> None:
        """face_tolerance in (0, pi] [rad], max_steps an integer >= 1; ValueError names
        the parameter."""
        ft = self.face_tolerance
        if not (isinstance(ft, numbers.Real) and math.isfinite(ft) and 0 < ft <= math.pi):
            raise ValueError(f"SeqConfig.face_tolerance must be in (0, pi] rad, got {ft!r}")
        ms = self.max_steps
        if isinstance(ms, bool) or not isinstance(ms, numbers.Integral) or ms < 1:
            raise ValueError(f"SeqConfig.max_steps must be an integer >= 1, got {ms!r}")


# --- steps -------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Step:
    """One validated step. ``kind`` in :data:`STEP_KINDS`; ``label`` what the sequencer
    called its target (a place name, ``field``, or ""); goto: x, y [m, map frame]; face:
    ``heading`` [rad, map frame] or the point x, y [m] to face; wait: ``seconds`` [s of
    sim time]; seek: ``strength`` [1], its s (None: the adapter's default)."""

    kind: str
    label: str = ""
    x: float | None = None
    y: float | None = None
    heading: float | None = None
    seconds: float | None = None
    strength: float | None = None

    def describe(self) -> str:
        """The step as a sequencer line would say it, e.g. ``goto field-1``."""
        if self.kind == "wait":
            return f"wait {self.seconds:g}"
        if self.kind == "seek":
            return "seek field" + (f" {self.strength:g}" if self.strength is not None else "")
        if self.label:
            return f"{self.kind} {self.label}"
        if self.heading is not None:
            return f"{self.kind} {self.heading:g}"
        return f"{self.kind} {self.x:g} {self.y:g}"


@dataclass(frozen=True, slots=True)
class StepBatch:
    """D-goals: one accepted steps message (its ``plan_id``, its steps, and whether it is
    queued behind those before it, ``append``)."""

    plan_id: int
    steps: tuple[Step, ...]
    append: bool = False


class StepLike(Protocol):
    """A step as the wire gives it (:class:`protocol.messages.Step`): its ``kind`` and the
    fields of that kind, the others None."""

    @property
    def kind(self) -> str:
        """goto, face, wait or seek."""
        ...

    @property
    def place(self) -> str | None:
        """A named place (goto, face)."""
        ...

    @property
    def x(self) -> float | None:
        """A point's x [m, map frame] (goto, face)."""
        ...

    @property
    def y(self) -> float | None:
        """A point's y [m, map frame] (goto, face)."""
        ...

    @property
    def heading(self) -> float | None:
        """A heading [rad, map frame] (face)."""
        ...

    @property
    def seconds(self) -> float | None:
        """How long [s of sim time] (wait)."""
        ...

    @property
    def strength(self) -> float | None:
        """The least field strength [1] (seek)."""
        ...


FIELDS = {
    "goto": ("place", "x", "y"),
    "face": ("place", "x", "y", "heading"),
    "wait": ("seconds",),
    "seek": ("strength",),
}
"""The fields each kind of step may have (beside ``kind``)."""


def parse_steps(
    entries: Sequence[StepLike],
    *,
    places: Mapping[str, tuple[float, float]] | None = None,
    bounds: tuple[float, float, float, float] | None = None,
    bounds_margin: float = 1.0,
    has_field: bool = True,
    max_steps: int = 1000,
) -> tuple[Step, ...]:
    """Wire steps (see :class:`StepLike`) -> :class:`Step` s, or :class:`StepRejected`
    naming ``steps[i]`` and the field.

    Each kind takes the fields of :data:`FIELDS` and no others. A goto or face with a
    place name and no point takes the place's (x, y [m, map frame]) from ``places``;
    points must lie within ``bounds_margin`` [m] of the world's ``bounds`` (xmin, ymin,
    xmax, ymax) [m] when they are known; a seek needs the field detector (``has_field``)
    and the bounds (it sweeps them); wait seconds and seek strengths must be > 0."""
    if len(entries) > max_steps:
        raise StepRejected(f"steps: {len(entries)} steps, more than max_steps={max_steps}")
    return tuple(
        _parse_step(i, e, places or {}, bounds, bounds_margin, has_field)
        for i, e in enumerate(entries)
    )


def _parse_step(
    i: int,
    e: StepLike,
    places: Mapping[str, tuple[float, float]],
    bounds: tuple[float, float, float, float] | None,
    margin: float,
    has_field: bool,
) -> Step:
    def err(fld: str, detail: str) -> StepRejected:
        return StepRejected(f"steps[{i}].{fld}: {detail}")

    kind = e.kind
    if kind not in FIELDS:
        raise err("kind", f"{_quote(kind)} is not one of {', '.join(STEP_KINDS)}")
    for fld in ("place", "x", "y", "heading", "seconds", "strength"):
        value = getattr(e, fld)
        if value is None:
            continue
        if fld not in FIELDS[kind]:
            raise err(fld, f"not a field of {kind} (its fields: {', '.join(FIELDS[kind])})")
        if fld != "place" and not math.isfinite(value):
            raise err(fld, f"not a finite number ({value})")
    label = e.place or ""

    def point() -> tuple[float, float]:
        if (e.x is None) != (e.y is None):
            raise err("y" if e.y is None else "x", f"{kind} to a point needs both x and y")
        if e.x is not None and e.y is not None:
            x, y = float(e.x), float(e.y)
            fld = "x"
        else:
            if not e.place:
                raise err("place", f"{kind} needs a place or a point x, y")
            if e.place not in places:
                known = ", ".join(sorted(places)) or "none known"
                raise err("place", f"no place {_quote(e.place)} ({known})")
            x, y = places[e.place]
            fld = "place"
        if bounds is not None:
            x0, y0, x1, y1 = bounds
            if not (x0 - margin <= x <= x1 + margin and y0 - margin <= y <= y1 + margin):
                raise err(
                    fld,
                    f"point ({x:g}, {y:g}) is outside the world's bounds "
                    f"[{x0:g}, {y0:g}, {x1:g}, {y1:g}] by more than {margin:g} m",
                )
        return x, y

    if kind == "goto":
        x, y = point()
        return Step("goto", label, x=x, y=y)
    if kind == "face":
        if e.heading is not None:
            if e.x is not None or e.y is not None or e.place is not None:
                raise err("heading", "face takes a heading, or a point or place, not both")
            return Step("face", label, heading=wrap_angle(float(e.heading)))
        x, y = point()
        return Step("face", label, x=x, y=y)
    if kind == "wait":
        if e.seconds is None or e.seconds <= 0:
            raise err("seconds", f"wait needs seconds > 0, got {e.seconds}")
        return Step("wait", label, seconds=float(e.seconds))
    if not has_field:
        raise err("kind", "seek needs the field detector, and no field points are configured")
    if bounds is None:
        raise err("kind", "seek sweeps the world's bounds, and none are known")
    if e.strength is not None and e.strength <= 0:
        raise err("strength", f"must be > 0, got {e.strength}")
    return Step("seek", "field", strength=None if e.strength is None else float(e.strength))


def _quote(text: str, most: int = 60) -> str:
    """``repr(text)``, cut to ``most`` characters: a hostile name must not flood the log."""
    r = repr(text)
    return r if len(r) <= most else r[: most - 3] + "..."


# --- values ------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class SeqState:
    """S-change and currentState: t [s, RADIC's clock], the pose x, y [m], theta [rad] in
    the map frame, the field detector's ``strength`` [1] there (None without a
    detector), and the navigator's events of the previous update (``nav``)."""

    t: float
    x: float
    y: float
    theta: float
    strength: float | None = None
    nav: tuple[NavEvent, ...] = ()


class SeqAction(NamedTuple):
    """The action: ``mode`` pass (the reactive command as it is), nav (drive to the point
    x, y [m, map frame] as the navigator's plan ``nav_id``), turn (on the spot by the
    heading error ``err`` [rad]) or hold (stand still); the intercepted reactive command
    v_r [m/s], w_r [rad/s]."""

    mode: str
    v_r: float
    w_r: float
    nav_id: int | None = None
    x: float = 0.0
    y: float = 0.0
    err: float = 0.0


@dataclass(eq=False, slots=True)
class StepGoal:
    """A goal's value: the message's ``plan_id``, the step's ``index`` in it and the
    ``step``; ``activated_t`` [s, RADIC's clock] once active; for goto and seek the point
    driven to (``target`` [m, map frame]) as the navigator's plan ``nav_id``; for face
    the heading error ``err`` [rad]; for seek the ``search`` and its threshold
    ``strength`` s [1]."""

    plan_id: int
    index: int
    step: Step
    activated_t: float | None = None
    target: tuple[float, float] | None = None
    nav_id: int | None = None
    err: float = 0.0
    search: FieldSearch | None = None
    strength: float = 0.0


# --- goal conditions ---------------------------------------------------------------


def _nav_said(goal: Goal[StepGoal], state: SeqState, kinds: tuple[str, ...]) -> bool:
    nav_id = goal.value.nav_id
    return nav_id is not None and any(e.plan_id == nav_id and e.kind in kinds for e in state.nav)


@dataclass(frozen=True, slots=True)
class Arrived:
    """goto: the navigator reported its plan to the place reached (within ε, or at the
    point it moved the place to, clear of an obstacle)."""

    name: str = "within"

    def __call__(self, goal: Goal[StepGoal], state: SeqState) -> bool:
        """True when the navigator reported this goal's point reached."""
        return _nav_said(goal, state, ("reached", "moved"))


@dataclass(frozen=True, slots=True)
class Unreachable:
    """goto: the navigator gave the place up (its goal timeout) or refused it."""

    name: str = "unreachable"

    def __call__(self, goal: Goal[StepGoal], state: SeqState) -> bool:
        """True when the navigator skipped or rejected this goal's point."""
        return _nav_said(goal, state, ("skipped", "rejected"))


def heading_error(step: Step, state: SeqState) -> float:
    """The face step's heading error [rad]: the heading to face (``step.heading``, or
    towards the point) minus the robot's; 0 next to the point (nothing to face)."""
    if step.heading is not None:
        want = step.heading
    else:
        assert step.x is not None and step.y is not None
        dx, dy = step.x - state.x, step.y - state.y
        if math.hypot(dx, dy) < NEAR_POINT:
            return 0.0
        want = math.atan2(dy, dx)
    return wrap_angle(want - state.theta)


@dataclass(frozen=True, slots=True)
class Facing:
    """face: |heading error| <= ``tolerance`` δ [rad]."""

    tolerance: float
    name: str = "facing"

    def __call__(self, goal: Goal[StepGoal], state: SeqState) -> bool:
        """True when the robot faces the step's heading or point within δ."""
        return abs(heading_error(goal.value.step, state)) <= self.tolerance


@dataclass(frozen=True, slots=True)
class Waited:
    """wait: ``seconds`` T [s of sim time] since the goal became active."""

    seconds: float
    name: str = "waited"

    def __call__(self, goal: Goal[StepGoal], state: SeqState) -> bool:
        """True once T seconds have passed since activation."""
        a = goal.value.activated_t
        return a is not None and state.t - a >= self.seconds


@dataclass(frozen=True, slots=True)
class Strong:
    """seek: the field detector reads at least ``strength`` s [1]."""

    strength: float
    name: str = "strength"

    def __call__(self, goal: Goal[StepGoal], state: SeqState) -> bool:
        """True when the current reading is >= s."""
        return state.strength is not None and state.strength >= self.strength


@dataclass(frozen=True, slots=True)
class Exhausted:
    """seek: the search swept the whole area and never read s."""

    name: str = "exhausted"

    def __call__(self, goal: Goal[StepGoal], state: SeqState) -> bool:
        """True once the step's search is exhausted."""
        s = goal.value.search
        return s is not None and s.exhausted


REACHED = frozenset(("within", "facing", "waited", "strength"))
"""Condition names that mean the step was done (the others skip it)."""


# --- the adapter -------------------------------------------------------------------


class SequencerAdapter:
    """The five functions for discrete steps (see the module docstring)."""

    def __init__(
        self, *, config: SeqConfig, bounds: tuple[float, float, float, float] | None
    ) -> None:
        """``config``; the world's ``bounds`` (xmin, ymin, xmax, ymax) [m, map frame] the
        seek step sweeps (None: no seek)."""
        self.config = config
        self.bounds = bounds
        self._nav_ids = itertools.count(1)

    def next_nav_id(self) -> int:
        """A fresh plan id for the navigator (ids the sequencer's own plans never see)."""
        return next(self._nav_ids)

    def convert_goal(
        self, d_goals: StepBatch | None, g_strat: GoalStrategy, state: SeqState | None
    ) -> list[Goal[StepGoal]]:
        """F2: each step of the message -> one ordered goal with its kind's C_G."""
        if d_goals is None:
            return []
        out = []
        for i, step in enumerate(d_goals.steps):
            value = StepGoal(d_goals.plan_id, i, step)
            out.append(Goal(value, self._conditions(value)))
        return out

    def _conditions(self, value: StepGoal) -> tuple[Any, ...]:
        step = value.step
        if step.kind == "goto":
            return (Arrived(), Unreachable())
        if step.kind == "face":
            return (Facing(self.config.face_tolerance),)
        if step.kind == "wait":
            assert step.seconds is not None
            return (Waited(step.seconds),)
        s = step.strength if step.strength is not None else self.config.seek.strength
        value.strength = s
        return (Strong(s), Exhausted())

    def update_state(self, state: SeqState | None, s_change: SeqState | None) -> SeqState:
        """S-change as it is (the process computes it); before any, the old state."""
        if s_change is not None:
            return s_change
        return state if state is not None else SeqState(0.0, 0.0, 0.0, 0.0)

    def default_action(self, r_out: tuple[float, float]) -> SeqAction:
        """The reactive (v [m/s], w [rad/s]), passed through."""
        return SeqAction("pass", r_out[0], r_out[1])

    def update_goal(
        self, goal: Goal[StepGoal], r_out: Any, s_change: Any, state: SeqState
    ) -> StepGoal:
        """Activation time; the point to drive to (goto, seek); the heading error (face)."""
        g = goal.value
        if not goal.active:
            return g
        if g.activated_t is None:
            g.activated_t = state.t
        step = g.step
        if step.kind == "goto":
            if g.nav_id is None:
                assert step.x is not None and step.y is not None
                g.target, g.nav_id = (step.x, step.y), self.next_nav_id()
        elif step.kind == "face":
            g.err = heading_error(step, state)
        elif step.kind == "seek":
            if g.search is None:
                assert self.bounds is not None
                g.search = FieldSearch(
                    config=self.config.seek, bounds=self.bounds, start=(state.x, state.y), t=state.t
                )
            if state.strength is not None:
                g.search.update(state.t, state.x, state.y, state.theta, state.strength)
            if g.search.target != g.target:
                g.target = g.search.target
                g.nav_id = self.next_nav_id() if g.target is not None else None
        return g

    def choose_action(self, goal: Goal[StepGoal], action: SeqAction) -> SeqAction:
        """The active step's action on top of the reactive command."""
        g = goal.value
        kind = g.step.kind
        if kind in ("goto", "seek") and g.target is not None and g.nav_id is not None:
            return SeqAction("nav", action.v_r, action.w_r, g.nav_id, g.target[0], g.target[1])
        if kind == "face":
            return SeqAction("turn", action.v_r, action.w_r, err=g.err)
        return SeqAction("hold", action.v_r, action.w_r)


# --- the sequencer RADIC -----------------------------------------------------------


@dataclass(slots=True)
class _Track:
    """An applied steps message not yet ended: its id and how many steps are left."""

    plan_id: int
    left: int


class SequencerRadic:
    """The sequencer RADIC as one pure object: the navigation RADIC beneath (dead
    reckoning, range guard, driving to points), the field detector, the core with
    :class:`SequencerAdapter`, the steps' lifecycle, events and status. The node feeds
    it messages' values (see the module docstring)."""

    def __init__(
        self,
        *,
        nav_config: NavConfig,
        geometry: WheelGeometry,
        start_pose: tuple[float, float, float],
        bounds: tuple[float, float, float, float] | None = None,
        places: Mapping[str, tuple[float, float]] | None = None,
        field_points: Sequence[FieldPoint] = (),
        falloff: float = 0.5,
        config: SeqConfig | None = None,
    ) -> None:
        """``nav_config`` for driving to points; robot ``geometry``; ``start_pose`` (x
        [m], y [m], theta [rad], map frame); the world's ``bounds`` [m] (the seek sweeps
        them; steps' points beyond them are refused); named ``places`` (x, y [m]);
        ``field_points`` and ``falloff`` [1/m] of the field detector (none: no seek);
        ``config``."""
        self.config = config or SeqConfig()
        self.bounds = bounds
        self.places = dict(places or {})
        self.nav = NavigationRadic(
            config=nav_config, geometry=geometry, start_pose=start_pose, bounds=bounds
        )
        self.field = (
            FieldRadic(
                geometry=geometry,
                start_pose=start_pose,
                points=field_points,
                falloff=falloff,
                odom=self.nav.odom,
            )
            if field_points
            else None
        )
        self.adapter = SequencerAdapter(config=self.config, bounds=bounds)
        self.core = Radic(adapter=self.adapter)
        self._append = OrderedBlocking(append=True)
        self._replace = OrderedBlocking(append=False)
        self._pending: list[StepBatch] = []
        self._plans: list[_Track] = []
        self._last_id = 0
        self.reached = 0
        self.skipped = 0
        self.total = 0
        self.changes = 0
        """Moves whenever the goal memory changes (a message accepted, applied or ended,
        a step done)."""
        self._nav_id: int | None = None  # the navigator's current plan
        self._nav_events: tuple[NavEvent, ...] = ()
        self.last_reading: FieldReading | None = None

    # inputs
    def on_encoders(self, t: float, left: int, right: int) -> OdomPose:
        """Feed one cumulative encoder reading (ticks) at sim time t [s]."""
        return self.nav.on_encoders(t, left, right)

    def on_ranges(
        self,
        t: float,
        source: str,
        points: Any,
        fov: tuple[float, float] = (-math.pi, math.pi),
    ) -> None:
        """Range-sensor obstacle points (N, 2) [m, base frame] for the navigator's guard."""
        self.nav.on_ranges(t, source, points, fov)

    def submit_steps(
        self,
        *,
        t: float,
        plan_id: int,
        steps: Sequence[StepLike],
        append: bool = False,
    ) -> list[NavEvent]:
        """Accept a steps message for the next update, or refuse it; returns the events
        (the lifecycle in the module docstring)."""
        try:
            parsed = parse_steps(
                steps,
                places=self.places,
                bounds=self.bounds,
                bounds_margin=self.nav.config.bounds_margin,
                has_field=self.field is not None,
                max_steps=self.config.max_steps,
            )
        except StepRejected as e:
            return [NavEvent(t, plan_id, "rejected", None, str(e))]
        if not parsed:
            if append:  # nothing to queue: a sequencer's end-of-input marker
                return [NavEvent(t, plan_id, "done", None, "no steps to append")]
            return self._cancel(t, plan_id)
        self.changes += 1
        events: list[NavEvent] = []
        if not append:
            for old in self._pending:
                reason = f"superseded by steps {plan_id} before they started"
                events.append(NavEvent(t, old.plan_id, "superseded", None, reason))
            self._pending = []
        self._pending.append(StepBatch(plan_id, parsed, append))
        return events

    def _cancel(self, t: float, plan_id: int) -> list[NavEvent]:
        reason = f"cancelled by steps {plan_id}"
        ids = [p.plan_id for p in self._plans] + [p.plan_id for p in self._pending]
        events = [NavEvent(t, i, "cancelled", None, reason) for i in ids]
        self._pending, self._plans = [], []
        self.core.memory.discard_where(lambda g: g.ordered)
        self._last_id = plan_id
        self.total = self.reached = self.skipped = 0
        self.changes += 1
        return events

    def _apply_pending(self, t: float) -> tuple[StepBatch | None, list[NavEvent]]:
        """The next waiting message for this update (D-goals), and ``superseded`` events
        for the messages it replaces. One per update: each has its own strategy."""
        if not self._pending:
            return None, []
        batch = self._pending.pop(0)
        self.changes += 1
        events: list[NavEvent] = []
        if not batch.append:
            reason = f"superseded by steps {batch.plan_id}"
            events = [NavEvent(t, p.plan_id, "superseded", None, reason) for p in self._plans]
            self._plans = []
            self.total = self.reached = self.skipped = 0
        self._plans.append(_Track(batch.plan_id, len(batch.steps)))
        self.total += len(batch.steps)
        self._last_id = batch.plan_id
        return batch, events

    def read_field(self, t: float) -> FieldReading | None:
        """The field detector's reading at sim time t [s] (None without one)."""
        if self.field is None:
            return None
        self.last_reading = self.field.read(t)
        return self.last_reading

    def on_reactive(self, *, t: float, v: float, w: float) -> tuple[float, float, list[NavEvent]]:
        """One intercepted reactive command (v [m/s], w [rad/s]) at sim time t [s]: runs
        updateRADIC and returns the command to publish plus events."""
        nav = self.nav
        now = nav.clock(t)  # nav.on_reactive reads it again at the same t: no step
        batch, events = self._apply_pending(t)
        _, x, y, theta = nav.pose_map()
        reading = self.read_field(t)
        sense = SeqState(
            now, x, y, theta, reading.strength if reading is not None else None, self._nav_events
        )
        self._nav_events = ()
        strategy = self._append if batch is None or batch.append else self._replace
        action = self.core.update((v, w), sense, batch, strategy)
        events += self._step_events(t, sense)
        cmd_v, cmd_w, nav_events = self._command(t, action)
        self._nav_events = tuple(nav_events)
        events += self._stalls(t, nav_events, sense)
        return cmd_v, cmd_w, events

    def _command(self, t: float, action: SeqAction) -> tuple[float, float, list[NavEvent]]:
        """The action -> (v [m/s], w [rad/s]) and the navigator's events."""
        nav = self.nav
        if action.mode == "nav":
            assert action.nav_id is not None
            if action.nav_id != self._nav_id:
                self._nav_id = action.nav_id
                said = nav.submit_plan(t=t, plan_id=action.nav_id, points=((action.x, action.y),))
                rejected = [e for e in said if e.kind == "rejected"]
                if rejected:  # a point the navigator refuses: its event decides the step
                    return action.v_r, action.w_r, rejected
            return nav.on_reactive(t=t, v=action.v_r, w=action.w_r)
        if self._nav_id is not None:
            self._nav_id = None
            nav.submit_plan(t=t, plan_id=self.adapter.next_nav_id(), points=())  # cancel
        if action.mode == "pass" or action.v_r < 0.0:
            return action.v_r, action.w_r, []
        if action.mode == "turn":
            cfg = nav.config
            w = max(-cfg.max_turn_rate, min(cfg.max_turn_rate, cfg.heading_gain * action.err))
            return 0.0, w, []
        return 0.0, 0.0, []

    def _step_events(self, t: float, state: SeqState) -> list[NavEvent]:
        """Events for the steps whose conditions held in the last update (and ``done``
        for a message whose last step it was)."""
        out: list[NavEvent] = []
        for r in self.core.removed:
            if r.condition is None:
                continue  # retired by a message that replaced it (superseded above)
            g: StepGoal = r.goal.value
            name = r.condition.name
            kind = "reached" if name in REACHED else "skipped"
            reason = self._reason(g, name, state)
            out.append(NavEvent(t, g.plan_id, kind, g.index, reason, state.x, state.y))
            self.changes += 1
            if kind == "reached":
                self.reached += 1
            else:
                self.skipped += 1
            for k, track in enumerate(self._plans):
                if track.plan_id == g.plan_id:
                    track.left -= 1
                    if track.left <= 0:
                        del self._plans[k]
                        out.append(NavEvent(t, g.plan_id, "done", None, ""))
                    break
        return out

    def _reason(self, g: StepGoal, name: str, state: SeqState) -> str:
        """What an event says about why step ``g`` ended (condition ``name``)."""
        step = g.step
        if name in ("within", "unreachable"):
            said = [e.reason for e in state.nav if e.plan_id == g.nav_id and e.index is not None]
            return said[0] if said else name
        if name == "facing":
            return f"facing: heading error {heading_error(step, state):.3f} rad"
        if name == "waited":
            return f"waited {step.seconds:g} s"
        if name == "strength":
            return f"strength: field strength {state.strength:.3f} >= {g.strength:g}"
        search = g.search
        bx, by, br = search.best if search is not None else (state.x, state.y, 0.0)
        return (
            f"exhausted: swept the area; the best field strength was {max(br, 0.0):.3f} at "
            f"({bx:.2f}, {by:.2f}), below {g.strength:g}"
        )

    def _stalls(self, t: float, nav_events: Sequence[NavEvent], state: SeqState) -> list[NavEvent]:
        """A goto step's ``stalled``: the navigator made no progress towards its place."""
        out = []
        for e in nav_events:
            if e.kind != "stalled":
                continue
            for goal in self.core.memory.active():
                g: StepGoal = goal.value
                if g.nav_id == e.plan_id and g.step.kind == "goto":
                    out.append(NavEvent(t, g.plan_id, "stalled", g.index, e.reason, e.x, e.y))
        return out

    # outputs
    def active_step(self) -> StepGoal | None:
        """The step acting now, or None."""
        for goal in self.core.memory.active():
            if goal.ordered:
                value: StepGoal = goal.value
                return value
        return None

    @property
    def plan_id(self) -> int:
        """The steps message being done (the first of the queue); with none, the last
        applied (0 before any)."""
        return self._plans[0].plan_id if self._plans else self._last_id

    def status(self) -> dict[str, Any]:
        """Fields of a radic_status message (without t): ``plan_id``, ``active`` (the
        index of the step acting now), ``remaining`` steps over the current and queued
        messages, ``reached`` and ``skipped`` since the last replacement or cancel. A
        message waiting for its first update is shown with all its steps remaining."""
        if not self._plans and self._pending:
            return {
                "plan_id": self._pending[0].plan_id,
                "active": None,
                "remaining": sum(len(p.steps) for p in self._pending),
                "reached": 0,
                "skipped": 0,
            }
        active = self.active_step()
        return {
            "plan_id": self.plan_id,
            "active": active.index if active is not None else None,
            "remaining": sum(p.left for p in self._plans),
            "reached": self.reached,
            "skipped": self.skipped,
        }

    def pose_map(self) -> tuple[float, float, float, float]:
        """(t [s], x [m], y [m], theta [rad]) in the map frame (dead reckoning)."""
        return self.nav.pose_map()
