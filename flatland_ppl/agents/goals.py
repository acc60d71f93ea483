"""Goals and the social reward (the paper's Eq. 1).

A personal goal is an instance of a *goal type*, declared in ``GOAL_TYPES``: a symbolic condition on the
state and the family of its instances an agent can hold in a scene. The paper's two types are the default
(``PAPER_GOAL_TYPES``):
- ``on``: an entity (the agent itself or an object) on a landmark, ``On(e, l)``;
- ``approach``: the agent touching another entity, ``Touching(i, e)`` (gap at most ``TOUCH_GAP``).
With 2 agents, 1 object and 4 landmarks that is 10 personal goals per agent; with "help" and "hinder" these
are the paper's 12 goal labels. Two more types can be declared by a model file (``GOAL_TYPES = (...)``) or
sampled by the generator:
- ``touch``: an object the agent moves touching another entity, ``Touching(o, e)`` ("ball touches purple");
- ``avoid``: the agent keeping a gap of at least ``AVOID_GAP`` from another entity, ``Apart(i, e)``.
Each condition has its cost-to-go for the planner in ``planner/potentials.py`` (``on`` and the touching
conditions through the symbolic planner's sub-goals; ``avoid`` as the missing gap). In a scene, a goal
type's instances follow from its entities, so the goal labels of a scene with more objects are more.

The reward of a goal is shaped by the wall-aware distance (``flatland_ppl.agents.planner.distance``):
R(s, g) = -D_g(s), where D_g is the cost-to-go of the goal's best symbolic plan (``planner/potentials.py``);
R = 0 exactly when the goal is achieved. The social reward of agent i (Eq. 1),
R_i(s, a) = R(s, g_i) + sum_j alpha_ij R(s, g_j) - C(a), is what plan selection scores along each candidate
plan (``planner/hierarchical.py``); C(a) is ``ACTION_COSTS``, charged by the motion planner.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from flatland_ppl import vocabulary
from flatland_ppl.errors import SettingsError
from flatland_ppl.physics import SceneSpec

ON = "on"
TOUCH = "touch"
AVOID = "avoid"
GOAL_KINDS = (ON, TOUCH, AVOID)  # the symbolic conditions a goal can state (``Goal.kind``)
assert GOAL_KINDS == vocabulary.GOAL_KINDS  # the stimulus loader checks ground truth against the shared words
SOCIAL_LABELS = ("help", "hinder")
TOUCH_GAP = 0.3
AVOID_GAP = 4.0  # an avoiding agent wants at least this gap (room units, surface to surface)


@dataclass(frozen=True, order=True)
class Goal:
    """``On(entity, landmark)``, ``Touching(entity, target)`` or ``Apart(entity, target)`` (kind ``avoid``);
    indices into the scene's lists."""

    kind: str
    entity: int
    landmark: int = -1
    target: int = -1

    def achieved(self, scene: SceneSpec, positions: np.ndarray) -> bool:
        """The goal's success predicate at entity ``positions`` (n, 2)."""
        if self.kind == ON:
            return scene.landmarks[self.landmark].contains(positions[self.entity])
        # math.dist, not numpy's norm: the same bits on every machine (numpy's may use a fused BLAS dot) and in the
        # compiled planner (physics/native/search.c)
        gap = math.dist(positions[self.entity], positions[self.target])
        gap -= scene.entities[self.entity].radius + scene.entities[self.target].radius
        if self.kind == AVOID:
            return bool(gap >= AVOID_GAP)
        return bool(gap <= TOUCH_GAP)

    def label(self, scene: SceneSpec, owner: int | None = None) -> str:
        """A short human label; ``owner``'s own entity is called "self"."""
        name = "self" if self.entity == owner else scene.entities[self.entity].name
        if self.kind == ON:
            return f"{name} → {scene.landmarks[self.landmark].name}"
        target = scene.entities[self.target].name
        if self.kind == AVOID:
            return f"avoid {target}" if self.entity == owner else f"{name} avoids {target}"
        if self.entity in scene.object_indices:
            return f"{name} touches {target}"
        return f"approach {target}" if self.entity == owner else f"{name} approaches {target}"

    def generic_label(self, scene: SceneSpec, owner: int) -> str:
        """The label with the owner's viewpoint in words (``self``, ``other``, object names), the same for
        either agent of a scene: the answers people choose among (the paper's Figure 4)."""
        def word(e: int) -> str:
            if e == owner:
                return "self"
            return "other" if e in scene.agent_indices else scene.entities[e].name

        if self.kind == ON:
            return f"{word(self.entity)} → {scene.landmarks[self.landmark].name}"
        if self.kind == AVOID:
            return f"avoid {word(self.target)}" if self.entity == owner else f"{word(self.entity)} avoids {word(self.target)}"
        if self.entity in scene.object_indices:
            return f"{word(self.entity)} touches {word(self.target)}"
        return f"approach {word(self.target)}" if self.entity == owner else f"{word(self.entity)} approaches {word(self.target)}"

    def to_dict(self, scene: SceneSpec) -> dict:
        """Names, as stored in a stimulus's ground truth."""
        out: dict = {"type": self.kind, "entity": scene.entities[self.entity].name}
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
        return cls(kind, entity, target=scene.entity_index(data["target"]))


