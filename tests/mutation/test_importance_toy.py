"""Rao–Blackwellised importance sampling on a toy model with a closed-form answer: a discrete z (enumerated) and
a continuous c = exp(u), u ~ N(0, s0^2), observed through y_z ~ N(u, s^2). Then p(x | z) = N(y_z; 0, s0^2 + s^2),
p(z | x) ∝ pi_z p(x | z) and E[u | z, x] = y_z s0^2 / (s0^2 + s^2): the evidence, the posterior of z and the
weighted mean of log c are known exactly. Also the proposals' densities by hand, the weights' diagnostics on
known weights, the warnings' thresholds and texts, and every refusal."""

import math
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import numpyro
import numpyro.distributions as dist
import pytest
from numpyro.distributions.transforms import ExpTransform
from scipy.special import logsumexp
from scipy.stats import norm

from flatland_ppl.inference import EnumerationError
from flatland_ppl.inference.importance import (
    ImportanceSamplingWarning,
    NullLikelihood,
    Proposal,
    conditional_posterior,
    continuous_sites,
    effective_sample_size,
    fit_gaussian_proposal,
    gaussian_proposal,
    importance_sample,
    log_evidence,
    normalised_weights,
    pareto_k,
    weigh,
    weight_warnings,
)

PI = np.array([0.3, 0.7])
Y = np.array([0.8, -0.4])  # the observation as each z reads it
S0, S = 0.5, 0.4


class ToyLikelihood:
    """log N(y_z; log c, S^2); ``label`` is an attribute a model may read through NullLikelihood."""

    label = "toy"

    def __call__(self, z, c):
        y = jnp.asarray(Y)[z]
        return -0.5 * ((y - jnp.log(c)) / S) ** 2 - math.log(S * math.sqrt(2 * math.pi))


def toy(likelihood):
    z = numpyro.sample("z", dist.Categorical(probs=jnp.asarray(PI)), infer={"enumerate": "parallel"})
    c = numpyro.sample("c", dist.LogNormal(0.0, S0))
    numpyro.factor("obs", likelihood(z, c))


def exact():
    log_px_z = norm.logpdf(Y, 0.0, math.sqrt(S0 ** 2 + S ** 2))
    log_ev = logsumexp(np.log(PI) + log_px_z)
    post = np.exp(np.log(PI) + log_px_z - log_ev)
    mean_u = float(post @ (Y * S0 ** 2 / (S0 ** 2 + S ** 2)))
    return log_ev, post, mean_u


@pytest.fixture(scope="module")
def prior_run():
    return importance_sample(jax.random.PRNGKey(0), toy, ToyLikelihood(), n_particles=4000)


def test_prior_proposal_recovers_the_closed_form_answer(prior_run):
    log_ev, post, mean_u = exact()
    res = prior_run
    assert res.continuous_sites == ("c",) and res.sites == ("z",) and res.proposal == "prior"
    np.testing.assert_array_equal(res.supports[0], [0, 1])
    assert res.n_particles == 4000 and res.values.shape == (4000, 1)
    assert res.log_evidence == pytest.approx(log_ev, abs=0.03)
    np.testing.assert_allclose(res.posterior, post, atol=0.02)
    assert res.weights @ np.log(res.values[:, 0]) == pytest.approx(mean_u, abs=0.03)
    # the prior proposal: log q is the prior density of c, and the weights are p(x | c_n)
    np.testing.assert_allclose(res.log_proposal, res.log_prior, rtol=1e-12)
    lognormal = norm.logpdf(np.log(res.values[:, 0]), 0.0, S0) - np.log(res.values[:, 0])
    np.testing.assert_allclose(res.log_prior, lognormal, rtol=1e-9)
    by_hand = logsumexp(np.log(PI)[None] + norm.logpdf(Y[None], np.log(res.values), S), axis=1)
    np.testing.assert_allclose(res.log_weights, by_hand, rtol=1e-9)
    assert res.ess == pytest.approx(np.exp(2 * logsumexp(by_hand) - logsumexp(2 * by_hand)), rel=1e-9)
    assert res.ess_fraction == pytest.approx(res.ess / 4000)
    assert res.log_evidence == pytest.approx(logsumexp(by_hand) - math.log(4000), rel=1e-12)
    assert 0.3 < res.ess_fraction < 1.0 and res.warnings == () and res.pareto_k < 0.7


