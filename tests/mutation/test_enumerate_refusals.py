"""Exact enumeration's refusal of a model whose log density is NaN: the count and the first hypothesis named.

(The tests in tests/mutation/ are hand-built checks of answers a user reads, each written for a mutant of
``benchmarks/mutation.py`` that the other tests let survive; a new batch goes into a new file, so that mutmut
re-tests only the survivors it covers.)"""

import jax.numpy as jnp
import numpyro
import numpyro.distributions as dist
import pytest

from flatland_ppl.inference import EnumerationError, enumerate_model

E = {"enumerate": "parallel"}


def test_a_nan_log_density_is_refused_naming_how_many_hypotheses_and_the_first():
    def model():
        a = numpyro.sample("a", dist.Categorical(probs=jnp.ones(2) / 2), infer=E)
        b = numpyro.sample("b", dist.Categorical(probs=jnp.ones(3) / 3), infer=E)
        numpyro.factor("data", jnp.where((a == 1) & (b >= 1), jnp.nan, 0.0))

    with pytest.raises(EnumerationError, match=r"^the model's log density is NaN for 2 of 6 hypotheses \(the first: "
                       r"a=1, b=1\); a factor or a prior probability is NaN$"):
        enumerate_model(model)
