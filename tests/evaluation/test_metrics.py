"""The Table 1 metrics on hand-built cases at their edges: correlations at exactly +-1 and of constant or empty
vectors, label sets other than the paper's, and the judgements ``check_judgement`` accepts or refuses."""

import warnings
from fractions import Fraction

import numpy as np
import pytest

from flatland_ppl.errors import SettingsError
from flatland_ppl.evaluation.metrics import check_judgement, entropy_bits, pearson, score, stack
from flatland_ppl.evaluation.targets import Judgement, Targets

LABELS5 = ("a", "b", "c", "help", "hinder")


def onehot(n, k, dtype=float):
    return np.eye(n, dtype=dtype)[k]


def judgement(goals=(0, 1), rel=0, comp=1, n_labels=12, dtype=float) -> Judgement:
    return Judgement(np.array([onehot(n_labels, g, dtype) for g in goals]), onehot(3, rel, dtype),
                     onehot(3, comp, dtype))


def test_a_perfect_correlation_is_exactly_one_even_where_rounding_overshoots():
    x = np.array([0.9, 0.0, 0.5])  # unclipped, (x . 1.5x) / sqrt(|x|^2 |1.5x|^2) rounds to 1 + 2e-16
    assert pearson(x, 1.5 * x) == 1.0
    assert pearson(x, -1.5 * x) == -1.0


def test_constant_or_empty_vectors_correlate_as_nan_without_a_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert np.isnan(pearson([1.0, 1.0, 1.0], [1.0, 2.0, 3.0]))
        assert np.isnan(pearson([1.0, 2.0, 3.0], [2.0, 2.0, 2.0]))
        assert np.isnan(pearson([], []))
        assert np.isnan(pearson([1.0], [2.0]))


def test_boolean_vectors_correlate_as_zeros_and_ones():
    right = [True, False, True, True]
    assert pearson(right, [1, 0, 1, 1]) == pytest.approx(1.0)
    assert pearson([1, 0, 1, 1], right) == pytest.approx(1.0)
    assert pearson(right, [False, True, False, False]) == pytest.approx(-1.0)


def test_the_entropy_of_exact_fractions_in_bits():
    assert entropy_bits([Fraction(1, 2), Fraction(1, 2)]) == pytest.approx(1.0)
    assert entropy_bits([[Fraction(1, 4)] * 4, [Fraction(1), Fraction(0), Fraction(0), Fraction(0)]]) == \
        pytest.approx([2.0, 0.0])


def test_a_label_set_of_five_is_scored_in_its_own_terms():
    targets = [Targets((0, 3), 1, 0, 5.0, LABELS5), Targets((4, 2), 2, 2, -5.0, LABELS5)]
    right = judgement((0, 3), 1, 0, n_labels=5)
    wrong = judgement((1, 1), 1, 0, n_labels=5)
    s = score([right, wrong], targets)
    assert s["goal_accuracy"] == 0.5  # 2 of the 4 agents' goals: both of the first stimulus
    assert s["relation_accuracy"] == 0.5 and s["goal_brier"] == pytest.approx((0 + 0 + 2 + 2) / 4)
    goal, rel, comp = stack([right, wrong])
    assert goal.shape == (2, 2, 5) and rel.shape == (2, 3) and comp.shape == (2, 3)


def test_judgements_of_two_label_sets_are_not_scored_together():
    targets = [Targets((0, 1), 0, 1, 0.0), Targets((0, 1), 0, 1, 0.0, LABELS5)]
    with pytest.raises(SettingsError, match=r"^judgements with different goal label sets \(5, 12 labels\) cannot be "
                       r"scored together: evaluate stimuli of one scene family at a time$"):
        score([judgement(), judgement(n_labels=5)], targets)


def test_no_judgements_stack_to_empty_arrays_of_the_papers_shapes():
    goal, rel, comp = stack([])
    assert goal.shape == (0, 2, 12) and rel.shape == (0, 3) and comp.shape == (0, 3)


def test_stacked_judgements_are_floats_even_when_given_as_integers():
    goal, rel, comp = stack([judgement(dtype=int)])
    assert goal.dtype == rel.dtype == comp.dtype == np.float64


def test_as_many_judgements_as_targets_and_at_least_one():
    t = Targets((0, 1), 0, 1, 0.0)
    with pytest.raises(SettingsError, match=r"^score: got 2 judgements for 1 targets$"):
        score([judgement(), judgement()], [t])
    with pytest.raises(SettingsError, match=r"^score: got 0 judgements for 0 targets$"):
        score([], [])


def test_check_judgement_returns_the_judgement_as_floats():
    j = judgement(dtype=int)
    checked = check_judgement(j, "cue")
    for got, given in zip(checked, j):
        assert got.dtype == np.float64 and np.array_equal(got, given)


def test_check_judgement_accepts_one_hots_and_probabilities_rounded_to_four_decimals():
    check_judgement(judgement(), "cue")  # zeros are probabilities
    third = np.full(3, 0.3333)  # sums to 0.9999
    check_judgement(Judgement(np.full((2, 12), 1 / 12), third, third), "cue")


@pytest.mark.parametrize("rel", [[1.5, -0.5, 0.0], [0.5, 0.0, 0.0], [0.5, 0.5, 0.5]])
def test_check_judgement_refuses_negative_or_unnormalised_probabilities(rel):
    with pytest.raises(SettingsError, match="cue: relationship_probs must hold probabilities summing to 1"):
        check_judgement(Judgement(np.full((2, 12), 1 / 12), np.array(rel), np.full(3, 1 / 3)), "cue")
