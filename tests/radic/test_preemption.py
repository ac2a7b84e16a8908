"""Preemption in the RADIC core: cancel goals or a plan, insert a goal before another,
change blocking relations; B_G, the active set and the dependents stay consistent."""

from __future__ import annotations

import heapq
import random
from dataclasses import dataclass

import pytest

from radic.core import (
    Goal,
    GoalError,
    GoalMemory,
    NoBlocking,
    OrderedBlocking,
    Radic,
    RadicError,
    Removal,
    RemovalCause,
)


@dataclass(frozen=True)
class Done:
    """Toy condition: the test marked the goal done (``value["done"]``)."""

    name: str = "done"

    def __call__(self, goal, state):
        return goal.value["done"]


def goal(name, *, ordered=True, plan=0):
    return Goal({"name": name, "done": False, "plan": plan}, (Done(),), ordered=ordered)


class Toy:
    """D-goals: goal names, or (name, ordered, plan) tuples; actions: the reactive
    output followed by the names of the goals that acted, in the order they acted.
    ``made`` holds the goals convert_goal built last."""

    def __init__(self):
        self.made = []

    def convert_goal(self, d_goals, g_strat, state):
        self.made = []
        for d in d_goals or ():
            name, ordered, plan = (d, True, 0) if isinstance(d, str) else d
            self.made.append(goal(name, ordered=ordered, plan=plan))
        return self.made

    def update_state(self, state, s_change):
        return (state or 0) + 1

    def default_action(self, r_out):
        return [r_out]

    def update_goal(self, goal, r_out, s_change, state):
        return goal.value

    def choose_action(self, goal, action):
        return [*action, goal.value["name"]]


def names(goals):
    return [g.value["name"] for g in goals]


def by_name(memory):
    return {g.value["name"]: g for g in memory}


def snapshot(memory):
    """Everything an operation that raises must leave untouched."""
    return (
        [(g, g.seq, frozenset(g.blocked_by)) for g in memory],
        memory.active(),
        {g: frozenset(d) for g, d in memory._dependents.items()},
        memory._seq,
    )


def chain(*goal_names, strategy=None):
    r = Radic(adapter=Toy())
    r.update("R", None, list(goal_names), strategy or OrderedBlocking())
    return r, by_name(r.memory)


# --- cancel -----------------------------------------------------------------------


def test_cancel_the_active_goal_of_a_chain_the_next_acts_in_the_next_update():
    r, g = chain("a", "b", "c")
    assert r.update("R", None, None, OrderedBlocking()) == ["R", "a"]
    removals = r.cancel([g["a"]])
    assert [(rm.goal, rm.condition, rm.cause, rm.reason) for rm in removals] == [
        (g["a"], None, RemovalCause.CANCELLED, "cancelled")
    ]
    assert r.memory.active() == [g["b"]]
    r.memory.check()
    assert r.update("R", None, None, OrderedBlocking()) == ["R", "b"]
    assert r.removed == removals  # reported once, in the next update
    assert r.update("R", None, None, OrderedBlocking()) == ["R", "b"]
    assert r.removed == []


def test_cancel_a_middle_goal_keeps_the_order_and_the_closure():
    r, g = chain("a", "b", "c", "d")
    assert r.memory.cancel([g["b"]]) == []  # b was blocked: nothing became active
    r.memory.check()
    assert names(r.memory) == ["a", "c", "d"]
    assert r.memory.blocking_goals(g["c"]) == {g["a"]}
    assert r.memory.blocking_goals(g["d"]) == {g["a"], g["c"]}
    g["a"].value["done"] = True
    assert r.update("R", None, None, OrderedBlocking()) == ["R", "c"]
    assert [(rm.goal, rm.reason) for rm in r.removed] == [(g["a"], "done")]


def test_cancel_returns_what_became_active_and_refuses_unknown_goals_whole():
    r, g = chain("a", "b", "c")
    before = snapshot(r.memory)
    with pytest.raises(GoalError, match="not in M"):
        r.cancel([g["a"], goal("outsider")])
    assert snapshot(r.memory) == before
    # a and b together: c is freed; b, freed by a's cancellation, is not reported
    assert r.memory.cancel([g["b"], g["a"], g["a"]]) == [g["c"]]
    assert names(r.memory) == ["c"] and r.memory.active() == [g["c"]]
    r.memory.check()


