"""updateRADIC (Fig. 2 of Kramer & Scheutz) as a pure, I/O-free object.

The paper's algorithm::

    FUNCTION updateRADIC(R-out, S-change, D-goals, G-strat)
      static M <- {} ; static currentState <- {} ; static oldState <- {}
      M <- M + convertGoal(D-goals, G-strat)
      oldState <- currentState
      currentState <- updateState(S-change)
      action <- defaultAction(R-out)
      for all G in M do
        for all C in C_G do
          if C holds then M <- M - {G}
        G <- updateGoal(R-out, S-change)
        if B_G = {} then action <- chooseAction(G, action)
      return action

:class:`Radic` keeps M, currentState and oldState (the ``static`` variables) and runs
that loop; an :class:`Adapter` supplies the five functions. Choices this module makes
where Fig. 2 is silent, stated once here:

* **A removed goal does not act.** When a condition of G holds, G leaves M and the
  loop moves on: its updateGoal/chooseAction are skipped (Fig. 2's indentation would
  let a just-removed goal still act once, which contradicts "a goal G is removed from
  M when at least one of its goal conditions is met"). Conditions are evaluated in
  order; the first one that holds is reported as the reason (:class:`Removal`).
* **How B_G is maintained.** Each goal stores its *direct* blockers
  (``Goal.blocked_by``); B_G is their transitive closure (:meth:`GoalMemory.blocking_goals`).
  B_G is empty exactly when the direct set is empty. Removing G from M removes G from
  every other goal's B_G: each goal G blocked gets G's own blockers instead (so the
  closure stays the same minus G), and a goal whose direct set becomes empty becomes
  active *in the same update* — it is visited later in the same loop, as it is in
  Fig. 2 where the loop reaches later goals after earlier ones were removed. This keeps
  the ordered strategy of §4.1 (B_Gi = {G_j | j < i}) at O(1) memory per goal instead
  of O(n) (10,000 plan points would need 5·10^7 set entries written out).
* **Which goals the loop visits.** ``GoalStrategy.evaluate_blocked`` selects:
  ``True`` visits every G in M in order, exactly as written in Fig. 2 (blocked goals'
  conditions are evaluated and they are updated; only active goals choose actions).
  ``False`` visits only active goals (B_G = {}), so one update costs O(active goals),
  not O(|M|). This is a semantic choice, not only an optimisation: with the literal
  loop a blocked plan point whose condition happens to hold is dropped unvisited —
  e.g. the square's closing point (0, 0), which the robot is within epsilon of at the
  start, would be deleted at the first update. §4.1 states the intent ("a plan point
  can only become active if all previous plan points have been visited"), which the
  lazy visit implements. For goals without conditions that can hold while blocked the
  two modes give the same result.

Exceptions::

    RadicError (ValueError)
    └── GoalError      a goal or a blocking relation is malformed
"""

from __future__ import annotations

import heapq
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, Generic, Protocol, TypeVar, runtime_checkable

__all__ = [
    "Adapter",
    "Condition",
    "Goal",
    "GoalError",
    "GoalMemory",
    "GoalStrategy",
    "NoBlocking",
    "OrderedBlocking",
    "Radic",
    "RadicError",
    "Removal",
]

V = TypeVar("V")


class RadicError(ValueError):
    """Base of RADIC's errors."""


class GoalError(RadicError):
    """A goal or a blocking relation is malformed (e.g. a goal blocks itself)."""


@runtime_checkable
class Condition(Protocol):
    """A goal condition C in C_G: ``C(goal, state) -> bool``; G leaves M when one holds.

    ``name`` labels why a goal was removed (e.g. ``"within"``, ``"timeout"``).
    """

    @property
    def name(self) -> str:
        """Why a goal was removed when this condition held; read-only, so frozen
        dataclasses (whose fields are read-only to type checkers) satisfy the protocol."""
        ...

    def __call__(self, goal: Goal[Any], state: Any) -> bool:
        """True when this condition of ``goal`` holds in ``state`` (the goal is met)."""
        ...


@dataclass(eq=False, slots=True)
class Goal(Generic[V]):
    """One goal G in M.

    ``value`` is the adapter's representation (for navigation: a point and its
    robot-relative position). ``conditions`` is C_G. ``blocked_by`` holds G's direct
    blocking goals; B_G is their transitive closure (see the module docstring).
    ``ordered`` tells ordered strategies whether G takes part in the ordering
    (navigation's avoid-past repulsors do not). Identity, not value, is equality.
    """

    value: V
    conditions: tuple[Condition, ...] = ()
    blocked_by: set[Goal[Any]] = field(default_factory=set)
    ordered: bool = True
    seq: int = -1  # position in M, assigned on insertion (M's iteration order)

    @property
    def active(self) -> bool:
        """True when B_G is empty (the goal takes part in action selection)."""
        return not self.blocked_by


@dataclass(frozen=True, slots=True)
class Removal:
    """A goal left M in an update: ``condition`` is the one that held, or None when a
    strategy superseded it (e.g. a new plan replaced the old one)."""

    goal: Goal[Any]
    condition: Condition | None

    @property
    def reason(self) -> str:
        """The condition's name, or ``"superseded"``."""
        return self.condition.name if self.condition is not None else "superseded"


