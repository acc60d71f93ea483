"""Goals and the social reward (the paper's Eq. 1).

A personal goal is one of: an entity on a landmark (``On(e, l)``: the agent itself or an object) or the
agent touching another entity (``Touching(i, e)``). With 2 agents, 1 object and 4 landmarks that is 10
personal goals per agent; with "help" and "hinder" these are the paper's 12 goal labels.

The reward of a goal is shaped by the wall-aware distance (``flatland_ppl.agents.planner.distance``):
R(s, g) = -D_g(s), where D_g is the cost-to-go of the goal's best symbolic plan (``planner/potentials.py``);
R = 0 exactly when the goal is achieved. The social reward of agent i (Eq. 1),
R_i(s, a) = R(s, g_i) + sum_j alpha_ij R(s, g_j) - C(a), is what plan selection scores along each candidate
plan (``planner/hierarchical.py``); C(a) is ``ACTION_COSTS``, charged by the motion planner.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flatland_ppl.errors import SettingsError
from flatland_ppl.physics import SceneSpec

ON = "on"
TOUCH = "touch"
GOAL_KINDS = (ON, TOUCH)
SOCIAL_LABELS = ("help", "hinder")
TOUCH_GAP = 0.3


@dataclass(frozen=True, order=True)
class Goal:
    """``On(entity, landmark)`` or ``Touching(entity, target)``; indices into the scene's lists."""

    kind: str
    entity: int
    landmark: int = -1
    target: int = -1

    def achieved(self, scene: SceneSpec, positions: np.ndarray) -> bool:
        """The goal's success predicate at entity ``positions`` (n, 2)."""
        if self.kind == ON:
            return scene.landmarks[self.landmark].contains(positions[self.entity])
        gap = np.linalg.norm(positions[self.entity] - positions[self.target])
        gap -= scene.entities[self.entity].radius + scene.entities[self.target].radius
        return bool(gap <= TOUCH_GAP)

    def label(self, scene: SceneSpec, owner: int | None = None) -> str:
        """A short human label; ``owner``'s own entity is called "self"."""
        name = "self" if self.entity == owner else scene.entities[self.entity].name
        if self.kind == ON:
            return f"{name} → {scene.landmarks[self.landmark].name}"
        target = scene.entities[self.target].name
        return f"approach {target}" if self.entity == owner else f"{name} approaches {target}"

    def to_dict(self, scene: SceneSpec) -> dict:
        """Names, as stored in a stimulus's ground truth."""
        out = {"type": self.kind, "entity": scene.entities[self.entity].name}
        if self.kind == ON:
            out["landmark"] = scene.landmarks[self.landmark].name
        else:
            out["target"] = scene.entities[self.target].name
        return out

    @classmethod
    def from_dict(cls, scene: SceneSpec, data: dict) -> "Goal":
        kind = data.get("type")
        if kind not in GOAL_KINDS:
            raise SettingsError(f"goal type {kind!r} is unknown; expected one of {', '.join(GOAL_KINDS)}")
        entity = scene.entity_index(data["entity"])
        if kind == ON:
            return cls(ON, entity, landmark=scene.landmark_index(data["landmark"]))
        return cls(TOUCH, entity, target=scene.entity_index(data["target"]))


def personal_goals(scene: SceneSpec, agent: int) -> tuple[Goal, ...]:
    """The personal goals of ``agent`` (entity index): itself or an object on each landmark, touch another."""
    movers = (agent, *scene.object_indices)
    on = tuple(Goal(ON, e, landmark=k) for e in movers for k in range(len(scene.landmarks)))
    touch = tuple(Goal(TOUCH, agent, target=e) for e in range(len(scene.entities)) if e != agent)
    return on + touch


def goal_labels(scene: SceneSpec, agent: int) -> tuple[str, ...]:
    """The paper's goal labels of ``agent``: its personal goals, then "help" and "hinder"."""
    return tuple(g.label(scene, agent) for g in personal_goals(scene, agent)) + SOCIAL_LABELS


#: C(a): a small cost per decision step for exerting force or acting; none for doing nothing.
ACTION_COSTS = np.array([0.02] * 8 + [0.01, 0.0, 0.01, 0.01])
ACTION_COSTS.setflags(write=False)


__all__ = ["ON", "TOUCH", "Goal", "personal_goals", "goal_labels", "ACTION_COSTS"]
