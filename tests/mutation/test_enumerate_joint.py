"""The enumerated joint by hand where a model scales a site, records a deterministic value between its sites, or
gives a log density exact enumeration cannot take; and the refusals of badly given continuous sites."""

import jax.numpy as jnp
import numpy as np
import numpyro
import numpyro.distributions as dist
import pytest
from numpyro import handlers

from flatland_ppl.inference import EnumerationError, enumerate_given, enumerate_model

E = {"enumerate": "parallel"}


def test_a_scaled_site_counts_as_many_times_as_its_scale():
    def model():
        a = numpyro.sample("a", dist.Categorical(probs=jnp.array([0.5, 0.5])), infer=E)
        with handlers.scale(scale=3.0):
            numpyro.factor("data", jnp.log(jnp.array([1.0, 2.0]))[a])

    np.testing.assert_allclose(enumerate_model(model).posterior, [1 / 9, 8 / 9], rtol=1e-12)  # 1 : 2^3


def test_sites_after_a_deterministic_value_still_count():
    def model():
        a = numpyro.sample("a", dist.Categorical(probs=jnp.array([0.5, 0.5])), infer=E)
        numpyro.deterministic("twice", 2 * a)
        numpyro.sample("b", dist.Categorical(probs=jnp.array([0.25, 0.75])), infer=E)
        numpyro.factor("data", jnp.log(jnp.array([1.0, 3.0]))[a])

    result = enumerate_model(model)
    assert result.sites == ("a", "b")
    np.testing.assert_allclose(result.marginal("a"), [0.25, 0.75], rtol=1e-12)
    np.testing.assert_allclose(result.marginal("b"), [0.25, 0.75], rtol=1e-12)


def test_a_log_density_with_more_dims_than_the_sites_is_refused():
    def model():
        numpyro.sample("a", dist.Categorical(probs=jnp.array([0.5, 0.5])), infer=E)
        numpyro.factor("data", jnp.zeros((2, 3)))

    with pytest.raises(EnumerationError, match=r"^site 'data' has a log density of shape \(2, 3\), more dims than the "
                       r"1 enumerated sites: reduce it to a scalar per hypothesis$"):
        enumerate_model(model)


def test_a_continuous_prior_that_depends_on_an_enumerated_site_is_refused():
    def model():
        z = numpyro.sample("z", dist.Categorical(probs=jnp.array([0.5, 0.5])), infer=E)
        numpyro.sample("f", dist.Normal(z, 1.0))

    with pytest.raises(EnumerationError, match=r"^continuous site 'f' depends on the enumerated sites \(its log "
                       r"density has shape \(3, 2\)\): its prior may depend only on other continuous sites$"):
        enumerate_given(model, {"f": np.zeros(3)})


def test_given_sites_need_as_many_values_each():
    def model():
        numpyro.sample("f", dist.Normal(0.0, 1.0))
        numpyro.sample("g", dist.Normal(0.0, 1.0))
        numpyro.sample("z", dist.Categorical(probs=jnp.array([0.5, 0.5])), infer=E)

    with pytest.raises(ValueError, match=r"^given sites need the same number of values each, got \[2, 3\]$"):
        enumerate_given(model, {"f": np.zeros(2), "g": np.zeros(3)})
