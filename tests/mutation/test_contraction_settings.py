"""What the likelihood's settings mean, through every path that carries them: a normalised kernel adds D log beta
per step (so ``state_dims`` reaches the kernel), a force scale reads the scaled distances (so ``velocity_weight``
reaches them), the mixture's outlier rate and broad sharpness reach its kernel, and the likelihood object a model
file calls, with kept predictions and noise levels, agrees level by level with the direct contraction."""

import dataclasses
import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from flatland_ppl.errors import SettingsError
from flatland_ppl.gspi.contraction import (
    GSPILikelihood,
    host_arrays,
    log_kernel,
    log_likelihood_grid,
    noisy_step_log_likelihoods,
    physics_distance,
    step_log_likelihoods,
)
from flatland_ppl.gspi.tables import Predictions
from flatland_ppl.settings import Observer

ALPHAS = (-1.0, 0.0, 1.0)
STRENGTHS = (2.0, 4.0)
D = 6  # state dimensions of a 3-entity scene's positions
VELOCITY_WEIGHT = 0.7
N_GOALS = 10


def predictions_of(rng, tables, n=3):
    T, F = tables.distance.shape[0], tables.distance.shape[-1]
    return Predictions(positions=rng.normal(size=(T, 12, 12, F, F, n, 2)),
                       velocities=rng.normal(size=(T, 12, 12, F, F, n, 2)),
                       attached=rng.integers(-1, 1, size=(T, 12, 12, F, F, 2)),
                       observed_positions=rng.normal(size=(T, n, 2)), observed_velocities=rng.normal(size=(T, n, 2)),
                       observed_attached=rng.integers(-1, 1, size=(T, 2)))


@pytest.fixture
def tables(synthetic_tables):
    return synthetic_tables(np.random.default_rng(11), T=2, F=2)


def as_dict(tables, predictions=None):
    out = {k: jnp.asarray(v) for k, v in tables._asdict().items()}
    if predictions is not None:
        out.update({f"prediction_{k}": jnp.asarray(v) for k, v in predictions._asdict().items()})
    return out


def test_a_normalised_kernel_adds_d_log_beta_to_every_step(tables):
    exponential = Observer(beta=8.0)
    laplace = dataclasses.replace(exponential, kernel="laplace")
    base = np.asarray(step_log_likelihoods(as_dict(tables), ALPHAS, exponential))
    np.testing.assert_allclose(step_log_likelihoods(as_dict(tables), ALPHAS, laplace, state_dims=D),
                               base + D * np.log(8.0), rtol=1e-12)
    np.testing.assert_allclose(log_likelihood_grid(as_dict(tables), ALPHAS, laplace, state_dims=D),
                               base.sum(axis=0) + 2 * D * np.log(8.0), rtol=1e-12)
    with pytest.raises(SettingsError, match=r"^the 'laplace' kernel needs the state's dimensions \(state_dims\)$"):
        log_likelihood_grid(as_dict(tables), ALPHAS, laplace)
    levels = np.asarray(noisy_step_log_likelihoods(as_dict(tables), ALPHAS, laplace, {"beta": (8.0, 2.0)},
                                                   state_dims=D))
    np.testing.assert_allclose(levels[..., 0], base + D * np.log(8.0), rtol=1e-10)
    no_levels = noisy_step_log_likelihoods(as_dict(tables), ALPHAS, laplace, {}, state_dims=D)
    np.testing.assert_allclose(no_levels, base + D * np.log(8.0), rtol=1e-12)


