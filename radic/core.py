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
* **Preemption happens between updates.** The deliberative layer may change M while
  no update runs (an update's own loop refuses it: the lazy visit's heap holds seqs
  and active goals): :meth:`GoalMemory.cancel` removes goals whose conditions did not
  hold (their dependents keep the closure minus them, exactly as above; a plan is
  cancelled by a predicate over its goals' values, :meth:`GoalMemory.cancel_where`);
  :meth:`GoalMemory.insert_before` puts a new goal in front of a target (the new goal
  takes over the target's direct blockers and the target is blocked by it, so the
  target resumes once the new goal leaves M; repeated calls before the same target
  queue a chain in call order); :meth:`GoalMemory.set_blockers` (and
  ``add_blocker``/``remove_blocker``) rewrites one goal's *direct* blockers, and the
  closures of the goals it blocks follow. Each of these validates first and leaves M
  untouched when it raises :class:`GoalError` (unknown goal, self-blocking, cycle).
  M's order is ``seq`` order; an insertion renumbers M (O(|M|), fine for the
  deliberative layer's rate, and seqs stay dense ints, so the heap needs no float
  ties). :class:`Radic`'s ``cancel``/``cancel_where`` report what they remove as
  :class:`Removal` s with cause ``cancelled`` (neither a condition that held nor
  ``superseded``), returned and also put at the front of the next update's
  :attr:`Radic.removed`. :meth:`GoalMemory.extend` additionally accepts blockers
  later in the same batch (the batch must then be acyclic) and is all-or-nothing.

Exceptions::

    RadicError (ValueError)
    └── GoalError      a goal or a blocking relation is malformed
"""

from __future__ import annotations

import heapq
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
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
    "RemovalCause",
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
    seq: int = -1  # position in M (M's order), assigned on insertion; insert_before renumbers

    @property
    def active(self) -> bool:
        """True when B_G is empty (the goal takes part in action selection)."""
        return not self.blocked_by


class RemovalCause(StrEnum):
    """Why a goal left M."""

    MET = "met"  # one of its goal conditions held (Removal.condition)
    SUPERSEDED = "superseded"  # the strategy retired it (a new plan replaced it)
    CANCELLED = "cancelled"  # the deliberative layer cancelled it (Radic.cancel)


@dataclass(frozen=True, slots=True)
class Removal:
    """A goal left M: ``condition`` is the one that held, or None when a strategy
    superseded it (e.g. a new plan replaced the old one) or the deliberative layer
    cancelled it. ``cause`` tells the three apart; it defaults from ``condition``
    (``MET`` with one, ``SUPERSEDED`` without), so ``Removal(g, None)`` keeps its meaning.
    """

    goal: Goal[Any]
    condition: Condition | None
    cause: RemovalCause = RemovalCause.MET

    def __post_init__(self) -> None:
        if self.condition is None and self.cause is RemovalCause.MET:
            object.__setattr__(self, "cause", RemovalCause.SUPERSEDED)
        elif self.condition is not None and self.cause is not RemovalCause.MET:
            raise RadicError(f"a removal whose condition held has cause met, not {self.cause}")

    @property
    def reason(self) -> str:
        """The condition's name, or ``"superseded"`` / ``"cancelled"``."""
        return self.condition.name if self.condition is not None else self.cause.value


