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


# -- the relationship and the strength comparison on hand-built posteriors ----------------------------------------
# alpha indices into ALPHAS: 0 hinder (alpha = -1), 1 neutral (0), 2 help (+1); strength indices: 0 is 20, 1 is 45

def relationship_read(s) -> dict:
    """The relationship as summary.json names it."""
    return to_json(s)["relationship"]


def test_a_hinderer_makes_the_pair_adversarial_with_probability_one():
    s = summary_of({(0, 0, 1, 0, 0, 0): 1.0})  # orange neutral, purple alpha = -1
    np.testing.assert_array_equal(s.relationship_probs, [0.0, 0.0, 1.0])  # (neutral, friendly, adversarial)
    assert relationship_read(s) == {"neutral": 0.0, "friendly": 0.0, "adversarial": 1.0}
    assert to_json(s)["map_relationship"] == "adversarial"
    assert to_json(s)["agents"]["purple"]["map_goal"] == "hinder"
    assert plain_language(s)[2] == "orange–purple: adversarial p = 1.00"


def test_a_helper_makes_the_pair_friendly_and_two_neutral_agents_neutral():
    helper = summary_of({(0, 0, 2, 0, 0, 1): 1.0})  # orange alpha = +1, purple neutral
    assert relationship_read(helper) == {"neutral": 0.0, "friendly": 1.0, "adversarial": 0.0}
    assert to_json(helper)["agents"]["orange"]["map_goal"] == "help"
    both_neutral = summary_of({(2, 0, 1, 1, 0, 1): 1.0})
    assert relationship_read(both_neutral) == {"neutral": 1.0, "friendly": 0.0, "adversarial": 0.0}


def test_a_mixture_of_stances_splits_the_relationship_by_hand():
    """0.4 purple hinders, 0.25 orange helps, 0.15 orange helps and purple hinders (adversarial: either hinders),
    0.2 both neutral: neutral 0.2, friendly 0.25, adversarial 0.55."""
    s = summary_of({(0, 0, 1, 0, 0, 0): 0.4, (0, 0, 2, 0, 0, 1): 0.25, (0, 0, 2, 0, 0, 0): 0.15,
                    (0, 0, 1, 0, 0, 1): 0.2})
    assert relationship_read(s) == pytest.approx({"neutral": 0.2, "friendly": 0.25, "adversarial": 0.55})
    assert plain_language(s)[2] == "orange–purple: adversarial p = .55"


def test_the_strength_comparison_of_a_mixture_by_hand():
    """0.6 orange 45 vs purple 20 (stronger), 0.3 both 20 (same), 0.1 orange 20 vs 45 (weaker):
    P(stronger) - P(weaker) = E[sign(f_0 - f_1)] = 0.5 and E[f_0 - f_1] = 0.6 * 25 - 0.1 * 25 = 12.5."""
    from flatland_ppl.evaluation.metrics import expected_comparison

    s = summary_of({(0, 1, 1, 0, 0, 1): 0.6, (0, 0, 1, 0, 0, 1): 0.3, (0, 0, 1, 0, 1, 1): 0.1})
    strength = to_json(s)["strength"]
    assert (strength["p_stronger"], strength["p_same"], strength["p_weaker"]) == pytest.approx((0.6, 0.3, 0.1))
    assert strength["expected_difference"] == pytest.approx(12.5)
    assert expected_comparison(s.strength_comparison_probs) == pytest.approx(0.6 * 1 + 0.3 * 0 + 0.1 * -1)
    assert plain_language(s)[3] == "orange stronger p = .60; E[f_orange - f_purple] = +12.5"
    weaker = summary_of({(0, 0, 1, 0, 1, 1): 1.0})  # orange 20, purple 45
    assert plain_language(weaker)[3] == "purple stronger p = 1.00; E[f_orange - f_purple] = -25.0"
    assert expected_comparison(weaker.strength_comparison_probs) == -1.0


