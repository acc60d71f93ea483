"""The symbolic planner: A* over symbolic states yields the sub-goals that achieve (or hinder) a goal.

Facts are tuples: ``("on", e, l)`` entity e on landmark l, ``("near", a, b)`` a can touch/grab b (the paper's
Reachable), ``("held", i, e)`` agent i is attached to e, and for hindering ``("away", e, l)`` e was pushed off
its way to l (or away from b) and ``("blocked", e, l)`` the actor stands between e and l. Absent facts are
false (the negations).

Operators (sub-goals) of an actor i: ``reach(e)``, ``grab(e)``, ``release(e)``, ``go(l)``, ``carry(e, l)``,
``bring(e, t)`` (carry e to entity t), and the hindering ``block(e, l)``, ``push_away(e, l)``,
``take_away(e, l)``. Each has a cost given by a ``cost`` callback (physical estimates in
:mod:`flatland_ppl.agents.planner.costs`; unit costs in tests); A* returns the cheapest sequence.
"""

from __future__ import annotations

import heapq
import itertools
import math
from dataclasses import dataclass, replace
from typing import Callable, Iterable

Fact = tuple
LANDMARK_NONE = -1


@dataclass(frozen=True)
class SubGoal:
    """One step of a symbolic plan: ``op`` by ``actor`` on ``entity`` (and a ``landmark`` or ``target``)."""

    op: str
    actor: int
    entity: int = -1
    landmark: int = LANDMARK_NONE
    target: int = -1

    def describe(self, entity_names, landmark_names) -> str:
        e = entity_names[self.entity] if self.entity >= 0 else ""
        if self.landmark >= 0:
            return f"{self.op}({e}, {landmark_names[self.landmark]})" if e else f"{self.op}({landmark_names[self.landmark]})"
        if self.target >= 0:
            return f"{self.op}({e}, {entity_names[self.target]})"
        return f"{self.op}({e})"


@dataclass(frozen=True)
class Problem:
    """A symbolic planning problem for one actor.

    ``goal`` facts must all hold at the end and ``forbidden`` facts must not; ``movable`` entities are the
    ones the actor may grab; ``hinder`` enables the hindering operators.
    """

    actor: int
    facts: frozenset
    goal: frozenset
    forbidden: frozenset = frozenset()
    movable: tuple[int, ...] = ()
    n_landmarks: int = 4
    entities: tuple[int, ...] = ()
    hinder: bool = False

    def satisfied(self, facts: frozenset) -> bool:
        return self.goal <= facts and not (self.forbidden & facts)


CostFn = Callable[[SubGoal, frozenset], float]


def _held_by(facts: frozenset, actor: int):
    return next((f[2] for f in facts if f[0] == "held" and f[1] == actor), None)


def _moved(facts: set, entity: int) -> None:
    """Entity ``entity`` changes place: its landmark and proximity facts no longer hold."""
    for f in list(facts):
        if (f[0] == "on" and f[1] == entity) or (f[0] == "near" and entity in (f[1], f[2])):
            facts.discard(f)


def successors(problem: Problem, facts: frozenset) -> Iterable[tuple[SubGoal, frozenset]]:
    """Applicable operators of the actor and the facts after each."""
    i = problem.actor
    held = _held_by(facts, i)
    others = [e for e in problem.entities if e != i]
    for e in others:
        if ("near", i, e) not in facts:
            new = set(facts)
            _moved(new, i)
            if held is not None:
                _moved(new, held)
                new.add(("near", i, held))
            new.add(("near", i, e))
            yield SubGoal("reach", i, e), frozenset(new)
    if held is None:
        for e in others:
            if ("near", i, e) in facts and e in problem.movable:
                yield SubGoal("grab", i, e), facts | {("held", i, e)}
    else:
        yield SubGoal("release", i, held), facts - {("held", i, held)}
    for lm in range(problem.n_landmarks):
        if held is None and ("on", i, lm) not in facts:
            new = set(facts)
            _moved(new, i)
            new.add(("on", i, lm))
            yield SubGoal("go", i, landmark=lm), frozenset(new)
        if held is not None and ("on", held, lm) not in facts:
            new = set(facts)
            _moved(new, i)
            _moved(new, held)
            new |= {("on", held, lm), ("near", i, held)}
            yield SubGoal("carry", i, held, landmark=lm), frozenset(new)
    if held is not None:
        for t in others:
            if t != held and ("near", held, t) not in facts:
                new = set(facts)
                _moved(new, i)
                _moved(new, held)
                new |= {("near", held, t), ("near", t, held), ("near", i, held)}
                yield SubGoal("bring", i, held, target=t), frozenset(new)
    if problem.hinder:
        for f in problem.goal:
            if f[0] not in ("away", "blocked"):
                continue
            _, e, where = f
            kw = {"landmark": where} if f[0] != "away" or where >= 0 else {}
            if f[0] == "blocked" and f not in facts:
                yield SubGoal("block", i, e, landmark=where), facts | {f}
            if f[0] == "away" and f not in facts:
                if held == e:
                    yield SubGoal("take_away", i, e, **kw), facts | {f}
                elif ("near", i, e) in facts:
                    yield SubGoal("push_away", i, e, **kw), facts | {f}