class GoalMemory:
    """M: the ordered goal memory with the blocking relation.

    Iteration is in M's order (insertion order, with :meth:`insert_before` placing a
    goal in front of another); ``seq`` increases along it. Active goals (B_G empty) are
    tracked so the lazy visit costs O(active). Operations are O(1) or O(degree) in the
    blocking relation except :meth:`blocking_goals` (O(|B_G|)), :meth:`insert_before`
    (O(|M|): renumbering), :meth:`set_blockers` when it adds a blocker (O(goals the
    goal blocks): cycle check) and :meth:`check` (O(|M| + relation)).
    """

    def __init__(self) -> None:
        self._goals: dict[Goal[Any], None] = {}
        self._active: dict[Goal[Any], None] = {}
        self._dependents: dict[Goal[Any], set[Goal[Any]]] = {}
        self._seq = 0
        # True while Radic.update's loop runs: its heap holds seqs and active goals
        self._visiting = False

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
        """M <- M + goals, appended in order. Each goal's ``blocked_by`` must already be
        set and refer to goals in M or in ``goals`` (a later one too, as long as the
        batch has no cycle). Raises GoalError, adding nothing, when a goal is already
        in M (or twice in ``goals``), blocks itself, is blocked by a goal in neither,
        or the batch has a cycle."""
        batch = list(goals)
        pos: dict[Goal[Any], int] = {}
        for i, g in enumerate(batch):
            if g in self._goals or g in pos:
                raise GoalError("goal added to M twice")
            pos[g] = i
        forward = False
        for i, g in enumerate(batch):
            if g in g.blocked_by:
                raise GoalError("a goal cannot block itself")
            for b in g.blocked_by:
                if b in self._goals:
                    continue
                j = pos.get(b)
                if j is None:
                    raise GoalError("blocking goal is not in M")
                if j > i:
                    forward = True
        # Blockers only in M or earlier in the batch cannot close a cycle.
        if forward and _has_cycle(batch, pos):
            raise GoalError("the new goals' blocking relation has a cycle")
        dependents = self._dependents
        for g in batch:
            g.seq = self._seq
            self._seq += 1
            self._goals[g] = None
            dependents[g] = set()
        for g in batch:
            for b in g.blocked_by:
                dependents[b].add(g)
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

    def where(self, predicate: Callable[[Goal[Any]], bool]) -> list[Goal[Any]]:
        """The goals of M satisfying ``predicate``, in M's order."""
        return [g for g in self._goals if predicate(g)]

    # --- preemption: the deliberative layer's changes, between updates

    def _between_updates(self, what: str) -> None:
        if self._visiting:
            raise RadicError(f"{what} during an update's loop; call it between updates")

    def cancel(self, goals: Iterable[Goal[Any]]) -> list[Goal[Any]]:
        """M <- M - goals for goals whose conditions did not hold; like :meth:`remove`,
        each goal they blocked keeps its B_G minus them. Returns the goals that became
        active, in M's order. Raises GoalError, cancelling nothing, when one of
        ``goals`` is not in M."""
        self._between_updates("cancel")
        gone = list(dict.fromkeys(goals))
        for g in gone:
            if g not in self._goals:
                raise GoalError("cancelled goal is not in M")
        became: list[Goal[Any]] = []
        for g in sorted(gone, key=_seq):
            became += self.remove(g)
        # a goal freed by one cancellation may be cancelled by a later one
        return sorted((g for g in became if g in self._goals), key=_seq)

    def cancel_where(self, predicate: Callable[[Goal[Any]], bool]) -> list[Goal[Any]]:
        """Cancel every goal satisfying ``predicate`` (e.g. a whole plan: for navigation
        ``lambda g: g.ordered and g.value.plan_id == 3``); returns the goals that
        became active, in M's order. :meth:`where` with the same predicate first gives
        the goals it cancels."""
        return self.cancel(self.where(predicate))

    def insert_before(self, new_goal: Goal[Any], target: Goal[Any]) -> None:
        """Put ``new_goal`` into M right in front of ``target`` (typically the active
        goal): it takes over target's direct blockers and target is blocked by it, so
        target is inactive until ``new_goal`` leaves M; in M's order ``new_goal`` sits
        after the goals before target. Calling it again with the same target queues
        the next goal behind the previous one (a chain in call order). O(|M|).

        Raises GoalError, changing nothing, when target is not in M, ``new_goal``
        already is, or ``new_goal.blocked_by`` is not empty (its blockers are
        target's; use :meth:`set_blockers` afterwards for others)."""
        self._between_updates("insert_before")
        if target not in self._goals:
            raise GoalError("insert_before: target is not in M")
        if new_goal in self._goals or new_goal is target:
            raise GoalError("goal added to M twice")
        if new_goal.blocked_by:
            raise GoalError("insert_before: the new goal's blocked_by must be empty")
        dependents = self._dependents
        inherited = target.blocked_by
        for b in inherited:
            dependents[b].discard(target)
            dependents[b].add(new_goal)
        new_goal.blocked_by = set(inherited)
        dependents[new_goal] = {target}
        target.blocked_by = {new_goal}
        self._active.pop(target, None)
        if not new_goal.blocked_by:
            self._active[new_goal] = None
        # dict order is M's order, so M is rebuilt; seqs stay dense and sorted along it
        goals: dict[Goal[Any], None] = {}
        n = 0
        for g in self._goals:
            if g is target:
                new_goal.seq = n
                goals[new_goal] = None
                n += 1
            g.seq = n
            goals[g] = None
            n += 1
        self._goals = goals
        self._seq = n

    def set_blockers(self, goal: Goal[Any], blockers: Iterable[Goal[Any]]) -> list[Goal[Any]]:
        """Make ``blockers`` the direct blocking goals of ``goal`` (both in M); B_G of
        ``goal`` and of every goal it blocks becomes the closure of the new relation.
        Returns ``[goal]`` when it became active, else ``[]``. Raises GoalError,
        changing nothing, for a goal not in M, a goal blocking itself or a cycle."""
        self._between_updates("set_blockers")
        new = set(blockers)
        if goal not in self._goals:
            raise GoalError("set_blockers: goal is not in M")
        if goal in new:
            raise GoalError("a goal cannot block itself")
        for b in new:
            if b not in self._goals:
                raise GoalError("blocking goal is not in M")
        old = goal.blocked_by
        added = new - old
        if added and self._blocks_any(goal, added):
            raise GoalError("set_blockers: the blocking relation would have a cycle")
        dependents = self._dependents
        for b in old - new:
            dependents[b].discard(goal)
        for b in added:
            dependents[b].add(goal)
        goal.blocked_by = new
        if new:
            self._active.pop(goal, None)
            return []
        if old:
            self._active[goal] = None
            return [goal]
        return []

    def add_blocker(self, goal: Goal[Any], blocker: Goal[Any]) -> None:
        """``blocker`` joins the direct blocking goals of ``goal`` (see
        :meth:`set_blockers`)."""
        self.set_blockers(goal, goal.blocked_by | {blocker})

    def remove_blocker(self, goal: Goal[Any], blocker: Goal[Any]) -> list[Goal[Any]]:
        """``blocker`` stops blocking ``goal`` directly (see :meth:`set_blockers`; goals
        that blocked ``goal`` only through ``blocker`` no longer do). Raises GoalError
        when it is not a direct blocker of ``goal``."""
        if goal not in self._goals or blocker not in goal.blocked_by:
            raise GoalError("remove_blocker: not a direct blocking goal of the goal")
        return self.set_blockers(goal, goal.blocked_by - {blocker})

    def _blocks_any(self, goal: Goal[Any], others: set[Goal[Any]]) -> bool:
        """True when ``goal`` is in B_G of one of ``others`` (a path of dependents)."""
        seen: set[Goal[Any]] = set()
        stack = [goal]
        while stack:
            g = stack.pop()
            for d in self._dependents[g]:
                if d in others:
                    return True
                if d not in seen:
                    seen.add(d)
                    stack.append(d)
        return False

    def check(self) -> None:
        """Raise AssertionError naming the first broken invariant of M: active goals are
        exactly those with B_G empty; blockers are in M; the dependents index mirrors
        ``blocked_by``; the relation is acyclic; seqs are unique and increase along
        M's order. O(|M| + relation); for tests, never called by the core."""
        goals = self._goals
        prev = None
        for g in goals:
            if prev is not None and not prev < g.seq:
                raise AssertionError(f"seq {g.seq} follows {prev} in M's order")
            prev = g.seq
        if prev is not None and self._seq <= prev:
            raise AssertionError(f"next seq {self._seq} is not after the last {prev}")
        active = {g for g in goals if not g.blocked_by}
        if set(self._active) != active:
            raise AssertionError("the active set is not {G in M : B_G = {}}")
        if set(self._dependents) != set(goals):
            raise AssertionError("the dependents index has entries for goals not in M")
        expected: dict[Goal[Any], set[Goal[Any]]] = {g: set() for g in goals}
        for g in goals:
            for b in g.blocked_by:
                if b not in goals:
                    raise AssertionError(f"goal seq {g.seq} is blocked by a goal not in M")
                expected[b].add(g)
        for b, deps in expected.items():
            if self._dependents[b] != deps:
                raise AssertionError(f"dependents of goal seq {b.seq} do not mirror blocked_by")
        if _has_cycle(list(goals), {g: i for i, g in enumerate(goals)}):
            raise AssertionError("the blocking relation has a cycle")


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


