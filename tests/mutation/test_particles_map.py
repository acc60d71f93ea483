"""The particle summary's MAP hypothesis when each agent's goal index differs from its alpha index (the words a user
reads name the goal, not the alpha's position), and the strength comparison at the tolerance from below."""

import numpy as np

from flatland_ppl.gspi.continuous import WeightedParticles
from flatland_ppl.results.particles import summarise_particles

ALPHAS = (-1.0, 0.0, 1.0)
LABELS = (("self → red", "ball → red", "help", "hinder"), ("self → blue", "ball → blue", "help", "hinder"))
LATTICE = (15.0, 30.0, 60.0)


def discrete(cells: dict) -> np.ndarray:
    """A (G, K, G, K) distribution with the given mass at (g_i, k_i, g_j, k_j) cells."""
    out = np.zeros((2, 3, 2, 3))
    for cell, p in cells.items():
        out[cell] = p
    return out


def particles(**kw) -> WeightedParticles:
    with np.errstate(divide="ignore"):
        log_joint = np.log(np.stack([discrete({(0, 1, 1, 1): 1.0})] * 5))
    defaults = dict(agent_names=("orange", "purple"), strength_range=(15.0, 60.0), strengths=np.full((5, 2), 20.0),
                    log_weights=np.zeros(5), log_joint=log_joint, log_proposal=np.zeros(5), log_evidence=0.0,
                    ess=5.0, pareto_k=float("-inf"), warnings=(), method="is (prior)")
    defaults.update(kw)
    return WeightedParticles(**defaults)


def summarise(p):
    return summarise_particles(p, np.zeros((0, 2, 3, 2, 3)), lattice=LATTICE, alphas=ALPHAS, goal_labels=LABELS,
                               times=np.array([]))


def test_two_neutral_agents_are_named_by_their_goal_indices():
    # MAP: agent 0 walks to red (goal 0, alpha index 1 = neutral), agent 1 walks to blue (goal 0, alpha index 1)
    cell = discrete({(0, 1, 0, 1): 0.7, (1, 0, 1, 2): 0.3})
    with np.errstate(divide="ignore"):
        log_joint = np.log(np.stack([cell] * 5))
    s = summarise(particles(log_joint=log_joint))
    assert s.map_hypothesis["goal_labels"] == ["self → red", "self → blue"]
    assert s.map_hypothesis["personal_goals"] == ["self → red", "self → blue"]
    assert s.map_hypothesis["alphas"] == [0.0, 0.0]


def test_a_difference_of_exactly_minus_the_tolerance_is_weaker():
    # f_0 - f_1 = 19 - 21 = -2 = -(10 % of the mean 20): not "same", weaker; 21 - 19 = +2: stronger
    forces = np.array([[19.0, 21.0], [21.0, 19.0], [20.0, 20.0], [20.0, 20.0], [20.0, 20.0]])
    s = summarise(particles(strengths=forces, log_weights=np.log([0.5, 0.2, 0.1, 0.1, 0.1])))
    np.testing.assert_allclose(s.strength_comparison_probs, [0.2, 0.3, 0.5], rtol=1e-12)