def test_cancel_a_whole_plan_passes_the_reactive_output_through():
    r = Radic(adapter=Toy())
    r.update("R", None, [("a", True, 1), ("b", True, 1)], OrderedBlocking())
    removals = r.cancel_where(lambda g: g.value["plan"] == 1)
    assert [(rm.goal.value["name"], rm.reason) for rm in removals] == [
        ("a", "cancelled"),
        ("b", "cancelled"),
    ]
    assert len(r.memory) == 0
    assert r.update("R", None, None, OrderedBlocking()) == ["R"]
    assert [rm.reason for rm in r.removed] == ["cancelled", "cancelled"]
    assert r.cancel_where(lambda g: True) == []


def test_cancel_the_current_plan_the_queued_one_takes_over():
    r = Radic(adapter=Toy())
    r.update("R", None, [("a", True, 1), ("b", True, 1)], OrderedBlocking())
    r.update("R", None, [("c", True, 2), ("u", False, 2)], OrderedBlocking(append=True))
    assert r.update("R", None, None, OrderedBlocking()) == ["R", "a", "u"]
    r.cancel_where(lambda g: g.ordered and g.value["plan"] == 1)
    r.memory.check()
    assert r.update("R", None, None, OrderedBlocking()) == ["R", "c", "u"]


def test_cancelled_removals_survive_an_update_that_raises():
    r, g = chain("a", "b")
    r.cancel([g["a"]])
    with pytest.raises(GoalError):
        r.update("R", None, ["c"], Bad())  # relate fails before the loop
    r.update("R", None, None, OrderedBlocking())
    assert [(rm.goal, rm.reason) for rm in r.removed] == [(g["a"], "cancelled")]


class Bad:
    evaluate_blocked = False

    def relate(self, new, memory):
        raise GoalError("refused")


# --- insert_before -----------------------------------------------------------------


def test_insert_before_the_active_goal_acts_first_then_the_old_one_resumes():
    r, g = chain("a", "b")
    x = goal("x")
    r.insert_before(x, g["a"])
    r.memory.check()
    assert names(r.memory) == ["x", "a", "b"] and r.memory.active() == [x]
    assert r.memory.blocking_goals(g["b"]) == {g["a"], x}
    assert r.update("R", None, None, OrderedBlocking()) == ["R", "x"]
    x.value["done"] = True
    # x reached: a becomes active and acts in the same update
    assert r.update("R", None, None, OrderedBlocking()) == ["R", "a"]
    assert [(rm.goal, rm.reason, rm.cause) for rm in r.removed] == [(x, "done", RemovalCause.MET)]
    g["a"].value["done"] = True
    assert r.update("R", None, None, OrderedBlocking()) == ["R", "b"]
    r.memory.check()


def test_insert_before_twice_queues_a_chain_and_works_for_blocked_targets():
    r, g = chain("a", "b", "c")
    x, y, z = goal("x"), goal("y"), goal("z")
    r.insert_before(x, g["a"])
    r.insert_before(y, g["a"])
    r.insert_before(z, g["c"])  # in the middle of the plan
    r.memory.check()
    assert names(r.memory) == ["x", "y", "a", "b", "z", "c"]
    assert [gg.seq for gg in r.memory] == sorted(gg.seq for gg in r.memory)
    assert r.memory.blocking_goals(y) == {x}
    assert r.memory.blocking_goals(z) == {x, y, g["a"], g["b"]}
    assert r.memory.blocking_goals(g["c"]) == {x, y, g["a"], g["b"], z}
    for name in ("x", "y", "a", "b", "z", "c"):
        assert r.update("R", None, None, OrderedBlocking()) == ["R", name]
        by_name(r.memory)[name].value["done"] = True
    r.update("R", None, None, OrderedBlocking())
    assert len(r.memory) == 0


