"""Goal types declared, not hard-coded: the paper's two unchanged, touch and avoid beside them, any number of
objects; their conditions and cost-to-go checked on hand-built states."""

from __future__ import annotations

import numpy as np
import pytest

from flatland_ppl.agents.generator import GeneratorConfig, generate_one, scene_entities
from flatland_ppl.agents.goals import (
    AVOID,
    AVOID_GAP,
    GOAL_TYPES,
    ON,
    PAPER_GOAL_TYPES,
    TOUCH,
    Goal,
    check_goal_types,
    generic_goal_labels,
    goal_labels,
    personal_goals,
)
from flatland_ppl.agents.planner.potentials import Objective, Potential, plan_for
from flatland_ppl.errors import SettingsError
from flatland_ppl.physics import default_scene, make_scene
from flatland_ppl.vocabulary import GENERIC_LABELS


def two_object_scene():
    positions = [(4.0, 10.0), (16.0, 10.0), (10.0, 4.0), (10.0, 16.0)]
    return make_scene("empty", positions, [0.9, 0.9, 1.0, 1.0], entities=scene_entities(2))


def test_the_papers_goal_types_give_the_papers_twelve_labels_in_order():
    scene = default_scene()
    for agent in scene.agent_indices:
        assert generic_goal_labels(scene, agent) == GENERIC_LABELS
        assert len(goal_labels(scene, agent)) == 12
    assert personal_goals(scene, 0) == personal_goals(scene, 0, PAPER_GOAL_TYPES)
    assert personal_goals(scene, 0)[:4] == tuple(Goal(ON, 0, landmark=k) for k in range(4))
    assert personal_goals(scene, 0)[8:] == (Goal(TOUCH, 0, target=1), Goal(TOUCH, 0, target=2))


def test_labels_follow_the_scenes_entities():
    scene = two_object_scene()
    labels = generic_goal_labels(scene, 0)
    assert len(labels) == 4 * 3 + 3 + 2 == 17
    assert labels[8:12] == tuple(f"ball2 → {c}" for c in ("red", "green", "blue", "yellow"))
    assert labels[12:] == ("approach other", "approach ball", "approach ball2", "help", "hinder")
    assert generic_goal_labels(scene, 1) == labels  # the same answers for either agent
    assert goal_labels(scene, 1)[12] == "approach orange"


def test_every_goal_type_of_the_paper_scene():
    scene = default_scene()
    labels = generic_goal_labels(scene, 0, tuple(GOAL_TYPES))
    assert labels[10:] == ("ball touches other", "avoid other", "avoid ball", "help", "hinder")
    assert goal_labels(scene, 1, ("avoid",)) == ("avoid orange", "avoid ball", "help", "hinder")
    assert personal_goals(scene, 0, ("touch",)) == (Goal(TOUCH, 2, target=1),)  # not "ball touches self"


@pytest.mark.parametrize("bad, words", [(("on", "fly"), "unknown goal type 'fly'"), ((), "none given"),
                                        (("on", "on"), "repeats a goal type"), (5, "must be a list")])
def test_bad_goal_types_are_named(bad, words):
    with pytest.raises(SettingsError, match=words):
        check_goal_types(bad)


def test_goal_types_read_from_text_in_declared_order():
    assert check_goal_types("avoid, on") == ("on", "avoid")


def test_avoid_condition_and_cost_to_go_on_hand_built_states():
    scene = default_scene()
    goal = Goal(AVOID, 0, target=1)
    r0, r1 = scene.entities[0].radius, scene.entities[1].radius
    held = np.array([-1, -1])
    pot = None
    for gap in (0.5, 2.0, AVOID_GAP - 0.01, AVOID_GAP, AVOID_GAP + 3):
        pos = np.array([[5.0, 10.0], [5.0 + r0 + r1 + gap, 10.0], [15.0, 15.0]])
        assert goal.achieved(scene, pos) == (gap >= AVOID_GAP)
        pot = pot or Potential(scene, 0, Objective(goal, 0), pos, held)
        assert pot(pos, held) == pytest.approx(-max(0.0, AVOID_GAP - gap), abs=1e-9)
    assert plan_for(scene, 0, goal, pos, held) == []
    assert goal.label(scene, 0) == "avoid purple" and goal.label(scene, 1) == "orange avoids purple"


def test_touch_plans_to_bring_the_object_and_its_cost_falls_as_it_nears():
    scene = default_scene()
    goal = Goal(TOUCH, 2, target=1)  # ball touches purple, pursued by orange
    pos = np.array([e.position for e in scene.entities], dtype=float)
    held = np.array([-1, -1])
    ops = [s.op for s in plan_for(scene, 0, goal, pos, held)]
    assert ops == ["reach", "grab", "bring", "release"]
    pot = Potential(scene, 0, Objective(goal, 0), pos, held)
    closer = pos.copy()
    closer[2] += 0.3 * (pos[1] - pos[2])
    assert pot(closer, held) > pot(pos, held)
    touching = pos.copy()
    touching[2] = pos[1] + (pos[2] - pos[1]) / np.linalg.norm(pos[2] - pos[1]) * (
        scene.entities[1].radius + scene.entities[2].radius + 0.1)
    assert goal.achieved(scene, touching) and pot(touching, held) == 0.0
    assert goal.label(scene, 0) == "ball touches purple"


def test_goals_round_trip_through_a_ground_truth():
    scene = two_object_scene()
    for goal in personal_goals(scene, 1, tuple(GOAL_TYPES)):
        assert Goal.from_dict(scene, goal.to_dict(scene)) == goal


def test_generator_with_two_objects_is_deterministic_and_labels_its_truth():
    config = GeneratorConfig(objects=2, duration=0.6, simulations=8, depth=2)
    a, b = generate_one(3, 21, config), generate_one(3, 21, config)
    assert [e.name for e in a.scene.entities] == ["orange", "purple", "ball", "ball2"]
    np.testing.assert_array_equal(a.frames.positions, b.frames.positions)
    assert a.frames.positions.shape[1] == 4
    for k, agent in enumerate(a.scene.agent_indices):
        assert a.ground_truth["outcomes"]["goal_labels"][k] in goal_labels(a.scene, agent)


def test_chase_scenario_one_approaches_the_other_avoids():
    config = GeneratorConfig(scenario="chase", goal_types=("on", "approach", "avoid"), duration=0.6, simulations=8,
                             depth=2)
    for index in range(3):
        stim = generate_one(index, 8, config)
        labels = stim.ground_truth["outcomes"]["goal_labels"]
        names = [e.name for e in stim.scene.entities]
        chaser = [k for k, label in enumerate(labels) if label.startswith("approach")]
        assert len(chaser) == 1
        c = chaser[0]
        assert labels[c] == f"approach {names[1 - c]}" and labels[1 - c] == f"avoid {names[c]}"
        assert stim.ground_truth["relationship"] == "neutral"


@pytest.mark.parametrize("kwargs, words", [
    ({"objects": 5}, "objects must be 1..4"), ({"objects": 0}, "objects must be 1..4"),
    ({"scenario": "race"}, "scenario must be one of"), ({"goal_types": ("on", "swim")}, "unknown goal type 'swim'"),
    ({"scenario": "chase"}, "chase scenario needs the goal types approach and avoid")])
def test_generator_refuses_bad_settings(kwargs, words):
    with pytest.raises(SettingsError, match=words):
        GeneratorConfig(**kwargs)
