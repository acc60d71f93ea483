"""Exact enumeration against brute force (a loop over every hypothesis with ``log_density``), on a plain NumPyro
model that knows nothing of Flatland, and its one-line errors."""

import jax.numpy as jnp
import numpy as np
import numpyro
import numpyro.distributions as dist
import pytest
from numpyro import handlers

from flatland_ppl.inference import EnumerationError, brute_force, enumerate_given, enumerate_model
from flatland_ppl.inference.enumerate import enumerate_over, latent_sites

E = {"enumerate": "parallel"}


def chain(scores):
    """A three-site model with a conditional prior and a factor over all sites."""
    a = numpyro.sample("a", dist.Categorical(probs=jnp.array([0.2, 0.5, 0.3])), infer=E)
    b = numpyro.sample("b", dist.Categorical(probs=jnp.array([[0.9, 0.1], [0.4, 0.6], [0.5, 0.5]])[a]), infer=E)
    c = numpyro.sample("c", dist.Bernoulli(0.3), infer=E)
    numpyro.factor("data", scores[a, b, c.astype(jnp.int32)])


def test_enumeration_matches_brute_force():
    scores = jnp.asarray(np.random.default_rng(0).normal(size=(3, 2, 2)))
    exact, brute = enumerate_model(chain, scores), brute_force(chain, scores)
    assert exact.sites == brute.sites == ("a", "b", "c")
    np.testing.assert_allclose(exact.log_joint, brute.log_joint, rtol=1e-12, atol=1e-12)
    assert exact.log_evidence == pytest.approx(brute.log_evidence, rel=1e-12)
    assert exact.posterior.sum() == pytest.approx(1.0)
    # by hand: p(a, b, c, x) = p(a) p(b | a) p(c) exp(score)
    pa, pb, pc = np.array([0.2, 0.5, 0.3]), np.array([[0.9, 0.1], [0.4, 0.6], [0.5, 0.5]]), np.array([0.7, 0.3])
    hand = np.log(pa[:, None, None] * pb[:, :, None] * pc[None, None, :]) + np.asarray(scores)
    np.testing.assert_allclose(exact.log_joint, hand, rtol=1e-12)
    np.testing.assert_allclose(exact.marginal("a"), np.exp(hand).sum(axis=(1, 2)) / np.exp(hand).sum(), rtol=1e-12)


def test_enumeration_over_known_sites_is_the_same_and_refuses_a_site_it_was_not_given():
    scores = jnp.asarray(np.random.default_rng(1).normal(size=(3, 2, 2)))
    exact = enumerate_model(chain, scores)
    known = enumerate_over(chain, zip(exact.sites, exact.supports), scores)  # an iterator is taken too
    assert known.sites == exact.sites
    assert [name for name, _ in exact.site_supports()] == list(exact.sites)
    np.testing.assert_array_equal(enumerate_over(chain, exact.site_supports(), scores).log_joint, exact.log_joint)
    np.testing.assert_array_equal(known.log_joint, exact.log_joint)
    with pytest.raises(EnumerationError, match="latent site 'c' is not one of the enumerated sites"):
        enumerate_over(chain, latent_sites(chain, scores)[:2], scores)


def test_the_latent_sites_trace_reads_the_supports_without_drawing():
    seen = []

    def model():
        a = numpyro.sample("a", dist.Categorical(probs=jnp.array([0.2, 0.8])), infer=E)
        seen.append(int(a))
        numpyro.sample("d", dist.DiscreteUniform(3, 5), infer=E)

    assert [(n, list(s)) for n, s in latent_sites(model)] == [("a", [0, 1]), ("d", [3, 4, 5])]
    assert seen == [0]  # the first value of the support, not a draw


def test_the_latent_sites_trace_reads_a_support_a_handler_inside_the_model_set_a_value_for():
    def model():
        inner = handlers.substitute(lambda: numpyro.sample("a", dist.Categorical(probs=jnp.array([0.5, 0.5])),
                                                           infer=E), data={"a": 1})
        inner()

    assert [(n, list(s)) for n, s in latent_sites(model)] == [("a", [0, 1])]


