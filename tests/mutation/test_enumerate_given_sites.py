"""enumerate_given's refusals word for word: a given site the model does not have, and a model with nothing to
enumerate."""

import jax.numpy as jnp
import numpyro
import numpyro.distributions as dist
import pytest

from flatland_ppl.inference import EnumerationError
from flatland_ppl.inference.enumerate import enumerate_given, enumerate_model


def model():
    numpyro.sample("z", dist.Categorical(probs=jnp.array([0.5, 0.5])), infer={"enumerate": "parallel"})
    numpyro.sample("c", dist.LogNormal(0.0, 1.0))


def test_a_given_site_the_model_does_not_have_is_named():
    with pytest.raises(EnumerationError, match=r"^the model has no sample sites \['strength', 'x'\]$"):
        enumerate_given(model, {"c": jnp.ones(2), "x": jnp.ones(2), "strength": jnp.ones(2)})


def test_a_model_without_latent_sites_is_refused_word_for_word():
    def observed_only():
        numpyro.sample("y", dist.Normal(0.0, 1.0), obs=0.5)

    with pytest.raises(EnumerationError, match=r"^the model has no latent sample sites$"):
        enumerate_model(observed_only)
