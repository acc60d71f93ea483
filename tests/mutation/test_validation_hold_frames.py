"""A hold gap beyond the limit is reported at the first frame beyond it, not at an earlier frame exactly at it."""

import numpy as np
import pytest

from flatland_ppl.physics.scene import EntitySpec, SceneSpec
from flatland_ppl.physics.validation import MAX_HOLD_GAP, check_motion

SCENE = SceneSpec(10.0, 10.0, (), (), (EntitySpec("a", "agent", 0.5, "red", (2.0, 6.0)),
                                      EntitySpec("ball", "object", 0.4, "green", (3.5, 6.0))))


class Bad(ValueError):
    pass


def test_the_first_frame_beyond_the_limit_is_named():
    # centres 1.5 apart with radii 0.5 and 0.4: exactly the limit in frame 0, 0.1 beyond it in frame 1
    positions = np.array([[[2.0, 6.0], [3.5, 6.0]], [[2.0, 6.0], [3.6, 6.0]]])
    assert np.linalg.norm(positions[0, 1] - positions[0, 0]) - 0.5 - 0.4 == MAX_HOLD_GAP
    with pytest.raises(Bad, match=r"^here: attached: frame 1: 'a' holds 'ball' 0\.7 room units away \(at most "
                                  r"0\.6\)$"):
        check_motion("here", SCENE, positions, np.zeros_like(positions), np.array([[1], [1]]), Bad)
