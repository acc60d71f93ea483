"""A stimulus's ground truth checked by hand: weak but positive strengths, goals with keys of any type, a scene
without landmarks, and the messages naming the missing and the unknown fields."""

import re

import pytest

from flatland_ppl.physics import default_scene
from flatland_ppl.physics.scene import EntitySpec, SceneSpec
from flatland_ppl.physics.stimulus import StimulusError, validate_ground_truth

SCENE = default_scene()
BARE = SceneSpec(10.0, 10.0, (), (), (EntitySpec("a", "agent", 0.5, "red", (2.0, 2.0)),
                                      EntitySpec("b", "agent", 0.5, "blue", (8.0, 2.0))))


def truth(**changes):
    base = {"strengths": [20.0, 45.0], "alpha": [[1.0, 0.0], [0.0, 1.0]], "seed": 0,
            "goals": [{"type": "touch", "entity": "orange", "target": "purple"},
                      {"type": "touch", "entity": "purple", "target": "orange"}]}
    return {**base, **changes}


def test_a_strength_below_one_is_still_a_positive_strength():
    validate_ground_truth(truth(strengths=[0.5, 45.0]), SCENE)
    with pytest.raises(StimulusError, match=r"^stimulus: ground_truth\.strengths\[0\]: expected a positive number, "
                       r"got 0\.0$"):
        validate_ground_truth(truth(strengths=[0.0, 45.0]), SCENE)


def test_unknown_goal_keys_of_any_type_are_named_in_order():
    goal = {"type": "touch", "entity": "orange", "target": "purple", 3: "x", "zz": 1}
    with pytest.raises(StimulusError, match=re.escape(
            "stimulus: ground_truth.goals[1]: unknown key(s) 3, 'zz'; allowed: type, entity, target, landmark")):
        validate_ground_truth(truth(goals=[truth()["goals"][0], goal]), SCENE)


def test_a_landmark_goal_in_a_scene_without_landmarks():
    goals = [{"type": "on", "entity": "a", "landmark": "red"}, {"type": "touch", "entity": "b", "target": "a"}]
    with pytest.raises(StimulusError, match=re.escape(
            "s.npz: ground_truth.goals[0] (type 'on'): landmark: unknown landmark 'red'; the scene has no landmarks")):
        validate_ground_truth(truth(goals=goals), BARE, where="s.npz")


def test_missing_and_unknown_fields_are_all_named():
    with pytest.raises(StimulusError, match=r"^stimulus: ground_truth: missing field\(s\) goals, alpha$"):
        validate_ground_truth({"strengths": [20.0, 45.0], "seed": 0}, SCENE)
    with pytest.raises(StimulusError, match=r"^stimulus: ground_truth: unknown field\(s\) 5, zz$"):
        validate_ground_truth({**truth(), 5: 1, "zz": 2}, SCENE)
