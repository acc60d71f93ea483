"""The shared validation of recorded motion (physics/validation.py) at its limits, on hand-built scenes: JSON
nesting and size, numbers, segment distances, the room's edges and walls at the tolerance, and the messages."""

import warnings

import numpy as np
import pytest

from flatland_ppl.physics.scene import EntitySpec, SceneSpec, Wall
from flatland_ppl.physics.validation import (
    POSITION_TOLERANCE,
    _segment_distances,
    check_motion,
    check_positions,
    is_finite_number,
    is_number,
    json_depth_ok,
    parse_json,
    segment_distance,
)

# a 10 x 10 room, a vertical wall x = 5 for y in [0, 4] and a diagonal one; two agents and a ball (radius 0.5)
SCENE = SceneSpec(10.0, 10.0, (Wall((5.0, 0.0), (5.0, 4.0)), Wall((6.0, 6.0), (8.0, 8.0))), (),
                  (EntitySpec("a", "agent", 0.5, "red", (2.0, 2.0)), EntitySpec("b", "agent", 0.5, "blue", (8.0, 2.0)),
                   EntitySpec("ball", "object", 0.5, "green", (2.0, 8.0))))
START = np.array([e.position for e in SCENE.entities])


class Bad(ValueError):
    pass


# -- JSON -------------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("text, limit, ok", [
    ("[[[1]]]", 3, True), ("[[[[1]]]]", 3, False),  # the depth itself, at the limit and one past it
    ('{"a": {"b": {"c": {}}}}', 4, True), ('{"a": {"b": {"c": {}}}}', 3, False),  # objects count as arrays do
    ("[[], [], [], [], []]", 2, True),  # siblings: the depth goes down again at every close
    ("[[[], [[]]]]", 3, False), ("[[[], [[]]]]", 4, True),  # a deeper branch after a closed one
    ('["[[[[[[", 1]', 2, True), ('["{{{{", "]]]]]", 1]', 2, True),  # brackets inside strings do not nest
    ('["\\"[[[[", 1]', 2, True),  # an escaped quote does not end the string
    ('["\\\\", [[[1]]]]', 3, False),  # an escaped backslash does: the brackets after it nest
    ('["", [[[1]]]]', 3, False), ('["\\n", [[[1]]]]', 3, False), ('["a", [[[1]]]]', 3, False),
])
def test_json_nesting_depth_by_hand(text, limit, ok):
    assert json_depth_ok(text, limit) is ok


def test_parse_json_names_the_file_and_the_limits():
    assert parse_json("[1]", "f.json", Bad, max_bytes=3) == [1]
    with pytest.raises(Bad, match=r"^f\.json: 3 characters of JSON, more than the limit of 2$"):
        parse_json("[1]", "f.json", Bad, max_bytes=2)
    with pytest.raises(Bad, match=r"^f\.json: not valid JSON \(Expecting value at line 1 column 2\)$"):
        parse_json("[", "f.json", Bad)
    with pytest.raises(Bad, match=r"^f\.json: meta: JSON nested deeper than 64 levels$"):
        parse_json("[" * 65 + "]" * 65, "f.json", Bad, "meta")
    with pytest.raises(Bad, match=r"^f\.json: cannot be read \(Exceeds the limit \(4300 digits\) for integer string "
                       r"conversion"):
        parse_json("1" * 5000, "f.json", Bad)


def test_numbers_a_float_can_hold_and_finite_ones_within_a_limit():
    assert is_number(1) and is_number(-2.5) and not is_number(True) and not is_number("1")
    assert not is_number(10 ** 400)  # an integer a float cannot hold
    assert is_finite_number(1e12, 1e12) and not is_finite_number(1.5e12, 1e12)
    assert is_finite_number(-3) and not is_finite_number(float("inf")) and not is_finite_number(float("nan"))
    assert not is_finite_number(10 ** 400) and not is_finite_number("1") and not is_finite_number(None)


# -- segment distances ------------------------------------------------------------------------------------------