def test_insert_before_an_unordered_goal_and_after_it_appending_still_chains():
    r = Radic(adapter=Toy())
    r.update("R", None, ["a", ("u", False, 0)], OrderedBlocking())
    g = by_name(r.memory)
    x = goal("x", ordered=False)
    r.insert_before(x, g["u"])
    assert r.update("R", None, None, OrderedBlocking()) == ["R", "a", "x"]
    r.update("R", None, ["b"], OrderedBlocking(append=True))
    r.memory.check()
    assert r.memory.blocking_goals(by_name(r.memory)["b"]) == {g["a"]}


def test_insert_before_refuses_bad_input_and_changes_nothing():
    r, g = chain("a", "b")
    before = snapshot(r.memory)
    with pytest.raises(GoalError, match="target"):
        r.insert_before(goal("x"), goal("outsider"))
    with pytest.raises(GoalError, match="twice"):
        r.insert_before(g["b"], g["a"])
    with pytest.raises(GoalError, match="twice"):
        r.insert_before(g["a"], g["a"])
    pre = goal("x")
    pre.blocked_by = {g["b"]}
    with pytest.raises(GoalError, match="blocked_by"):
        r.insert_before(pre, g["a"])
    assert snapshot(r.memory) == before


# --- set_blockers ------------------------------------------------------------------


def test_set_blockers_cycle_is_refused_and_memory_unchanged():
    r, g = chain("a", "b", "c")
    before = snapshot(r.memory)
    with pytest.raises(GoalError, match="cycle"):
        r.set_blockers(g["a"], [g["c"]])  # c is blocked by b, b by a
    with pytest.raises(GoalError, match="cycle"):
        r.memory.add_blocker(g["b"], g["c"])
    with pytest.raises(GoalError, match="itself"):
        r.set_blockers(g["b"], [g["b"]])
    with pytest.raises(GoalError, match="not in M"):
        r.set_blockers(g["b"], [goal("outsider")])
    with pytest.raises(GoalError, match="not in M"):
        r.set_blockers(goal("outsider"), [])
    with pytest.raises(GoalError, match="direct"):
        r.memory.remove_blocker(g["c"], g["a"])  # a blocks c only through b
    assert snapshot(r.memory) == before
    r.memory.check()


def test_set_blockers_rewires_the_relation_and_the_active_set():
    r, g = chain("a", "b", "c")
    assert r.set_blockers(g["c"], []) == [g["c"]]
    r.memory.check()
    assert r.update("R", None, None, OrderedBlocking()) == ["R", "a", "c"]
    # now a waits for c: a reversed order without touching M's order
    assert r.set_blockers(g["a"], [g["c"]]) == []
    r.memory.check()
    assert r.memory.active() == [g["c"]]
    assert r.memory.blocking_goals(g["b"]) == {g["a"], g["c"]}
    assert r.update("R", None, None, OrderedBlocking()) == ["R", "c"]
    g["c"].value["done"] = True
    assert r.update("R", None, None, OrderedBlocking()) == ["R", "a"]
    assert r.memory.remove_blocker(g["b"], g["a"]) == [g["b"]]
    assert r.update("R", None, None, OrderedBlocking()) == ["R", "a", "b"]
    r.memory.add_blocker(g["a"], g["b"])
    r.memory.check()
    assert r.memory.active() == [g["b"]]


def test_a_blocked_unordered_goal_becomes_active_when_its_blocker_is_reached():
    r = Radic(adapter=Toy())
    r.update("R", None, ["a", ("u", False, 0)], OrderedBlocking())
    g = by_name(r.memory)
    r.memory.add_blocker(g["u"], g["a"])
    assert r.update("R", None, None, OrderedBlocking()) == ["R", "a"]
    g["a"].value["done"] = True
    assert r.update("R", None, None, OrderedBlocking()) == ["R", "u"]


# --- extend, Removal, guards, the checker ------------------------------------------


