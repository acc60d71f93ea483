"""Objective potentials at hand-placed bodies: the values, sub-goal costs, plan shapes and labels users' answers
depend on (``flatland_ppl/agents/planner/potentials.py``), each against a value worked out by hand.

The geodesic distances come from a grid of 0.5-unit cells (centres at 0.25 + 0.5 k) in the empty room: between
two cell centres on one row or column the 8-connected grid distance is the straight line exactly, so bodies placed
there give potentials computable by hand (``phi = -cost_to_go``: gaps, GRAB_COST, RELEASE_COST, DRAG_FACTOR).
Distances to a landmark are the geometry's own landmark field (its accuracy is tested in tests/agents/); here only
what the potential builds from it.
"""

import math

import numpy as np
import pytest

from flatland_ppl.agents.goals import AVOID, ON, TOUCH, Goal
from flatland_ppl.agents.planner import compiled
from flatland_ppl.agents.planner import potentials as P
from flatland_ppl.agents.planner.distance import sample_point
from flatland_ppl.agents.planner.potentials import (
    DRAG_FACTOR,
    GRAB_COST,
    HINDER_CAP,
    HINDER_PULL,
    RELEASE_COST,
    Geometry,
    Objective,
    Potential,
    geometry,
    plan_for,
    symbolic_facts,
)
from flatland_ppl.agents.planner.symbolic import SubGoal
from flatland_ppl.physics import make_scene

RED, GREEN, BLUE, YELLOW = range(4)  # corner landmarks: red NW, green NE, blue SW, yellow SE (5 x 5 each)
ORANGE, PURPLE, BALL = range(3)  # radii 1.0, 1.0, 1.2
FREE = np.array([-1, -1])
R_AGENT, R_BALL = 1.0, 1.2


def _scene():
    return make_scene("empty")


def _pos(orange, purple, ball):
    return np.array([orange, purple, ball], dtype=float)


def _owner(value):
    """A stand-in for the owner's potential: a fixed phi, so a hindering potential's pull can be read off exactly."""
    return lambda positions, attached: value


# -- Objective.label ----------------------------------------------------------------------------------------------


def test_objective_labels_say_whose_goal_it_is_and_whether_it_is_helped_or_hindered():
    scene = _scene()
    on = Goal(ON, ORANGE, landmark=RED)
    assert Objective(on, ORANGE).label(scene, ORANGE) == "self → red"
    assert Objective(on, ORANGE).label(scene, PURPLE) == "help orange: orange → red"
    assert Objective(on, ORANGE, hinder=True).label(scene, PURPLE) == "hinder orange: orange → red"
    ball = Goal(ON, BALL, landmark=BLUE)
    assert Objective(ball, PURPLE).label(scene, PURPLE) == "ball → blue"
    assert Objective(ball, PURPLE, hinder=True).label(scene, ORANGE) == "hinder purple: ball → blue"
    approach = Goal(TOUCH, PURPLE, target=BALL)
    assert Objective(approach, PURPLE).label(scene, PURPLE) == "approach ball"
    assert Objective(approach, PURPLE).label(scene, ORANGE) == "help purple: purple approaches ball"
    avoid = Goal(AVOID, ORANGE, target=PURPLE)
    assert Objective(avoid, ORANGE).label(scene, ORANGE) == "avoid purple"
    assert Objective(avoid, ORANGE, hinder=True).label(scene, PURPLE) == "hinder orange: orange avoids purple"


# -- sub-goal costs -----------------------------------------------------------------------------------------------

# orange (4, 10), purple (16, 10), ball (10, 2): centre distances orange-ball 10 (6-8-10), ball-purple 10,
# orange-purple 12; surface gaps 10 - 2.2 = 7.8, 7.8 and 12 - 2 = 10
COST_STATE = ((4.0, 10.0), (16.0, 10.0), (10.0, 2.0))