def _has_cycle(goals: Sequence[Goal[Any]], pos: dict[Goal[Any], int]) -> bool:
    """True when the blocking relation restricted to ``goals`` (``pos``: their index)
    has a cycle (Kahn's algorithm)."""
    indegree = [0] * len(goals)
    blocks: list[list[int]] = [[] for _ in goals]
    for i, g in enumerate(goals):
        for b in g.blocked_by:
            j = pos.get(b)
            if j is not None:
                indegree[i] += 1
                blocks[j].append(i)
    ready = [i for i, n in enumerate(indegree) if n == 0]
    done = 0
    while ready:
        i = ready.pop()
        done += 1
        for k in blocks[i]:
            indegree[k] -= 1
            if indegree[k] == 0:
                ready.append(k)
    return done < len(goals)


class Radic:
    """updateRADIC with its static memory (M, currentState, oldState).

    ``update`` runs Fig. 2 once and returns the action. Goals that left M during the
    last update are in :attr:`removed` (conditions that held, or superseded by the
    strategy), for the caller to turn into events; it starts with the goals the
    deliberative layer cancelled since the update before (:meth:`cancel`). Between
    updates, :meth:`cancel`, :meth:`cancel_where`, :meth:`insert_before` and
    :meth:`set_blockers` preempt (module docstring).
    """

    def __init__(self, *, adapter: Adapter) -> None:
        """``adapter``: the five functions (see :class:`Adapter`)."""
        self.adapter = adapter
        self.memory = GoalMemory()
        self.current_state: Any = None
        self.old_state: Any = None
        self.removed: list[Removal] = []
        self._cancelled: list[Removal] = []

    def cancel(self, goals: Iterable[Goal[Any]]) -> list[Removal]:
        """Cancel ``goals`` (all in M; see :meth:`GoalMemory.cancel`) and return their
        removals (cause ``cancelled``) in M's order. The same removals open the next
        update's :attr:`removed`: a caller turns either into events, not both."""
        gone = list(dict.fromkeys(goals))
        self.memory.cancel(gone)
        removals = [Removal(g, None, RemovalCause.CANCELLED) for g in sorted(gone, key=_seq)]
        self._cancelled += removals
        return removals

    def cancel_where(self, predicate: Callable[[Goal[Any]], bool]) -> list[Removal]:
        """Cancel every goal of M satisfying ``predicate`` (e.g. a whole plan); see
        :meth:`cancel`. With nothing matching, nothing happens and ``[]`` is returned."""
        return self.cancel(self.memory.where(predicate))

    def insert_before(self, new_goal: Goal[Any], target: Goal[Any]) -> None:
        """Put ``new_goal`` (built by the adapter, with its C_G) in front of ``target``:
        it acts instead of target from the next update until it leaves M (see
        :meth:`GoalMemory.insert_before`)."""
        self.memory.insert_before(new_goal, target)

    def set_blockers(self, goal: Goal[Any], blockers: Iterable[Goal[Any]]) -> list[Goal[Any]]:
        """Change the direct blocking goals of ``goal`` (see
        :meth:`GoalMemory.set_blockers`); returns ``[goal]`` when it became active."""
        return self.memory.set_blockers(goal, blockers)

    def update(self, r_out: Any, s_change: Any, d_goals: Any, g_strat: GoalStrategy) -> Any:
        """One call of updateRADIC(R-out, S-change, D-goals, G-strat) -> action."""
        ad = self.adapter
        removed = list(self._cancelled)  # cleared once the update has run
        new = list(ad.convert_goal(d_goals, g_strat, self.current_state))
        if new:
            for g in g_strat.relate(new, self.memory):
                removed.append(Removal(g, None, RemovalCause.SUPERSEDED))
            self.memory.extend(new)
        self.old_state = self.current_state
        self.current_state = ad.update_state(self.old_state, s_change)
        state = self.current_state
        action = ad.default_action(r_out)
        memory = self.memory
        memory._visiting = True
        try:
            for g in self._visit(g_strat.evaluate_blocked):
                held = None
                for c in g.conditions:
                    if c(g, state):
                        held = c
                        break
                if held is not None:
                    self._newly_active.extend(memory.remove(g))
                    removed.append(Removal(g, held))
                    continue
                g.value = ad.update_goal(g, r_out, s_change, state)
                if not g.blocked_by:
                    action = ad.choose_action(g, action)
        finally:
            memory._visiting = False
        self.removed = removed
        self._cancelled = []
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
