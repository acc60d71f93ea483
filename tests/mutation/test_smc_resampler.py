"""The resampler chosen for ``smc.run`` is the one its steps use: with one site per Gibbs block the moved particles
depend on their ancestors (a block of every site would redraw them from the target whatever the resampler)."""

import jax
import jax.numpy as jnp
import numpy as np

from flatland_ppl.inference import smc


def by_hand(key, prior, lls, n, **options):
    init_key, key = jax.random.split(key)
    state = smc.init(init_key, prior, n)
    for ll in lls:
        key, sub = jax.random.split(key)
        state, _ = smc.step(sub, state, ll, **options)
    return np.asarray(state.particles)


def test_run_resamples_with_the_resampler_it_is_given():
    rng = np.random.default_rng(3)
    prior = jnp.asarray(np.log(rng.dirichlet(np.ones(20)).reshape(4, 5)))
    lls = jnp.asarray(rng.normal(size=(3, 4, 5)) * 3)
    key = jax.random.PRNGKey(7)
    for resampler in ("multinomial", "stratified", "residual"):
        run = smc.run(key, prior, lls, n_particles=64, ess_threshold=1.0, resampler=resampler)
        assert np.asarray(run.resampled).all()
        np.testing.assert_array_equal(np.asarray(run.final.particles),
                                      by_hand(key, prior, lls, 64, ess_threshold=1.0, resampler=resampler))
        assert not np.array_equal(np.asarray(run.final.particles),
                                  by_hand(key, prior, lls, 64, ess_threshold=1.0, resampler="systematic"))
