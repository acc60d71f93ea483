"""Recorded motion and stimuli exactly at their limits: a hold gap of exactly MAX_HOLD_GAP, a wall depth of exactly
the tolerance, letters outside strings in the JSON depth scan, a one-frame stimulus of one-frame decisions, and
the message for frames of the wrong shape."""

import dataclasses
import re

import numpy as np
import pytest

from flatland_ppl.physics import DEFAULT_PARAMS, default_scene, rollout
from flatland_ppl.physics.scene import EntitySpec, SceneSpec, Wall
from flatland_ppl.physics.stimulus import Stimulus, StimulusError, validate_stimulus
from flatland_ppl.physics.validation import (
    MAX_HOLD_GAP,
    check_motion,
    check_position,
    json_depth_ok,
    segment_distance,
)

SCENE = SceneSpec(10.0, 10.0, (Wall((5.0, 0.0), (5.0, 4.0)),), (),
                  (EntitySpec("a", "agent", 0.5, "red", (2.0, 2.0)), EntitySpec("ball", "object", 0.4, "green",
                                                                               (2.0, 8.0))))


class Bad(ValueError):
    pass


def test_a_hold_gap_of_exactly_the_limit_is_allowed():
    x = 3.5  # centres 1.5 apart, radii 0.5 and 0.4: a gap of 0.6 exactly in floating point
    assert np.linalg.norm([x - 2.0, 0.0]) - 0.5 - 0.4 == MAX_HOLD_GAP
    positions = np.array([[[2.0, 6.0], [x, 6.0]]])
    velocities = np.zeros_like(positions)
    previous = positions[0]
    check_motion("here", SCENE, positions, velocities, np.array([[1]]), Bad, previous=previous)
    beyond = positions + np.array([[[0.0, 0.0], [1e-9, 0.0]]])
    with pytest.raises(Bad, match=r"^here: attached: frame 0: 'a' holds 'ball' 0\.6 room units away \(at most "
                                  r"0\.6\)$"):
        check_motion("here", SCENE, beyond, velocities, np.array([[1]]), Bad, previous=beyond[0])


def test_a_wall_depth_of_exactly_the_tolerance_is_allowed():
    position = (5.5, 2.0)  # right of the wall x = 5: depth 0.5 + wall radius - 0.05 - 0.5
    depth = 0.5 + SCENE.wall_radius - 0.05 - segment_distance(position, (5.0, 0.0), (5.0, 4.0))
    assert depth > 0
    check_position(SCENE, 0, position, where="here", tolerance=depth)
    with pytest.raises(Exception, match="inside wall 0"):
        check_position(SCENE, 0, position, where="here", tolerance=depth * (1 - 1e-9))


def test_letters_outside_strings_do_not_open_containers():
    assert json_depth_ok("[]" * 10 + "X" * 10 + "[]", limit=2)  # invalid JSON, but not deep: the parser says why


def test_a_stimulus_of_one_frame_with_one_frame_decisions_is_valid():
    scene = default_scene()
    params = dataclasses.replace(DEFAULT_PARAMS, frames_per_decision=1)
    actions = np.zeros((1, 2), dtype=np.int64)
    stim = Stimulus(scene=scene, params=params, frames=rollout(scene, actions, [20.0, 20.0], params=params),
                    actions=actions, ground_truth=None, metadata={})
    assert stim.frames.positions.shape[0] == 1
    validate_stimulus(stim)


def test_frames_of_the_wrong_shape_are_named_without_a_gloss():
    scene = default_scene()
    actions = np.zeros((2, 2), dtype=np.int64)
    frames = rollout(scene, actions, [20.0, 20.0])
    bad = frames._replace(velocities=frames.velocities[:, :1]) if hasattr(frames, "_replace") else \
        dataclasses.replace(frames, velocities=frames.velocities[:, :1])
    stim = Stimulus(scene=scene, params=DEFAULT_PARAMS, frames=bad, actions=actions, ground_truth=None, metadata={})
    shape = frames.velocities.shape
    with pytest.raises(StimulusError, match="^" + re.escape(f"stimulus: velocities: expected shape {shape}, got "
                                                            f"{(shape[0], 1, 2)}") + "$"):
        validate_stimulus(stim)