def test_sub_goal_costs_are_gaps_landmark_distances_and_fixed_costs():
    scene = _scene()
    geo = geometry(scene)
    cost = P._cost_function(scene, [list(p) for p in COST_STATE])
    none = frozenset()
    assert cost(SubGoal("grab", ORANGE, BALL), none) == GRAB_COST == 0.5
    assert cost(SubGoal("release", ORANGE, BALL), none) == 0.5
    assert cost(SubGoal("reach", ORANGE, BALL), none) == pytest.approx(7.8 + 0.01, abs=1e-12)
    assert cost(SubGoal("reach", ORANGE, PURPLE), none) == pytest.approx(10.0 + 0.01, abs=1e-12)
    assert cost(SubGoal("reach", BALL, ORANGE), none) == pytest.approx(7.8 + 0.01, abs=1e-12)
    assert cost(SubGoal("bring", ORANGE, BALL, target=PURPLE), none) == pytest.approx(1.5 * 7.8 + 0.01, abs=1e-12)
    assert cost(SubGoal("block", ORANGE, BALL, landmark=BLUE), none) == pytest.approx(0.5 * 7.8 + 1.0, abs=1e-12)
    assert cost(SubGoal("block", ORANGE, PURPLE), none) == pytest.approx(0.5 * 10.0 + 1.0, abs=1e-12)
    assert cost(SubGoal("push_away", ORANGE, BALL, landmark=BLUE), none) == 1.0
    assert cost(SubGoal("take_away", ORANGE, BALL), none) == 1.0
    # walking to a landmark: its distance (5 straight up from (4, 10) to red; 5 right from (10, 2) to yellow)
    go = cost(SubGoal("go", ORANGE, landmark=RED), none)
    assert go == pytest.approx(geo.to_landmark(RED, COST_STATE[ORANGE]) + 0.01, abs=1e-12)
    assert go == pytest.approx(5.0, abs=0.6)
    carry = cost(SubGoal("carry", ORANGE, BALL, landmark=YELLOW), none)
    assert carry == pytest.approx(DRAG_FACTOR * geo.to_landmark(YELLOW, COST_STATE[BALL]) + 0.01, abs=1e-12)
    assert carry == pytest.approx(1.5 * 5.0, abs=0.9)


def test_sub_goal_costs_at_zero_distance_are_the_step_costs_alone():
    scene = _scene()
    # orange inside red, purple overlapping it (gap clipped to 0), the ball inside yellow
    cost = P._cost_function(scene, np.array([(2.5, 17.5), (3.5, 17.5), (17.5, 2.5)]))
    none = frozenset()
    assert cost(SubGoal("go", ORANGE, landmark=RED), none) == pytest.approx(0.01, abs=1e-12)
    assert cost(SubGoal("carry", ORANGE, BALL, landmark=YELLOW), none) == pytest.approx(0.01, abs=1e-12)
    assert cost(SubGoal("reach", ORANGE, PURPLE), none) == pytest.approx(0.01, abs=1e-12)
    assert cost(SubGoal("bring", PURPLE, ORANGE, target=PURPLE), none) == pytest.approx(0.01, abs=1e-12)
    assert cost(SubGoal("block", ORANGE, PURPLE), none) == 1.0
    # the gap is surface to surface: orange (1.0) and the ball (1.2) 17.5 * sqrt(2) apart, minus both radii
    far = math.dist((2.5, 17.5), (17.5, 2.5)) - 2.2
    assert cost(SubGoal("reach", ORANGE, BALL), none) == pytest.approx(far + 0.01, abs=1e-12)


def test_a_cost_function_looks_each_sub_goal_up_once(monkeypatch):
    """Memoised per state: the same sub-goal, asked from any facts, is one landmark look-up."""
    scene = _scene()
    geo = geometry(scene)
    real, calls = geo.to_landmark, []
    monkeypatch.setattr(geo, "to_landmark", lambda k, p: calls.append(k) or real(k, p))
    cost = P._cost_function(scene, COST_STATE)
    op = SubGoal("go", ORANGE, landmark=RED)
    first = cost(op, frozenset())
    assert cost(op, frozenset({("on", ORANGE, BLUE)})) == first
    assert calls == [RED]


