"""The symbolic planner's sub-goal sequences on hand-made problems."""

from flatland_ppl.agents.planner.symbolic import Problem, SubGoal, astar, unit_cost

AGENT, OTHER, BALL = 0, 1, 2
ENTS = (0, 1, 2)


def ops(plan):
    return [(s.op, s.entity, s.landmark, s.target) for s in plan]


def test_object_to_landmark_reach_grab_carry_release():
    p = Problem(AGENT, frozenset(), goal=frozenset({("on", BALL, 2)}), forbidden=frozenset({("held", AGENT, BALL)}),
                movable=(BALL,), entities=ENTS)
    assert ops(astar(p, unit_cost)) == [("reach", BALL, -1, -1), ("grab", BALL, -1, -1), ("carry", BALL, 2, -1),
                                        ("release", BALL, -1, -1)]


def test_already_holding_skips_to_carry():
    p = Problem(AGENT, frozenset({("near", AGENT, BALL), ("held", AGENT, BALL)}), goal=frozenset({("on", BALL, 0)}),
                movable=(BALL,), entities=ENTS)
    assert ops(astar(p, unit_cost)) == [("carry", BALL, 0, -1)]


def test_go_to_landmark_releases_first():
    p = Problem(AGENT, frozenset({("near", AGENT, BALL), ("held", AGENT, BALL)}), goal=frozenset({("on", AGENT, 3)}),
                forbidden=frozenset({("held", AGENT, BALL)}), movable=(BALL,), entities=ENTS)
    assert ops(astar(p, unit_cost)) == [("release", BALL, -1, -1), ("go", -1, 3, -1)]


def test_satisfied_goal_gives_empty_plan():
    p = Problem(AGENT, frozenset({("on", AGENT, 1)}), goal=frozenset({("on", AGENT, 1)}), entities=ENTS)
    assert astar(p, unit_cost) == []


def test_touch_goal_is_one_reach():
    p = Problem(AGENT, frozenset(), goal=frozenset({("near", AGENT, OTHER)}), entities=ENTS)
    assert ops(astar(p, unit_cost)) == [("reach", OTHER, -1, -1)]


def test_help_other_to_landmark_by_dragging_it():
    p = Problem(AGENT, frozenset(), goal=frozenset({("on", OTHER, 1)}), movable=(BALL, OTHER), entities=ENTS)
    assert ops(astar(p, unit_cost)) == [("reach", OTHER, -1, -1), ("grab", OTHER, -1, -1), ("carry", OTHER, 1, -1)]


def test_bring_object_to_other_agent():
    p = Problem(AGENT, frozenset(), goal=frozenset({("near", BALL, OTHER)}), movable=(BALL,), entities=ENTS)
    assert ops(astar(p, unit_cost)) == [("reach", BALL, -1, -1), ("grab", BALL, -1, -1), ("bring", BALL, -1, OTHER)]


def test_hinder_block_is_cheapest_when_costs_say_so():
    goal = frozenset({("blocked", OTHER, 2)})
    p = Problem(AGENT, frozenset(), goal=goal, movable=(BALL,), entities=ENTS, hinder=True)
    assert ops(astar(p, unit_cost)) == [("block", OTHER, 2, -1)]


def test_hinder_take_object_away_costs_decide():
    """Two ways to hinder 'ball on blue': take the ball away (needs reach+grab) or push it (needs reach)."""
    p = Problem(AGENT, frozenset(), goal=frozenset({("away", BALL, 2)}), movable=(BALL,), entities=ENTS, hinder=True)
    assert ops(astar(p, unit_cost)) == [("reach", BALL, -1, -1), ("push_away", BALL, 2, -1)]

    def pushing_is_hard(op: SubGoal, facts):
        return 10.0 if op.op == "push_away" else 1.0

    assert ops(astar(p, pushing_is_hard)) == [("reach", BALL, -1, -1), ("grab", BALL, -1, -1),
                                              ("take_away", BALL, 2, -1)]


