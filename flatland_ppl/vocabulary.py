"""The words every wing shares: the paper's 12 goal labels, the three relationships, the strength comparisons.

- ``GENERIC_LABELS``: the paper's 12 goal options per agent (Figure 4): the agent itself or the ball to each
  landmark, approaching the other agent or the ball, helping and hindering (other scenes and goal types have
  their own, ``flatland_ppl.agents.goals.generic_goal_labels``);
- ``RELATIONS`` and ``pair_relationship``: the relationship of a pair (Eq. 9), from both agents' alpha;
- ``COMPARISONS`` and ``comparison_index``: agent 0's strength against agent 1's (Eq. 10 in words);
- ``top_choices``: the answers whose probability is within ``TIE_TOLERANCE`` of the most probable one: a
  summary names them all as a tie, and accuracy credits a tie of k answers with 1/k when it holds the truth.
"""

from __future__ import annotations

import numpy as np

LANDMARK_ORDER = ("red", "green", "blue", "yellow")
GOAL_KINDS = ("on", "touch", "avoid")  # what a goal states (a stimulus's ground-truth goal "type"): see agents.goals
RELATIONS = ("neutral", "friendly", "adversarial")
COMPARISONS = ("stronger", "same", "weaker")
GENERIC_LABELS = tuple(f"self → {c}" for c in LANDMARK_ORDER) + tuple(
    f"ball → {c}" for c in LANDMARK_ORDER) + ("approach other", "approach ball", "help", "hinder")


def pair_relationship(alpha_ij: float, alpha_ji: float) -> str:
    """Documented rule for a pair: adversarial if either hinders, else friendly if either helps, else neutral."""
    if alpha_ij < 0 or alpha_ji < 0:
        return "adversarial"
    if alpha_ij > 0 or alpha_ji > 0:
        return "friendly"
    return "neutral"


TIE_TOLERANCE = 1e-3  # answers within this probability of the most probable one are tied with it


def top_choices(probs, tolerance: float = TIE_TOLERANCE) -> list[int]:
    """Indices of the answers tied for the most probability (within ``tolerance`` of it), in index order."""
    p = np.asarray(probs, dtype=float).ravel()
    return [int(k) for k in np.flatnonzero(p >= p.max() - tolerance)]


def choice_credit(probs, truth: int, tolerance: float = TIE_TOLERANCE) -> float:
    """The accuracy credit of the most probable answer: 1/k when the truth is among k tied answers, else 0."""
    top = top_choices(probs, tolerance)
    return 1.0 / len(top) if truth in top else 0.0


def comparison_index(f0: float, f1: float) -> int:
    """Index into ``COMPARISONS`` of agent 0's strength ``f0`` against agent 1's ``f1``."""
    return 0 if f0 > f1 else 1 if f0 == f1 else 2


__all__ = ["COMPARISONS", "GENERIC_LABELS", "GOAL_KINDS", "LANDMARK_ORDER", "RELATIONS", "TIE_TOLERANCE", "choice_credit",
           "comparison_index", "pair_relationship", "top_choices"]