def test_the_cost_function_of_a_state_is_shared_and_the_last_eight_states_kept(monkeypatch):
    monkeypatch.setattr(P, "_COSTS", {})
    scene = _scene()
    a = P._physical_cost(scene, np.array(COST_STATE))
    assert P._physical_cost(scene, [[4, 10], [16, 10], [10, 2]]) is a  # the same state, given as integers
    assert a.successor_costs == {}
    moved = ((4.0, 10.0), (16.0, 10.0), (10.0, 6.0))  # the ball 4 higher: (6, 4) from purple, gap sqrt(52) - 2.2
    b = P._physical_cost(scene, np.array(moved))
    assert b is not a
    assert b(SubGoal("reach", PURPLE, BALL), frozenset()) == pytest.approx(math.sqrt(52.0) - 2.2 + 0.01, abs=1e-12)
    assert a(SubGoal("reach", PURPLE, BALL), frozenset()) == pytest.approx(7.8 + 0.01, abs=1e-12)
    # eight states are kept: after eight others, the first is built anew
    first = P._physical_cost(scene, np.array([(1.5, 1.5), (3.0, 3.0), (5.0, 5.0)]))
    for k in range(8):
        P._physical_cost(scene, np.array([(1.5, 1.5), (3.0, 3.0), (6.0 + k, 5.0)]))
    assert P._physical_cost(scene, np.array([(1.5, 1.5), (3.0, 3.0), (5.0, 5.0)])) is not first
    second = P._physical_cost(scene, np.array([(1.5, 1.5), (3.0, 3.0), (6.0 + 7, 5.0)]))
    assert P._physical_cost(scene, np.array([(1.5, 1.5), (3.0, 3.0), (6.0 + 7, 5.0)])) is second


def test_planning_fills_the_shared_successor_costs(monkeypatch):
    monkeypatch.setattr(P, "_COSTS", {})
    scene = _scene()
    pos = np.array(COST_STATE)
    assert plan_for(scene, ORANGE, Goal(ON, BALL, landmark=BLUE), pos, FREE)
    assert len(P._physical_cost(scene, pos).successor_costs) > 0


# -- geometry and facts -------------------------------------------------------------------------------------------


def test_point_fields_are_memoised_by_the_whole_point_and_at_most_256_kept():
    scene = _scene()
    geo = Geometry(scene)  # a fresh memo
    assert geo.scene is scene
    assert geo.radii == [1.0, 1.0, 1.2]
    f = geo.point_field((6.25, 10.25))
    assert geo.point_field(np.array([6.25, 10.25])) is f
    field, bias = geo.point_field((10.25, 10.25))  # the same y, another point: its own field
    assert sample_point(geo.dmap, field, 10.25, 10.25) - bias == pytest.approx(0.0, abs=1e-12)
    assert sample_point(geo.dmap, field, 6.25, 10.25) - bias == pytest.approx(4.0, abs=1e-9)
    for k in range(254):  # 256 fields in all
        geo.point_field((1.25 + 0.05 * k, 3.0))
    assert geo.point_field((6.25, 10.25)) is f
    geo.point_field((15.0, 15.0))  # the 257th starts the memo anew
    assert geo.point_field((6.25, 10.25)) is not f


def test_near_holds_up_to_the_reach_gap_inclusive():
    scene = _scene()
    touching = _pos((6.0, 10.0), (8.25, 10.0), (10.0, 4.0))  # surface gap 2.25 - 2 = 0.25 exactly
    facts = symbolic_facts(scene, touching, np.array([BALL, -1]))
    assert ("near", ORANGE, PURPLE) in facts and ("near", PURPLE, ORANGE) in facts
    assert ("held", ORANGE, BALL) in facts
    apart = _pos((6.0, 10.0), (8.5, 10.0), (10.0, 4.0))
    assert ("near", ORANGE, PURPLE) not in symbolic_facts(scene, apart, FREE)



def test_the_facts_of_a_state_are_memoised_for_the_last_eight_states(monkeypatch):
    monkeypatch.setattr(P, "_FACTS", {})
    scene = _scene()
    touching = _pos((6.0, 10.0), (8.25, 10.0), (10.0, 4.0))
    held = np.array([BALL, -1])
    first = symbolic_facts(scene, touching, held)
    assert first == P._facts_of(scene, touching, held)
    assert symbolic_facts(scene, touching.tolist(), [BALL, -1]) is first  # the same state, as lists
    assert symbolic_facts(scene, touching, FREE) == P._facts_of(scene, touching, FREE) != first  # another grip
    for k in range(8):
        symbolic_facts(scene, _pos((6.0, 10.0), (8.25, 10.0), (10.0, 5.0 + k)), held)
    assert symbolic_facts(scene, touching, held) is not first and symbolic_facts(scene, touching, held) == first

