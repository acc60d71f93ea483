"""In-memory stimuli that cannot be written, refused word for word: the wrong types, a scene or physics that
would not survive the file, positions of the wrong rank, goals that are not a list, and the actions' shape."""

import dataclasses
import re

import numpy as np
import pytest

from flatland_ppl.physics import DEFAULT_PARAMS, default_scene, rollout
from flatland_ppl.physics.stimulus import Stimulus, StimulusError, validate_ground_truth, validate_stimulus


@pytest.fixture(scope="module")
def stim():
    scene = default_scene()
    actions = np.random.default_rng(0).integers(0, 12, size=(4, 2)).astype(np.int64)
    return Stimulus(scene=scene, params=DEFAULT_PARAMS, frames=rollout(scene, actions, [20.0, 20.0]), actions=actions,
                    ground_truth=None, metadata={})


def refused(stim, message, **changes):
    with pytest.raises(StimulusError, match="^" + re.escape(f"stimulus: {message}") + "$"):
        validate_stimulus(dataclasses.replace(stim, **changes))


def test_the_wrong_types_are_named(stim):
    refused(stim, "scene: expected a SceneSpec, got tuple", scene=stim.scene.entities)
    refused(stim, "params: expected a PhysicsParams, got dict", params=stim.params.to_dict())
    refused(stim, "frames: expected a physics.world.Frames, got tuple", frames=tuple(stim.frames))


def test_a_scene_or_physics_the_file_would_change_is_refused(stim):
    entity = dataclasses.replace(stim.scene.entities[0], position=[4.0, 12.0])  # a list: read back as a tuple
    refused(stim, "scene: does not survive the file format's round trip (use tuples of floats)",
            scene=dataclasses.replace(stim.scene, entities=(entity, *stim.scene.entities[1:])))
    entity = dataclasses.replace(stim.scene.entities[0], position=(float("nan"), 12.0))
    with pytest.raises(StimulusError, match=r"^stimulus: Out of range float values are not JSON compliant"):
        validate_stimulus(dataclasses.replace(stim, scene=dataclasses.replace(
            stim.scene, entities=(entity, *stim.scene.entities[1:]))))
    for value, message in ((float("nan"), "Out of range float values are not JSON compliant: nan"),
                           (np.float32(0.25), "Object of type float32 is not JSON serializable")):
        params = dataclasses.replace(stim.params)
        object.__setattr__(params, "damping", value)  # past PhysicsParams' own check, as a careless caller may
        refused(stim, f"params: {message}", params=params)


def test_positions_of_the_wrong_rank_or_type(stim):
    refused(stim, "positions: expected a (frames, entities, 2) array, got (12, 6)",
            frames=stim.frames._replace(positions=stim.frames.positions.reshape(12, 6)))
    refused(stim, "positions: expected a (frames, entities, 2) array, got list",
            frames=stim.frames._replace(positions=stim.frames.positions.tolist()))


def test_the_actions_shape_is_named_in_decisions_and_agents(stim):
    refused(stim, "actions: expected shape (4, 2) (n_decisions x n_agents), got (3, 2)", actions=stim.actions[:3])


def test_goals_that_are_not_a_list_of_one_per_agent(stim):
    truth = {"strengths": [20.0, 20.0], "alpha": [[1.0, 0.0], [0.0, 1.0]], "seed": 0, "goals": {"a": 1}}
    with pytest.raises(StimulusError, match=re.escape("stimulus: ground_truth.goals: expected a list of 2 goals (one "
                                                      "per agent), got dict")):
        validate_ground_truth(truth, stim.scene)
    with pytest.raises(StimulusError, match=re.escape("got a list of 1")):
        validate_ground_truth({**truth, "goals": [{"type": "on"}]}, stim.scene)
