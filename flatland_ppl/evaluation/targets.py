"""What every judge of a stimulus (GSPI, the cue models, people) is scored on, in one shared form.

A *judgement* of a two-agent stimulus is three distributions, each in a fixed order:
- ``goal_probs`` (2, 12): each agent's 12 goal labels in ``GENERIC_LABELS`` order (the agent's own
  ``goal_labels(scene, agent)``, with "approach <other>" generic as "approach other");
- ``relationship_probs`` (3,): ``RELATIONS`` (neutral, friendly, adversarial);
- ``comparison_probs`` (3,): ``COMPARISONS`` of agent 0 against agent 1 (stronger, same, weaker).
The truth of a generated stimulus is the same three as indices (``Targets``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from flatland_ppl.agents.goals import goal_labels
from flatland_ppl.errors import SettingsError
from flatland_ppl.physics.stimulus import Stimulus
from flatland_ppl.results.summary import GSPISummary
from flatland_ppl.vocabulary import COMPARISONS, GENERIC_LABELS, RELATIONS, comparison_index


class Targets(NamedTuple):
    goal: tuple[int, int]  # index into GENERIC_LABELS per agent
    relationship: int  # index into RELATIONS
    comparison: int  # index into COMPARISONS (agent 0 vs agent 1)
    strength_difference: float  # f_0 - f_1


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


def true_targets(stim: Stimulus) -> Targets:
    """The ground truth of a generated stimulus as label indices."""
    truth = stim.ground_truth
    if not truth or "outcomes" not in truth:
        raise SettingsError("the stimulus has no generator ground truth (goals, relationship, strengths)")
    agents = stim.scene.agent_indices
    if len(agents) != 2:
        raise SettingsError(f"judgements need exactly 2 agents; the stimulus has {len(agents)}")
    goals = tuple(goal_labels(stim.scene, a).index(label) for a, label in zip(agents, truth["outcomes"]["goal_labels"]))
    f0, f1 = (float(f) for f in truth["strengths"])
    return Targets(goals, RELATIONS.index(truth["relationship"]), comparison_index(f0, f1), f0 - f1)


def judgement_from_summary(summary: GSPISummary) -> Judgement:
    return Judgement(np.asarray(summary.goal_label_probs), np.asarray(summary.relationship_probs),
                     np.asarray(summary.strength_comparison_probs))


__all__ = ["Targets", "Judgement", "true_targets", "comparison_index", "judgement_from_summary", "GENERIC_LABELS",
           "RELATIONS", "COMPARISONS"]