def test_a_force_scale_reads_the_scaled_distances(tables):
    rng = np.random.default_rng(5)
    arrays = as_dict(tables, predictions_of(rng, tables))
    scaled = {**arrays, "distance": physics_distance(arrays, 2.5, velocity_weight=VELOCITY_WEIGHT)}
    observer = Observer(beta=3.0, force_scale=2.5)
    expected = np.asarray(step_log_likelihoods(scaled, ALPHAS, dataclasses.replace(observer, force_scale=1.0)))
    np.testing.assert_allclose(step_log_likelihoods(arrays, ALPHAS, observer, velocity_weight=VELOCITY_WEIGHT),
                               expected, rtol=1e-12)
    np.testing.assert_allclose(log_likelihood_grid(arrays, ALPHAS, observer, velocity_weight=VELOCITY_WEIGHT),
                               expected.sum(axis=0), rtol=1e-12)
    np.testing.assert_allclose(noisy_step_log_likelihoods(arrays, ALPHAS, observer, {},
                                                          velocity_weight=VELOCITY_WEIGHT), expected, rtol=1e-12)
    # a force scale among the noise levels: level 1.0 is the table's own distance, level 2.5 the scaled one
    levels = np.asarray(noisy_step_log_likelihoods(arrays, ALPHAS, Observer(beta=3.0), {"force_scale": (1.0, 2.5)},
                                                   velocity_weight=VELOCITY_WEIGHT))
    np.testing.assert_allclose(levels[..., 1], expected, rtol=1e-10)
    np.testing.assert_allclose(levels[..., 0], step_log_likelihoods(arrays, ALPHAS, Observer(beta=3.0)), rtol=1e-10)
    # the distance depends on the velocity weight given
    other = physics_distance(arrays, 2.5, velocity_weight=0.1)
    assert not np.allclose(other, scaled["distance"])


def test_the_mixture_kernels_outliers_reach_each_noise_level(tables):
    mixture = Observer(beta=8.0, kernel="mixture", outlier=0.3, broad_beta=0.5)
    distance = jnp.asarray(tables.distance)
    sharp = D * np.log(8.0) - 8.0 * tables.distance
    broad = D * np.log(0.5) - 0.5 * tables.distance
    np.testing.assert_allclose(log_kernel(distance, mixture, state_dims=D),
                               np.logaddexp(np.log(0.7) + sharp, np.log(0.3) + broad), rtol=1e-12)
    direct = np.asarray(step_log_likelihoods(as_dict(tables), ALPHAS, mixture, state_dims=D))
    levels = np.asarray(noisy_step_log_likelihoods(as_dict(tables), ALPHAS, mixture, {"lapse": (0.05, 0.3)},
                                                   state_dims=D))
    np.testing.assert_allclose(levels[..., 0], direct, rtol=1e-10)
    less = dataclasses.replace(mixture, outlier=0.01)
    assert not np.allclose(levels[..., 0], step_log_likelihoods(as_dict(tables), ALPHAS, less, state_dims=D))


def test_the_model_files_likelihood_with_predictions_and_levels_is_the_direct_contraction(tables):
    rng = np.random.default_rng(8)
    predictions = predictions_of(rng, tables)
    observer = Observer(beta=5.0, kernel="laplace")
    grids = {"beta": (5.0, 12.0), "force_scale": (1.0, 2.0)}
    lik = GSPILikelihood(lambda: (tables, predictions), n_goals=N_GOALS, strengths=STRENGTHS, alphas=ALPHAS,
                         agent_names=("a", "b"), goal_labels=[[str(k) for k in range(N_GOALS)]] * 2,
                         observer=observer, noise_grids=grids, state_dims=D, velocity_weight=VELOCITY_WEIGHT)
    assert lik.strengths == STRENGTHS and lik.alphas == ALPHAS
    assert set(lik.host_arrays()) == set(as_dict(tables, predictions))
    arrays = as_dict(tables, predictions)
    g, f, k = (jnp.arange(n) for n in (N_GOALS, len(STRENGTHS), len(ALPHAS)))
    for (b, beta), (c, scale) in itertools.product(enumerate(grids["beta"]), enumerate(grids["force_scale"])):
        at_level = dataclasses.replace(observer, beta=beta, force_scale=scale)
        expected = np.asarray(log_likelihood_grid(arrays, ALPHAS, at_level, state_dims=D,
                                                  velocity_weight=VELOCITY_WEIGHT))
        got = lik((g[:, None, None, None, None, None], g[None, None, None, :, None, None]),
                  (f[None, :, None, None, None, None], f[None, None, None, None, :, None]),
                  (k[None, None, :, None, None, None], k[None, None, None, None, None, :]), beta=b, force_scale=c)
        np.testing.assert_allclose(got, expected, rtol=1e-9)
    steps = np.asarray(lik.step_log_likelihoods())
    np.testing.assert_allclose(steps[..., 1, 1], step_log_likelihoods(
        arrays, ALPHAS, dataclasses.replace(observer, beta=12.0, force_scale=2.0), state_dims=D,
        velocity_weight=VELOCITY_WEIGHT), rtol=1e-9)


