"""Symbolic plans for objectives (``flatland_ppl/agents/planner/potentials.py``): the plan shape of each goal kind,
the plans for touching goals, the hindering plans for known goals, against plans worked out by hand from the
sub-goal costs (reach: gap + 0.01, grab/release 0.5, bring: 1.5 gap + 0.01, block: 0.5 gap + 1, push/take away 1).

Bodies sit at grid-cell centres (0.25 + 0.5 k) of the empty room, as in test_potentials_values.py.
"""

from dataclasses import replace

import numpy as np
import pytest

from flatland_ppl.agents.goals import AVOID, ON, TOUCH, Goal
from flatland_ppl.agents.planner import potentials as P
from flatland_ppl.agents.planner.potentials import (
    DRAG_FACTOR,
    GRAB_COST,
    RELEASE_COST,
    Objective,
    Potential,
    hinder_plan,
    plan_for,
)
from flatland_ppl.agents.planner.symbolic import SubGoal
from flatland_ppl.physics import make_scene

RED, GREEN, BLUE, YELLOW = range(4)  # corner landmarks: red NW, green NE, blue SW, yellow SE (5 x 5 each)
ORANGE, PURPLE, BALL = range(3)  # radii 1.0, 1.0, 1.2
FREE = np.array([-1, -1])


def _scene():
    return make_scene("empty")


def _pos(orange, purple, ball):
    return np.array([orange, purple, ball], dtype=float)


# -- plan shapes ----------------------------------------------------------------------------------------------------


def test_plan_shape_is_the_first_move_of_the_plan():
    objects = (BALL,)
    carry = [SubGoal("reach", ORANGE, BALL), SubGoal("grab", ORANGE, BALL),
             SubGoal("carry", ORANGE, BALL, landmark=BLUE), SubGoal("release", ORANGE, BALL)]
    assert P._plan_shape(carry, ORANGE, Goal(ON, BALL, landmark=BLUE), objects) == (BALL, BLUE, -1)
    bring = [SubGoal("reach", ORANGE, BALL), SubGoal("grab", ORANGE, BALL), SubGoal("bring", ORANGE, BALL, target=PURPLE)]
    assert P._plan_shape(bring, ORANGE, Goal(TOUCH, BALL, target=PURPLE), objects) == (BALL, -1, PURPLE)
    go = [SubGoal("release", ORANGE, BALL), SubGoal("go", ORANGE, landmark=RED)]
    assert P._plan_shape(go, ORANGE, Goal(ON, ORANGE, landmark=RED), objects) == (ORANGE, RED, -1)
    # a helper carrying the other agent: the carried agent moves
    assert P._plan_shape([SubGoal("carry", PURPLE, ORANGE, landmark=RED)], PURPLE, Goal(ON, ORANGE, landmark=RED),
                         objects) == (ORANGE, RED, -1)



def test_plan_shape_follows_the_plans_first_move_even_where_the_goal_names_another():
    objects = (BALL,)
    touch = Goal(TOUCH, BALL, target=PURPLE)
    assert P._plan_shape([SubGoal("carry", ORANGE, BALL, landmark=YELLOW)], ORANGE, touch, objects) == (BALL, YELLOW, -1)
    assert P._plan_shape([SubGoal("go", ORANGE, landmark=GREEN)], ORANGE, touch, objects) == (ORANGE, GREEN, -1)
    on_blue = Goal(ON, BALL, landmark=BLUE)
    assert P._plan_shape([SubGoal("bring", ORANGE, BALL, target=PURPLE)], ORANGE, on_blue, objects) == (BALL, -1, PURPLE)
    # the first move counts, not a later one
    go_then_carry = [SubGoal("go", ORANGE, landmark=RED), SubGoal("carry", ORANGE, BALL, landmark=BLUE)]
    assert P._plan_shape(go_then_carry, ORANGE, on_blue, objects) == (ORANGE, RED, -1)
    carry_then_go = [SubGoal("carry", ORANGE, BALL, landmark=BLUE), SubGoal("go", ORANGE, landmark=RED)]
    assert P._plan_shape(carry_then_go, ORANGE, on_blue, objects) == (BALL, BLUE, -1)


