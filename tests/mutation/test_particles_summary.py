"""What GSPI reports from weighted particles, on hand-built particles whose answers are worked out by hand:
weighted quantiles, lattice cells, the strength comparison at its tolerance, moments, labels and relationship,
the MAP hypothesis, the timeline, and the words and JSON a user reads."""

from types import SimpleNamespace

import numpy as np
import pytest

from flatland_ppl.gspi.continuous import WeightedParticles
from flatland_ppl.results.particles import (
    SAME_STRENGTH_TOLERANCE,
    lattice_cells,
    plain_language_continuous,
    summarise_continuous,
    summarise_particles,
    to_json_continuous,
    weighted_quantiles,
)

ALPHAS = (-1.0, 0.0, 1.0)
G = 2
LABELS = (("self → red", "ball → red", "help", "hinder"), ("self → blue", "ball → blue", "help", "hinder"))
LATTICE = (15.0, 30.0, 60.0)
# five particles: (f_0, f_1) and their normalised weights
FORCES = np.array([[30.0, 20.0], [20.0, 21.0], [10.0, 30.0], [22.0, 20.0], [21.0, 19.0]])
WEIGHTS = np.array([0.1, 0.2, 0.3, 0.15, 0.25])


def discrete(cells: dict) -> np.ndarray:
    """A (G, K, G, K) distribution with the given mass at (g_i, k_i, g_j, k_j) cells."""
    out = np.zeros((G, 3, G, 3))
    for cell, p in cells.items():
        out[cell] = p
    return out


# every particle's conditional posterior: agent 0 helps (alpha index 2) with 0.6 or walks to red (goal 0,
# neutral) with 0.4; agent 1 carries the ball to blue (goal 1) and is neutral
CONDITIONAL = discrete({(0, 2, 1, 1): 0.6, (0, 1, 1, 1): 0.4})
# the last particle's instead: agent 1 hinders, agent 0 takes the ball to red
LAST = discrete({(1, 1, 0, 0): 1.0})


def particles(**kw) -> WeightedParticles:
    with np.errstate(divide="ignore"):
        log_joint = np.log(np.stack([CONDITIONAL] * 4 + [LAST])) + 5.0  # an unnormalised joint per particle
    defaults = dict(agent_names=("orange", "purple"), strength_range=(15.0, 60.0), strengths=FORCES,
                    log_weights=np.log(WEIGHTS) - 2.0, log_joint=log_joint, log_proposal=np.zeros(5),
                    log_evidence=-12.5, ess=3.5, pareto_k=float("-inf"), warnings=(), method="is (prior)")
    defaults.update(kw)
    return WeightedParticles(**defaults)


def summary(p=None, **kw):
    timeline = np.stack([discrete({(0, 1, 1, 1): 1.0}), np.tensordot(WEIGHTS, np.stack([CONDITIONAL] * 4 + [LAST]),
                                                                     axes=1)])
    return summarise_particles(p or particles(), timeline, lattice=LATTICE, alphas=ALPHAS, goal_labels=LABELS,
                               times=np.array([0.5, 1.0]), **kw)


def test_weighted_quantiles_interpolate_the_midpoint_cdf():
    x, w = np.array([3.0, 1.0, 4.0, 2.0]), np.array([0.3, 0.1, 0.4, 0.2]) * 10  # unsorted, unnormalised
    # sorted: 1, 2, 3, 4 with 0.1, 0.2, 0.3, 0.4: CDF at the midpoints 0.05, 0.2, 0.45, 0.8
    np.testing.assert_allclose(weighted_quantiles(x, w, [0.05, 0.2, 0.5, 0.8, 0.9, 0.01]),
                               [1.0, 2.0, 3.0 + 0.05 / 0.35, 4.0, 4.0, 1.0], rtol=1e-12)


def test_lattice_cells_are_nearest_in_log_force():
    f = np.array([1.0, 15.0, 21.2, 21.3, 30.0, 42.4, 42.5, 60.0, 500.0])  # edges sqrt(15 * 30) = 21.21, 42.43
    np.testing.assert_array_equal(lattice_cells(LATTICE, f), [0, 0, 0, 1, 1, 1, 2, 2, 2])