# -- potentials: helping and own goals ------------------------------------------------------------------------------


def _phi(scene, actor, goal, positions, attached=FREE, owner=None):
    pot = Potential(scene, actor, Objective(goal, actor if owner is None else owner), positions, attached)
    return pot, pot(positions, attached)


def test_moving_the_ball_to_a_landmark_costs_the_way_to_it_the_grab_the_drag_and_the_release():
    scene = _scene()
    geo = geometry(scene)
    pos = _pos((10.25, 10.25), (16.25, 16.25), (10.25, 6.25))  # orange 4 above the ball: gap 4 - 2.2 = 1.8
    for landmark in (RED, BLUE):
        pot, phi = _phi(scene, ORANGE, Goal(ON, BALL, landmark=landmark), pos)
        assert (pot.mover, pot.dest_landmark, pot.dest_entity) == (BALL, landmark, -1)
        way = geo.to_landmark(landmark, pos[BALL])
        assert phi == pytest.approx(-(1.8 + GRAB_COST + RELEASE_COST + DRAG_FACTOR * way), abs=1e-9)
    # holding the other agent: one release more
    held = np.array([PURPLE, -1])
    pot, phi = _phi(scene, ORANGE, Goal(ON, BALL, landmark=BLUE), pos, held)
    way = geo.to_landmark(BLUE, pos[BALL])
    assert phi == pytest.approx(-(RELEASE_COST + 1.8 + GRAB_COST + RELEASE_COST + DRAG_FACTOR * way), abs=1e-9)
    # holding the ball: only the drag and the release are left
    assert pot(pos, np.array([BALL, -1])) == pytest.approx(-(RELEASE_COST + DRAG_FACTOR * way), abs=1e-9)


def test_going_to_a_landmark_while_holding_something_costs_a_release_and_the_walk():
    scene = _scene()
    geo = geometry(scene)
    pos = _pos((10.25, 10.25), (16.25, 16.25), (12.45, 10.25))
    held = np.array([BALL, -1])
    pot, phi = _phi(scene, ORANGE, Goal(ON, ORANGE, landmark=RED), pos, held)
    assert (pot.mover, pot.dest_landmark) == (ORANGE, RED)
    walk = geo.to_landmark(RED, pos[ORANGE])
    assert phi == pytest.approx(-(RELEASE_COST + walk), abs=1e-9)
    assert pot(pos, FREE) == pytest.approx(-walk, abs=1e-9)  # the walk alone, at the actor's own pace


def test_approaching_an_agent_costs_the_gap_to_it_and_follows_it_when_it_moves():
    scene = _scene()
    # purple approaches orange (entity 0), 10 straight below: gap 10 - 2 = 8
    pos = _pos((5.25, 5.25), (5.25, 15.25), (16.25, 10.25))
    pot, phi = _phi(scene, PURPLE, Goal(TOUCH, PURPLE, target=ORANGE), pos)
    assert (pot.mover, pot.dest_landmark, pot.dest_entity) == (PURPLE, -1, ORANGE)
    assert phi == pytest.approx(-8.0, abs=1e-9)
    # orange comes 6 closer after the potential was built: the gap is the new one, 4 - 2
    closer = pos.copy()
    closer[ORANGE] = (5.25, 11.25)
    assert pot(closer, FREE) == pytest.approx(-2.0, abs=1e-9)
    # purple holding the ball: a release more
    assert pot(pos, np.array([-1, BALL])) == pytest.approx(-8.5, abs=1e-9)
    # touching: achieved
    touching = pos.copy()
    touching[ORANGE] = (5.25, 13.25)
    assert pot(touching, FREE) == 0.0


