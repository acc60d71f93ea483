"""What every judge of a stimulus (GSPI, the cue models, people) is scored on, in one shared form.

A *judgement* of a two-agent stimulus is three distributions, each in a fixed order:
- ``goal_probs`` (2, L): each agent's L goal labels in the order of ``generic_goal_labels(scene, agent,
  goal_types)`` (the agent's own ``goal_labels``, with the other agent called "other"); for the paper's scene
  and goal types L = 12 and the order is ``GENERIC_LABELS``. A scene with more objects, or a hypothesis space
  with more goal types, has more labels; judgements are compared only within one label set;
- ``relationship_probs`` (3,): ``RELATIONS`` (neutral, friendly, adversarial);
- ``comparison_probs`` (3,): ``COMPARISONS`` of agent 0 against agent 1 (stronger, same, weaker).
The truth of a generated stimulus is the same three as indices (``Targets``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from flatland_ppl.agents.goals import PAPER_GOAL_TYPES, check_goal_types, generic_goal_labels, goal_labels
from flatland_ppl.errors import SettingsError
from flatland_ppl.physics.stimulus import Stimulus
from flatland_ppl.results.summary import GSPISummary
from flatland_ppl.vocabulary import COMPARISONS, GENERIC_LABELS, RELATIONS, comparison_index


class Targets(NamedTuple):
    goal: tuple[int, int]  # index into the label set (``label_set``) per agent
    relationship: int  # index into RELATIONS
    comparison: int  # index into COMPARISONS (agent 0 vs agent 1)
    strength_difference: float  # f_0 - f_1
    goal_labels: tuple[str, ...] = GENERIC_LABELS  # the label set the goal indices point into


def stimulus_goal_types(stim: Stimulus) -> tuple[str, ...]:
    """The goal types a generated stimulus's goals were drawn from (the paper's for files without them)."""
    try:
        types = stim.ground_truth["generator"]["config"]["goal_types"]
    except (KeyError, TypeError):
        return PAPER_GOAL_TYPES
    return check_goal_types(types, f"{stim.metadata.get('name', 'stimulus')}: goal types")


def label_set(stim: Stimulus, goal_types=None) -> tuple[str, ...]:
    """The generic goal labels of a stimulus's scene under ``goal_types`` (default: its generator's)."""
    types = stimulus_goal_types(stim) if goal_types is None else goal_types
    return generic_goal_labels(stim.scene, stim.scene.agent_indices[0], types)


class Judgement(NamedTuple):
    goal_probs: np.ndarray  # (2, 12)
    relationship_probs: np.ndarray  # (3,)
    comparison_probs: np.ndarray  # (3,)

    def to_json(self) -> dict:
        return {"goal_probs": np.asarray(self.goal_probs).tolist(),
                "relationship_probs": np.asarray(self.relationship_probs).tolist(),
                "comparison_probs": np.asarray(self.comparison_probs).tolist()}

    @classmethod
    def from_json(cls, payload: dict) -> "Judgement":
        return cls(*(np.asarray(payload[k], dtype=float) for k in cls._fields))

    @property
    def goal_entropy_bits(self) -> np.ndarray:
        p = np.clip(np.asarray(self.goal_probs), 1e-300, 1.0)
        return -(np.asarray(self.goal_probs) * np.log2(p)).sum(axis=-1)


def true_targets(stim: Stimulus, goal_types=None) -> Targets:
    """The ground truth of a generated stimulus as indices into its label set under ``goal_types`` (default:
    the goal types its generator drew from); a one-line error when a true goal is not among them."""
    truth = stim.ground_truth
    if not truth or "outcomes" not in truth:
        raise SettingsError("the stimulus has no generator ground truth (goals, relationship, strengths)")
    agents = stim.scene.agent_indices
    if len(agents) != 2:
        raise SettingsError(f"judgements need exactly 2 agents; the stimulus has {len(agents)}")
    types = stimulus_goal_types(stim) if goal_types is None else check_goal_types(goal_types)
    goals = []
    for a, label in zip(agents, truth["outcomes"]["goal_labels"]):
        labels = goal_labels(stim.scene, a, types)
        if label not in labels:
            raise SettingsError(f"the true goal {label!r} of {stim.scene.entities[a].name} is not among the goal "
                                f"types {', '.join(types)}: infer and evaluate with a model file whose GOAL_TYPES "
                                "include its type")
        goals.append(labels.index(label))
    f0, f1 = (float(f) for f in truth["strengths"])
    return Targets(tuple(goals), RELATIONS.index(truth["relationship"]), comparison_index(f0, f1), f0 - f1,
                   label_set(stim, types))


def judgement_from_summary(summary: GSPISummary) -> Judgement:
    return Judgement(np.asarray(summary.goal_label_probs), np.asarray(summary.relationship_probs),
                     np.asarray(summary.strength_comparison_probs))


__all__ = ["Targets", "Judgement", "label_set", "stimulus_goal_types", "true_targets", "comparison_index", "judgement_from_summary", "GENERIC_LABELS",
           "RELATIONS", "COMPARISONS"]