class GoalMemory:
    """M: the ordered goal memory with the blocking relation.

    Iteration is in insertion order. Active goals (B_G empty) are tracked so the lazy
    visit costs O(active). All operations except :meth:`blocking_goals` are O(1) or
    O(degree) in the blocking relation.
    """

    def __init__(self) -> None:
        self._goals: dict[Goal[Any], None] = {}
        self._active: dict[Goal[Any], None] = {}
        self._dependents: dict[Goal[Any], set[Goal[Any]]] = {}
        self._seq = 0

    def __len__(self) -> int:
        return len(self._goals)

    def __iter__(self) -> Iterator[Goal[Any]]:
        return iter(list(self._goals))

    def __contains__(self, goal: object) -> bool:
        return goal in self._goals

    def active(self) -> list[Goal[Any]]:
        """Goals with B_G empty, in M's order."""
        if len(self._active) < 2:
            return list(self._active)
        return sorted(self._active, key=_seq)

    def extend(self, goals: Iterable[Goal[Any]]) -> None:
        """M <- M + goals. Each goal's ``blocked_by`` must already be set and refer to
        goals in M or earlier in ``goals``."""
        for g in goals:
            if g in self._goals:
                raise GoalError("goal added to M twice")
            if g in g.blocked_by:
                raise GoalError("a goal cannot block itself")
            for b in g.blocked_by:
                if b not in self._goals:
                    raise GoalError("blocking goal is not in M")
            g.seq = self._seq
            self._seq += 1
            self._goals[g] = None
            self._dependents.setdefault(g, set())
            for b in g.blocked_by:
                self._dependents[b].add(g)
            if not g.blocked_by:
                self._active[g] = None

    def remove(self, goal: Goal[Any]) -> list[Goal[Any]]:
        """M <- M - {goal}; goal leaves every other B_G. Returns goals that became
        active."""
        if goal not in self._goals:
            return []
        del self._goals[goal]
        self._active.pop(goal, None)
        became_active: list[Goal[Any]] = []
        inherited = goal.blocked_by
        for b in inherited:
            self._dependents[b].discard(goal)
        for d in self._dependents.pop(goal, set()):
            d.blocked_by.discard(goal)
            # Keep the closure: d is still blocked by whatever blocked `goal`.
            d.blocked_by |= inherited
            for b in inherited:
                self._dependents[b].add(d)
            if not d.blocked_by:
                self._active[d] = None
                became_active.append(d)
        goal.blocked_by = set()
        return became_active

    def blocking_goals(self, goal: Goal[Any]) -> set[Goal[Any]]:
        """B_G written out (transitive closure of direct blockers); O(|B_G|)."""
        out: set[Goal[Any]] = set()
        stack = list(goal.blocked_by)
        while stack:
            g = stack.pop()
            if g not in out:
                out.add(g)
                stack.extend(g.blocked_by)
        return out

    def last(self, predicate: Callable[[Goal[Any]], bool]) -> Goal[Any] | None:
        """The last goal of M satisfying ``predicate`` (scans from the end)."""
        for g in reversed(self._goals):
            if predicate(g):
                return g
        return None

    def discard_where(self, predicate: Callable[[Goal[Any]], bool]) -> list[Goal[Any]]:
        """Remove every goal satisfying ``predicate``; returns them in M's order."""
        gone = [g for g in self._goals if predicate(g)]
        for g in gone:
            self.remove(g)
        return gone


class GoalStrategy(Protocol):
    """G-strat: relates new goals G to their blocking goals B_G (and, through the
    adapter's convert_goal, to their conditions C_G).

    ``relate(new, memory)`` sets each new goal's direct blockers (goals in ``memory``
    or earlier in ``new``) and may retire goals of ``memory`` (returned, in order).
    ``evaluate_blocked`` picks the visit mode of the update loop (module docstring).
    """

    evaluate_blocked: bool

    def relate(self, new: Sequence[Goal[Any]], memory: GoalMemory) -> list[Goal[Any]]:
        """Set the blocking goals of ``new``; return the goals of ``memory`` to retire."""
        ...


@dataclass
class OrderedBlocking:
    """§4.1's strategy: B_Gi = {G_j | j < i} over ordered goals.

    Stored as a chain (G_i directly blocked by G_{i-1}), whose closure is B_Gi. With
    ``append=False`` a new sequence of ordered goals replaces the ordered goals in M;
    with ``append=True`` it is queued behind them. Unordered goals (``ordered=False``)
    are never blocked and never block.
    """

    append: bool = False
    evaluate_blocked: bool = False

    def relate(self, new: Sequence[Goal[Any]], memory: GoalMemory) -> list[Goal[Any]]:
        """Chain the ordered goals of ``new`` behind (or instead of) those in M."""
        ordered = [g for g in new if g.ordered]
        retired: list[Goal[Any]] = []
        if ordered and not self.append:
            retired = memory.discard_where(lambda g: g.ordered)
        prev = memory.last(lambda g: g.ordered) if ordered else None
        for g in new:
            if not g.ordered:
                continue
            g.blocked_by = {prev} if prev is not None else set()
            prev = g
        return retired


