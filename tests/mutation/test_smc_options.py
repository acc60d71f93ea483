"""Grid SMC's options: the documented defaults, the limits of the ESS threshold, and the resamplers named when
one is unknown."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from flatland_ppl.inference import smc


def test_the_defaults_are_1000_particles_and_one_gibbs_sweep():
    prior = jnp.log(jnp.full((2, 3), 1 / 6))
    ll = jnp.zeros((1, 2, 3)) + jnp.log(jnp.array([1.0, 1e-6, 1e-6]))  # forces a resampling
    key = jax.random.PRNGKey(0)
    run = smc.run(key, prior, ll)
    assert run.final.particles.shape == (1000, 2)
    assert bool(run.resampled[0])
    explicit = smc.run(key, prior, ll, n_particles=1000, ess_threshold=0.5, resampler="systematic", n_sweeps=1)
    np.testing.assert_array_equal(np.asarray(run.final.particles), np.asarray(explicit.final.particles))


def test_an_ess_threshold_of_one_is_allowed_and_resamples_at_every_uneven_step():
    prior = jnp.log(jnp.full((4,), 0.25))
    run = smc.run(jax.random.PRNGKey(1), prior, jnp.log(jnp.array([[0.4, 0.3, 0.2, 0.1]])), n_particles=50,
                  ess_threshold=1.0)
    assert bool(run.resampled[0])


def test_an_unknown_resampler_is_refused_naming_the_known_ones():
    with pytest.raises(ValueError, match=r"^unknown resampler 'best'; choose one of systematic, stratified, "
                       r"multinomial, residual$"):
        smc.run(jax.random.PRNGKey(0), jnp.zeros(2), jnp.zeros((1, 2)), resampler="best")


def test_run_is_init_then_one_step_per_decision_with_the_options_passed_on():
    """``run`` with every option set equals ``init`` then ``step`` by hand, the keys split as documented by the
    code (init's key first, then one key per step)."""
    rng = np.random.default_rng(0)
    prior = jnp.asarray(np.log(rng.dirichlet(np.ones(12)).reshape(3, 4)))
    lls = jnp.asarray(rng.normal(size=(3, 3, 4)) * 2)
    options = dict(ess_threshold=0.9, resampler="multinomial", n_sweeps=2, blocks=((0, 1),))
    run = smc.run(jax.random.PRNGKey(5), prior, lls, n_particles=64, **options)
    init_key, key = jax.random.split(jax.random.PRNGKey(5))
    state = smc.init(init_key, prior, 64)
    for t, ll in enumerate(lls):
        key, sub = jax.random.split(key)
        state, info = smc.step(sub, state, ll, **options)
        np.testing.assert_allclose(np.asarray(run.posteriors[t]), np.asarray(smc.particle_posterior(state)))
        assert float(run.log_evidence[t]) == pytest.approx(float(state.log_evidence))
        assert bool(run.resampled[t]) == bool(info.resampled)
    np.testing.assert_array_equal(np.asarray(run.final.particles), np.asarray(state.particles))
    assert np.asarray(run.resampled).any()


def test_init_draws_from_an_unnormalised_float32_prior_and_reaches_its_last_cell():
    prior = np.log(np.array([0.1, 0.1, 0.8]))
    key = jax.random.PRNGKey(2)
    assert smc.init(key, jnp.asarray(prior, dtype=jnp.float32), 10).log_target.dtype == jnp.float64
    state = smc.init(key, prior + 800.0, 20000)  # exp(800) overflows a float: the prior is normalised first
    counts = np.bincount(np.asarray(state.particles[:, 0]), minlength=3) / 20000
    np.testing.assert_allclose(counts, [0.1, 0.1, 0.8], atol=0.01)
    np.testing.assert_array_equal(np.asarray(state.particles), np.asarray(smc.init(key, prior, 20000).particles))
    assert np.all(np.asarray(state.log_weights) == pytest.approx(-np.log(20000)))


def test_no_decision_step_is_refused_word_for_word():
    with pytest.raises(ValueError, match=r"^SMC needs at least one decision step$"):
        smc.run(jax.random.PRNGKey(0), jnp.zeros(2), jnp.zeros((0, 2)))