def hand_built_particles(weights, strengths, cells):
    """Weighted particles over (G = 2 goals, K = 3 alphas) per agent, each a point mass at one (g_i, k_i, g_j,
    k_j) cell given its forces."""
    from flatland_ppl.gspi.continuous import WeightedParticles

    log_joint = np.full((len(weights), 2, 3, 2, 3), -1e4)
    for n, cell in enumerate(cells):
        log_joint[(n, *cell)] = 0.0
    return WeightedParticles(("orange", "purple"), (15.0, 60.0), np.array(strengths, dtype=float),
                             np.log(np.array(weights, dtype=float)), log_joint, np.zeros(len(weights)), 0.0,
                             1.0, -np.inf, (), "hand-built")


def test_the_particle_summary_reads_relationship_and_strength_by_hand():
    """Particle 0 (weight 0.6): orange 45, purple 20, purple hinders; particle 1 (0.1): orange 20, purple 45,
    orange helps; particle 2 (0.3): 30 and 30.5 (within 10 %: the same), both neutral."""
    from flatland_ppl.results.particles import plain_language_continuous, summarise_particles, to_json_continuous

    p = hand_built_particles([0.6, 0.1, 0.3], [[45, 20], [20, 45], [30, 30.5]],
                             [(0, 1, 1, 0), (0, 2, 1, 1), (1, 1, 0, 1)])
    s = summarise_particles(p, np.zeros((1, 2, 3, 2, 3)), lattice=(20.0, 30.0, 45.0), alphas=ALPHAS,
                            goal_labels=[("goal 0", "goal 1", "help", "hinder")] * 2, times=np.array([0.1]))
    payload = to_json_continuous(s)
    assert payload["relationship"] == pytest.approx({"neutral": 0.3, "friendly": 0.1, "adversarial": 0.6})
    strength = payload["strength"]
    assert (strength["p_stronger"], strength["p_same"], strength["p_weaker"]) == pytest.approx((0.6, 0.3, 0.1))
    assert strength["expected_difference"] == pytest.approx(0.6 * 25 - 0.1 * 25 - 0.3 * 0.5)
    assert payload["agents"]["purple"]["goal_probs"]["hinder"] == pytest.approx(0.6)
    assert payload["agents"]["orange"]["goal_probs"]["help"] == pytest.approx(0.1)
    lines = plain_language_continuous(s)
    assert "orange–purple: adversarial p = .60" in lines and lines[3].startswith("orange stronger p = .60")


# -- from the log joint and the per-step likelihoods: the filtered timeline, the evidence, the runs --------------

CELL_A, CELL_B = (0, 0, 1, 0, 0, 1), (2, 1, 1, 0, 0, 2)  # A: both neutral, goals 0; B: orange goal 2, purple helps


def two_step_grid(noise_levels: int = 0):
    """Prior 1/2 on A and B; step 1 likelihoods 3/4 and 1/4, step 2 1/6 and 1/2, so that after step 1
    P(A) = 3/4, after step 2 P(A) = (1/2 3/4 1/6) / (1/2 3/4 1/6 + 1/2 1/4 1/2) = 1/2, and p(x) = 1/8. With
    ``noise_levels`` trailing levels of equal prior, the likelihoods are the same at every level."""
    with np.errstate(divide="ignore"):
        log_prior = np.log(np.zeros((3, 2, 3, 3, 2, 3)))
    step_ll = np.zeros((2, 3, 2, 3, 3, 2, 3))
    log_prior[CELL_A] = log_prior[CELL_B] = np.log(0.5)
    step_ll[(0, *CELL_A)], step_ll[(0, *CELL_B)] = np.log(3 / 4), np.log(1 / 4)
    step_ll[(1, *CELL_A)], step_ll[(1, *CELL_B)] = np.log(1 / 6), np.log(1 / 2)
    if noise_levels:
        log_prior = log_prior[..., None] + np.log(np.full(noise_levels, 1 / noise_levels))
        step_ll = np.repeat(step_ll[..., None], noise_levels, axis=-1)
    return log_prior + step_ll.sum(axis=0), step_ll