def test_the_posterior_mixes_each_particles_conditional_posterior(prior_run):
    res = prior_run
    per = res.discrete_posterior
    assert per.shape == (4000, 2)
    c = res.values[:, 0]
    joint = np.log(PI)[None] + norm.logpdf(Y[None], np.log(c)[:, None], S)
    np.testing.assert_allclose(per, np.exp(joint - logsumexp(joint, axis=1, keepdims=True)), rtol=1e-9)
    np.testing.assert_allclose(res.posterior, res.weights @ per, rtol=1e-12)


def test_the_adaptive_proposal_fits_the_posterior():
    log_ev, post, mean_u = exact()
    res = importance_sample(jax.random.PRNGKey(1), toy, ToyLikelihood(), n_particles=2000, proposal="adaptive",
                            pilot=2000)
    assert res.proposal == "adaptive" and res.n_particles == 2000
    assert res.log_evidence == pytest.approx(log_ev, abs=0.02)
    np.testing.assert_allclose(res.posterior, post, atol=0.02)
    assert res.weights @ np.log(res.values[:, 0]) == pytest.approx(mean_u, abs=0.02)
    assert res.ess_fraction > 0.5
    # the defensive mixture: 10 % of the draws come from the prior, the log density mixes both
    assert not np.allclose(res.log_proposal, res.log_prior)
    no_defence = importance_sample(jax.random.PRNGKey(1), toy, ToyLikelihood(), n_particles=400,
                                   proposal="adaptive", defensive=0.0, pilot=2000)
    assert no_defence.log_evidence == pytest.approx(log_ev, abs=0.05)


def test_fitting_a_gaussian_takes_the_weighted_moments_in_log_space_widened():
    values = np.array([[1.0], [math.e], [math.e ** 2], [5.0]])
    log_weights = np.array([np.log(0.2), np.log(0.5), np.log(0.3), -np.inf])  # the last draw has no weight
    q = fit_gaussian_proposal(values, log_weights, [ExpTransform()], widen=2.0)
    mean = 0.2 * 0 + 0.5 * 1 + 0.3 * 2
    var = 0.2 * (0 - mean) ** 2 + 0.5 * (1 - mean) ** 2 + 0.3 * (2 - mean) ** 2
    sd = 2.0 * math.sqrt(var + 1e-6)
    c = np.array([[0.5], [2.0], [9.0]])
    np.testing.assert_allclose(q.log_density(c, np.zeros(3)), norm.logpdf(np.log(c[:, 0]), mean, sd)
                               - np.log(c[:, 0]), rtol=1e-9)
    assert q.name == "adaptive"
    draws = q.sample(jax.random.PRNGKey(0), 20000)
    assert draws.shape == (20000, 1) and (draws > 0).all()
    assert np.log(draws[:, 0]).mean() == pytest.approx(mean, abs=0.05)
    assert np.log(draws[:, 0]).std() == pytest.approx(sd, rel=0.03)