def test_bringing_the_ball_to_an_agent_costs_the_way_to_the_ball_and_the_drag_to_the_agent():
    scene = _scene()
    # orange, ball, purple on one row: orange-ball 5 apart (gap 2.8), ball-purple 6 (gap 3.8)
    pos = _pos((5.25, 10.25), (16.25, 10.25), (10.25, 10.25))
    pot, phi = _phi(scene, ORANGE, Goal(TOUCH, BALL, target=PURPLE), pos)
    assert (pot.mover, pot.dest_landmark, pot.dest_entity) == (BALL, -1, PURPLE)
    assert phi == pytest.approx(-(2.8 + GRAB_COST + RELEASE_COST + DRAG_FACTOR * 3.8), abs=1e-9)
    assert phi == pytest.approx(-9.5, abs=1e-9)
    # holding it already: the drag and the release
    assert pot(pos, np.array([BALL, -1])) == pytest.approx(-(DRAG_FACTOR * 3.8 + RELEASE_COST), abs=1e-9)
    # the compiled twin gives the same number
    assert compiled.evaluate([pot], pos, FREE)[0] == pytest.approx(phi, abs=1e-9)


def test_a_ball_that_rolled_away_from_its_target_is_fetched_again():
    scene = _scene()
    # built with the ball touching purple (achieved, empty plan), then the ball rolls 6 left of it
    built = _pos((10.25, 4.25), (12.25, 10.25), (10.25, 10.25))
    pot, phi = _phi(scene, ORANGE, Goal(TOUCH, BALL, target=PURPLE), built)
    assert pot.plan == [] and phi == 0.0
    assert (pot.mover, pot.dest_entity) == (BALL, PURPLE)
    rolled = built.copy()
    rolled[BALL] = (6.25, 10.25)
    to_ball = math.dist(rolled[ORANGE], rolled[BALL]) - R_AGENT - R_BALL  # sqrt(4^2 + 6^2) - 2.2
    expected = -(to_ball + GRAB_COST + RELEASE_COST + DRAG_FACTOR * (6.0 - R_BALL - R_AGENT))
    assert pot(rolled, FREE) == pytest.approx(expected, abs=1e-9)


def test_avoiding_costs_the_missing_gap_and_a_release():
    scene = _scene()
    goal = Goal(AVOID, ORANGE, target=BALL)
    close = _pos((6.0, 10.0), (16.0, 16.0), (10.0, 10.0))  # gap 4 - 2.2 = 1.8 of the 4 wanted
    pot, phi = _phi(scene, ORANGE, goal, close)
    assert pot.plan == [] and (pot.mover, pot.dest_landmark, pot.dest_entity) == (-1, -1, -1)
    assert phi == pytest.approx(-(4.0 - 1.8), abs=1e-12)
    assert pot(close, np.array([PURPLE, -1])) == pytest.approx(-(4.0 - 1.8 + RELEASE_COST), abs=1e-12)
    far = _pos((2.0, 10.0), (16.0, 16.0), (17.0, 10.0))  # gap 15 - 2.2, more than enough
    assert pot(far, FREE) == 0.0
    assert pot(far, np.array([PURPLE, -1])) == -RELEASE_COST
    # a helper's potential for it: the same gap; the helper's own hands count
    helper = Potential(scene, PURPLE, Objective(goal, ORANGE), close, FREE)
    assert helper(close, FREE) == pytest.approx(-2.2, abs=1e-12)
    assert helper(close, np.array([-1, BALL])) == pytest.approx(-2.7, abs=1e-12)
    assert helper(close, np.array([BALL, -1])) == pytest.approx(-2.2, abs=1e-12)
    # agents of equal radii: the gap counts both radii
    other = Potential(scene, ORANGE, Objective(Goal(AVOID, ORANGE, target=PURPLE), ORANGE), close, FREE)
    assert other(_pos((6.0, 10.0), (9.0, 10.0), (16.0, 4.0)), FREE) == pytest.approx(-(4.0 - 1.0), abs=1e-12)


# -- potentials: hindering ----------------------------------------------------------------------------------------


def _hinder(scene, goal, positions, attached=FREE, owner_phi=-7.0, actor=PURPLE, owner=ORANGE):
    return Potential(scene, actor, Objective(goal, owner, hinder=True), positions, attached,
                     owner_potential=_owner(owner_phi))