def grid_summary(joint, step_ll, noise_grids=None):
    from flatland_ppl.results.summary import summarise_grid

    return summarise_grid(joint, step_ll, strengths=STRENGTHS, alphas=ALPHAS, agent_names=("orange", "purple"),
                          goal_labels=LABELS, times=np.array([0.1, 0.2]), noise_grids=noise_grids)


@pytest.mark.parametrize("noise", [0, 2])
def test_the_filtered_timeline_and_the_evidence_of_a_two_step_grid_by_hand(noise):
    s = grid_summary(*two_step_grid(noise), noise_grids={"beta": (1.0, 10.0)} if noise else None)
    assert s.log_evidence == pytest.approx(np.log(1 / 8))
    # orange: goal 0 (cell A) or goal 2 (cell B); purple: goal 0 (A) or help (B)
    np.testing.assert_allclose(s.timeline_probs[:, 0], [[3 / 4, 0, 1 / 4, 0, 0], [1 / 2, 0, 1 / 2, 0, 0]], atol=1e-12)
    np.testing.assert_allclose(s.timeline_probs[:, 1], [[3 / 4, 0, 0, 1 / 4, 0], [1 / 2, 0, 0, 1 / 2, 0]], atol=1e-12)
    np.testing.assert_allclose(s.goal_label_probs, s.timeline_probs[-1], atol=1e-12)
    assert s.relationship_probs == pytest.approx([0.5, 0.5, 0.0])
    assert s.strength_comparison_probs == pytest.approx([0.5, 0.5, 0.0])  # B: 45 vs 20 (stronger); A: 20 vs 20
    np.testing.assert_array_equal(s.timeline_times, [0.1, 0.2])
    if noise:
        assert s.noise == (("beta", (1.0, 10.0), pytest.approx((0.5, 0.5))),)


def test_the_filtered_timeline_with_noise_levels_that_the_data_tell_apart():
    """Level 0 has the two-step likelihoods; at level 1 every step is flat (likelihood 1). The prior is 1/4 per
    (cell, level): after step 1, A0 3/16, B0 1/16, A1 1/4, B1 1/4 of 3/4: P(A) = (3/16 + 1/4) / (3/4) = 7/12;
    after step 2, A0 1/32, B0 1/32, A1 1/4, B1 1/4 of 9/16: P(A) = 1/2, P(level 0) = (1/16) / (9/16) = 1/9."""
    joint0, step0 = two_step_grid()
    step_ll = np.stack([step0, np.zeros_like(step0)], axis=-1)
    log_prior = (joint0 - step0.sum(axis=0))[..., None] + np.log(0.5)
    s = grid_summary(log_prior + step_ll.sum(axis=0), step_ll, noise_grids={"lapse": (0.0, 0.5)})
    np.testing.assert_allclose(s.timeline_probs[:, 0, 0], [7 / 12, 1 / 2], atol=1e-12)
    assert s.noise[0][2] == pytest.approx((1 / 9, 8 / 9))
    assert s.log_evidence == pytest.approx(np.log(9 / 16))
    assert "observer: lapse 0.5 p = .89 (mean 0.444)" in plain_language(s)
    assert to_json(s)["observer_posterior"] == {"lapse": {"0": pytest.approx(1 / 9), "0.5": pytest.approx(8 / 9)}}


def test_a_posterior_of_the_wrong_rank_is_refused():
    with pytest.raises(ValueError, match=r"summarise_posterior: a posterior of 7 axes for 6 sites and noise levels "
                       r"\[\]"):
        summarise_posterior(np.ones((1,) * 7), log_evidence=0.0, timeline_probs=np.zeros((1, 2, 3)),
                            strengths=(1.0,), alphas=(0.0,), agent_names=("a", "b"), goal_labels=[("g",)] * 2,
                            times=np.zeros(1))


