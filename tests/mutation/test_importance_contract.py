"""Importance sampling's contract beyond the toy's closed form: models that read their likelihood's attributes,
the adaptive proposal's options (pilot, widen, defensive) and their refusals, double precision whatever the
inputs' precision, draws outside the prior's support, whose warnings reach the user and from where, the fitted
Gaussian's moments (dropped draws, two dimensions, the defensive mixture), and the Pareto k at its tolerances."""

import math
import os
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import numpyro
import numpyro.distributions as dist
import pytest
from arviz_stats.base import array_stats
from numpyro.distributions.transforms import ExpTransform
from scipy.special import logsumexp
from scipy.stats import multivariate_normal, norm

from flatland_ppl.inference.importance import (
    ImportanceSamplingWarning,
    Proposal,
    continuous_sites,
    effective_sample_size,
    fit_gaussian_proposal,
    gaussian_proposal,
    importance_sample,
    normalised_weights,
    pareto_k,
    sample_prior,
    weigh,
)

PI = np.array([0.3, 0.7])


class Gauss:
    """log N(y_z; log c, s^2), and the prior's scale of log c as an attribute the model reads."""

    def __init__(self, y=(0.8, -0.4), s=0.4, prior_sd=0.5):
        self.y, self.s, self.prior_sd = np.asarray(y, dtype=np.float64), s, prior_sd

    def __call__(self, z, c):
        return -0.5 * ((jnp.asarray(self.y)[z] - jnp.log(c)) / self.s) ** 2 - math.log(self.s * math.sqrt(2 * math.pi))


def reads_its_likelihood(likelihood):
    """The prior itself comes from the likelihood object (as the project's models read agent names, grids...)."""
    z = numpyro.sample("z", dist.Categorical(probs=jnp.asarray(PI)), infer={"enumerate": "parallel"})
    c = numpyro.sample("c", dist.LogNormal(0.0, likelihood.prior_sd))
    numpyro.factor("obs", likelihood(z, c))


def exact(lik: Gauss):
    """log p(x) and p(z | x) of reads_its_likelihood in closed form."""
    log_px_z = norm.logpdf(lik.y, 0.0, math.sqrt(lik.prior_sd ** 2 + lik.s ** 2))
    log_ev = logsumexp(np.log(PI) + log_px_z)
    return log_ev, np.exp(np.log(PI) + log_px_z - log_ev)


def test_a_model_reading_its_likelihood_is_sampled_with_that_likelihood_everywhere():
    """Every prior run (sites, bijectors, prior draws, the pilot) sees the real likelihood's attributes; a prior
    scale of 0.25 read from it gives the closed-form answer of that prior, with the pilot as large as the run."""
    lik = Gauss(prior_sd=0.25)
    assert continuous_sites(reads_its_likelihood, lik) == ["c"]
    draws = sample_prior(jax.random.PRNGKey(0), reads_its_likelihood, lik, ["c"], 4000)
    assert np.log(draws[:, 0]).std() == pytest.approx(0.25, rel=0.05)
    log_ev, post = exact(lik)
    for proposal in ("prior", "adaptive"):
        res = importance_sample(jax.random.PRNGKey(1), reads_its_likelihood, lik, n_particles=2000, proposal=proposal)
        assert res.n_particles == 2000
        assert res.log_evidence == pytest.approx(log_ev, abs=0.03)
        np.testing.assert_allclose(res.posterior, post, atol=0.02)


def test_the_default_run_has_a_thousand_particles():
    assert importance_sample(jax.random.PRNGKey(0), reads_its_likelihood, Gauss()).n_particles == 1000


