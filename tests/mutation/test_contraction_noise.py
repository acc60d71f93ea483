"""The likelihood over latent noise levels is, level by level, the likelihood of the observer at that level;
and the likelihood object a model file calls reads its grid, per step and summed, with and without levels."""

import jax.numpy as jnp
import numpy as np
import pytest

from flatland_ppl.errors import SettingsError
from flatland_ppl.gspi.contraction import GSPILikelihood, noisy_step_log_likelihoods, step_log_likelihoods
from flatland_ppl.settings import Observer

ALPHAS = (-1.0, 0.0, 1.0)
OBSERVER = Observer(beta=10.0, action_temperature=0.1, lapse=0.05, objective_temperature=0.2)


def tables_of(synthetic_tables):
    return synthetic_tables(np.random.default_rng(3), T=2, F=2)._asdict()


def test_without_levels_it_is_the_observers_likelihood(synthetic_tables):
    tables = tables_of(synthetic_tables)
    np.testing.assert_array_equal(noisy_step_log_likelihoods(tables, ALPHAS, OBSERVER, {}),
                                  step_log_likelihoods(tables, ALPHAS, OBSERVER))


def test_each_combination_of_levels_is_the_observer_at_those_levels(synthetic_tables):
    tables = tables_of(synthetic_tables)
    grids = {"lapse": (0.0, 0.2), "beta": (5.0, 20.0, 40.0), "action_temperature": (0.05, 0.5)}
    out = np.asarray(noisy_step_log_likelihoods(tables, ALPHAS, OBSERVER, grids))
    assert out.shape == (2, 10, 2, 3, 10, 2, 3, 3, 2, 2)  # the levels last, in NOISE_SITES order: beta, tau, lapse
    for i, beta in enumerate(grids["beta"]):
        for j, tau in enumerate(grids["action_temperature"]):
            for k, lapse in enumerate(grids["lapse"]):
                want = step_log_likelihoods(tables, ALPHAS, OBSERVER.replace(beta=beta, action_temperature=tau,
                                                                             lapse=lapse))
                np.testing.assert_allclose(out[..., i, j, k], want, rtol=1e-10, atol=1e-10)


def likelihood(tables, noise_grids=None):
    return GSPILikelihood(lambda: tables, n_goals=10, strengths=(20.0, 45.0), alphas=ALPHAS,
                          agent_names=("orange", "purple"), goal_labels=[[f"g{k}" for k in range(10)]] * 2,
                          observer=OBSERVER, noise_grids=noise_grids)


def test_the_likelihood_object_reads_its_grid_with_and_without_levels(synthetic_tables):
    from flatland_ppl.gspi.tables import Tables

    tables = Tables(**tables_of(synthetic_tables))
    plain = likelihood(tables)
    steps = np.asarray(step_log_likelihoods(tables._asdict(), ALPHAS, OBSERVER))
    np.testing.assert_allclose(plain.step_log_likelihoods(), steps, rtol=1e-12)
    np.testing.assert_allclose(plain(jnp.array([1, 2]), jnp.array([0, 1]), jnp.array([2, 0])),
                               steps.sum(axis=0)[1, 0, 2, 2, 1, 0], rtol=1e-12)
    noisy = likelihood(tables, {"beta": (5.0, 20.0)})
    levels = np.asarray(noisy.step_log_likelihoods())
    assert levels.shape == steps.shape + (2,)
    np.testing.assert_allclose(noisy((3, 4), (1, 1), (1, 2), beta=1), levels.sum(axis=0)[3, 1, 1, 4, 1, 2, 1],
                               rtol=1e-12)
    host = noisy.host_step_log_likelihoods()  # the same values, a view of the noise-major steps: no copy
    np.testing.assert_array_equal(host, levels)
    assert np.shares_memory(host, np.asarray(noisy.noise_major_steps())) and not host.flags.c_contiguous
    np.testing.assert_array_equal(plain.host_step_log_likelihoods(), np.asarray(plain.step_log_likelihoods()))
    with pytest.raises(SettingsError, match=r"^GSPI likelihood: the model file declares the noise levels \['beta'\]; "
                       r"the model passed none$"):
        noisy((3, 4), (1, 1), (1, 2))
    noisy.release()
    assert noisy._grid is None and noisy._steps is None and noisy._host_tables is None


def test_noise_levels_given_as_integers_are_floats():
    from flatland_ppl.gspi.contraction import noise_combinations

    out = noise_combinations(OBSERVER, {"beta": (5, 20)})
    assert out["beta"].dtype == np.float64 and out["beta"].tolist() == [5.0, 20.0]


def test_the_noise_major_layout_holds_the_same_logs_as_the_steps_first_one(synthetic_tables):
    """The contraction takes the log (and adds the kernel's shift back) inside its map over the noise pairs for
    the noise-major layout, after it for the steps-first one: the same values but for the last bit of a few
    (XLA's vectorised log rounds a few elements differently by their place in the array: 72 of 115,200 here,
    before that change as after it; on the demo the noise-major values were bit-identical before and after)."""
    from flatland_ppl.gspi.contraction import noise_major_step_log_likelihoods, ordered_noise_grids, steps_first

    tables = tables_of(synthetic_tables)
    grids = {"lapse": (0.0, 0.2), "beta": (5.0, 40.0), "action_temperature": (0.05, 0.5),
             "objective_temperature": (0.1, 0.3)}
    major, total = noise_major_step_log_likelihoods(tables, ALPHAS, OBSERVER, grids)
    first = np.asarray(noisy_step_log_likelihoods(tables, ALPHAS, OBSERVER, grids))
    np.testing.assert_allclose(np.asarray(steps_first(major, ordered_noise_grids(grids))), first, rtol=1e-15, atol=0)
    np.testing.assert_allclose(np.asarray(total), first.sum(axis=0), rtol=1e-12)