def test_blocking_pulls_the_hinderer_to_halfway_between_the_entity_and_its_landmark():
    scene = _scene()
    # ball (8, 8) on its way to blue (centre 2.5, 2.5): halfway is (5.25, 5.25); purple 8 above that
    pos = _pos((16.25, 16.25), (5.25, 13.25), (8.0, 8.0))
    pot = _hinder(scene, Goal(ON, BALL, landmark=BLUE), pos)
    assert pot.plan == [SubGoal("block", PURPLE, BALL, landmark=BLUE)]
    # the owner's cost-to-go (7) minus half the way still to go to the blocking point, less purple's radius
    assert pot(pos, FREE) == pytest.approx(7.0 - HINDER_PULL * (8.0 - R_AGENT), abs=1e-9)
    # the ball moves 4 down: the blocking point 2 down, 10 from purple
    down = pos.copy()
    down[BALL] = (8.0, 4.0)
    assert pot(down, FREE) == pytest.approx(7.0 - 0.5 * (10.0 - 1.0), abs=1e-9)
    # standing within its radius of the blocking point: no pull left
    there = pos.copy()
    there[PURPLE] = (5.25, 5.75)
    assert pot(there, FREE) == pytest.approx(7.0, abs=1e-9)
    # the owner's cost-to-go counts up to HINDER_CAP
    capped = _hinder(scene, Goal(ON, BALL, landmark=BLUE), pos, owner_phi=-100.0)
    assert capped(pos, FREE) == pytest.approx(HINDER_CAP - 0.5 * 7.0, abs=1e-9)


def test_the_pull_is_measured_from_the_blocking_point_itself():
    scene = _scene()
    # a blocking point between grid cells, (5.5, 5.5), with purple standing on it when the potential is built
    pos = _pos((16.25, 16.25), (5.5, 5.5), (8.5, 8.5))
    pot = _hinder(scene, Goal(ON, BALL, landmark=BLUE), pos)
    assert pot.plan == [SubGoal("block", PURPLE, BALL, landmark=BLUE)]
    assert pot(pos, FREE) == pytest.approx(7.0, abs=1e-9)
    up = pos.copy()
    up[BALL] = (8.5, 16.5)  # the blocking point moves to (5.5, 9.5): 4 from purple
    assert pot(up, FREE) == pytest.approx(7.0 - 0.5 * (4.0 - 1.0), abs=1e-9)


def test_pushing_away_pulls_the_hinderer_to_the_entitys_surface():
    scene = _scene()
    pos = _pos((16.25, 16.25), (12.25, 10.25), (10.25, 10.25))  # purple touching the ball
    pot = _hinder(scene, Goal(ON, BALL, landmark=BLUE), pos)
    assert pot.plan == [SubGoal("push_away", PURPLE, BALL, landmark=BLUE)]
    assert pot(pos, FREE) == pytest.approx(7.0, abs=1e-9)
    away = pos.copy()
    away[PURPLE] = (10.25, 18.25)  # 8 above the ball's centre: 8 - 1 - 1.2 from its surface
    assert pot(away, FREE) == pytest.approx(7.0 - 0.5 * (8.0 - R_AGENT - R_BALL), abs=1e-9)
    real = Potential(scene, PURPLE, Objective(Goal(ON, BALL, landmark=BLUE), ORANGE, hinder=True), pos, FREE)
    assert compiled.evaluate([real], away, FREE)[0] == pytest.approx(real(away, FREE), abs=1e-9)


def test_pushing_away_the_owner_pulls_the_hinderer_to_the_owner():
    scene = _scene()
    # "ball touches orange": purple touches orange and pushes it away
    pos = _pos((10.25, 10.25), (12.25, 10.25), (4.25, 4.25))
    pot = _hinder(scene, Goal(TOUCH, BALL, target=ORANGE), pos)
    assert pot.plan == [SubGoal("push_away", PURPLE, ORANGE)]
    away = pos.copy()
    away[PURPLE] = (10.25, 18.25)  # 8 above orange: 8 - 2 from its surface
    assert pot(away, FREE) == pytest.approx(7.0 - 0.5 * (8.0 - 2.0), abs=1e-9)


