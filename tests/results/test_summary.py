"""What a person reads, against hand-built posteriors: goal labels, the relationship rule, the strength
comparison's sign, ties reported as ties, and tie-aware accuracy."""

import numpy as np
import pytest

from flatland_ppl.evaluation.metrics import accuracy
from flatland_ppl.results.summary import plain_language, summarise_posterior, to_json
from flatland_ppl.vocabulary import RELATIONS, choice_credit, top_choices

ALPHAS = (-1.0, 0.0, 1.0)  # hinder, neutral, help
STRENGTHS = (20.0, 45.0)
LABELS = [tuple(f"goal {k}" for k in range(3)) + ("help", "hinder")] * 2


def summary_of(cells: dict):
    """A posterior on a (3, 2, 3, 3, 2, 3) grid with the given mass per cell."""
    post = np.zeros((3, 2, 3, 3, 2, 3))
    for cell, p in cells.items():
        post[cell] = p
    return summarise_posterior(post / post.sum(), log_evidence=0.0, timeline_probs=np.zeros((1, 2, 5)),
                               strengths=STRENGTHS, alphas=ALPHAS, agent_names=("orange", "purple"),
                               goal_labels=LABELS, times=np.array([0.1]))


def test_labels_relationship_and_strength_by_hand():
    # orange pursues goal 1 (neutral) and is the weaker; purple hinders; one cell only
    s = summary_of({(1, 0, 1, 2, 1, 0): 1.0})
    assert s.goal_label_probs[0].tolist() == [0, 1, 0, 0, 0] and s.goal_label_probs[1].tolist() == [0, 0, 0, 0, 1]
    assert RELATIONS[int(np.argmax(s.relationship_probs))] == "adversarial"
    assert s.strength_comparison_probs.tolist() == [0.0, 0.0, 1.0]  # orange weaker than purple
    assert s.strength_difference_mean == pytest.approx(20.0 - 45.0)
    # one helper and a neutral agent is friendly; a helper and a hinderer adversarial; both neutral neutral
    for (a_i, a_j), rel in {(2, 1): "friendly", (1, 2): "friendly", (2, 0): "adversarial", (1, 1): "neutral"}.items():
        s = summary_of({(0, 1, a_i, 0, 0, a_j): 1.0})
        assert RELATIONS[int(np.argmax(s.relationship_probs))] == rel, (a_i, a_j)
        assert s.strength_comparison_probs.tolist() == [1.0, 0.0, 0.0]  # orange stronger


def test_ties_are_reported_as_ties():
    s = summary_of({(0, 0, 1, 0, 0, 1): 0.5, (2, 0, 1, 0, 0, 1): 0.5})
    payload = to_json(s)
    assert payload["agents"]["orange"]["map_goal"] == "tie: goal 0 | goal 2"
    assert payload["agents"]["purple"]["map_goal"] == "goal 0"
    assert payload["map_relationship"] == "neutral"
    assert plain_language(s)[0].startswith("orange: goal tied between 'goal 0' and 'goal 2' p = .50")
    near = summary_of({(0, 0, 1, 0, 0, 1): 0.5004, (2, 0, 1, 0, 0, 1): 0.4996})
    assert to_json(near)["agents"]["orange"]["map_goal"].startswith("tie")  # within the tolerance of 0.001
    apart = summary_of({(0, 0, 1, 0, 0, 1): 0.51, (2, 0, 1, 0, 0, 1): 0.49})
    assert to_json(apart)["agents"]["orange"]["map_goal"] == "goal 0"


def test_accuracy_counts_a_tie_of_k_as_one_kth():
    assert top_choices([0.5, 0.2, 0.5 - 1e-9]) == [0, 2]
    assert choice_credit([0.5, 0.0, 0.5], 0) == 0.5 and choice_credit([0.5, 0.0, 0.5], 1) == 0.0
    assert choice_credit([0.2, 0.7, 0.1], 1) == 1.0
    probs = np.array([[0.5, 0.5, 0.0], [0.1, 0.8, 0.1], [1 / 3, 1 / 3, 1 / 3], [0.6, 0.4, 0.0]])
    assert accuracy(probs, np.array([1, 1, 2, 1])) == pytest.approx((0.5 + 1 + 1 / 3 + 0) / 4)