def test_unreachable_returns_none():
    p = Problem(AGENT, frozenset(), goal=frozenset({("on", BALL, 0)}), movable=(), entities=ENTS)
    assert astar(p, unit_cost) is None


def test_memoised_successors_are_the_successors_and_plans_do_not_depend_on_the_memo():
    from flatland_ppl.agents.goals import Goal
    from flatland_ppl.agents.planner import potentials, symbolic
    from flatland_ppl.agents.planner.potentials import plan_for
    from flatland_ppl.physics import make_scene, reset

    scene = make_scene("empty", positions=((6.0, 10.0), (14.0, 10.0), (10.0, 4.0)))
    state = reset(scene)
    goal = Goal("on", 2, landmark=1)
    symbolic._SUCCESSORS.clear()
    symbolic._SUCCESSOR_IDS.clear()
    potentials._COSTS.clear()  # and the searches an earlier test made from this state
    cold = plan_for(scene, 0, goal, state.positions, state.attached)
    assert symbolic._SUCCESSORS  # filled
    warm = plan_for(scene, 0, goal, state.positions, state.attached)
    assert cold == warm and cold
    for (context, facts), cached in list(symbolic._SUCCESSORS.items())[:20]:
        actor, entities, movable, n_landmarks, hinder_goal = context
        assert hinder_goal is None
        problem = symbolic.Problem(actor, facts, goal=frozenset(), movable=movable, n_landmarks=n_landmarks,
                                   entities=entities)
        assert cached == tuple(symbolic.successors(problem, facts))
        with_ids = symbolic._SUCCESSOR_IDS[context][facts]
        assert tuple((op, nxt) for op, nxt, _ in with_ids) == cached
        assert all(symbolic._OP_IDS[op] == k for op, _, k in with_ids)


def test_searches_sharing_one_uniform_cost_search_return_the_plans_of_their_own_searches():
    """Goals asked of one shared search in any order, under the expansion limit or past it, with ties and free
    operators: each plan (or None) is the one its own search returns."""
    import random
    import zlib

    def price(op: SubGoal, facts) -> float:  # 0, 0.5, 1 or 1.5 by the operator: ties and free steps
        return 0.5 * (zlib.crc32(repr(op).encode()) % 4)

    def sharing():
        def cost(op, facts):
            return price(op, facts)
        cost.successor_costs, cost.searches = {}, {}
        return cost

    goals = ([frozenset({("on", e, lm)}) for e in ENTS for lm in range(4)]
             + [frozenset({("near", a, b)}) for a in ENTS for b in ENTS if a != b]
             + [frozenset({("on", BALL, 1), ("near", OTHER, AGENT)}), frozenset({("on", OTHER, 5)})])  # 5: none
    starts = [frozenset(), frozenset({("near", AGENT, BALL), ("held", AGENT, BALL), ("on", OTHER, 2)})]
    rng = random.Random(0)
    compared = found = unfound = 0
    for facts in starts:
        for limit in (0, 3, 12, 20000):
            for forbidden in (frozenset(), frozenset({("held", AGENT, BALL), ("held", AGENT, OTHER)})):
                cost = sharing()
                order = goals[:]
                rng.shuffle(order)
                for goal in order:
                    p = Problem(AGENT, facts, goal=goal, forbidden=forbidden, movable=(OTHER, BALL), entities=ENTS)
                    own = astar(p, price, max_expansions=limit)
                    assert astar(p, cost, max_expansions=limit) == own, (facts, limit, goal)
                    compared += 1
                    found += own is not None
                    unfound += own is None
                assert len(cost.searches) == 1  # one search served every goal
    assert compared == 2 * 4 * 2 * len(goals) and found > 50 and unfound > 20