def test_the_pilots_weights_are_not_reported_only_the_final_ones():
    """A tight likelihood: the prior's weights are degenerate (it warns), the adaptive run's are not, and the
    adaptive run says nothing about its pilot."""
    tight = Gauss(y=(0.3, 0.3), s=0.03)
    with pytest.warns(ImportanceSamplingWarning, match="effective sample size"):
        importance_sample(jax.random.PRNGKey(2), reads_its_likelihood, tight, proposal="prior")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = importance_sample(jax.random.PRNGKey(2), reads_its_likelihood, tight, proposal="adaptive")
    assert res.warnings == () and res.ess_fraction > 0.5


def test_widen_spreads_the_fitted_proposal():
    narrow = importance_sample(jax.random.PRNGKey(2), reads_its_likelihood, Gauss(), proposal="adaptive", widen=1.5)
    wide = importance_sample(jax.random.PRNGKey(2), reads_its_likelihood, Gauss(), proposal="adaptive", widen=10.0)
    assert narrow.ess_fraction > 0.75 and wide.ess_fraction < 0.4
    assert np.log(wide.values[:, 0]).std() > 3 * np.log(narrow.values[:, 0]).std()


@pytest.mark.parametrize("defensive", [0.5, 0.1])
def test_the_defensive_share_bounds_the_proposal_below_by_the_prior(defensive):
    """q = (1 - d) N + d p >= d p everywhere, with equality where the fitted Gaussian vanishes (the prior's tails,
    which a posterior 8 times narrower than the prior leaves to the prior's draws)."""
    sharp = Gauss(y=(0.3, 0.3), s=0.06)
    res = importance_sample(jax.random.PRNGKey(3), reads_its_likelihood, sharp, proposal="adaptive",
                            defensive=defensive)
    gap = res.log_proposal - res.log_prior
    assert gap.min() >= math.log(defensive) - 1e-9
    assert gap.min() == pytest.approx(math.log(defensive), abs=0.01)
    undefended = importance_sample(jax.random.PRNGKey(3), reads_its_likelihood, sharp, proposal="adaptive",
                                   defensive=0.0)
    assert (undefended.log_proposal - undefended.log_prior).min() < math.log(0.1) - 1.0


def test_the_proposal_options_are_refused_outside_their_ranges():
    for defensive in (-0.1, 1.0, 1.5):
        with pytest.raises(ValueError, match=r"^the defensive weight must be in \[0, 1\) \(the prior's share of the "
                                             rf"proposal\), got {defensive}$"):
            importance_sample(jax.random.PRNGKey(0), reads_its_likelihood, Gauss(), proposal="adaptive",
                              defensive=defensive)
    for widen in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match=rf"^widen must be positive \(it scales the fitted proposal's spread\), "
                                             rf"got {widen}$"):
            importance_sample(jax.random.PRNGKey(0), reads_its_likelihood, Gauss(), proposal="adaptive", widen=widen)
    assert importance_sample(jax.random.PRNGKey(0), reads_its_likelihood, Gauss(), n_particles=20, proposal="adaptive",
                             defensive=0.0, widen=0.5).n_particles == 20


