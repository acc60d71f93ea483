"""The contraction's physics distance and its per-step stabiliser against explicit loops and exact identities
(``flatland_ppl/gspi/contraction.py``): a force scale moves each predicted push away from the passive motion by
that factor, the distance adds the velocity term and counts the attachment mismatches, entries never computed stay
out, and a step whose distances are all larger by c has a log likelihood lower by exactly beta c — even when that
is thousands of nats, so no step's exp() may underflow because another step is more likely."""

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

from flatland_ppl.gspi.contraction import NOOP, physics_distance, step_log_likelihoods
from flatland_ppl.settings import Observer

ALPHAS = (-1.0, 0.0, 1.0)


def _predictions(rng, T, F, n=3):
    return {"prediction_positions": rng.normal(size=(T, 12, 12, F, F, n, 2)),
            "prediction_velocities": rng.normal(size=(T, 12, 12, F, F, n, 2)),
            "prediction_attached": rng.integers(-1, 2, size=(T, 12, 12, F, F, 2)),
            "prediction_observed_positions": rng.normal(size=(T, n, 2)),
            "prediction_observed_velocities": rng.normal(size=(T, n, 2)),
            "prediction_observed_attached": rng.integers(-1, 2, size=(T, 2))}


def test_the_scaled_physics_distance_is_the_explicit_loop(synthetic_tables):
    rng = np.random.default_rng(21)
    T, F, scale, vw = 2, 2, 1.7, 0.4
    tables = synthetic_tables(rng, T=T, F=F)
    distance = np.array(tables.distance)
    distance[1, 3, 4, 0, 1] = np.inf  # pruned: never computed
    arrays = {**{k: jnp.asarray(v) for k, v in tables._asdict().items()}, "distance": jnp.asarray(distance),
              **{k: jnp.asarray(v) for k, v in _predictions(rng, T, F).items()}}
    p = {k: np.asarray(v) for k, v in arrays.items()}
    expected = np.empty((T, 12, 12, F, F))
    for t, a, b, f, g in np.ndindex(expected.shape):
        passive_x = p["prediction_positions"][t, NOOP, NOOP, f, g]
        passive_v = p["prediction_velocities"][t, NOOP, NOOP, f, g]
        x = passive_x + scale * (p["prediction_positions"][t, a, b, f, g] - passive_x)
        v = passive_v + scale * (p["prediction_velocities"][t, a, b, f, g] - passive_v)
        mismatches = np.count_nonzero(p["prediction_attached"][t, a, b, f, g] != p["prediction_observed_attached"][t])
        expected[t, a, b, f, g] = (np.sqrt(np.sum((x - p["prediction_observed_positions"][t]) ** 2))
                                   + vw * np.sqrt(np.sum((v - p["prediction_observed_velocities"][t]) ** 2))
                                   + mismatches)
    expected[1, 3, 4, 0, 1] = np.inf
    got = np.asarray(physics_distance(arrays, scale, velocity_weight=vw))
    np.testing.assert_allclose(got, expected, rtol=1e-12)
    # a scale of 1 is the table's own distance, bit for bit (the predictions are not read)
    np.testing.assert_array_equal(physics_distance(arrays, 1.0, velocity_weight=vw), distance)


@pytest.mark.parametrize("kernel", ["exponential", "laplace"])
def test_a_step_with_every_distance_larger_by_c_is_less_likely_by_exactly_beta_c(synthetic_tables, kernel):
    rng = np.random.default_rng(4)
    one = synthetic_tables(rng, T=1, F=2)
    c, beta = 100.0, 20.0  # beta c = 2000 nats: exp(-2000) is 0 in float64, so the shift must be per step
    tables = {k: jnp.asarray(v) for k, v in one._asdict().items()}
    for k in ("action_values", "delta_own", "delta_other"):  # (2, T, ...): both steps the same
        tables[k] = jnp.asarray(np.concatenate([getattr(one, k)] * 2, axis=1))
    tables["distance"] = jnp.asarray(np.concatenate([one.distance, one.distance + c]))
    observer = dataclasses.replace(Observer(beta=beta), kernel=kernel)
    ll = np.asarray(step_log_likelihoods(tables, ALPHAS, observer, state_dims=6))
    assert np.all(np.isfinite(ll))
    np.testing.assert_allclose(ll[1], ll[0] - beta * c, rtol=1e-12)
