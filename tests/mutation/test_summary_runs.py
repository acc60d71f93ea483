"""``summarise`` of an exact and of an online run with a latent noise level, three steps, by hand: the final
posterior and evidence, the times, the observer's posterior; and the refusal of anything else."""

from types import SimpleNamespace

import numpy as np
import pytest

from flatland_ppl.gspi.online import OnlineRun
from flatland_ppl.gspi.run import ExactRun
from flatland_ppl.results.summary import summarise

ALPHAS, STRENGTHS, LABELS = (0.0,), (20.0,), [("g0", "g1", "help", "hinder")] * 2
TIMES = np.array([0.1, 0.2, 0.3])


def three_steps():
    """Two goals for agent 0 (agent 1: goal 0), two beta levels of prior 1/2; the likelihoods favour goal 1 at
    beta 10, step by step: the posteriors after each step (exact), and the log evidence after each."""
    step_ll = np.zeros((3, 2, 1, 1, 2, 1, 1, 2))
    step_ll[:, 1, 0, 0, 0, 0, 0, 1] = np.log([2.0, 3.0, 4.0])  # goal 1 at beta 10: 2, 3, 4 times as likely
    log_prior = np.full((2, 1, 1, 2, 1, 1, 2), -np.inf)
    log_prior[:, 0, 0, 0, 0, 0, :] = np.log(0.25)
    cumulative = log_prior + np.cumsum(step_ll, axis=0)
    evidence = np.logaddexp.reduce(cumulative.reshape(3, -1), axis=1)
    posts = np.exp(cumulative - evidence[:, None, None, None, None, None, None, None])
    return log_prior + step_ll.sum(axis=0), step_ll, posts, evidence


def prepared():
    return SimpleNamespace(model=SimpleNamespace(strengths=STRENGTHS, alphas=ALPHAS), agent_names=("o", "p"),
                           goal_labels=LABELS, noise_grids={"beta": (1.0, 10.0)})


def test_summarise_an_exact_run_with_a_noise_level():
    joint, step_ll, posts, evidence = three_steps()
    s = summarise(ExactRun(prepared(), None, joint, step_ll, TIMES, None))
    # after 3 steps goal 1 at beta 10 has weight 24 against 1 for each other cell: evidence (1 + 1 + 1 + 24) / 4
    assert s.log_evidence == pytest.approx(np.log(27 / 4))
    np.testing.assert_allclose(s.goal_label_probs[0], [2 / 27, 25 / 27, 0, 0], rtol=1e-12, atol=1e-14)
    # P(goal 1) after each step: (1 + 2) / 5, (1 + 6) / 9, (1 + 24) / 27
    np.testing.assert_allclose(s.timeline_probs[:, 0, 1], [3 / 5, 7 / 9, 25 / 27], rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(s.timeline_times, TIMES)
    assert s.noise == (("beta", (1.0, 10.0), pytest.approx((2 / 27, 25 / 27))),)


def test_summarise_an_online_run_reads_the_final_particles_and_evidence():
    _, _, posts, evidence = three_steps()
    smc = SimpleNamespace(posteriors=posts, log_evidence=evidence)
    s = summarise(OnlineRun(prepared(), smc, None, None, None, TIMES, *[None] * 7))
    assert s.log_evidence == pytest.approx(np.log(27 / 4))
    np.testing.assert_allclose(s.goal_label_probs[0], [2 / 27, 25 / 27, 0, 0], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(s.timeline_probs[:, 0, 1], [3 / 5, 7 / 9, 25 / 27], rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(s.timeline_times, TIMES)
    assert s.noise[0][2] == pytest.approx((2 / 27, 25 / 27))


def test_the_pair_is_named_in_the_strength_of_summary_json():
    from flatland_ppl.results.summary import to_json

    joint, step_ll, _, _ = three_steps()
    strength = to_json(summarise(ExactRun(prepared(), None, joint, step_ll, TIMES, None)))["strength"]
    assert strength == {"pair": ["o", "p"], "expected_difference": 0.0, "p_stronger": 0.0,
                        "p_same": pytest.approx(1.0), "p_weaker": 0.0}


def test_summarise_refuses_anything_else_naming_the_continuous_summary():
    with pytest.raises(TypeError, match=r"^summarise: expected an ExactRun or an OnlineRun, got list \(continuous "
                       r"strengths: flatland_ppl\.results\.particles\.summarise_particles\)$"):
        summarise([])


def test_a_noise_site_is_named_in_words():
    from flatland_ppl.results.summary import plain_language

    joint, step_ll, _, _ = three_steps()
    p = prepared()
    p.noise_grids = {"action_temperature": (1.0, 10.0)}
    s = summarise(ExactRun(p, None, joint, step_ll, TIMES, None))
    assert f"observer: action temperature 10 p = .93 (mean {(2 * 1 + 25 * 10) / 27:.3g})" in plain_language(s)


def test_each_agent_is_read_in_its_own_labels_and_two_noise_sites_in_their_own_axes():
    """A point mass at orange goal 1, strength 20.5; purple goal 2, strength 20 (G = 3, F = 2): orange is
    stronger by 0.5; two noise sites of 2 and 3 levels with marginals (0.25, 0.75) and (0.2, 0.3, 0.5)."""
    from flatland_ppl.results.summary import summarise_posterior

    labels = [("o0", "o1", "o2", "help", "hinder"), ("p0", "p1", "p2", "help", "hinder")]
    post = np.zeros((3, 2, 1, 3, 2, 1, 2, 3))
    post[1, 1, 0, 2, 0, 0] = np.outer([0.25, 0.75], [0.2, 0.3, 0.5])
    s = summarise_posterior(post, log_evidence=0.0, timeline_probs=np.zeros((1, 2, 5)), strengths=(20.0, 20.5),
                            alphas=ALPHAS, agent_names=("o", "p"), goal_labels=labels, times=np.zeros(1),
                            noise_grids={"beta": (1.0, 10.0), "lapse": (0.0, 0.1, 0.2)})
    assert s.map_hypothesis["goal_labels"] == ["o1", "p2"]
    assert s.map_hypothesis["personal_goals"] == ["o1", "p2"]
    assert s.map_hypothesis["strengths"] == [20.5, 20.0]
    assert s.strength_comparison_probs.tolist() == [1.0, 0.0, 0.0]
    assert s.strength_difference_mean == pytest.approx(0.5)
    assert s.noise[0][2] == pytest.approx((0.25, 0.75)) and s.noise[1][2] == pytest.approx((0.2, 0.3, 0.5))