def test_without_levels_the_likelihood_object_passes_its_settings_on(tables):
    rng = np.random.default_rng(9)
    predictions = predictions_of(rng, tables)
    observer = Observer(beta=4.0, kernel="laplace", force_scale=1.5)
    lik = GSPILikelihood(lambda: (tables, predictions), n_goals=N_GOALS, strengths=STRENGTHS, alphas=ALPHAS,
                         agent_names=("a", "b"), goal_labels=[[str(k) for k in range(N_GOALS)]] * 2,
                         observer=observer, state_dims=D, velocity_weight=VELOCITY_WEIGHT)
    arrays = as_dict(tables, predictions)
    expected = step_log_likelihoods(arrays, ALPHAS, observer, state_dims=D, velocity_weight=VELOCITY_WEIGHT)
    np.testing.assert_allclose(lik.step_log_likelihoods(), expected, rtol=1e-12)
    np.testing.assert_allclose(lik.grid(), np.sum(expected, axis=0), rtol=1e-12)
    assert lik((1, 2), (0, 1), (2, 0)) == pytest.approx(float(np.sum(expected, axis=0)[1, 0, 2, 2, 1, 0]), rel=1e-12)


def test_the_likelihoods_refusals_name_what_is_wrong(tables):
    lik = GSPILikelihood(lambda: tables, n_goals=N_GOALS, strengths=STRENGTHS, alphas=ALPHAS, agent_names=("a", "b"),
                         goal_labels=[[str(k) for k in range(N_GOALS)]] * 2, noise_grids={})
    with pytest.raises(SettingsError, match=r"^GSPI likelihood takes one goal, strength and alpha index per agent "
                                            r"\(2 agents\)$"):
        lik((0,), (0,), (0,))
    with pytest.raises(SettingsError, match=r"^GSPI likelihood: the model file declares the noise levels none; "
                                            r"the model passed \['beta'\]$"):
        lik((0, 0), (0, 0), (0, 0), beta=0)
    levelled = GSPILikelihood(lambda: tables, n_goals=N_GOALS, strengths=STRENGTHS, alphas=ALPHAS,
                              agent_names=("a", "b"), goal_labels=[[str(k) for k in range(N_GOALS)]] * 2,
                              noise_grids={"lapse": (0.0, 0.1)})
    with pytest.raises(SettingsError, match=r"^GSPI likelihood: the model file declares the noise levels "
                                            r"\['lapse'\]; the model passed none$"):
        levelled((0, 0), (0, 0), (0, 0))


def test_the_tables_can_be_fetched_inside_a_vectorised_model():
    fetch = lambda: {"x": np.arange(3.0)}  # noqa: E731
    out = jax.vmap(lambda s: host_arrays(fetch)["x"] * s)(jnp.array([1.0, 2.0]))
    np.testing.assert_array_equal(out, [[0.0, 1.0, 2.0], [0.0, 2.0, 4.0]])


def test_every_noise_site_at_once_is_the_observer_at_those_levels(tables):
    """All five noise sites declared (each part of the contraction computed at the levels it depends on, one
    contraction serving every lapse): each combination is the plain contraction at that observer."""
    arrays = as_dict(tables, predictions_of(np.random.default_rng(7), tables))
    observer = Observer(kernel="mixture", outlier=0.1, broad_beta=0.5, own_weight_when_social=0.25)
    grids = {"beta": (2.0, 8.0, 30.0), "action_temperature": (0.05, 0.4), "lapse": (0.0, 0.05, 0.3),
             "objective_temperature": (0.05, 0.5), "force_scale": (1.0, 2.5)}
    out = np.asarray(noisy_step_log_likelihoods(arrays, ALPHAS, observer, grids, state_dims=D,
                                                velocity_weight=VELOCITY_WEIGHT))
    assert out.shape == (2, N_GOALS, 2, 3, N_GOALS, 2, 3, 3, 2, 3, 2, 2)
    for index in np.ndindex(*out.shape[7:]):
        levels = {name: grids[name][k] for name, k in zip(grids, index)}
        want = step_log_likelihoods(arrays, ALPHAS, dataclasses.replace(observer, **levels), state_dims=D,
                                    velocity_weight=VELOCITY_WEIGHT)
        np.testing.assert_allclose(out[(Ellipsis, *index)], want, rtol=1e-10, atol=1e-10, err_msg=str(levels))