def test_a_gaussian_proposal_in_two_dimensions_and_its_defensive_mixture():
    mean, cov = np.array([0.5, -1.0]), np.array([[0.3, 0.1], [0.1, 0.2]])
    exp = ExpTransform()
    q = gaussian_proposal(mean, cov, [exp, exp], name="g")
    c = np.array([[1.2, 0.4], [0.3, 2.0]])
    z = np.log(c)
    dens = np.array([-0.5 * (v - mean) @ np.linalg.solve(cov, v - mean) for v in z])
    dens += -math.log(2 * math.pi) - 0.5 * math.log(np.linalg.det(cov)) - z.sum(axis=1)
    np.testing.assert_allclose(q.log_density(c, np.zeros(2)), dens, rtol=1e-9)
    assert q.log_density(np.array([[-1.0, 1.0]]), np.zeros(1))[0] == -np.inf  # outside the support
    fixed = Proposal("fixed", lambda key, n: np.full((n, 2), 7.0), lambda v, lp: lp)
    mixed = gaussian_proposal(mean, cov, [exp, exp], prior=fixed, defensive=0.25)
    log_prior = np.array([-1.5, -0.5])
    np.testing.assert_allclose(mixed.log_density(c, log_prior),
                               np.logaddexp(np.log(0.75) + dens, np.log(0.25) + log_prior), rtol=1e-9)
    draws = mixed.sample(jax.random.PRNGKey(3), 10)
    assert draws.shape == (10, 2)
    assert (draws[:2] == 7.0).all() and not (draws[2:] == 7.0).any()  # round(0.25 * 10) = 2 from the prior first
    plain = gaussian_proposal(mean, cov, [exp, exp], defensive=0.25)  # no prior: no mixture
    assert not (plain.sample(jax.random.PRNGKey(3), 10) == 7.0).any()
    np.testing.assert_allclose(plain.log_density(c, log_prior), dens, rtol=1e-9)
    a, b = mixed.sample(jax.random.PRNGKey(3), 10), mixed.sample(jax.random.PRNGKey(4), 10)
    np.testing.assert_array_equal(a, draws)
    assert not np.array_equal(a[2:], b[2:])


def test_the_weights_diagnostics_on_known_weights():
    lw = np.log([0.1, 0.2, 0.3, 0.4]) + 3.0
    np.testing.assert_allclose(normalised_weights(lw), [0.1, 0.2, 0.3, 0.4], rtol=1e-12)
    assert log_evidence(lw) == pytest.approx(3.0 + math.log(1.0 / 4), rel=1e-12)
    assert log_evidence(np.log([2.0, 4.0])) == pytest.approx(math.log(3.0), rel=1e-12)
    assert effective_sample_size(lw) == pytest.approx(1 / 0.3, rel=1e-12)
    joint = np.log(np.array([[[0.1, 0.3], [0.2, 0.4]], [[1.0, 1.0], [1.0, 1.0]]]))
    joint = np.concatenate([joint, np.full((1, 2, 2), -np.inf)])
    out = conditional_posterior(joint)
    np.testing.assert_allclose(out[0], [[0.1, 0.3], [0.2, 0.4]], rtol=1e-12)
    np.testing.assert_allclose(out[1], 0.25, rtol=1e-12)
    np.testing.assert_array_equal(out[2], 0.0)
    assert pareto_k(np.full(50, 2.0)) == -np.inf
    for n in range(2, 6):  # too few draws for a tail to fit (arviz's PSIS needs 5): no k, not an error
        assert pareto_k(np.random.default_rng(n).normal(size=n)) == -np.inf
    assert pareto_k(np.array([-np.inf] * 5)) == -np.inf
    assert pareto_k(np.array([1.0, 1.0 + 1e-14, 1.0])) == -np.inf  # equal within rounding
    rng = np.random.default_rng(1)
    heavy = rng.standard_t(1.5, size=3000)
    assert pareto_k(np.log(np.abs(heavy))) > 0.4
    with_zeros = np.concatenate([rng.normal(scale=0.1, size=2000), np.full(10, -np.inf)])
    assert pareto_k(with_zeros) < 0.5


