"""Flatland's physical world: scenes, layouts, actions, the pymunk simulator, stimulus files, rendering.

Nothing here imports JAX or NumPyro.
"""

from .actions import ACTION_NAMES, DIRECTIONS, MOVE_ACTIONS, N_ACTIONS, Action, parse_action
from .build import DEFAULT_ENTITIES, default_scene, make_scene
from .layouts import LAYOUTS, corner_landmarks, layout_walls
from .params import DEFAULT_PARAMS, PhysicsParams
from .scene import EntitySpec, Landmark, SceneError, SceneSpec, Wall, validate_scene
from .world import NO_ATTACHMENT, Frames, Simulator, WorldState, reset, rollout, simulator, step

__all__ = [
    "DEFAULT_ENTITIES", "default_scene", "make_scene",
    "ACTION_NAMES", "DIRECTIONS", "MOVE_ACTIONS", "N_ACTIONS", "Action", "parse_action",
    "LAYOUTS", "corner_landmarks", "layout_walls",
    "DEFAULT_PARAMS", "PhysicsParams",
    "EntitySpec", "Landmark", "SceneError", "SceneSpec", "Wall", "validate_scene",
    "NO_ATTACHMENT", "Frames", "Simulator", "WorldState", "reset", "rollout", "simulator", "step",
]