@dataclass(frozen=True)
class GoalType:
    """A declared goal type: a name, what it means, and its instances for an agent of a scene."""

    name: str
    description: str
    instances: Callable[[SceneSpec, int], tuple[Goal, ...]]


def _on(scene: SceneSpec, agent: int) -> tuple[Goal, ...]:
    movers = (agent, *scene.object_indices)
    return tuple(Goal(ON, e, landmark=k) for e in movers for k in range(len(scene.landmarks)))


def _approach(scene: SceneSpec, agent: int) -> tuple[Goal, ...]:
    return tuple(Goal(TOUCH, agent, target=e) for e in range(len(scene.entities)) if e != agent)


def _touch(scene: SceneSpec, agent: int) -> tuple[Goal, ...]:
    return tuple(Goal(TOUCH, o, target=e) for o in scene.object_indices for e in range(len(scene.entities))
                 if e not in (o, agent))


def _avoid(scene: SceneSpec, agent: int) -> tuple[Goal, ...]:
    return tuple(Goal(AVOID, agent, target=e) for e in range(len(scene.entities)) if e != agent)


GOAL_TYPES: dict[str, GoalType] = {t.name: t for t in (
    GoalType("on", "an entity (self or an object) on a landmark", _on),
    GoalType("approach", "self touching another entity", _approach),
    GoalType("touch", "an object touching another entity (the agent brings it there)", _touch),
    GoalType("avoid", f"self keeping a gap of at least {AVOID_GAP:g} from another entity", _avoid),
)}
PAPER_GOAL_TYPES = ("on", "approach")


def check_goal_types(goal_types, where: str = "goal types") -> tuple[str, ...]:
    """``goal_types`` as a tuple of declared names, in ``GOAL_TYPES`` order; a one-line error otherwise."""
    if isinstance(goal_types, str):
        goal_types = tuple(t.strip() for t in goal_types.split(",") if t.strip())
    try:
        names = tuple(goal_types)
    except TypeError:
        raise SettingsError(f"{where} must be a list of goal type names, got {goal_types!r}") from None
    unknown = [t for t in names if t not in GOAL_TYPES]
    if unknown or not names:
        raise SettingsError(f"{where}: {'unknown goal type ' + repr(unknown[0]) if unknown else 'none given'}; "
                            f"expected some of {', '.join(GOAL_TYPES)}")
    if len(set(names)) != len(names):
        raise SettingsError(f"{where} repeats a goal type: {', '.join(names)}")
    return tuple(t for t in GOAL_TYPES if t in names)


def personal_goals(scene: SceneSpec, agent: int, goal_types=PAPER_GOAL_TYPES) -> tuple[Goal, ...]:
    """The personal goals of ``agent`` (entity index): the instances of each goal type, in ``GOAL_TYPES``
    order (the paper's: itself or each object on each landmark, then approach each other entity)."""
    return tuple(g for t in check_goal_types(goal_types) for g in GOAL_TYPES[t].instances(scene, agent))


def goal_labels(scene: SceneSpec, agent: int, goal_types=PAPER_GOAL_TYPES) -> tuple[str, ...]:
    """The goal labels of ``agent``: its personal goals, then "help" and "hinder"."""
    return tuple(g.label(scene, agent) for g in personal_goals(scene, agent, goal_types)) + SOCIAL_LABELS


def generic_goal_labels(scene: SceneSpec, agent: int, goal_types=PAPER_GOAL_TYPES) -> tuple[str, ...]:
    """The goal labels from ``agent``'s viewpoint ("self → red", "approach other", ..., "help", "hinder"): the
    same tuple for both agents of a scene; for the paper's scene and goal types, ``GENERIC_LABELS``."""
    return tuple(g.generic_label(scene, agent) for g in personal_goals(scene, agent, goal_types)) + SOCIAL_LABELS


#: C(a): a small cost per decision step for exerting force or acting; none for doing nothing.
ACTION_COSTS = np.array([0.02] * 8 + [0.01, 0.0, 0.01, 0.01])
ACTION_COSTS.setflags(write=False)


__all__ = ["ACTION_COSTS", "AVOID", "AVOID_GAP", "GOAL_TYPES", "ON", "PAPER_GOAL_TYPES", "TOUCH", "Goal", "GoalType",
           "check_goal_types", "generic_goal_labels", "goal_labels", "personal_goals"]
