"""Fixtures of the GSPI tests."""

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from numpyro import handlers
from numpyro.infer.util import log_density

from flatland_ppl.inference.enumerate import latent_sites


def _compiled_brute_force(model, *args):
    """The log joint over every hypothesis of ``model``, by a loop over the hypotheses that scores one at a time
    with NumPyro's ``log_density``, as ``flatland_ppl.inference.brute_force`` does, with that density compiled
    once: the loop then takes about a second for 10^4 hypotheses instead of five minutes. The enumeration's
    tables must be computed before (``enumerate_model`` first): the compiled density reads them as constants."""
    sites = latent_sites(model, *args)
    names = [name for name, _ in sites]
    seeded = handlers.seed(model, jax.random.PRNGKey(0))
    density = jax.jit(lambda values: log_density(seeded, args, {}, dict(zip(names, values)))[0])
    levels = [[jnp.asarray(value) for value in support] for _, support in sites]  # made once, not per hypothesis
    joint = np.empty(tuple(len(support) for _, support in sites))
    for index in itertools.product(*(range(n) for n in joint.shape)):
        joint[index] = float(density(tuple(site[i] for site, i in zip(levels, index))))
    return joint


@pytest.fixture
def compiled_brute_force():
    return _compiled_brute_force