def test_summarise_reads_an_exact_run_and_an_online_run_alike():
    from types import SimpleNamespace

    from flatland_ppl.gspi.online import OnlineRun
    from flatland_ppl.gspi.run import ExactRun
    from flatland_ppl.results.summary import summarise

    joint, step_ll = two_step_grid()
    prepared = SimpleNamespace(model=SimpleNamespace(strengths=STRENGTHS, alphas=ALPHAS),
                               agent_names=("orange", "purple"), goal_labels=LABELS, noise_grids={})
    times = np.array([0.1, 0.2])
    exact = summarise(ExactRun(prepared, None, joint, step_ll, times, None))
    assert exact.log_evidence == pytest.approx(np.log(1 / 8))
    np.testing.assert_allclose(exact.timeline_probs[0, 0], [3 / 4, 0, 1 / 4, 0, 0], atol=1e-12)
    # online: the particle posteriors after each step (here the exact ones) and the running log evidence
    posts = [np.exp(joint - step_ll[1] - np.logaddexp.reduce((joint - step_ll[1]).ravel())),
             np.exp(joint - np.logaddexp.reduce(joint.ravel()))]
    smc = SimpleNamespace(posteriors=posts, log_evidence=[np.log(1 / 2), np.log(1 / 8)])
    online = summarise(OnlineRun(prepared, smc, None, None, None, times, *[None] * 7))
    assert online.log_evidence == pytest.approx(np.log(1 / 8))
    np.testing.assert_allclose(online.timeline_probs, exact.timeline_probs, atol=1e-12)
    np.testing.assert_allclose(online.goal_label_probs, exact.goal_label_probs, atol=1e-12)
    with pytest.raises(TypeError, match="summarise: expected an ExactRun or an OnlineRun, got dict"):
        summarise({})


def test_the_map_hypothesis_and_the_strength_marginals_by_hand():
    s = summary_of({(1, 0, 1, 2, 1, 0): 0.7, (0, 1, 2, 0, 0, 1): 0.3})
    assert s.map_hypothesis == {"goal_labels": ["goal 1", "hinder"], "personal_goals": ["goal 1", "goal 2"],
                                "strengths": [20.0, 45.0], "alphas": [0.0, -1.0], "probability": 0.7}
    helper = summary_of({(0, 1, 2, 0, 0, 1): 1.0})
    assert helper.map_hypothesis["goal_labels"] == ["help", "goal 0"]
    np.testing.assert_allclose(s.strength_probs, [[0.7, 0.3], [0.3, 0.7]])  # per agent, over (20, 45)
    payload = to_json(s)
    assert payload["schema"] == "flatland-gspi-summary/1" and payload["log_evidence"] == 0.0
    assert payload["agents"]["orange"]["strength_probs"] == {"20": pytest.approx(0.7), "45": pytest.approx(0.3)}
    assert payload["agents"]["purple"]["goal_entropy_bits"] == pytest.approx(-(0.7 * np.log2(0.7) + 0.3
                                                                               * np.log2(0.3)))
    assert payload["map_hypothesis"] == s.map_hypothesis
    assert payload["timeline"] == {"times": [0.1], "labels": {"orange": list(LABELS[0]), "purple": list(LABELS[1])},
                                   "probs": {"orange": [[0.0] * 5], "purple": [[0.0] * 5]}}
    lines = plain_language(s)
    assert lines[0] == "orange: goal 'goal 1' p = .70 (entropy 0.88 bits)"
    assert lines[1] == "purple: goal 'hinder' p = .70 (entropy 0.88 bits)"
    assert lines[-1] == "log evidence = 0.00"


def test_ties_of_the_relationship_and_of_the_strengths_are_named():
    s = summary_of({(0, 0, 2, 0, 0, 1): 0.5, (0, 1, 1, 0, 0, 1): 0.5})  # friendly and equal / neutral and stronger
    lines = plain_language(s)
    assert lines[2] == "orange–purple: neutral or friendly (tie) p = .50"
    assert lines[3] == "orange stronger or equally strong (tie) p = .50; E[f_orange - f_purple] = +12.5"
    assert to_json(s)["map_relationship"] == "tie: neutral | friendly"
