"""Human responses at their edges, by hand: stimulus names that are paths, comments, the simulated observers'
defaults and limits, their draws given a stance (exact frequencies), the tempered judgement, and the messages."""

import re
import warnings

import numpy as np
import pytest

from flatland_ppl.errors import HumanDataError, SettingsError
from flatland_ppl.evaluation import humans
from flatland_ppl.evaluation.humans import (
    load_human_csv,
    model_human_correlations,
    observer_judgement,
    simulate_observers,
)
from flatland_ppl.evaluation.targets import Judgement
from flatland_ppl.vocabulary import GENERIC_LABELS

HEADER = "stimulus,subject,agent,goals,relationship,strength"
HELP, HINDER, RED = (GENERIC_LABELS.index(x) for x in ("help", "hinder", "self → red"))


def write(tmp_path, text):
    path = tmp_path / "r.csv"
    path.write_text(text, encoding="utf-8")
    return path


def uniform() -> Judgement:
    return Judgement(np.full((2, 12), 1 / 12), np.full(3, 1 / 3), np.full(3, 1 / 3))


@pytest.mark.parametrize("name", ["dir/stim_1", "dir\\stim_1", "stim_1.npz"])
def test_a_stimulus_named_by_a_path_or_a_file_name_is_refused(tmp_path, name):
    text = f"{HEADER}\n\"{name}\",p1,0,help,friendly,1\n"
    with pytest.raises(HumanDataError, match=re.escape(f"r.csv:2: column 'stimulus': give the stimulus file's stem "
                                                       f"(e.g. stim_00003), not a path or file name: {name!r}")):
        load_human_csv(write(tmp_path, text))


def test_comments_are_kept_without_their_hash_and_the_path_with_the_responses(tmp_path):
    path = write(tmp_path, f"#tight\n#  spaced  \n{HEADER}\ns,p1,0,help,friendly,1\ns,p1,1,help,friendly,-1\n")
    loaded = load_human_csv(path)
    assert loaded.comments == ("tight", "spaced") and loaded.path == path


def test_a_uniform_draw_of_zero_never_picks_an_answer_of_probability_zero():
    class Zero:
        def random(self, size):
            return np.zeros(size)

    assert humans._sample(Zero(), np.array([0.0, 0.0, 1.0]), (3,)).tolist() == [2, 2, 2]


def test_judgements_given_as_boolean_one_hots_correlate_as_zeros_and_ones():
    def one_hot(dtype, k):
        goals = np.zeros((2, 12), dtype=dtype)
        goals[:, k] = 1
        return Judgement(goals, np.eye(3, dtype=dtype)[k % 3], np.eye(3, dtype=dtype)[(k + 1) % 3])

    floats = {f"s{k}": one_hot(float, k) for k in range(3)}
    bools = {f"s{k}": one_hot(bool, k) for k in range(3)}
    assert model_human_correlations(bools, floats) == model_human_correlations(floats, floats)


def test_the_stance_probabilities_of_two_goal_draws_by_hand():
    """q: 0.5 on personal goals, 0.3 help, 0.2 hinder; two draws: no social label 0.25, help and no hinder
    0.8^2 - 0.25 = 0.39, hinder and no help 0.7^2 - 0.25 = 0.24 (the rest, 0.12, both)."""
    q = np.zeros(12)
    q[[RED, RED + 1]] = 0.25
    q[HELP], q[HINDER] = 0.3, 0.2
    np.testing.assert_allclose(humans._stance_probabilities(q, 2), [0.25, 0.39, 0.24], atol=1e-12)


def test_the_draws_given_a_stance_have_the_conditional_frequencies():
    """q: 0.4 "self → red", 0.4 help, 0.2 hinder, two draws. Given "help" (no hinder): red and help are 1/2 each,
    and the three pairs with a help, (help, help), (help, red), (red, help), are equally likely. Given "hinder"
    (no help): red 2/3, hinder 1/3; the pairs with a hinder: (h, h) 1/9, (h, red) 2/9, (red, h) 2/9, of 5/9."""
    q = np.zeros(12)
    q[RED], q[HELP], q[HINDER] = 0.4, 0.4, 0.2
    n = 30000
    stances = np.repeat([1, -1, 0], n)
    draws = humans._draws_with_stance(np.random.default_rng(0), q, 2, stances)

    def share(rows, pair):
        return np.mean(np.all(draws[rows] == pair, axis=1))

    helping, hindering, neither = np.arange(n), np.arange(n, 2 * n), np.arange(2 * n, 3 * n)
    for pair, p in (((HELP, HELP), 1 / 3), ((HELP, RED), 1 / 3), ((RED, HELP), 1 / 3)):
        assert share(helping, pair) == pytest.approx(p, abs=0.015), pair
    for pair, p in (((HINDER, HINDER), 1 / 5), ((HINDER, RED), 2 / 5), ((RED, HINDER), 2 / 5)):
        assert share(hindering, pair) == pytest.approx(p, abs=0.015), pair
    assert share(neither, (RED, RED)) == 1.0


