"""Grid SMC's moves and initial draws at their edges: one Gibbs sweep visits every block (the third too), and a
uniform draw of exactly 0 never lands on a cell of prior probability 0."""

import jax
import jax.numpy as jnp
import numpy as np

from flatland_ppl.inference import smc


def test_the_last_block_of_three_is_swept():
    """Each site its own block: the sweep draws site 2 too, from a conditional that is nearly a point."""
    target = np.zeros((2, 2, 5))  # sites 0 and 1 flat; site 2 puts all its mass on 4
    target[:, :, :4] = -50.0
    particles = smc.gibbs_sweep(jax.random.PRNGKey(1), jnp.zeros((40, 3), dtype=jnp.int32), jnp.asarray(target))
    assert (np.asarray(particles)[:, 2] == 4).all()


def test_a_uniform_draw_of_zero_skips_the_cells_of_prior_zero(monkeypatch):
    prior = jnp.log(jnp.array([0.0, 0.0, 0.5, 0.5]))
    monkeypatch.setattr(jax.random, "uniform", lambda key, shape, dtype=None: jnp.zeros(shape, dtype=dtype))
    state = smc.init(jax.random.PRNGKey(0), prior, 6)
    assert (np.asarray(state.particles)[:, 0] == 2).all()
