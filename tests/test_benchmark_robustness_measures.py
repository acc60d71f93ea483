"""benchmarks/robustness.py's measures on hand-built judgements: accuracy counts what the truth got, the expected
accuracy is the probability the model gives its own answer, and a confident error is P(truth) < 0.01."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parents[1] / "benchmarks"))
robustness = pytest.importorskip("robustness")


def goal_probs(*peaks):
    """(2, 12) goal probabilities: agent k puts p on label l for each (l, p) of peaks[k], the rest spread evenly."""
    out = np.zeros((2, 12))
    for k, peak in enumerate(peaks):
        rest = 1 - sum(p for _, p in peak)
        out[k] = rest / (12 - len(peak))
        for label, p in peak:
            out[k, label] = p
    return out


def row(goals, relationship, comparison, truth):
    return {"goal_probs": goals.tolist(), "relationship_probs": list(relationship),
            "comparison_probs": list(comparison),
            "truth": {"goal": list(truth[0]), "relationship": truth[1], "comparison": truth[2]}}


def test_measures_by_hand():
    rows = [row(goal_probs([(0, 0.7)], [(1, 0.4), (2, 0.3)]), (0.2, 0.5, 0.3), (0.9, 0.05, 0.05), ((0, 2), 1, 0)),
            row(goal_probs([(3, 0.995)], [(4, 0.6)]), (0.1, 0.1, 0.8), (0.3, 0.6, 0.1), ((5, 4), 2, 0))]
    m = robustness.measures(rows)
    assert m["goal_accuracy"] == pytest.approx(2 / 4)  # agent 0 of row 1, agent 1 of row 2
    assert m["relation_accuracy"] == pytest.approx(1.0)
    assert m["strength_accuracy"] == pytest.approx(1 / 2)
    assert m["goal_expected_accuracy"] == pytest.approx(np.mean([0.7, 0.4, 0.995, 0.6]))
    assert m["relation_expected_accuracy"] == pytest.approx(np.mean([0.5, 0.8]))
    assert m["strength_expected_accuracy"] == pytest.approx(np.mean([0.9, 0.6]))
    p_truth_goal = [0.7, 0.3, (1 - 0.995) / 11, 0.6]
    assert m["goal_mean_p_truth"] == pytest.approx(np.mean(p_truth_goal))
    assert m["goal_confident_errors"] == pytest.approx(1 / 4)  # agent 0 of row 2: P(truth) 0.00045
    assert m["confident_errors"] == pytest.approx(1 / 8)
