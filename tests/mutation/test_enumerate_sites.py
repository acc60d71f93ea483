"""Exact enumeration refuses, word for word, given sites the model does not have and a model with no latent
site at all."""

import jax.numpy as jnp
import numpy as np
import numpyro
import numpyro.distributions as dist
import pytest

from flatland_ppl.inference import EnumerationError, enumerate_given, enumerate_model

E = {"enumerate": "parallel"}


def test_given_sites_the_model_does_not_have_are_named():
    def model():
        numpyro.sample("z", dist.Categorical(probs=jnp.ones(2) / 2), infer=E)

    with pytest.raises(EnumerationError, match=r"^the model has no sample sites \['g', 'h'\]$"):
        enumerate_given(model, {"h": np.zeros(2), "g": np.zeros(2)})


def test_a_model_without_latent_sites_is_refused_word_for_word():
    with pytest.raises(EnumerationError, match=r"^the model has no latent sample sites$"):
        enumerate_model(lambda: numpyro.factor("only", 0.0))
