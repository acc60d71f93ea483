"""The metrics every comparison in the paper's terms uses (Table 1, the human-data correlations).

- ``pearson``: Pearson r of two flat vectors (NaN when either is constant);
- ``measure_vectors``: the three vectors correlated per judgement: goal (stimuli x 2 agents x 12 labels),
  relation (stimuli x 3) and strength, the expected comparison P(stronger) - P(weaker) of agent 0 against
  agent 1 (``expected_comparison``);
- ``score``: Table 1 against ground truth (correlations, accuracies of the most probable answer with a tie
  of k answers credited 1/k, Brier scores, the mean goal entropy in bits).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from flatland_ppl.errors import SettingsError
from flatland_ppl.evaluation.targets import Judgement, Targets
from flatland_ppl.vocabulary import COMPARISONS, GENERIC_LABELS, RELATIONS, choice_credit

MEASURES = ("goal", "relation", "strength")
SHAPES = {"goal_probs": (2, len(GENERIC_LABELS)), "relationship_probs": (len(RELATIONS),),
          "comparison_probs": (len(COMPARISONS),)}  # the paper's label set; goal_probs is (2, L) in general


def shapes(n_goal_labels: int = len(GENERIC_LABELS)) -> dict[str, tuple[int, ...]]:
    """The shape of each judgement field for a label set of ``n_goal_labels`` goal labels."""
    return {**SHAPES, "goal_probs": (2, int(n_goal_labels))}


def _n_labels(judgements: Sequence[Judgement]) -> int:
    sizes = {np.shape(j.goal_probs)[-1] for j in judgements}
    if len(sizes) > 1:
        raise SettingsError(f"judgements with different goal label sets ({', '.join(map(str, sorted(sizes)))} labels) "
                            "cannot be scored together: evaluate stimuli of one scene family at a time")
    return sizes.pop() if sizes else len(GENERIC_LABELS)


# -- scoring (pure) --------------------------------------------------------------------------------------------

def pearson(x, y) -> float:
    """Pearson r of two flat vectors; NaN when either is constant or shorter than 2."""
    x, y = np.ravel(np.asarray(x, dtype=float)), np.ravel(np.asarray(y, dtype=float))
    if len(x) < 2 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return float("nan")
    x, y = x - x.mean(), y - y.mean()
    return float(np.clip((x * y).sum() / math.sqrt((x * x).sum() * (y * y).sum()), -1.0, 1.0))


def stack(judgements: Sequence[Judgement]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(goal (N, 2, L), relationship (N, 3), comparison (N, 3)) probabilities."""
    return tuple(np.array([np.asarray(getattr(j, f), dtype=float) for j in judgements]).reshape(-1, *shape)
                 for f, shape in shapes(_n_labels(judgements)).items())


def truth_judgement(t: Targets) -> Judgement:
    """The ground truth as a one-hot judgement."""
    goal = np.zeros(shapes(len(t.goal_labels))["goal_probs"])
    goal[[0, 1], list(t.goal)] = 1.0
    return Judgement(goal, np.eye(len(RELATIONS))[t.relationship], np.eye(len(COMPARISONS))[t.comparison])


def expected_comparison(comparison: np.ndarray) -> np.ndarray:
    """P(stronger) - P(weaker) of agent 0 against agent 1: in [-1, 1], the sign of f_0 - f_1 for a one-hot."""
    comparison = np.asarray(comparison)
    return comparison[..., COMPARISONS.index("stronger")] - comparison[..., COMPARISONS.index("weaker")]


def measure_vectors(judgements: Sequence[Judgement]) -> dict[str, np.ndarray]:
    """The vectors correlated per measure: goal (N*2*L), relation (N*3), strength (N,)."""
    goal, rel, comp = stack(judgements)
    return {"goal": goal.ravel(), "relation": rel.ravel(), "strength": expected_comparison(comp)}


def accuracy(probs: np.ndarray, truth: np.ndarray) -> float:
    """Mean credit of the most probable answer over the cases (last axis: the answers): 1 for a unique right
    answer, 1/k when the truth is among k answers tied within ``TIE_TOLERANCE``, 0 otherwise."""
    probs = np.asarray(probs, dtype=float)
    flat, truths = probs.reshape(-1, probs.shape[-1]), np.asarray(truth).ravel()
    return float(np.mean([choice_credit(p, int(t)) for p, t in zip(flat, truths)]))


def brier(probs: np.ndarray, onehot: np.ndarray) -> float:
    """Multi-class Brier score: sum over the classes (last axis) of (p - y)^2, averaged over the cases."""
    return float(((np.asarray(probs) - np.asarray(onehot)) ** 2).sum(axis=-1).mean())


def entropy_bits(probs: np.ndarray) -> np.ndarray:
    p = np.asarray(probs, dtype=float)
    return -(p * np.log2(np.clip(p, 1e-300, 1.0))).sum(axis=-1)


def score(judgements: Sequence[Judgement], targets: Sequence[Targets]) -> dict:
    """Table 1 against ground truth: correlations, MAP accuracies, Brier scores and mean goal entropy."""
    if len(judgements) != len(targets) or not len(targets):
        raise SettingsError(f"score: got {len(judgements)} judgements for {len(targets)} targets")
    truth = [truth_judgement(t) for t in targets]
    p, y = stack(judgements), stack(truth)
    vp, vy = measure_vectors(judgements), measure_vectors(truth)
    out = {"n_stimuli": len(targets)}
    out.update({f"{m}_r": pearson(vp[m], vy[m]) for m in MEASURES})
    for m, a, b in zip(MEASURES, p, y):
        out[f"{m}_accuracy"] = accuracy(a, b.argmax(-1))
        out[f"{m}_brier"] = brier(a, b)
    out["goal_entropy_bits"] = float(entropy_bits(p[0]).mean())
    return out


def check_judgement(j: Judgement, who: str, n_goal_labels: int = len(GENERIC_LABELS)) -> Judgement:
    """``j`` with float arrays of the right shapes (``n_goal_labels`` goal labels) holding finite
    distributions, else a one-line error."""
    arrays = []
    for field, shape in shapes(n_goal_labels).items():
        a = np.asarray(getattr(j, field), dtype=float)
        if a.shape != shape:
            raise SettingsError(f"{who}: {field} must have shape {shape}, got {a.shape}")
        if not np.all(np.isfinite(a)) or np.any(a < 0) or not np.allclose(a.sum(axis=-1), 1.0, atol=1e-4):
            raise SettingsError(f"{who}: {field} must hold probabilities summing to 1, got {a.tolist()}")
        arrays.append(a)
    return Judgement(*arrays)


__all__ = ["MEASURES", "SHAPES", "shapes", "accuracy", "brier", "check_judgement", "entropy_bits", "expected_comparison", "measure_vectors",
           "pearson", "score", "stack", "truth_judgement"]