def test_given_continuous_sites_share_one_particle_axis():
    def model(_):
        f = numpyro.sample("f", dist.Normal(0.0, 1.0))
        z = numpyro.sample("z", dist.Categorical(probs=jnp.array([0.25, 0.75])), infer=E)
        numpyro.factor("data", -((f - z) ** 2))

    values = np.array([-1.0, 0.0, 2.0])
    cond = enumerate_given(model, {"f": values}, None)
    assert cond.log_joint.shape == (3, 2)
    normal = -0.5 * values ** 2 - 0.5 * np.log(2 * np.pi)
    hand = normal[:, None] + np.log([0.25, 0.75])[None, :] - (values[:, None] - np.arange(2)[None, :]) ** 2
    np.testing.assert_allclose(cond.log_joint, hand, rtol=1e-12)
    np.testing.assert_allclose(cond.log_given, normal, rtol=1e-12)


@pytest.mark.parametrize("body, message", [
    (lambda: numpyro.sample("x", dist.Normal(0.0, 1.0), infer=E), "is not discrete"),
    (lambda: numpyro.sample("x", dist.Categorical(probs=jnp.ones(3) / 3)), "not marked for enumeration"),
    (lambda: numpyro.sample("x", dist.Categorical(probs=jnp.ones((2, 3)) / 3), infer=E), "batch shape"),
    (lambda: numpyro.factor("only", 0.0), "no latent sample sites"),
])
def test_models_that_cannot_be_enumerated_are_refused(body, message):
    with pytest.raises(EnumerationError, match=message):
        enumerate_model(lambda: body())


def test_a_model_ruling_out_everything_is_refused():
    def model():
        numpyro.sample("x", dist.Categorical(probs=jnp.ones(2) / 2), infer=E)
        numpyro.factor("never", -jnp.inf)

    with pytest.raises(EnumerationError, match="zero probability"):
        enumerate_model(model)


def test_brute_force_gives_the_whole_answer_and_passes_keyword_arguments():
    def model(*, scores):
        a = numpyro.sample("a", dist.Categorical(probs=jnp.array([0.25, 0.75])), infer=E)
        numpyro.factor("data", scores[a])

    scores = jnp.array([0.0, np.log(3.0)])  # p(a, x): 1/4 and 9/4, p(x) = 5/2
    exact, brute = enumerate_model(model, scores=scores), brute_force(model, scores=scores)
    for r in (exact, brute):
        assert r.sites == ("a",)
        np.testing.assert_array_equal(r.supports[0], [0, 1])
        np.testing.assert_allclose(r.posterior, [0.1, 0.9], rtol=1e-12)
        assert r.log_evidence == pytest.approx(np.log(2.5), rel=1e-12)


def test_enumerate_given_names_the_enumerated_sites_and_their_supports():
    def model():
        numpyro.sample("f", dist.Normal(0.0, 1.0))
        numpyro.sample("z", dist.Categorical(probs=jnp.ones(3) / 3), infer=E)

    cond = enumerate_given(model, {"f": np.zeros(2)})
    assert cond.sites == ("z",)
    np.testing.assert_array_equal(cond.supports[0], [0, 1, 2])


@pytest.mark.parametrize("make", [
    lambda: dist.Categorical(probs=jnp.array([[0.2, 0.0, 0.8], [0.5, 0.25, 0.25]])[:, None, :]),  # a prob of 0
    lambda: dist.Categorical(logits=jnp.array([3.0, -1.0, 0.5])),  # unnormalised logits
    lambda: dist.Bernoulli(probs=jnp.array([0.3, 0.9])),  # through NumPyro
    lambda: dist.DiscreteUniform(2, 5),
])
def test_support_log_prob_is_numpyros_log_prob_on_the_support(make):
    """The numpy log density of the enumerated sites equals NumPyro's at every value of the support, placed
    on its own axis and broadcast against the distribution's batch shape as ``_joint`` places it."""
    from flatland_ppl.inference.enumerate import support_log_prob

    fn = make()
    support = np.asarray(fn.enumerate_support(expand=False)).reshape(-1)
    value = support.reshape((-1,) + (1,) * (len(fn.batch_shape) + 1))
    got = support_log_prob(fn, jnp.asarray(value))
    want = np.asarray(fn.log_prob(jnp.asarray(value)))
    assert got.shape == want.shape
    np.testing.assert_array_equal(np.isneginf(got), np.isneginf(want))
    np.testing.assert_allclose(got[np.isfinite(want)], want[np.isfinite(want)], rtol=1e-14, atol=1e-14)
