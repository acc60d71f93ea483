"""More of physics/validation.py by hand: text that is not JSON at all, one entity's position checked alone at
the default tolerance, and the distance to a segment past its end."""

import numpy as np
import pytest

from flatland_ppl.physics.scene import EntitySpec, SceneError, SceneSpec
from flatland_ppl.physics.validation import check_position, parse_json, segment_distance

SCENE = SceneSpec(10.0, 10.0, (), (), (EntitySpec("a", "agent", 0.5, "red", (2.0, 2.0)),
                                       EntitySpec("b", "agent", 0.5, "blue", (8.0, 2.0))))


class Bad(ValueError):
    pass


def test_letters_among_many_brackets_are_not_json_and_do_not_nest():
    with pytest.raises(Bad, match=r"^f: not valid JSON \("):
        parse_json("[" * 40 + "X" * 40 + "]" * 40, "f", Bad)
    with pytest.raises(Bad, match=r"^f: JSON nested deeper than 64 levels$"):
        parse_json("X" * 40 + "[" * 65 + "]" * 65, "f", Bad)


def test_one_position_at_the_default_tolerance_of_a_micrometre():
    check_position(SCENE, 0, (0.5 - 0.5e-6, 5.0), where="w")
    with pytest.raises(SceneError, match=r"^w: entity 'a' at \(0\.500, 5\.000\) is outside the 10x10 room by "
                       r"0\.000 \(allowed 1e-06\)$"):
        check_position(SCENE, 0, (0.5 - 2e-6, 5.0), where="w")


@pytest.mark.parametrize("position", [(float("nan"), 1.0), (1.0, float("inf"))])
def test_a_non_finite_coordinate_is_named(position):
    x, y = position
    with pytest.raises(SceneError, match=rf"^w: entity 'b' has a non-finite position \({x}, {y}\)$"):
        check_position(SCENE, 1, position, where="w")


def test_the_distance_to_a_segment_past_its_end_is_to_the_end():
    assert segment_distance((4.0, 4.0), (0.0, 0.0), (1.0, 0.0)) == 5.0
    assert segment_distance((-3.0, 4.0), (0.0, 0.0), (1.0, 0.0)) == 5.0
    assert segment_distance(np.array([0.5, 2.0]), (0.0, 0.0), (1.0, 0.0)) == 2.0