def test_the_strength_comparison_counts_the_tolerance_as_different():
    s = summary()
    assert s.same_tolerance == SAME_STRENGTH_TOLERANCE == 0.1
    # diffs 10, -1, -20, 2, 2 against tolerances 2.5, 2.05, 2.0, 2.1, 2.0 (10 % of each pair's mean):
    # stronger: particles 0 and 4 (a difference of exactly the tolerance is not "same"), same: 1 and 3, weaker: 2
    np.testing.assert_allclose(s.strength_comparison_probs, [0.1 + 0.25, 0.2 + 0.15, 0.3], rtol=1e-12)
    assert s.strength_difference_mean == pytest.approx(WEIGHTS @ (FORCES[:, 0] - FORCES[:, 1]), rel=1e-12)
    assert s.strength_difference_mean == pytest.approx(0.1 * 10 - 0.2 - 0.3 * 20 + 0.15 * 2 + 0.25 * 2)
    wide = summary(same_tolerance=0.5)  # 50 %: only particle 2 (diff -20 vs 10) differs
    np.testing.assert_allclose(wide.strength_comparison_probs, [0.0, 0.7, 0.3], rtol=1e-12)


def test_strength_moments_quantiles_and_lattice_mass():
    s = summary(quantiles=(0.25, 0.5, 0.75))
    mean = WEIGHTS @ FORCES
    np.testing.assert_allclose(s.strength_mean, mean, rtol=1e-12)
    np.testing.assert_allclose(s.strength_sd, np.sqrt(WEIGHTS @ (FORCES - mean) ** 2), rtol=1e-12)
    assert s.quantile_levels == (0.25, 0.5, 0.75)
    for k in range(2):
        np.testing.assert_allclose(s.strength_quantiles[k], weighted_quantiles(FORCES[:, k], WEIGHTS,
                                                                               [0.25, 0.5, 0.75]), rtol=1e-12)
    np.testing.assert_allclose(s.difference_quantiles, weighted_quantiles(FORCES[:, 0] - FORCES[:, 1], WEIGHTS,
                                                                          [0.25, 0.5, 0.75]), rtol=1e-12)
    # agent 0's forces 30, 20, 10, 22, 21 fall in cells 1, 0, 0, 1, 0; agent 1's 20, 21, 30, 20, 19 in 0, 0, 1, 0, 0
    np.testing.assert_allclose(s.strength_probs, [[0.2 + 0.3 + 0.25, 0.1 + 0.15, 0.0],
                                                  [0.1 + 0.2 + 0.15 + 0.25, 0.3, 0.0]], rtol=1e-12)
    assert s.strengths == LATTICE
    assert s.map_hypothesis["strengths"] == [pytest.approx(float(weighted_quantiles(FORCES[:, k], WEIGHTS, [0.5])[0]))
                                             for k in range(2)]


def test_labels_relationship_and_map_from_the_mixed_posterior():
    s = summary()
    w_last = WEIGHTS[-1]
    # agent 0: help 0.6 (1 - w_last), self → red 0.4 (1 - w_last), ball → red w_last; agent 1: ball → blue or hinder
    np.testing.assert_allclose(s.goal_label_probs[0], [0.4 * (1 - w_last), w_last, 0.6 * (1 - w_last), 0.0])
    np.testing.assert_allclose(s.goal_label_probs[1], [0.0, 1 - w_last, 0.0, w_last])
    # friendly: agent 0 helps, agent 1 neutral; adversarial: agent 1 hinders; neutral: both neutral
    np.testing.assert_allclose(s.relationship_probs, [0.4 * (1 - w_last), 0.6 * (1 - w_last), w_last], rtol=1e-12)
    assert s.map_hypothesis["goal_labels"] == ["help", "ball → blue"]
    assert s.map_hypothesis["personal_goals"] == ["self → red", "ball → blue"]
    assert s.map_hypothesis["alphas"] == [1.0, 0.0]
    assert s.map_hypothesis["probability"] == pytest.approx(0.6 * (1 - w_last))
    hinder_wins = summary(particles(log_weights=np.log([0.01, 0.01, 0.01, 0.01, 0.96])))
    assert hinder_wins.map_hypothesis["goal_labels"] == ["ball → red", "hinder"]
    assert hinder_wins.map_hypothesis["alphas"] == [0.0, -1.0]
    entropy = -(s.goal_label_probs[1][1:4:2] * np.log2(s.goal_label_probs[1][1:4:2])).sum()
    assert s.goal_entropy_bits[1] == pytest.approx(entropy)