def test_helping_an_agent_approach_the_ball_brings_the_agent_when_it_is_at_hand():
    scene = _scene()
    # orange touches purple; the ball 6 below purple (gap 3.8), 4.12 from orange: bringing purple is cheaper
    pos = _pos((10.25, 10.25), (12.25, 10.25), (12.25, 4.25))
    goal = Goal(TOUCH, PURPLE, target=BALL)
    assert plan_for(scene, ORANGE, goal, pos, FREE) == [
        SubGoal("grab", ORANGE, PURPLE), SubGoal("bring", ORANGE, PURPLE, target=BALL), SubGoal("release", ORANGE, PURPLE)]
    pot = Potential(scene, ORANGE, Objective(goal, PURPLE), pos, FREE)
    assert (pot.mover, pot.dest_landmark, pot.dest_entity) == (PURPLE, -1, BALL)
    assert pot(pos, FREE) == pytest.approx(-(0.0 + GRAB_COST + RELEASE_COST + DRAG_FACTOR * 3.8), abs=1e-9)

def test_plan_shape_without_a_move_is_the_goals_own():
    objects = (BALL,)
    # nothing left to do: the goal's entity to its landmark
    assert P._plan_shape([], ORANGE, Goal(ON, BALL, landmark=GREEN), objects) == (BALL, GREEN, -1)
    assert P._plan_shape([SubGoal("release", ORANGE, BALL)], ORANGE, Goal(ON, ORANGE, landmark=RED),
                         objects) == (ORANGE, RED, -1)
    # avoid: no mover, no destination (a straight-line gap)
    assert P._plan_shape([], ORANGE, Goal(AVOID, ORANGE, target=PURPLE), objects) == (-1, -1, -1)
    # approach: the actor goes to the target
    approach = Goal(TOUCH, ORANGE, target=PURPLE)
    assert P._plan_shape([SubGoal("reach", ORANGE, PURPLE)], ORANGE, approach, objects) == (ORANGE, -1, PURPLE)
    # an object touching an entity: the object is moved to it, whoever pursues it
    assert P._plan_shape([], ORANGE, Goal(TOUCH, BALL, target=PURPLE), objects) == (BALL, -1, PURPLE)
    assert P._plan_shape([], PURPLE, Goal(TOUCH, BALL, target=PURPLE), objects) == (BALL, -1, PURPLE)
    # helping another agent approach an entity: the helper moves that entity to the agent
    assert P._plan_shape([], ORANGE, Goal(TOUCH, PURPLE, target=BALL), objects) == (BALL, -1, PURPLE)
    assert P._plan_shape([], ORANGE, Goal(TOUCH, PURPLE, target=ORANGE), objects) == (ORANGE, -1, PURPLE)


# -- symbolic plans -----------------------------------------------------------------------------------------------


def test_plans_for_touching_goals():
    scene = _scene()
    pos = _pos((5.25, 10.25), (16.25, 10.25), (10.25, 10.25))
    assert plan_for(scene, ORANGE, Goal(TOUCH, ORANGE, target=PURPLE), pos, FREE) == [SubGoal("reach", ORANGE, PURPLE)]
    assert plan_for(scene, ORANGE, Goal(TOUCH, BALL, target=PURPLE), pos, FREE) == [
        SubGoal("reach", ORANGE, BALL), SubGoal("grab", ORANGE, BALL), SubGoal("bring", ORANGE, BALL, target=PURPLE),
        SubGoal("release", ORANGE, BALL)]
    assert plan_for(scene, ORANGE, Goal(AVOID, ORANGE, target=PURPLE), pos, FREE) == []


def test_plans_use_the_scenes_own_landmarks():
    base = _scene()
    two = replace(base, landmarks=base.landmarks[:2])  # red and green only
    pos = _pos((10.25, 10.25), (4.25, 6.25), (14.25, 6.25))
    assert plan_for(two, ORANGE, Goal(ON, ORANGE, landmark=GREEN), pos, FREE) == [SubGoal("go", ORANGE, landmark=GREEN)]
    hinder = Objective(Goal(ON, BALL, landmark=GREEN), ORANGE, hinder=True)
    assert hinder_plan(two, PURPLE, hinder, pos, FREE) == [SubGoal("block", PURPLE, BALL, landmark=GREEN)]