_SUCCESSORS: dict = {}
_SUCCESSORS_MAX = 200_000
_OP_IDS: dict = {}  # SubGoal -> an integer: a cost function's values are kept by it (hashing an int is cheap)
_NEXT_OP_ID = itertools.count()  # never reused, so a cost kept under an id cleared from _OP_IDS is never misread
_SUCCESSOR_IDS: dict = {}  # context -> {facts -> the successors with their operators' ids}
_SUCCESSOR_ID_COUNT = 0  # the facts kept in _SUCCESSOR_IDS, over every context


def _successors_cached(problem: Problem, context: tuple, facts: frozenset) -> tuple:
    """``successors`` as a tuple, memoised: it depends only on the facts and on the problem's actor, entities,
    movable entities, landmarks and (when hindering) goal, so every A* of every step shares it."""
    key = (context, facts)
    out = _SUCCESSORS.get(key)
    if out is None:
        if len(_SUCCESSORS) >= _SUCCESSORS_MAX:
            _SUCCESSORS.clear()
        out = _SUCCESSORS[key] = tuple(successors(problem, facts))
    return out


def _successor_ids_of(context: tuple) -> dict:
    """The memo of ``_op_ids`` for one context (a search looks it up once, then each facts by itself)."""
    table = _SUCCESSOR_IDS.get(context)
    if table is None:
        table = _SUCCESSOR_IDS[context] = {}
    return table


def _op_ids(problem: Problem, context: tuple, facts: frozenset, table: dict | None = None) -> tuple:
    """The successors of ``facts`` as (operator, next facts, the operator's id), memoised as they are (in
    ``table``, the context's memo from ``_successor_ids_of``, when the caller holds it)."""
    global _SUCCESSOR_ID_COUNT
    if table is None:
        table = _successor_ids_of(context)
    out = table.get(facts)
    if out is None:
        if _SUCCESSOR_ID_COUNT >= _SUCCESSORS_MAX or len(_OP_IDS) >= _SUCCESSORS_MAX:
            _OP_IDS.clear()
            _SUCCESSOR_IDS.clear()  # a search goes on filling the table it holds; later ones start afresh
            _SUCCESSOR_ID_COUNT = 0
            table = _successor_ids_of(context)
        out = table[facts] = tuple((op, nxt, _op_id(op)) for op, nxt in _successors_cached(problem, context, facts))
        _SUCCESSOR_ID_COUNT += 1
    return out


def _op_id(op: SubGoal) -> int:
    k = _OP_IDS.get(op)
    if k is None:
        k = _OP_IDS[op] = next(_NEXT_OP_ID)
    return k