def test_weight_warnings_at_their_thresholds():
    assert weight_warnings(10.0, 100, 0.7) == ()  # exactly at both thresholds: fine
    ess_note, = weight_warnings(9.99, 100, 0.1)
    assert ess_note == ("effective sample size 10.0 of 100 particles (< 10%): the weights are dominated by a few "
                        "particles")
    k_note, = weight_warnings(50.0, 100, 0.71)
    assert k_note == ("Pareto k = 0.71 > 0.7: the importance weights are heavy-tailed and the estimates unreliable "
                      "(more particles or a better proposal, e.g. --proposal adaptive)")
    assert weight_warnings(5.0, 100, 2.0) == (weight_warnings(50.0, 100, 2.0)[0], weight_warnings(5.0, 100, 0.0)[0])


def test_weighing_warns_in_the_proposals_name_unless_told_not_to():
    narrow = gaussian_proposal([3.0], [[0.01]], [ExpTransform()], name="narrow")
    values = narrow.sample(jax.random.PRNGKey(0), 200)
    with pytest.warns(ImportanceSamplingWarning) as record:
        res = weigh(toy, ToyLikelihood(), ["c"], values, narrow)
    assert [str(w.message) for w in record] == [f"importance sampling (narrow proposal): {n}" for n in res.warnings]
    assert any(w.startswith("effective sample size") for w in res.warnings)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        quiet = weigh(toy, ToyLikelihood(), ["c"], values, narrow, warn=False)
    assert quiet.warnings == res.warnings


def test_the_null_likelihood_keeps_the_attributes_and_returns_zeros():
    null = NullLikelihood(ToyLikelihood())
    assert null.label == "toy"
    out = null(jnp.zeros((3, 1)), jnp.ones((1, 4)), scale=jnp.ones(4))
    assert out.shape == (3, 4) and not np.asarray(out).any()
    assert null().shape == ()


def test_the_continuous_sites_are_the_unobserved_ones_without_enumerable_support():
    def model(likelihood):
        a = numpyro.sample("a", dist.Normal(0.0, 1.0))
        numpyro.sample("k", dist.Bernoulli(0.5), infer={"enumerate": "parallel"})
        numpyro.sample("b", dist.HalfNormal(1.0))
        numpyro.sample("x", dist.Normal(a, 1.0), obs=0.3)

    assert continuous_sites(model, ToyLikelihood()) == ["a", "b"]


def test_importance_samplings_refusals():
    with pytest.raises(ValueError, match=r"^importance sampling needs at least 2 particles$"):
        importance_sample(jax.random.PRNGKey(0), toy, ToyLikelihood(), n_particles=1)
    assert importance_sample(jax.random.PRNGKey(0), toy, ToyLikelihood(), n_particles=2).n_particles == 2

    def discrete_only(likelihood):
        numpyro.sample("z", dist.Categorical(probs=jnp.asarray(PI)), infer={"enumerate": "parallel"})

    with pytest.raises(EnumerationError, match=r"^the model has no continuous latent sites to importance-sample "
                                               r"\(use exact enumeration\)$"):
        importance_sample(jax.random.PRNGKey(0), discrete_only, ToyLikelihood())
    with pytest.raises(ValueError, match=r"^unknown proposal 'gaussian': use 'prior', 'adaptive' or a Proposal$"):
        importance_sample(jax.random.PRNGKey(0), toy, ToyLikelihood(), proposal="gaussian")

    def impossible(likelihood):
        numpyro.sample("c", dist.LogNormal(0.0, 1.0))
        numpyro.factor("never", -jnp.inf)

    with pytest.raises(EnumerationError, match=r"^every particle has zero weight: the likelihood or prior is 0 at "
                                               r"every draw$"):
        importance_sample(jax.random.PRNGKey(0), impossible, ToyLikelihood(), n_particles=8)


def test_a_given_proposal_is_used_as_it_is():
    fixed = Proposal("mine", lambda key, n: np.full((n, 1), 1.5), lambda v, lp: lp)
    res = importance_sample(jax.random.PRNGKey(0), toy, ToyLikelihood(), n_particles=5, proposal=fixed)
    assert res.proposal == "mine" and (res.values == 1.5).all()
    assert res.pareto_k == -np.inf and res.ess == pytest.approx(5.0)