def test_single_precision_inputs_are_computed_in_double_precision():
    lw32 = np.random.default_rng(0).standard_t(2, size=500).astype(np.float32)
    lw64 = lw32.astype(np.float64)  # the same numbers, exactly
    assert effective_sample_size(lw32) == pytest.approx(effective_sample_size(lw64), rel=1e-13)
    np.testing.assert_allclose(normalised_weights(lw32), normalised_weights(lw64), rtol=1e-13)
    assert normalised_weights(lw32).dtype == np.float64
    assert pareto_k(lw32) == pytest.approx(pareto_k(lw64), rel=1e-13)
    mean, cov = np.array([0.5, -1.0], dtype=np.float32), np.array([[0.3, 0.1], [0.1, 0.2]], dtype=np.float32)
    c = np.array([[1.2, 0.4], [0.3, 2.0]])
    q32 = gaussian_proposal(mean, cov, [ExpTransform()] * 2)
    q64 = gaussian_proposal(mean.astype(np.float64), cov.astype(np.float64), [ExpTransform()] * 2)
    np.testing.assert_allclose(q32.log_density(c, np.zeros(2)), q64.log_density(c, np.zeros(2)), rtol=1e-13)
    # a proposal of single-precision draws and densities: the result holds them in double precision
    single = Proposal("single", lambda key, n: np.linspace(0.5, 2.0, n, dtype=np.float32)[:, None],
                      lambda v, lp: np.asarray(lp, dtype=np.float32))
    res = weigh(reads_its_likelihood, Gauss(), ["c"], single.sample(None, 64), single)
    assert res.values.dtype == np.float64 and res.log_proposal.dtype == np.float64
    as_double = Proposal("double", lambda key, n: single.sample(key, n).astype(np.float64),
                         lambda v, lp: np.asarray(lp, dtype=np.float32).astype(np.float64))
    ref = weigh(reads_its_likelihood, Gauss(), ["c"], as_double.sample(None, 64), as_double)
    np.testing.assert_allclose(res.log_weights, ref.log_weights, rtol=1e-13)
    with jax.enable_x64(False):  # prior draws come back in double precision even when JAX computes in single
        draws = sample_prior(jax.random.PRNGKey(0), reads_its_likelihood, Gauss(), ["c"], 8)
    assert draws.dtype == np.float64


def test_draws_outside_the_priors_support_get_zero_weight_silently():
    """Negative strengths under a log-normal prior: weight exactly 0, no numpyro warning, the rest weighted as
    the closed form says."""
    values = np.array([[-1.0], [0.5], [-0.2], [1.5]])
    fixed = Proposal("fixed", lambda key, n: values[:n], lambda v, lp: np.zeros(len(v)))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = weigh(reads_its_likelihood, Gauss(), ["c"], values, fixed)
    assert res.log_weights[0] == -np.inf and res.log_weights[2] == -np.inf
    lik = Gauss()
    by_hand = [logsumexp(np.log(PI) + norm.logpdf(lik.y, math.log(c), lik.s)) + norm.logpdf(math.log(c), 0, 0.5)
               - math.log(c) for c in (0.5, 1.5)]
    np.testing.assert_allclose(res.log_weights[[1, 3]], by_hand, rtol=1e-10)
    np.testing.assert_allclose(res.weights, [0.0, *np.exp(by_hand - logsumexp(by_hand))[:1], 0.0,
                                             np.exp(by_hand - logsumexp(by_hand))[1]], rtol=1e-10)


def test_the_models_own_warnings_still_reach_the_user():
    def chatty(likelihood):
        warnings.warn("a note from the model", UserWarning)
        reads_its_likelihood(likelihood)

    values = np.array([[0.5], [1.5]])
    with pytest.warns(UserWarning, match="^a note from the model$"):
        weigh(chatty, Gauss(), ["c"], values, Proposal("fixed", None, lambda v, lp: lp))


def test_a_weight_warning_points_at_the_line_that_called_importance_sample():
    with pytest.warns(ImportanceSamplingWarning) as record:
        res = importance_sample(jax.random.PRNGKey(2), reads_its_likelihood, Gauss(y=(0.3, 0.3), s=0.03))
    if "MUTANT_UNDER_TEST" not in os.environ:  # mutmut's trampoline adds a frame between the two
        assert record[0].filename == __file__
    assert res.pareto_k == pareto_k(res.log_weights) and np.isfinite(res.pareto_k)


def test_fitting_drops_draws_outside_the_support_and_renormalises():
    values = np.array([[1.0], [math.e], [math.e ** 2], [-1.0]])  # log(-1) is not a number: the draw is dropped
    q = fit_gaussian_proposal(values, np.log([0.2, 0.5, 0.2, 0.1]), [ExpTransform()])
    w = np.array([0.2, 0.5, 0.2]) / 0.9
    mean = w @ [0.0, 1.0, 2.0]
    sd = 1.5 * math.sqrt(w @ (np.array([0.0, 1.0, 2.0]) - mean) ** 2 + 1e-6)  # widen 1.5 unless told otherwise
    c = np.array([[0.5], [2.0], [9.0]])
    np.testing.assert_allclose(q.log_density(c, np.zeros(3)), norm.logpdf(np.log(c[:, 0]), mean, sd)
                               - np.log(c[:, 0]), rtol=1e-9)


