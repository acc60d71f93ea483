"""The grid SMC engine against exact enumeration (stated tolerances) and its kernels, on synthetic problems."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from flatland_ppl.inference import smc

SHAPE = (4, 3, 2, 4, 3, 2)


def synthetic_problem(seed=0, T=12, scale=0.6):
    rng = np.random.default_rng(seed)
    ll = rng.normal(size=(T,) + SHAPE) * scale
    prior = np.log(rng.dirichlet(np.ones(np.prod(SHAPE))).reshape(SHAPE))
    cumulative = prior + np.cumsum(ll, axis=0)
    log_ev = np.logaddexp.reduce(cumulative.reshape(T, -1), axis=1)
    post = np.exp(cumulative - log_ev.reshape((T,) + (1,) * len(SHAPE)))
    return prior, ll, post, log_ev


def marginals(grid):
    return [grid.sum(axis=tuple(a for a in range(grid.ndim) if a != k)) for k in range(grid.ndim)]


def test_smc_matches_enumeration_at_every_step():
    """Marginals within 0.03 and the running log evidence within 0.05 of exact, with 20000 particles (the Monte
    Carlo error is about 1/sqrt(ESS) ~ 0.01 for these marginals)."""
    prior, ll, post, log_ev = synthetic_problem()
    run = smc.run(jax.random.PRNGKey(0), prior, ll, n_particles=20000)
    assert np.asarray(run.resampled).any()  # the moves were exercised
    for t in range(len(ll)):
        for exact, approx in zip(marginals(post[t]), marginals(np.asarray(run.posteriors[t]))):
            np.testing.assert_allclose(approx, exact, atol=0.03)
    np.testing.assert_allclose(np.asarray(run.log_evidence), log_ev, atol=0.05)


def test_without_resampling_smc_is_importance_sampling_from_the_prior():
    """ess_threshold 0 never resamples: the estimate is then exactly log mean_n prod_t L_t(H_n)."""
    prior, ll, _, _ = synthetic_problem(T=5)
    key = jax.random.PRNGKey(3)
    run = smc.run(key, prior, ll, n_particles=500, ess_threshold=0.0)
    assert not np.asarray(run.resampled).any()
    particles = np.asarray(smc.init(jax.random.split(key)[0], prior, 500).particles)
    total = ll.sum(axis=0)[tuple(particles.T)]
    expected = np.logaddexp.reduce(total) - np.log(500)
    assert float(run.log_evidence[-1]) == pytest.approx(expected, abs=1e-9)


def test_gibbs_sweep_leaves_the_target_invariant():
    prior, ll, post, _ = synthetic_problem(seed=1, T=3)
    target = jnp.asarray(prior + ll.sum(axis=0))
    state = smc.init(jax.random.PRNGKey(0), target, 40000)  # exact draws from the target
    moved = smc.gibbs_sweep(jax.random.PRNGKey(1), state.particles, target)
    assert np.mean(np.any(np.asarray(moved) != np.asarray(state.particles), axis=1)) > 0.3
    after = np.zeros(target.size)
    np.add.at(after, np.ravel_multi_index(tuple(np.asarray(moved).T), SHAPE), 1 / 40000)
    for exact, approx in zip(marginals(post[-1]), marginals(after.reshape(SHAPE))):
        np.testing.assert_allclose(approx, exact, atol=0.015)


def test_init_draws_from_the_prior():
    prior, *_ = synthetic_problem()
    state = smc.init(jax.random.PRNGKey(5), prior, 50000)
    counts = np.zeros(prior.size)
    np.add.at(counts, np.ravel_multi_index(tuple(np.asarray(state.particles).T), SHAPE), 1)
    for exact, approx in zip(marginals(np.exp(prior)), marginals(counts.reshape(SHAPE) / 50000)):
        np.testing.assert_allclose(approx, exact, atol=0.01)


def test_same_key_same_run_and_bad_options():
    prior, ll, _, _ = synthetic_problem(T=4)
    a = smc.run(jax.random.PRNGKey(9), prior, ll, n_particles=300)
    b = smc.run(jax.random.PRNGKey(9), prior, ll, n_particles=300)
    assert np.array_equal(np.asarray(a.final.particles), np.asarray(b.final.particles))
    with pytest.raises(ValueError, match="unknown resampler 'best'"):
        smc.run(jax.random.PRNGKey(0), prior, ll, resampler="best")
    with pytest.raises(ValueError, match=r"ess_threshold must be in \[0, 1\]"):
        smc.run(jax.random.PRNGKey(0), prior, ll, ess_threshold=1.5)
    with pytest.raises(ValueError, match="at least one decision step"):
        smc.run(jax.random.PRNGKey(0), prior, ll[:0])


@pytest.mark.parametrize("resampler", sorted(smc.RESAMPLERS))
def test_every_resampler_agrees_with_enumeration(resampler):
    prior, ll, post, log_ev = synthetic_problem(seed=2, T=6)
    run = smc.run(jax.random.PRNGKey(1), prior, ll, n_particles=8000, resampler=resampler, ess_threshold=0.9)
    for exact, approx in zip(marginals(post[-1]), marginals(np.asarray(run.posteriors[-1]))):
        np.testing.assert_allclose(approx, exact, atol=0.04)
    assert float(run.log_evidence[-1]) == pytest.approx(log_ev[-1], abs=0.08)


@pytest.mark.parametrize("blocks", [((0, 1, 2), (3, 4, 5)), ((0, 1, 2), (3, 4, 5), (0, 2, 3, 5))],
                         ids=["agent blocks", "overlapping blocks (as online GSPI uses)"])
def test_block_gibbs_leaves_the_target_invariant(blocks):
    prior, ll, post, _ = synthetic_problem(seed=4, T=3)
    target = jnp.asarray(prior + ll.sum(axis=0))
    state = smc.init(jax.random.PRNGKey(2), target, 40000)
    moved = smc.gibbs_sweep(jax.random.PRNGKey(3), state.particles, target, blocks)
    after = np.zeros(target.size)
    np.add.at(after, np.ravel_multi_index(tuple(np.asarray(moved).T), SHAPE), 1 / 40000)
    for exact, approx in zip(marginals(post[-1]), marginals(after.reshape(SHAPE))):
        np.testing.assert_allclose(approx, exact, atol=0.015)
    # one block covering everything is an exact draw from the target whatever the start
    start = jnp.zeros((40000, len(SHAPE)), dtype=jnp.int32)
    whole = smc.gibbs_sweep(jax.random.PRNGKey(4), start, target, (tuple(range(len(SHAPE))),))
    counts = np.zeros(target.size)
    np.add.at(counts, np.ravel_multi_index(tuple(np.asarray(whole).T), SHAPE), 1 / 40000)
    np.testing.assert_allclose(counts, post[-1].ravel(), atol=0.01)


def state_of_four_particles():
    """Four equally weighted particles, one on each cell of a one-site grid of 4 cells."""
    return smc.SMCState(jnp.arange(4, dtype=jnp.int32)[:, None], jnp.full(4, -np.log(4.0)), jnp.zeros(()),
                        jnp.zeros(4))


@pytest.mark.parametrize("increments, ess", [
    ([0.25, 0.25, 0.25, 0.25], 4.0),  # equal weights: N
    ([1.0, 0.0, 0.0, 0.0], 1.0),  # one particle holds all the weight
    ([0.4, 0.3, 0.2, 0.1], 1 / (0.4**2 + 0.3**2 + 0.2**2 + 0.1**2)),  # 1 / 0.3
], ids=["equal", "one", "uneven"])
def test_the_effective_sample_size_is_one_over_the_sum_of_squared_weights(increments, ess):
    step_ll = jnp.log(jnp.asarray(increments))  # log 0 = -inf: a particle given no weight
    _, info = smc.step(jax.random.PRNGKey(0), state_of_four_particles(), step_ll)
    assert float(info.ess) == pytest.approx(ess, rel=1e-9)
    assert bool(info.resampled) == (ess < 0.5 * 4)  # the default threshold: half the particles


def test_resampling_follows_the_effective_sample_size_against_the_threshold():
    """ESS 1/0.3 = 3.33 of 4 particles: kept at a threshold of 0.8 (3.2 particles), resampled at 0.85 (3.4)."""
    step_ll = jnp.log(jnp.array([0.4, 0.3, 0.2, 0.1]))
    for threshold, resampled in ((0.8, False), (0.85, True)):
        _, info = smc.step(jax.random.PRNGKey(0), state_of_four_particles(), step_ll, ess_threshold=threshold)
        assert bool(info.resampled) == resampled, threshold


def test_categorical_draws_each_entry_at_its_softmax_probability():
    """The inverse-CDF draw of the Gibbs moves: frequencies of 200,000 draws within 5 standard errors of the
    softmax, never an entry of probability 0 (-inf), and a row whose weight is all on its last entry."""
    logits = jnp.asarray([[0.0, -jnp.inf, np.log(3.0), -1.0, -jnp.inf],
                          [-jnp.inf, -jnp.inf, -jnp.inf, -jnp.inf, 5.0],
                          [-800.0, -801.0, -jnp.inf, -799.0, -jnp.inf]])  # far below 0: scaled by the row's max
    n = 200_000
    draws = np.asarray(jax.vmap(lambda k: smc.categorical(k, logits))(jax.random.split(jax.random.PRNGKey(3), n)))
    for row, probs in enumerate(np.asarray(jax.nn.softmax(logits, axis=1))):
        freq = np.bincount(draws[:, row], minlength=5) / n
        assert (freq[probs == 0] == 0).all()
        assert np.all(np.abs(freq - probs) <= 5 * np.sqrt(probs * (1 - probs) / n) + 1e-12), (row, freq, probs)