@dataclass
class NoBlocking:
    """Every goal is active at once (B_G = {}); used by the field detector."""

    evaluate_blocked: bool = True

    def relate(self, new: Sequence[Goal[Any]], memory: GoalMemory) -> list[Goal[Any]]:
        """Clear the new goals' blockers."""
        for g in new:
            g.blocked_by = set()
        return []


class Adapter(Protocol):
    """The five functions that specialise updateRADIC (§3). Contracts:

    ``convert_goal(d_goals, g_strat, state) -> Sequence[Goal]``
        F1: turn the deliberative layer's goals (``d_goals``, possibly empty or None)
        from their global representation into the adapter's (e.g. robot-centric)
        one, attaching each goal's conditions C_G according to ``g_strat``. Called
        every update, before updateState, with the state of the previous update
        (None at the first). The returned goals are then related by
        ``g_strat.relate`` (which sets B_G) and appended to M. May return goals that
        do not come from D-goals (e.g. avoid-past repulsors).
    ``update_state(state, s_change) -> state``
        New currentState from the old one and the sensor change S-change (which may
        be None: "missing"). Must not mutate ``state``.
    ``default_action(r_out) -> action``
        The action with no goal involved, from the reactive output R-out. When no
        goal is active the update returns it unchanged (pass-through).
    ``update_goal(goal, r_out, s_change, state) -> value``
        The goal's new ``value`` after the state change (e.g. its robot-relative
        position; progress monitoring). The core stores it into ``goal.value``.
    ``choose_action(goal, action) -> action``
        Combine an active goal with the action chosen so far; called once per active
        goal per update, in M's order.
    """

    def convert_goal(self, d_goals: Any, g_strat: GoalStrategy, state: Any) -> Sequence[Goal[Any]]:
        """D-goals -> goals for M, each with B_G and C_G (F1); see the class docstring."""
        ...

    def update_state(self, state: Any, s_change: Any) -> Any:
        """The new current state from the old one and S-change."""
        ...

    def default_action(self, r_out: Any) -> Any:
        """The action from R-out alone, before any goal is considered."""
        ...

    def update_goal(self, goal: Goal[Any], r_out: Any, s_change: Any, state: Any) -> Any:
        """The goal's new value after the state change."""
        ...

    def choose_action(self, goal: Goal[Any], action: Any) -> Any:
        """Combine an active goal with the action chosen so far."""
        ...


def _seq(goal: Goal[Any]) -> int:
    """A goal's position in M (the sort key of M's order)."""
    return goal.seq


class Radic:
    """updateRADIC with its static memory (M, currentState, oldState).

    ``update`` runs Fig. 2 once and returns the action. Goals that left M during the
    last update are in :attr:`removed` (conditions that held, or superseded by the
    strategy), for the caller to turn into events.
    """

    def __init__(self, *, adapter: Adapter) -> None:
        """``adapter``: the five functions (see :class:`Adapter`)."""
        self.adapter = adapter
        self.memory = GoalMemory()
        self.current_state: Any = None
        self.old_state: Any = None
        self.removed: list[Removal] = []

    def update(self, r_out: Any, s_change: Any, d_goals: Any, g_strat: GoalStrategy) -> Any:
        """One call of updateRADIC(R-out, S-change, D-goals, G-strat) -> action."""
        ad = self.adapter
        removed: list[Removal] = []
        new = list(ad.convert_goal(d_goals, g_strat, self.current_state))
        if new:
            for g in g_strat.relate(new, self.memory):
                removed.append(Removal(g, None))
            self.memory.extend(new)
        self.old_state = self.current_state
        self.current_state = ad.update_state(self.old_state, s_change)
        state = self.current_state
        action = ad.default_action(r_out)
        for g in self._visit(g_strat.evaluate_blocked):
            held = None
            for c in g.conditions:
                if c(g, state):
                    held = c
                    break
            if held is not None:
                self._newly_active.extend(self.memory.remove(g))
                removed.append(Removal(g, held))
                continue
            g.value = ad.update_goal(g, r_out, s_change, state)
            if not g.blocked_by:
                action = ad.choose_action(g, action)
        self.removed = removed
        return action

    def _visit(self, evaluate_blocked: bool) -> Iterator[Goal[Any]]:
        """Goals the loop visits, in M's order (see the module docstring)."""
        newly: list[Goal[Any]] = []
        self._newly_active = newly
        memory = self.memory
        if evaluate_blocked:
            for g in memory:
                if g in memory:
                    yield g
            return
        # active() is in M's order, so already a heap on seq (seqs are unique)
        heap = [(g.seq, g) for g in memory.active()]
        seen: set[Goal[Any]] = set()
        while True:
            if newly:
                for g in newly:
                    heapq.heappush(heap, (g.seq, g))
                newly.clear()
            if not heap:
                break
            _, g = heapq.heappop(heap)
            if g in seen or g not in memory:
                continue
            seen.add(g)
            yield g