def test_fitting_in_two_dimensions_and_mixing_with_the_prior():
    rng = np.random.default_rng(4)
    z = rng.normal(size=(6, 2)) @ np.array([[1.0, 0.4], [0.0, 0.7]])
    w = rng.dirichlet(np.ones(6))
    mean = w @ z
    cov = (w[:, None] * (z - mean)).T @ (z - mean)
    spread = 2.0 ** 2 * (cov + 1e-6 * np.eye(2))
    c = np.exp(rng.normal(size=(4, 2)))
    gauss = multivariate_normal(mean, spread).logpdf(np.log(c)) - np.log(c).sum(axis=1)
    q = fit_gaussian_proposal(np.exp(z), np.log(w), [ExpTransform()] * 2, widen=2.0)
    np.testing.assert_allclose(q.log_density(c, np.zeros(4)), gauss, rtol=1e-9)
    fixed = Proposal("fixed", lambda key, n: np.full((n, 2), 7.0), lambda v, lp: lp)
    log_prior = rng.normal(size=4)
    for kwargs, d in (({}, 0.1), ({"defensive": 0.3}, 0.3)):  # 0.1 of the prior unless told otherwise
        mixed = fit_gaussian_proposal(np.exp(z), np.log(w), [ExpTransform()] * 2, widen=2.0, prior=fixed, **kwargs)
        np.testing.assert_allclose(mixed.log_density(c, log_prior),
                                   np.logaddexp(np.log1p(-d) + gauss, np.log(d) + log_prior), rtol=1e-9)
        assert (mixed.sample(jax.random.PRNGKey(0), 10)[:round(10 * d)] == 7.0).all()
    default = gaussian_proposal(mean, spread, [ExpTransform()] * 2, prior=fixed)
    np.testing.assert_allclose(default.log_density(c, log_prior),
                               np.logaddexp(np.log1p(-0.1) + gauss, np.log(0.1) + log_prior), rtol=1e-9)


def test_a_draw_outside_the_support_does_not_void_the_others():
    q = gaussian_proposal([0.0], [[1.0]], [ExpTransform()])
    out = q.log_density(np.array([[1.0], [-1.0], [2.0]]), np.zeros(3))
    assert out[1] == -np.inf
    np.testing.assert_allclose(out[[0, 2]], norm.logpdf(np.log([1.0, 2.0])) - np.log([1.0, 2.0]), rtol=1e-12)


def test_pareto_k_at_its_tolerances():
    rng = np.random.default_rng(5)
    x = rng.normal(size=50)
    for spread in (1e-12, 1.5e-12):  # spreads at and just above the rounding tolerance still get a k
        lw = (x - x.min()) / np.ptp(x) * spread
        assert np.ptp(lw) == spread and np.isfinite(pareto_k(lw))
    assert pareto_k(1e3 + rng.normal(scale=1e-10, size=50)) == -np.inf  # equal to 1e-12 of their size
    assert pareto_k(np.r_[np.zeros(49), 1e-9]) == -np.inf  # a tail of equal weights: the fit's NaN is no k
    ordinary = rng.normal(scale=0.1, size=2000)
    assert -np.inf < pareto_k(ordinary) < 0.5
    # independent draws: ArviZ's PSIS with a relative efficiency of 1 (not corrected for autocorrelation)
    heavy = rng.standard_t(2, size=500)
    assert pareto_k(heavy) == float(array_stats.psislw(-heavy, r_eff=1.0)[1])
    assert pareto_k(heavy) != float(array_stats.psislw(-heavy, r_eff=2.0)[1])  # a shorter tail: another k