def test_extend_accepts_blockers_later_in_the_batch_and_refuses_a_cycle_whole():
    m = GoalMemory()
    p, q = goal("p"), goal("q")
    p.blocked_by = {q}  # q comes later in the batch
    m.extend([p, q])
    m.check()
    assert names(m) == ["p", "q"] and m.active() == [q]
    before = snapshot(m)
    s, t = goal("s"), goal("t")
    s.blocked_by, t.blocked_by = {t, p}, {s}
    with pytest.raises(GoalError, match="cycle"):
        m.extend([s, t])
    d = goal("d")
    with pytest.raises(GoalError, match="twice"):
        m.extend([d, d])
    e = goal("e")
    e.blocked_by = {goal("outsider")}
    with pytest.raises(GoalError, match="not in M"):
        m.extend([goal("f"), e])  # f is not added either
    assert snapshot(m) == before


def test_removal_cause_keeps_reason_and_the_two_argument_form():
    g = goal("a")
    assert Removal(g, None).cause is RemovalCause.SUPERSEDED
    assert Removal(g, None).reason == "superseded"
    assert Removal(g, Done()).cause is RemovalCause.MET
    assert Removal(g, Done()).reason == "done"
    assert Removal(g, None, RemovalCause.CANCELLED).reason == "cancelled"
    with pytest.raises(RadicError):
        Removal(g, Done(), RemovalCause.CANCELLED)
    r = Radic(adapter=Toy())
    r.update("R", None, ["a"], OrderedBlocking())
    r.update("R", None, ["b"], OrderedBlocking())
    assert [(rm.cause, rm.reason) for rm in r.removed] == [(RemovalCause.SUPERSEDED, "superseded")]


class Meddling(Toy):
    """An adapter that tries to preempt from inside the loop."""

    def __init__(self, op):
        super().__init__()
        self.op, self.radic, self.error = op, None, None

    def update_goal(self, goal, r_out, s_change, state):
        try:
            self.op(self.radic, goal)
        except RadicError as e:
            self.error = e
        return goal.value


@pytest.mark.parametrize(
    "op",
    [
        lambda r, g: r.cancel([g]),
        lambda r, g: r.insert_before(goal("x"), g),
        lambda r, g: r.set_blockers(g, []),
    ],
)
def test_preemption_inside_the_update_loop_is_refused(op):
    toy = Meddling(op)
    r = Radic(adapter=toy)
    toy.radic = r
    r.update("R", None, ["a", "b"], OrderedBlocking())
    assert isinstance(toy.error, RadicError) and "between updates" in str(toy.error)
    assert names(r.memory) == ["a", "b"]
    r.memory.check()
    toy.op = lambda r, g: None
    assert r.cancel([r.memory.active()[0]])[0].reason == "cancelled"  # fine after it


def test_check_catches_a_hand_edited_relation():
    r, g = chain("a", "b")
    r.memory.check()
    g["b"].blocked_by = set()  # the desynchronisation the preemption API avoids
    with pytest.raises(AssertionError, match="active"):
        r.memory.check()
    g["b"].blocked_by = {g["a"]}
    g["a"].blocked_by = {g["b"]}
    with pytest.raises(AssertionError):
        r.memory.check()


# --- property test -----------------------------------------------------------------


def closures(memory):
    return {g: frozenset(memory.blocking_goals(g)) for g in memory}


def closure_of(direct):
    """B_G for every goal of a direct relation {goal: set of blockers} (acyclic)."""
    out = {}

    def visit(g):
        if g not in out:
            acc = set()
            for b in direct[g]:
                acc.add(b)
                acc |= visit(b)
            out[g] = frozenset(acc)
        return out[g]

    for g in direct:
        visit(g)
    return out


def has_cycle(direct):
    state = {}

    def visit(g):
        state[g] = 1
        for b in direct.get(g, ()):
            if b not in direct:
                continue
            if state.get(b) == 1 or (b not in state and visit(b)):
                return True
        state[g] = 2
        return False

    return any(g not in state and visit(g) for g in list(direct))