def test_a_goal_nothing_can_achieve_has_an_empty_plan():
    alone = make_scene("empty", positions=((6.0, 10.0),), radii=(1.0,), entities=(("orange", "agent", "#f28e2b"),))
    assert plan_for(alone, 0, Goal(TOUCH, 0, target=0), np.array([(6.0, 10.0)]), np.array([-1])) == []


# -- hindering plans ----------------------------------------------------------------------------------------------


def test_hindering_a_landmark_goal_blocks_pushes_or_takes_the_entity_away():
    scene = _scene()
    goal = Objective(Goal(ON, BALL, landmark=BLUE), ORANGE, hinder=True)
    # far from the ball: block its way to blue (0.5 * gap + 1 beats reaching it and pushing, gap + 1.01)
    far = _pos((16.25, 16.25), (5.25, 13.25), (8.0, 8.0))
    assert hinder_plan(scene, PURPLE, goal, far, FREE) == [SubGoal("block", PURPLE, BALL, landmark=BLUE)]
    # touching it (gap 0): pushing it away costs 1, as much as blocking; pushing it is the plan
    touching = _pos((16.25, 16.25), (12.25, 10.25), (10.25, 10.25))
    assert hinder_plan(scene, PURPLE, goal, touching, FREE) == [SubGoal("push_away", PURPLE, BALL, landmark=BLUE)]
    # holding it: take it away
    assert hinder_plan(scene, PURPLE, goal, far, np.array([-1, BALL])) == [
        SubGoal("take_away", PURPLE, BALL, landmark=BLUE)]
    # the goal's entity is an agent: the hinderer blocks that agent, whatever else is near
    self_red = Objective(Goal(ON, ORANGE, landmark=RED), ORANGE, hinder=True)
    ball_near = _pos((16.25, 4.25), (8.0, 12.0), (10.5, 12.0))
    assert hinder_plan(scene, PURPLE, self_red, ball_near, FREE) == [SubGoal("block", PURPLE, ORANGE, landmark=RED)]
    # keeping away is motion, not a sequence of steps
    avoid = Objective(Goal(AVOID, ORANGE, target=BALL), ORANGE, hinder=True)
    assert hinder_plan(scene, PURPLE, avoid, far, FREE) == []


def test_hindering_a_touching_goal_acts_on_the_cheaper_of_its_two_entities():
    scene = _scene()
    approach = Objective(Goal(TOUCH, ORANGE, target=BALL), ORANGE, hinder=True)
    near_ball = _pos((4.25, 10.25), (10.25, 16.25), (12.25, 10.25))
    assert hinder_plan(scene, PURPLE, approach, near_ball, FREE) == [SubGoal("block", PURPLE, BALL)]
    near_orange = _pos((4.25, 10.25), (4.25, 16.25), (12.25, 10.25))
    assert hinder_plan(scene, PURPLE, approach, near_orange, FREE) == [SubGoal("block", PURPLE, ORANGE)]
    # touching orange: push it away (no landmark: away from the ball)
    touching = _pos((4.25, 10.25), (4.25, 12.25), (12.25, 10.25))
    assert hinder_plan(scene, PURPLE, approach, touching, FREE) == [SubGoal("push_away", PURPLE, ORANGE)]


def test_a_hinderer_never_plans_on_itself():
    scene = _scene()
    pos = _pos((4.25, 10.25), (10.25, 16.25), (12.25, 10.25))
    # an objective whose entity is the hinderer: it skips itself and blocks the other entity
    odd = Objective(Goal(TOUCH, ORANGE, target=BALL), PURPLE, hinder=True)
    assert hinder_plan(scene, ORANGE, odd, pos, FREE) == [SubGoal("block", ORANGE, BALL)]
    # its own place on a landmark: nothing to hinder
    own = Objective(Goal(ON, PURPLE, landmark=RED), ORANGE, hinder=True)
    assert hinder_plan(scene, PURPLE, own, pos, FREE) == []
