"""The GSPI contraction (Eqs. 3 and 5) against explicit sums over actions, written out by the definition."""

import numpy as np
import pytest

from flatland_ppl.gspi.contraction import agent_action_probs, log_likelihood_grid
from flatland_ppl.gspi.model_file import load_model_file
from flatland_ppl.inference import enumerate_model
from flatland_ppl.settings import Observer

G = 10
TAU_A, LAPSE, BETA = 0.1, 0.05, 20.0


def _softmax2(u, tau):
    z = np.array(u) / tau
    z = np.exp(z - z.max())
    return z / z.sum()


def pi_a(tables, agent, t, f, o):
    q = tables.action_values[agent, t, f, o] / TAU_A
    e = np.exp(q - q.max())
    return (1 - LAPSE) * e / e.sum() + LAPSE / 12


def explicit_action_probs(t, agent, f, g_self, alpha, g_other, tables, *, w_social, tau):
    """A_i^t(a) by the definition (Eq. 3), with plain Python."""
    own_o = tables.own_objective[agent][g_self]
    if alpha == 0:
        return pi_a(tables, agent, t, f, own_o)
    soc_o = (tables.help_objective if alpha > 0 else tables.hinder_objective)[agent][g_other]
    if w_social == 0:
        return pi_a(tables, agent, t, f, soc_o)
    u = [w_social * tables.delta_own[agent, t, f, o, g_self] + alpha * tables.delta_other[agent, t, f, o, g_other]
         for o in (own_o, soc_o)]
    p = _softmax2(u, tau)
    return p[0] * pi_a(tables, agent, t, f, own_o) + p[1] * pi_a(tables, agent, t, f, soc_o)


@pytest.mark.parametrize("w_social", [0.0, 0.7])
def test_contraction_matches_explicit_sum_over_actions(w_social, synthetic_tables):
    rng = np.random.default_rng(0)
    tables = synthetic_tables(rng)
    alphas = (-1.0, 0.0, 1.0)
    observer = Observer(own_weight_when_social=w_social, objective_temperature=0.3, action_temperature=TAU_A,
                        lapse=LAPSE, beta=BETA)
    grid = np.asarray(log_likelihood_grid(tables._asdict(), alphas, observer))
    assert grid.shape == (G, 2, 3, G, 2, 3)
    for _ in range(25):
        gi, fi, ki, gj, fj, kj = (int(rng.integers(n)) for n in grid.shape)
        total = 0.0
        for t in range(3):
            a_i = explicit_action_probs(t, 0, fi, gi, alphas[ki], gj, tables, w_social=w_social, tau=0.3)
            a_j = explicit_action_probs(t, 1, fj, gj, alphas[kj], gi, tables, w_social=w_social, tau=0.3)
            kern = np.exp(-BETA * tables.distance[t, :, :, fi, fj])
            total += np.log(sum(kern[a, b] * a_i[a] * a_j[b] for a in range(12) for b in range(12)))
        assert grid[gi, fi, ki, gj, fj, kj] == pytest.approx(total, rel=1e-10, abs=1e-10)


def test_action_probabilities_are_distributions(synthetic_tables):
    tables = synthetic_tables(np.random.default_rng(1))
    observer = Observer(own_weight_when_social=0.5, objective_temperature=0.1, action_temperature=0.05, lapse=0.05)
    a = np.asarray(agent_action_probs(tables._asdict(), 0, np.array([-1.0, 0.0, 1.0]), observer))
    assert a.shape == (3, 2, G, 3, G, 12)
    np.testing.assert_allclose(a.sum(-1), 1.0, rtol=1e-12)


@pytest.mark.parametrize("name, alpha_prior", [("gspi.py", [1 / 3] * 3), ("gspi_friendly.py", [0.2, 0.3, 0.5])])
def test_flat_likelihood_returns_the_prior(name, alpha_prior, synthetic_tables, likelihood_on):
    mf = load_model_file(f"models/{name}")
    tables = synthetic_tables(np.random.default_rng(3), F=len(mf.strengths))
    tables = tables._replace(distance=np.zeros_like(tables.distance),
                             action_values=np.zeros_like(tables.action_values))
    exact = enumerate_model(mf.model, likelihood_on(tables, mf))
    for site in exact.sites:
        if site.startswith("alpha"):
            np.testing.assert_allclose(exact.marginal(site), alpha_prior, atol=1e-12)
    if name == "gspi_friendly.py":
        joint = exact.posterior.sum(axis=(0, 2, 3, 5))  # strengths of the two agents
        assert np.trace(joint) == pytest.approx(0.6 + 0.4 / 3 * 3 * (1 / 3), rel=1e-9)


def test_the_observer_changes_only_the_contraction(synthetic_tables):
    """With uniform policies log L = log mean_ab exp(-beta d_ab), a log-sum-exp of lines in beta: convex, and by
    hand at one cell."""
    tables = synthetic_tables(np.random.default_rng(4))._asdict()
    tables["action_values"] = np.zeros_like(tables["action_values"])  # uniform policies
    alphas = (0.0,)
    lo, hi = (np.asarray(log_likelihood_grid(tables, alphas, Observer(beta=b))) for b in (10.0, 20.0))
    mid = np.asarray(log_likelihood_grid(tables, alphas, Observer(beta=15.0)))
    assert not np.allclose(lo, hi)
    assert np.all(mid <= (lo + hi) / 2 + 1e-9)
    d = tables["distance"][:, :, :, 0, 1]  # (T, 12, 12) at f_i = 0, f_j = 1
    hand = sum(np.log(np.mean(np.exp(-15.0 * d[t]))) for t in range(d.shape[0]))
    assert mid[3, 0, 0, 5, 1, 0] == pytest.approx(hand, rel=1e-12)
