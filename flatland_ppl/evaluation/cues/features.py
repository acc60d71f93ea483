"""Per-frame cues of each agent, as the paper's cue-based baselines see a video.

For agent k the entities are ordered relative to it, ``[self, other agent, object, object2, ...]`` (the
scene's objects in order), so one set of features serves either agent. Per frame (F frames, D = 21 + 7 N cues
for N objects, 28 for the paper's one; names from :func:`feature_names`):

- own state: coordinates ``x, y``, velocity ``vx, vy``, acceleration ``ax, ay`` (backward finite difference;
  the first frame differences against the scene's initial velocity at time 0);
- per other entity e (``other``, ``object``, ``object2``, ...): offset ``dx, dy`` = p_e - p_self, ``distance`` between centres,
  relative velocity ``dvx, dvy`` = v_self - v_e, ``approach_speed`` = (v_self - v_e) · (p_e - p_self)/|p_e - p_self|
  (the rate at which the distance shrinks), and ``touch`` (1 if the centres are within the sum of radii plus
  ``TOUCH_TOLERANCE`` or one of the two holds the other);
- per landmark (red, green, blue, yellow): ``distance`` to its centre and ``approach_speed`` toward it
  (landmarks do not move, so their relative velocity is the agent's velocity projected toward the centre).

The offsets go beyond the paper's list so that an object's position (hence "ball → landmark" goals) can be
read from an agent's cues.
"""

from __future__ import annotations

import numpy as np

from flatland_ppl.errors import CueModelError
from flatland_ppl.physics.layouts import LANDMARK_COLOURS
from flatland_ppl.physics.stimulus import Stimulus

#: Slack (room units) on "centres within the sum of radii": contacts allow slight gaps and penetration.
TOUCH_TOLERANCE = 0.1

SELF_CUES = ("x", "y", "vx", "vy", "ax", "ay")
ENTITY_CUES = ("dx", "dy", "distance", "dvx", "dvy", "approach_speed", "touch")
LANDMARK_CUES = ("distance", "approach_speed")
RELATIVE_ENTITIES = ("other", "object")  # the paper's scene; ``relative_entities(n)`` in general
LANDMARKS = tuple(name for name, _, _ in LANDMARK_COLOURS)


def relative_entities(n_objects: int = 1) -> tuple[str, ...]:
    """How an agent's cues name the other entities: ``other``, ``object``, ``object2``, ..."""
    return ("other", "object", *(f"object{k}" for k in range(2, n_objects + 1)))


def feature_names(n_objects: int = 1) -> list[str]:
    """Names of the D per-frame cues of a scene with ``n_objects`` objects, in :func:`cue_features` order."""
    return ([*SELF_CUES]
            + [f"{e}.{c}" for e in relative_entities(n_objects) for c in ENTITY_CUES]
            + [f"{lm}.{c}" for lm in LANDMARKS for c in LANDMARK_CUES])


def n_objects_of(features: np.ndarray) -> int:
    """The number of objects of the scene whose cues are ``features`` (..., D): D = 21 + 7 N."""
    return (np.shape(features)[-1] - len(SELF_CUES) - len(ENTITY_CUES) - len(LANDMARKS) * len(LANDMARK_CUES)) \
        // len(ENTITY_CUES)


def _check_standard(stim: Stimulus) -> None:
    scene = stim.scene
    if len(scene.agent_indices) != 2 or not scene.object_indices or scene.landmark_names != LANDMARKS:
        raise CueModelError(f"cue features need 2 agents, at least 1 object and the landmarks {', '.join(LANDMARKS)}; the stimulus "
                         f"has {len(scene.agent_indices)} agents, {len(scene.object_indices)} objects and landmarks "
                         f"{', '.join(scene.landmark_names) or 'none'}")


def _unit(offset: np.ndarray, distance: np.ndarray) -> np.ndarray:
    return offset / np.maximum(distance, 1e-12)[..., None]


def cue_features(stim: Stimulus) -> np.ndarray:
    """Cues of each agent in every frame: (2, n_frames, D) float64, agents in scene order."""
    _check_standard(stim)
    scene, frames = stim.scene, stim.frames
    pos, vel, held = frames.positions, frames.velocities, frames.attached  # (F, n, 2), (F, n, 2), (F, m)
    initial = np.array([e.velocity for e in scene.entities], dtype=float)
    acc = np.diff(np.concatenate([initial[None], vel]), axis=0) * stim.fps  # (F, n, 2)
    radii = np.array([e.radius for e in scene.entities])
    centres = np.array([lm.centre for lm in scene.landmarks])  # (4, 2)
    agents = list(scene.agent_indices)
    out = []
    for k, me in enumerate(agents):
        other = agents[1 - k]
        cues = [pos[:, me], vel[:, me], acc[:, me]]
        for e in (other, *scene.object_indices):
            offset = pos[:, e] - pos[:, me]
            dist = np.linalg.norm(offset, axis=-1)
            rel = vel[:, me] - vel[:, e]
            approach = np.sum(rel * _unit(offset, dist), axis=-1)
            holding = held[:, k] == e
            if e in agents:
                holding |= held[:, agents.index(e)] == me
            touch = (dist <= radii[me] + radii[e] + TOUCH_TOLERANCE) | holding
            cues += [offset, dist[:, None], rel, approach[:, None], touch[:, None].astype(float)]
        for c in centres:
            offset = c[None] - pos[:, me]
            dist = np.linalg.norm(offset, axis=-1)
            cues += [dist[:, None], np.sum(vel[:, me] * _unit(offset, dist), axis=-1)[:, None]]
        out.append(np.concatenate(cues, axis=-1))
    return np.stack(out)


__all__ = ["TOUCH_TOLERANCE", "cue_features", "feature_names", "n_objects_of", "relative_entities"]