def test_the_timeline_and_the_diagnostics_pass_through():
    s = summary(p=particles(ess=2.25, pareto_k=0.8, warnings=("Pareto k = 0.80 > 0.7: unreliable",),
                            method="smc (continuous)"))
    np.testing.assert_array_equal(s.timeline_times, [0.5, 1.0])
    np.testing.assert_allclose(s.timeline_probs[0], [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
    np.testing.assert_allclose(s.timeline_probs[1], s.goal_label_probs, rtol=1e-12)
    assert (s.n_particles, s.ess, s.pareto_k, s.method) == (5, 2.25, 0.8, "smc (continuous)")
    assert s.weight_warnings == ("Pareto k = 0.80 > 0.7: unreliable",)
    assert s.log_evidence == -12.5
    assert s.agent_names == ("orange", "purple") and s.goal_labels == LABELS
    renamed = summarise_particles(particles(), s.timeline_probs[:0].reshape(0, G, 3, G, 3), lattice=LATTICE,
                                  alphas=ALPHAS, goal_labels=LABELS, times=np.array([]), agent_names=("a", "b"))
    assert renamed.agent_names == ("a", "b")


def test_the_words_a_user_reads():
    s = summary(quantiles=(0.05, 0.5, 0.95))
    lines = plain_language_continuous(s)
    mean, sd, q = s.strength_mean, s.strength_sd, s.strength_quantiles
    assert lines[-1] == "is (prior): ESS 4 of 5 particles, Pareto k -inf"
    assert f"orange: strength {mean[0]:.1f} ± {sd[0]:.1f} (90% interval {q[0, 0]:.1f}–{q[0, -1]:.1f})" in lines
    assert lines.index(f"purple: strength {mean[1]:.1f} ± {sd[1]:.1f} (90% interval {q[1, 0]:.1f}–{q[1, -1]:.1f})") \
        == len(lines) - 3
    warned = summary(p=particles(warnings=("one", "two")))
    assert plain_language_continuous(warned)[-1].endswith("Pareto k -inf — unreliable: one; two")


def test_the_json_a_user_reads():
    s = summary(quantiles=(0.25, 0.5))
    out = to_json_continuous(s)
    cs = out["continuous_strengths"]
    assert cs["lattice"] == list(LATTICE) and cs["same_tolerance"] == 0.1
    assert set(cs["agents"]) == {"orange", "purple"}
    assert cs["agents"]["purple"] == {"mean": s.strength_mean[1], "sd": s.strength_sd[1],
                                      "quantiles": {"0.25": s.strength_quantiles[1, 0],
                                                    "0.5": s.strength_quantiles[1, 1]}}
    assert cs["difference_quantiles"] == {"0.25": s.difference_quantiles[0], "0.5": s.difference_quantiles[1]}
    assert out["diagnostics"] == {"method": "is (prior)", "n_particles": 5, "ess": 3.5, "ess_fraction": 0.7,
                                  "pareto_k": None, "warnings": []}
    finite = to_json_continuous(summary(p=particles(pareto_k=0.42, warnings=("w",))))
    assert finite["diagnostics"]["pareto_k"] == 0.42 and finite["diagnostics"]["warnings"] == ["w"]


def test_a_continuous_run_is_summarised_with_its_model_files_settings():
    timeline = np.stack([CONDITIONAL])
    run = SimpleNamespace(particles=particles(), timeline_posterior=timeline, lattice=LATTICE, times=np.array([2.0]),
                          prepared=SimpleNamespace(model=SimpleNamespace(alphas=ALPHAS), goal_labels=LABELS,
                                                   agent_names=("x", "y")))
    s = summarise_continuous(run, same_tolerance=0.5, quantiles=(0.5,))
    assert s.agent_names == ("x", "y") and s.same_tolerance == 0.5 and s.quantile_levels == (0.5,)
    np.testing.assert_allclose(s.strength_comparison_probs, [0.0, 0.7, 0.3], rtol=1e-12)
    np.testing.assert_array_equal(s.timeline_times, [2.0])
    np.testing.assert_allclose(s.relationship_probs, summary().relationship_probs, rtol=1e-12)
    default = summarise_continuous(run)
    assert default.same_tolerance == 0.1 and default.quantile_levels == (0.05, 0.25, 0.5, 0.75, 0.95)