def test_hindering_plans_read_from_the_shared_search_are_those_of_their_own_searches():
    """Hindering goals ("away" / "blocked"), read from the shared search without the goal, in any order, with
    ties and free operators, under the expansion limit and past it: each plan (or None) is its own search's."""
    import random
    import zlib

    from flatland_ppl.agents.planner import symbolic

    def price(op: SubGoal, facts) -> float:
        return 0.5 * (zlib.crc32(repr(op).encode()) % 4)

    facts_kinds = ("away", "blocked")
    goals = [frozenset({(kind, e, where)}) for kind in facts_kinds for e in (OTHER, BALL) for where in (-1, 0, 2)]
    starts = [frozenset(), frozenset({("near", AGENT, BALL), ("held", AGENT, BALL), ("on", OTHER, 2)}),
              frozenset({("near", AGENT, OTHER), ("near", OTHER, AGENT)})]
    rng = random.Random(1)
    read = []
    original = symbolic._hindering_plan

    def counting(*args):
        plan = original(*args)
        read.append(plan is not symbolic._UNDECIDED)
        return plan

    symbolic._hindering_plan = counting
    try:
        for facts in starts:
            for limit in (0, 3, 12, 20000):
                def cost(op, facts):
                    return price(op, facts)
                cost.successor_costs, cost.searches = {}, {}
                order = goals[:]
                rng.shuffle(order)
                for k, goal in enumerate(order):
                    if k == len(order) // 2:  # the shared search, part-way, also serves a goal of its own
                        own_goal = Problem(AGENT, facts, goal=frozenset({("on", BALL, 1)}), movable=(OTHER, BALL),
                                           entities=ENTS)
                        assert astar(own_goal, cost, max_expansions=limit) == astar(own_goal, price,
                                                                                     max_expansions=limit)
                    p = Problem(AGENT, facts, goal=goal, movable=(OTHER, BALL), entities=ENTS, hinder=True)
                    assert astar(p, cost, max_expansions=limit) == astar(p, price, max_expansions=limit), (
                        facts, limit, goal)
    finally:
        symbolic._hindering_plan = original
    assert sum(read) > 40 and not all(read)  # most read from the shared search, some left to their own

def test_a_shared_search_without_kept_costs_and_one_past_the_memo_limit_return_the_same_plans(monkeypatch):
    """The shared search's two paths (a cost function that keeps no operator costs; a memo cleared mid-search when
    it passes ``_SUCCESSORS_MAX``) give the plans of a search of its own."""
    from flatland_ppl.agents.planner import symbolic

    def price(op: SubGoal, facts) -> float:
        return 0.25 + 0.5 * (len(repr(op)) % 3)

    class Clearings(dict):
        clearings = 0

        def clear(self):
            type(self).clearings += 1
            super().clear()

    goals = [frozenset({("on", e, lm)}) for e in ENTS for lm in range(4)] + [frozenset({("near", AGENT, BALL)})]
    starts = [frozenset(), frozenset({("near", AGENT, BALL), ("held", AGENT, BALL)})]
    for limit in (None, 5):
        if limit is not None:
            monkeypatch.setattr(symbolic, "_SUCCESSORS_MAX", limit)
            monkeypatch.setattr(symbolic, "_SUCCESSOR_IDS", Clearings())
            monkeypatch.setattr(symbolic, "_SUCCESSOR_ID_COUNT", 0)
        for facts in starts:
            def shared(op, facts):
                return price(op, facts)
            shared.searches = {}  # shares a search, keeps no operator costs
            if limit is not None:
                shared.successor_costs = {}
            for goal in goals:
                p = Problem(AGENT, facts, goal=goal, movable=(OTHER, BALL), entities=ENTS)
                assert astar(p, shared) == astar(p, price), (limit, facts, goal)
            assert len(shared.searches) == 1
        if limit is not None:
            assert symbolic._SUCCESSOR_IDS.clearings >= 2  # the memo was cleared on the way, more than once