class Model:
    """The expected M: its order, every goal's closure B_G, and the cancellations the
    next update reports. Defined by closures only: removing G takes G out of every B_G
    (the module's invariant); set_blockers is defined on the direct relation."""

    def __init__(self):
        self.order = []
        self.closure = {}
        self.pending = []

    def remove(self, g):
        self.order.remove(g)
        del self.closure[g]
        for x, c in self.closure.items():
            if g in c:
                self.closure[x] = c - {g}

    def active(self):
        return [g for g in self.order if not self.closure[g]]

    def update(self, new, strategy):
        """Expected (action, removals) of Radic.update with ``new`` goals."""
        removed = list(self.pending)
        self.pending = []
        if new:
            if isinstance(strategy, OrderedBlocking):
                if any(g.ordered for g in new) and not strategy.append:
                    for g in [g for g in self.order if g.ordered]:
                        self.remove(g)
                        removed.append((g, RemovalCause.SUPERSEDED))
                prev = next((g for g in reversed(self.order) if g.ordered), None)
                for g in new:
                    if g.ordered:
                        self.closure[g] = self.closure[prev] | {prev} if prev else frozenset()
                        prev = g
                    else:
                        self.closure[g] = frozenset()
            else:
                for g in new:
                    self.closure[g] = frozenset()
            self.order += new
        acted = []
        pos = {g: i for i, g in enumerate(self.order)}
        if strategy.evaluate_blocked:
            for g in list(self.order):
                if g.value["done"]:
                    self.remove(g)
                    removed.append((g, RemovalCause.MET))
                elif not self.closure[g]:
                    acted.append(g)
        else:
            heap = [(pos[g], g) for g in self.active()]
            heapq.heapify(heap)
            seen = set()
            while heap:
                _, g = heapq.heappop(heap)
                if g in seen or g not in self.closure:
                    continue
                seen.add(g)
                if g.value["done"]:
                    freed = [x for x, c in self.closure.items() if c == {g}]
                    self.remove(g)
                    removed.append((g, RemovalCause.MET))
                    for x in freed:
                        heapq.heappush(heap, (pos[x], x))
                else:
                    acted.append(g)
        return ["R", *names(acted)], removed