def test_blocking_a_touching_goal_pulls_the_hinderer_between_the_two_entities():
    scene = _scene()
    goal = Goal(TOUCH, ORANGE, target=BALL)
    # orange (4.25, 10.25) and the ball (12.25, 10.25): halfway (8.25, 10.25)
    for purple, first in (((10.25, 16.25), SubGoal("block", PURPLE, BALL)),
                          ((4.25, 16.25), SubGoal("block", PURPLE, ORANGE))):
        pos = _pos((4.25, 10.25), purple, (12.25, 10.25))
        pot = _hinder(scene, goal, pos)
        assert pot.plan == [first]
        above = pos.copy()
        above[PURPLE] = (8.25, 16.25)  # 6 above halfway
        assert pot(above, FREE) == pytest.approx(7.0 - 0.5 * (6.0 - 1.0), abs=1e-9)
        # orange moves 4 down: halfway moves 2 down, 8 from purple
        moved = above.copy()
        moved[ORANGE] = (4.25, 6.25)
        assert pot(moved, FREE) == pytest.approx(7.0 - 0.5 * (8.0 - 1.0), abs=1e-9)
        real = Potential(scene, PURPLE, Objective(goal, ORANGE, hinder=True), pos, FREE)  # the compiled twin agrees
        assert compiled.evaluate([real], moved, FREE)[0] == pytest.approx(real(moved, FREE), abs=1e-9)


def test_hindering_an_avoider_pulls_to_the_avoider_and_scores_its_missing_gap():
    scene = _scene()
    goal = Goal(AVOID, ORANGE, target=BALL)
    pos = _pos((6.25, 10.25), (6.25, 18.25), (10.25, 10.25))  # orange-ball gap 1.8; purple 8 above orange
    pot = Potential(scene, PURPLE, Objective(goal, ORANGE, hinder=True), pos, FREE)
    assert pot.plan == []
    assert pot.owner_potential.actor == ORANGE and pot.owner_potential.objective == Objective(goal, ORANGE)
    # orange's cost-to-go, 4 - 1.8, minus half the way to orange's surface, 8 - 2
    assert pot(pos, FREE) == pytest.approx((4.0 - 1.8) - 0.5 * (8.0 - 2.0), abs=1e-9)


# -- many potentials at once ----------------------------------------------------------------------------------------


def test_many_potentials_at_one_state_are_each_potential_bit_for_bit():
    """``PotentialValues`` (the C potentials gathered once, one call per state) against ``evaluate`` and the Python
    reference, for own, helping and hindering objectives, at states away from the one they were built at."""
    from flatland_ppl.agents.planner.compiled import PotentialValues

    scene = _scene()
    built = _pos((6.25, 10.25), (14.25, 10.25), (10.25, 4.25))
    goals = [Goal(ON, BALL, landmark=BLUE), Goal(ON, ORANGE, landmark=YELLOW), Goal(TOUCH, ORANGE, target=PURPLE),
             Goal(AVOID, ORANGE, target=BALL), Goal(TOUCH, BALL, target=PURPLE)]
    pots = [Potential(scene, ORANGE, Objective(g, ORANGE), built, FREE) for g in goals]
    pots += [Potential(scene, PURPLE, Objective(g, ORANGE, hinder=True), built, FREE) for g in goals]
    values = PotentialValues(pots)
    rng = np.random.default_rng(3)
    for k in range(20):
        pos = built + rng.normal(0.0, 2.0, size=built.shape)
        held = np.array([BALL, -1]) if k % 3 == 0 else FREE
        got = values(pos, held)
        assert got.dtype == np.float64 and got.shape == (len(pots),)
        assert np.array_equal(got, compiled.evaluate(pots, pos, held))
        assert np.array_equal(got, np.array([p(pos, held) for p in pots]))
    assert PotentialValues([])(built, FREE).shape == (0,)
    stand_in = PotentialValues([_owner(-3.5)])  # not a Potential: the Python reference answers
    assert stand_in._pointers is None and stand_in(built, FREE).tolist() == [-3.5]