def test_the_tempered_judgement_by_hand_and_its_defaults():
    j = Judgement(np.tile(np.eye(12)[RED], (2, 1)), np.array([0.0, 0.25, 0.75]), np.array([2.0, 1.0, 1.0]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # zeros in the judgement: log 0, silently
        q = observer_judgement(j)  # temperature 1, lapse 0.1
        sharp = observer_judgement(j, temperature=0.5, lapse=0.0)
    np.testing.assert_allclose(q.goal_probs[0], 0.9 * np.eye(12)[RED] + 0.1 / 12)
    np.testing.assert_allclose(q.relationship_probs, 0.9 * np.array([0.0, 0.25, 0.75]) + 0.1 / 3)
    np.testing.assert_allclose(q.comparison_probs, 0.9 * np.array([0.5, 0.25, 0.25]) + 0.1 / 3)  # renormalised
    np.testing.assert_allclose(sharp.relationship_probs, [0.0, 0.1, 0.9])  # squared: 1/16 : 9/16


def test_a_very_low_temperature_keeps_a_uniform_agent_uniform_beside_a_certain_one():
    goals = np.vstack([np.full(12, 1 / 12), np.eye(12)[RED]])
    q = observer_judgement(Judgement(goals, np.full(3, 1 / 3), np.full(3, 1 / 3)), temperature=0.001, lapse=0.0)
    np.testing.assert_allclose(q.goal_probs, goals)


def test_simulated_observers_defaults_and_limits():
    j = {"s": uniform()}
    default = simulate_observers(j, n_subjects=3, seed=4)
    assert default == simulate_observers(j, n_subjects=3, seed=4, temperature=1.0, lapse=0.1, max_goals=2)
    assert [r["subject"] for r in simulate_observers(j, n_subjects=1, seed=0)] == ["sim001", "sim001"]
    assert len(simulate_observers(j, n_subjects=2, seed=0, lapse=1.0)) == 4  # only lapses: allowed
    many = simulate_observers(j, n_subjects=20, seed=0, max_goals=12)  # as many draws as labels: allowed
    assert max(len(r["goals"].split(";")) for r in many) > 3


def test_the_messages_of_simulated_observers():
    with pytest.raises(SettingsError, match=r"^no judgements to simulate observers from$"):
        simulate_observers({}, n_subjects=2, seed=0)
    goals = np.zeros((2, 12))
    goals[:, HINDER] = 1.0
    with pytest.raises(SettingsError, match=r"^source judgement of 's': every answer it allows contradicts itself "
                       r"\(its social goals and relationship disagree\); simulate with a lapse > 0$"):
        simulate_observers({"s": Judgement(goals, np.array([0.0, 1.0, 0.0]), np.ones(3) / 3)}, n_subjects=2, seed=0,
                           lapse=0.0)
    with pytest.raises(SettingsError, match=re.escape("source judgement of 's': goal_probs must have shape (2, 12), "
                                                      "got (12,)")):
        simulate_observers({"s": uniform()._replace(goal_probs=np.full(12, 1 / 12))}, n_subjects=2, seed=0)


@pytest.mark.parametrize("field, value", [("relationship_probs", np.zeros(3)),
                                          ("goal_probs", np.vstack([np.full(12, 1 / 12), np.zeros(12)]))])
def test_a_source_judgement_with_no_probability_for_a_question_is_refused(field, value):
    with pytest.raises(SettingsError, match=f"source judgement of 's': {field} must be finite, non-negative and not "
                       "all zero"):
        simulate_observers({"s": uniform()._replace(**{field: value})}, n_subjects=2, seed=0)


def test_the_last_column_is_read_to_its_last_character(tmp_path):
    text = "stimulus,agent,goals,relationship,strength,subject\ns,0,help,friendly,1,pX\ns,1,help,friendly,-1,pX\n"
    assert load_human_csv(write(tmp_path, text)).subjects == ("pX",)