def run_property(seed, steps=60):
    rng = random.Random(seed)
    toy = Toy()
    r = Radic(adapter=toy)
    m = r.memory
    model = Model()
    counter = [0]
    plans = [0]

    def fresh(ordered=None, plan=None):
        counter[0] += 1
        o = rng.random() < 0.75 if ordered is None else ordered
        return goal(f"g{counter[0]}", ordered=o, plan=plans[0] if plan is None else plan)

    def some(k):
        goals = list(m)
        return rng.sample(goals, min(k, len(goals)))

    def agree():
        m.check()
        assert list(m) == model.order
        assert closures(m) == model.closure
        assert m.active() == model.active()

    def refused(call, *args):
        before = snapshot(m)
        with pytest.raises(GoalError):
            call(*args)
        assert snapshot(m) == before

    ops = ["add", "extend", "cancel", "plan", "insert", "blockers", "reach"]
    weights = [5, 2, 3, 1, 3, 3, 4]
    for _ in range(steps):
        op = rng.choices(ops, weights)[0]
        if len(m) > 30 and op in ("add", "extend", "insert"):
            op = "reach"
        before = closures(m)
        removed_now = None
        if op == "add":
            plans[0] += 1
            specs = [
                (f"g{counter[0] + i + 1}", rng.random() < 0.75, plans[0])
                for i in range(rng.randint(1, 4))
            ]
            counter[0] += len(specs)
            if rng.random() < 0.7:
                strat = OrderedBlocking(
                    append=rng.random() < 0.6, evaluate_blocked=rng.random() < 0.3
                )
            else:
                strat = NoBlocking(evaluate_blocked=rng.random() < 0.5)
            action = r.update("R", None, specs, strat)
            want_action, want_removed = model.update(toy.made, strat)
            assert action == want_action
            assert [(rm.goal, rm.cause) for rm in r.removed] == want_removed
            removed_now = {g for g, _ in want_removed}
        elif op == "extend":
            batch = [fresh() for _ in range(rng.randint(1, 3))]
            for g in batch:
                g.blocked_by = set(some(rng.randint(0, 2)))
                g.blocked_by |= {b for b in batch if b is not g and rng.random() < 0.3}
            direct = {g: set(g.blocked_by) for g in m} | {g: set(g.blocked_by) for g in batch}
            if rng.random() < 0.05:
                batch[0].blocked_by.add(goal("outsider"))
                refused(m.extend, batch)
            elif has_cycle(direct):
                refused(m.extend, batch)
            else:
                m.extend(batch)
                model.closure = {**model.closure, **closure_of(direct)}
                model.order += batch
        elif op in ("cancel", "plan") and len(m):
            if op == "plan":
                tag = rng.choice(list(m)).value["plan"]
                gone = [g for g in m if g.value["plan"] == tag]
                removals = r.cancel_where(lambda g, tag=tag: g.value["plan"] == tag)
            else:
                gone = some(rng.randint(1, 3))
                if rng.random() < 0.1:
                    refused(r.cancel, [*gone, goal("outsider")])
                    continue
                if rng.random() < 0.3:  # the memory's own call returns what became active
                    was_blocked = [g for g in model.order if model.closure[g] and g not in gone]
                    freed = m.cancel(gone)
                    removals = None
                else:
                    removals = r.cancel(gone)
            gone_sorted = [g for g in model.order if g in gone]
            for g in gone_sorted:
                model.remove(g)
            if removals is None:
                assert freed == [g for g in was_blocked if not model.closure[g]]
            else:
                assert [(rm.goal, rm.reason) for rm in removals] == [
                    (g, "cancelled") for g in gone_sorted
                ]
                model.pending += [(g, RemovalCause.CANCELLED) for g in gone_sorted]
            removed_now = set(gone)
        elif op == "insert" and len(m):
            active = m.active()
            target = rng.choice(active if active and rng.random() < 0.5 else list(m))
            new = fresh()
            if rng.random() < 0.05:
                new.blocked_by = {target}
                refused(r.insert_before, new, target)
                continue
            r.insert_before(new, target)
            model.order.insert(model.order.index(target), new)
            model.closure[new] = model.closure[target]
            for x, c in model.closure.items():
                if x is target or target in c:
                    model.closure[x] = c | {new}
        elif op == "blockers" and len(m):
            g = rng.choice(list(m))
            direct = {x: set(x.blocked_by) for x in m}
            kind = rng.random()
            if kind < 0.15 and g.blocked_by:
                b = rng.choice(sorted(g.blocked_by, key=lambda x: x.seq))
                new_set = direct[g] - {b}

                def call(g=g, b=b):
                    return m.remove_blocker(g, b)
            elif kind < 0.3:
                b = rng.choice(list(m))
                new_set = direct[g] | {b}

                def call(g=g, b=b):
                    return m.add_blocker(g, b) or []
            else:
                new_set = set(some(rng.randint(0, 3)))
                if rng.random() < 0.05:
                    new_set.add(goal("outsider"))

                def call(g=g, new_set=new_set):
                    return r.set_blockers(g, new_set)

            direct[g] = new_set
            if g in new_set or not new_set <= set(m) or has_cycle(direct):
                refused(call)
            else:
                freed = call()
                assert freed == ([g] if not new_set and model.closure[g] else [])
                model.closure = closure_of(direct)
        elif op == "reach":
            for g in some(rng.randint(0, 2)):
                g.value["done"] = True
            strat = OrderedBlocking(evaluate_blocked=rng.random() < 0.3)
            action = r.update("R", None, None, strat)
            want_action, want_removed = model.update([], strat)
            assert action == want_action
            assert [(rm.goal, rm.cause) for rm in r.removed] == want_removed
            assert all(rm.reason == "done" for rm in r.removed if rm.cause is RemovalCause.MET)
            removed_now = {g for g, _ in want_removed}
        agree()
        if removed_now is not None:
            # the removals' invariant, straight from the core: B_G minus what left M
            after = closures(m)
            for g, c in before.items():
                if g in after:
                    assert after[g] == c - removed_now, (seed, op)
    return len(m)


def test_property_random_preemption_keeps_memory_consistent():
    sizes = [run_property(seed) for seed in range(200)]
    assert max(sizes) > 5  # the runs did build up memory, not only empty it