def astar(problem: Problem, cost: CostFn, *, heuristic: Callable[[frozenset], float] | None = None,
          max_expansions: int = 20000) -> list[SubGoal] | None:
    """The cheapest operator sequence from ``problem.facts`` to a state satisfying the problem, or None.

    ``heuristic`` must not overestimate the remaining cost (default 0: uniform-cost search); ties are broken
    by insertion order, so the result is deterministic.

    A cost function that does not depend on the facts may carry a ``searches`` dict (as
    ``potentials._physical_cost`` does): then the uniform-cost searches from one start share one
    :class:`SharedSearch`, which every goal reads; the plans are those of a search of its own.
    """
    context = (problem.actor, problem.entities, problem.movable, problem.n_landmarks,
               problem.goal if problem.hinder else None)
    searches = getattr(cost, "searches", None)
    if heuristic is None and searches is not None:
        if problem.hinder:
            plan = _hindering_plan(problem, context, cost, searches, max_expansions)
            if plan is not _UNDECIDED:
                return plan
        key = (context, problem.facts, max_expansions)
        shared = searches.get(key)
        if shared is None:
            shared = searches[key] = SharedSearch(problem, context, max_expansions)
        return shared.plan(problem.satisfied, cost)
    h = heuristic or (lambda facts: 0.0)
    counter = itertools.count()
    start = problem.facts
    frontier = [(h(start), 0.0, next(counter), start)]
    best = {start: 0.0}
    parent: dict[frozenset, tuple[frozenset, SubGoal]] = {}
    expansions = 0
    # a cost function that does not depend on the facts may carry a dict to keep each facts' successors with
    # their costs in (potentials._physical_cost does: every A* from one state shares it)
    known = getattr(cost, "successor_costs", None)
    while frontier:
        _, g, _, facts = heapq.heappop(frontier)
        if g > best.get(facts, float("inf")):
            continue
        if problem.satisfied(facts):
            return _plan_to(parent, facts)
        expansions += 1
        if expansions > max_expansions:
            return None
        for op, nxt, step_cost in _steps(problem, context, facts, cost, known):
            g2 = g + step_cost
            if g2 < best.get(nxt, float("inf")):
                best[nxt] = g2
                parent[nxt] = (facts, op)
                heapq.heappush(frontier, (g2 + h(nxt), g2, next(counter), nxt))
    return None


def _steps(problem: Problem, context: tuple, facts: frozenset, cost: CostFn, known: dict | None) -> list:
    """(operator, next facts, cost) of every successor of ``facts`` (kept in ``known`` when given: then the cost
    does not depend on the facts, and each operator's cost is kept by its id in ``known`` too)."""
    if known is None:
        return [(op, nxt, max(0.0, float(cost(op, facts)))) for op, nxt in
                _successors_cached(problem, context, facts)]
    steps = known.get((context, facts))
    if steps is None:
        steps = []
        for op, nxt, k in _op_ids(problem, context, facts):
            c = known.get(k)
            if c is None:
                c = known[k] = max(0.0, float(cost(op, facts)))
            steps.append((op, nxt, c))
        known[(context, facts)] = steps
    return steps


_UNDECIDED = object()  # what ``_hindering_plan`` returns when it leaves the problem to a search of its own
_HINDERING = ("away", "blocked")


def _hindering_plan(problem: Problem, context: tuple, cost: CostFn, searches: dict, max_expansions: int):
    """The plan of a uniform-cost search for a hindering goal, read from the shared search of the same start
    without the goal (the one ``plan_for`` reads), or ``_UNDECIDED``.

    A hindering goal is one fact ``("away" | "blocked", e, l)``, added only by the hindering operators, which
    ``successors`` lists after the others. So a search of its own settles the other states in the shared
    search's order, with the same costs and parents, and stops at the first goal state it pops: of the goal
    states that the settled states push (each settled state's cost plus its hindering operator's), the
    cheapest, the first pushed among equals. A settled state that costs as much as the cheapest goal state
    so far is popped after it, or pushes only later equals. Any other problem (more goal facts, forbidden
    facts, a goal that already holds), one that might pass ``max_expansions`` or a cost function that keeps
    no operator costs is left to a search of its own.
    """
    known = getattr(cost, "successor_costs", None)
    if (known is None or len(problem.goal) != 1 or problem.forbidden or problem.satisfied(problem.facts)
            or next(iter(problem.goal))[0] not in _HINDERING):
        return _UNDECIDED
    base_context = context[:4] + (None,)
    key = (base_context, problem.facts, max_expansions)
    base = searches.get(key)
    if base is None:
        base = searches[key] = SharedSearch(replace(problem, goal=frozenset(), hinder=False), base_context,
                                            max_expansions)
    cheapest = None  # (cost, the settled state, the hindering operator)
    settled = 0
    while True:
        if settled == len(base.settled) and not base.settle_next(cost):
            if base.over_limit:
                return _UNDECIDED
            break
        facts = base.settled[settled]
        g = base.best[facts]
        if cheapest is not None and g >= cheapest[0]:
            break
        settled += 1
        if settled > max_expansions:
            return _UNDECIDED
        others = len(_op_ids(base.problem, base_context, facts, base.successor_ids))
        for op, _, k in _op_ids(problem, context, facts)[others:]:
            step_cost = known.get(k)
            if step_cost is None:
                step_cost = known[k] = max(0.0, float(cost(op, facts)))
            if cheapest is None or g + step_cost < cheapest[0]:
                cheapest = (g + step_cost, facts, op)
    if cheapest is None:
        return None
    # a search of its own expands the states cheaper than the goal state and some of those as cheap as it (the
    # ones pushed before it): if all of them would pass the limit, let it say whether it does
    ties = settled
    while ties <= max_expansions:
        if ties == len(base.settled) and not base.settle_next(cost):
            if base.over_limit:
                return _UNDECIDED
            break
        if base.best[base.settled[ties]] > cheapest[0]:
            break
        ties += 1
    if ties > max_expansions:
        return _UNDECIDED
    return _plan_to(base.parent, cheapest[1]) + [cheapest[2]]


