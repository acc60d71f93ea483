"""The words every wing shares: the 12 goal labels, the three relationships, the strength comparisons.

- ``GENERIC_LABELS``: the paper's 12 goal options per agent (Figure 4): the agent itself or the ball to each
  landmark, approaching the other agent or the ball, helping and hindering;
- ``RELATIONS`` and ``pair_relationship``: the relationship of a pair (Eq. 9), from both agents' alpha;
- ``COMPARISONS`` and ``comparison_index``: agent 0's strength against agent 1's (Eq. 10 in words).
"""

from __future__ import annotations

LANDMARK_ORDER = ("red", "green", "blue", "yellow")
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


def comparison_index(f0: float, f1: float) -> int:
    """Index into ``COMPARISONS`` of agent 0's strength ``f0`` against agent 1's ``f1``."""
    return 0 if f0 > f1 else 1 if f0 == f1 else 2


__all__ = ["COMPARISONS", "GENERIC_LABELS", "LANDMARK_ORDER", "RELATIONS", "comparison_index", "pair_relationship"]