def test_distances_to_a_segment_and_to_a_point():
    points = np.array([[[1.0, 1.0], [0.5, -2.0], [-3.0, 0.0]], [[4.0, 4.0], [2.0, 0.0], [1.0, 0.0]]])  # (2, 3, 2)
    want = [[1.0, 2.0, 3.0], [5.0, 1.0, 0.0]]  # to the segment (0, 0)-(1, 0) of length 1
    np.testing.assert_allclose(_segment_distances(points, (0, 0), (1, 0)), want)
    assert [segment_distance(p, (0, 0), (1, 0)) for p in points[0]] == pytest.approx(want[0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        np.testing.assert_allclose(_segment_distances(points, (1, 1), (1, 1)),
                                   np.linalg.norm(points - 1.0, axis=-1))  # a segment of no length: a point
        assert segment_distance((4.0, 5.0), (1, 1), (1, 1)) == 5.0


# -- the room's edges and the walls, at the tolerance --------------------------------------------------------------

def one_frame(entity: int, position) -> np.ndarray:
    positions = START.copy()[None]
    positions[0, entity] = position
    return positions


# entity a (radius 0.5) against each edge of the room and against the vertical wall (radius 0.2, slack 0.05)
EDGES = {"left": (lambda d: (0.5 - d, 5.0)), "right": (lambda d: (9.5 + d, 5.0)),
         "bottom": (lambda d: (3.0, 0.5 - d)), "top": (lambda d: (3.0, 9.5 + d))}
WALL = lambda d: (5.0 - (0.5 + 0.2 - 0.05) + d, 2.0)  # noqa: E731  (d: how far into the wall)


@pytest.mark.parametrize("edge", sorted(EDGES))
def test_the_rooms_edges_allow_the_tolerance_and_not_a_nanometre_more(edge):
    check_positions("f", SCENE, one_frame(0, EDGES[edge](POSITION_TOLERANCE - 1e-6)), Bad)
    with pytest.raises(Bad, match=r"^f: positions: frame 0: entity 'a' at .* is outside the 10x10 room by 0\.150 "
                       r"\(allowed 0\.15\)$"):
        check_positions("f", SCENE, one_frame(0, EDGES[edge](POSITION_TOLERANCE + 5e-10)), Bad)


def test_a_wall_allows_the_tolerance_and_not_a_nanometre_more():
    check_positions("f", SCENE, one_frame(0, WALL(POSITION_TOLERANCE - 1e-6)), Bad)
    with pytest.raises(Bad, match=r"^f: positions: frame 0: entity 'a' at .* is inside wall 0 by 0\.150"):
        check_positions("f", SCENE, one_frame(0, WALL(POSITION_TOLERANCE + 5e-10)), Bad)


def test_exactly_at_a_given_tolerance_is_allowed():
    check_positions("f", SCENE, one_frame(0, (0.25, 5.0)), Bad, tolerance=0.25)  # reach 0.25, exactly
    with pytest.raises(Bad, match="outside the 10x10 room by 0.250 "):
        check_positions("f", SCENE, one_frame(0, (0.25, 5.0)), Bad, tolerance=0.2)


def test_the_frame_is_named_from_the_first_frame_or_by_the_caller():
    positions = np.concatenate([START[None], one_frame(1, (11.0, 2.0))])
    with pytest.raises(Bad, match=r"^f: positions: frame 1: entity 'b' at \(11\.000, 2\.000\)"):
        check_positions("f", SCENE, positions, Bad)
    with pytest.raises(Bad, match=r"^f: positions: frame 8: entity 'b'"):
        check_positions("f", SCENE, positions, Bad, first_frame=7)
    with pytest.raises(Bad, match=r"^f: line 12: entity 'b'"):
        check_positions("f", SCENE, positions, Bad, frame_label=lambda f: f"line {f + 11}")


# -- motion -----------------------------------------------------------------------------------------------------

def motion(positions):
    n_frames = len(positions)
    return positions, np.zeros_like(positions), np.full((n_frames, 2), -1)


def test_jumps_are_measured_from_the_previous_frame_given():
    moved = START + [[0.0, 3.5], [0.0, 0.0], [0.0, 0.0]]  # a 3.5 up: a jump from the start, none from ``previous``
    check_motion("f", SCENE, *motion(moved[None]), Bad, previous=moved)
    with pytest.raises(Bad, match=r"^f: positions: frame 0: entity 'a' jumps 3\.5 room units in one frame"):
        check_motion("f", SCENE, *motion(moved[None]), Bad)


def test_huge_velocities_are_refused_without_a_warning():
    positions, velocities, attached = motion(START[None])
    velocities[0, 2] = (1.7e308, 1.7e308)  # finite, but their hypotenuse is not
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(Bad, match=r"^f: velocities: frame 0: entity 'ball' moves at inf room units per second"):
            check_motion("f", SCENE, positions, velocities, attached, Bad)


def test_huge_positions_are_refused_as_outside_the_room_without_a_warning():
    """(1e308, -1e308) against the diagonal wall: the projection overflows to inf - inf on the way."""
    positions, velocities, attached = motion(one_frame(2, (1e308, -1e308)))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(Bad, match=r"^f: positions: frame 0: entity 'ball' at \(1\d+\.000, -1\d+\.000\) is "
                           r"outside the 10x10 room"):
            check_motion("f", SCENE, positions, velocities, attached, Bad)


def frames(*moves):
    """Frames of the scene's start, each with some entities moved: ``{entity: position}`` per frame."""
    out = np.repeat(START[None], len(moves), axis=0)
    for f, move in enumerate(moves):
        for e, position in move.items():
            out[f, e] = position
    return out


def test_the_speed_limit_is_inclusive_and_the_fastest_entity_is_named():
    positions, velocities, attached = motion(frames({}, {}))
    velocities[1, 1] = (600.0, 800.0)  # exactly 1000
    check_motion("f", SCENE, positions, velocities, attached, Bad)
    velocities[1, 1] = (600.0, 1000.0)
    with pytest.raises(Bad, match=r"^f: velocities: frame 1: entity 'b' moves at 1\.17e\+03 room units per second, "
                       r"above 1000$"):
        check_motion("f", SCENE, positions, velocities, attached, Bad)


def test_the_jump_limit_is_inclusive_and_the_jumping_entity_and_frame_are_named():
    check_motion("f", SCENE, *motion(frames({}, {1: (8.0, 5.0)})), Bad)  # b jumps exactly 3
    with pytest.raises(Bad, match=r"^f: positions: frame 6: entity 'b' jumps 3\.5 room units in one frame "
                       r"\(at most 3\)$"):
        check_motion("f", SCENE, *motion(frames({}, {1: (8.0, 5.5)})), Bad, first_frame=5)
    with pytest.raises(Bad, match=r"^f: positions: frame 5: entity 'b' at \(11\.000, 2\.000\) is outside"):
        check_motion("f", SCENE, *motion(frames({1: (11.0, 2.0)})), Bad, first_frame=5)


def test_overlapping_entities_are_named_with_the_first_frame_where_they_overlap():
    check_motion("f", SCENE, *motion(frames({0: (2.0, 2.0), 1: (2.5, 2.0)})), Bad, previous=frames(
        {0: (2.0, 2.0), 1: (2.5, 2.0)})[0])  # centres exactly half the radii's sum apart: allowed
    moves = frames({}, {0: (3.0, 2.0), 1: (4.0, 2.0)}, {0: (3.0, 2.0), 1: (3.4, 2.0)})
    previous = frames({0: (3.0, 2.0), 1: (5.5, 2.0)})[0]
    with pytest.raises(Bad, match=r"^f: positions: frame 2: entities 'a' and 'b' overlap \(centres 0\.4 apart, "
                       r"radii 0\.5 and 0\.5\)$"):
        check_motion("f", SCENE, moves[1:], *motion(moves[1:])[1:], Bad, previous=previous, first_frame=1)


def test_what_an_agent_holds_is_within_reach_whatever_its_index():
    """b holds a (entity 0) in frames 1 and 2; in frame 2 the surface gap is 0.625, past the 0.6 allowed."""
    positions = frames({1: (3.5, 2.0)}, {1: (3.5, 2.0)}, {1: (3.625, 2.0)})
    _, velocities, attached = motion(positions)
    attached[1:, 1] = 0
    check_motion("f", SCENE, positions[:2], velocities[:2], attached[:2], Bad, previous=positions[0])
    with pytest.raises(Bad, match=r"^f: attached: frame 2: 'b' holds 'a' 0\.625 room units away \(at most 0\.6\)$"):
        check_motion("f", SCENE, positions, velocities, attached, Bad, previous=positions[0])