def _plan_to(parent: dict, facts: frozenset) -> list[SubGoal]:
    plan = []
    while facts in parent:
        facts, op = parent[facts]
        plan.append(op)
    return plan[::-1]


class SharedSearch:
    """One uniform-cost search from a start, resumed for each goal asked of it.

    Without a heuristic the order in which a search settles states does not depend on its goal (it stops at
    the first settled state that satisfies the goal), so each goal reads the first satisfying state in the
    shared order, expanding further only when no settled state satisfies it. A settled state's cost and parent
    never change (costs are non-negative), so its plan is the one a search of its own returns; so is the
    answer None when a search of its own would pass ``max_expansions``.
    """

    def __init__(self, problem: Problem, context: tuple, max_expansions: int):
        self.problem, self.context, self.max_expansions = problem, context, max_expansions
        self.counter = itertools.count()
        self.frontier = [(0.0, 0.0, next(self.counter), problem.facts)]
        self.best = {problem.facts: 0.0}
        self.parent: dict[frozenset, tuple[frozenset, SubGoal]] = {}
        self.settled: list[frozenset] = []
        self.expansions = 0
        self.over_limit = False
        self.pending: tuple[frozenset, float] | None = None
        self.successor_ids = _successor_ids_of(context)

    def plan(self, satisfied: Callable[[frozenset], bool], cost: CostFn) -> list[SubGoal] | None:
        """The plan to the first state in the search's order that is ``satisfied``, or None. ``cost`` is the
        cost function the search was made for (not kept: it keeps the search)."""
        for facts in self.settled:
            if satisfied(facts):
                return _plan_to(self.parent, facts)
        while self.settle_next(cost):
            facts = self.settled[-1]
            if satisfied(facts):
                return _plan_to(self.parent, facts)
        return None

    def settle_next(self, cost: CostFn) -> bool:
        """Settle the next state in the search's order: appended to ``settled`` and left pending (``plan``
        expands it when it goes on); False when no state is left or the search passed ``max_expansions``."""
        if self.over_limit:
            return False
        if self.pending is not None:  # the state settled last: not expanded yet
            facts, g = self.pending
            self.pending = None
            if not self._expand(facts, g, cost):
                return False
        frontier, best = self.frontier, self.best
        while frontier:
            _, g, _, facts = heapq.heappop(frontier)
            if g > best.get(facts, math.inf):
                continue
            self.settled.append(facts)
            self.pending = (facts, g)
            return True
        return False

    def _expand(self, facts: frozenset, g: float, cost: CostFn) -> bool:
        """Push the successors of a settled state; False (and none pushed) past ``max_expansions``."""
        self.expansions += 1
        if self.expansions > self.max_expansions:
            self.over_limit = True
            return False
        best, parent, frontier, counter = self.best, self.parent, self.frontier, self.counter
        inf, push = math.inf, heapq.heappush
        # each operator's cost kept by its id in ``known``, as ``_steps`` keeps it, but no list of the steps: one
        # search per start expands these facts, so such a list would never be read again. A cost function that
        # keeps no costs may depend on the facts: its operators are priced anew at each expansion.
        known = getattr(cost, "successor_costs", None)
        if known is None:
            known = {}
        for op, nxt, k in _op_ids(self.problem, self.context, facts, self.successor_ids):
            step_cost = known.get(k)
            if step_cost is None:
                step_cost = known[k] = max(0.0, float(cost(op, facts)))
            g2 = g + step_cost
            if g2 < best.get(nxt, inf):
                best[nxt] = g2
                parent[nxt] = (facts, op)
                push(frontier, (g2, g2, next(counter), nxt))
        return True


def unit_cost(op: SubGoal, facts: frozenset) -> float:
    """Every operator costs 1 (shortest sequence in steps)."""
    return 1.0
