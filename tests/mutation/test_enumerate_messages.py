"""Exact enumeration: its refusals word for word, the joint of given continuous sites with two enumerated sites
by hand, and float64 answers even when JAX computes in 32 bits."""

import jax
import jax.numpy as jnp
import numpy as np
import numpyro
import numpyro.distributions as dist
import pytest

from flatland_ppl.inference import EnumerationError, enumerate_given, enumerate_model

E = {"enumerate": "parallel"}


def test_the_refusals_word_for_word():
    with pytest.raises(EnumerationError, match=r"^latent site 'x' \(Normal\) is not discrete: exact enumeration needs "
                       r"a discrete distribution \(use --method is/smc for continuous sites\)$"):
        enumerate_model(lambda: numpyro.sample("x", dist.Normal(0.0, 1.0), infer=E))
    with pytest.raises(EnumerationError, match=r"^latent site 'x' is not marked for enumeration: add "
                       r"infer=\{'enumerate': 'parallel'\} to its numpyro.sample$"):
        enumerate_model(lambda: numpyro.sample("x", dist.Categorical(probs=jnp.ones(2) / 2)))

    def never():
        numpyro.sample("x", dist.Categorical(probs=jnp.ones(2) / 2), infer=E)
        numpyro.factor("never", -jnp.inf)

    with pytest.raises(EnumerationError, match=r"^every hypothesis has zero probability \(the joint is -inf "
                       r"everywhere\)$"):
        enumerate_model(never)


def test_given_values_with_two_enumerated_sites_by_hand():
    def model():
        f = numpyro.sample("f", dist.Normal(0.0, 1.0))
        a = numpyro.sample("a", dist.Categorical(probs=jnp.array([0.5, 0.5])), infer=E)
        b = numpyro.sample("b", dist.Categorical(probs=jnp.array([0.2, 0.3, 0.5])), infer=E)
        numpyro.factor("data", f * (a + 10 * b))

    values = np.array([0.0, 1.0])
    cond = enumerate_given(model, {"f": values})
    normal = -0.5 * values ** 2 - 0.5 * np.log(2 * np.pi)
    a, b = np.arange(2)[:, None], np.arange(3)[None, :]
    hand = (normal[:, None, None] + np.log(0.5) + np.log([0.2, 0.3, 0.5])[None, None, :]
            + values[:, None, None] * (a + 10 * b)[None])
    assert cond.log_joint.shape == (2, 2, 3)
    np.testing.assert_allclose(cond.log_joint, hand, rtol=1e-12)


def test_the_answers_are_float64_even_when_jax_computes_in_32_bits():
    def model():
        f = numpyro.sample("f", dist.Normal(0.0, 1.0))
        a = numpyro.sample("a", dist.Categorical(probs=jnp.array([0.25, 0.75])), infer=E)
        numpyro.factor("data", f * a)

    with jax.enable_x64(False):
        cond = enumerate_given(model, {"f": np.array([0.0, 1.0])})
        exact = enumerate_model(lambda: numpyro.sample("a", dist.Categorical(probs=jnp.array([0.25, 0.75])), infer=E))
    assert cond.log_joint.dtype == cond.log_given.dtype == exact.log_joint.dtype == np.float64
