"""The pieces of GSPI's likelihood by hand: the action policy, the three physics kernels, the force scale's
shortcut and refusals, the noise-level combinations and the kernel-noise draws."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from flatland_ppl.errors import SettingsError
from flatland_ppl.gspi.contraction import (
    NOISE_SITES,
    action_policy,
    log_kernel,
    noise_combinations,
    physics_distance,
    sample_kernel_noise,
)
from flatland_ppl.settings import Observer


def test_the_action_policy_is_a_tempered_softmax_mixed_with_the_lapse():
    values = jnp.array([[0.0, np.log(3.0), 0.0, 0.0]])
    p = np.asarray(action_policy(values, action_temperature=1.0, lapse=0.2))
    np.testing.assert_allclose(p, [[0.8 / 6 + 0.05, 0.8 * 3 / 6 + 0.05, 0.8 / 6 + 0.05, 0.8 / 6 + 0.05]])
    sharp = np.asarray(action_policy(values, action_temperature=0.5, lapse=0.0))  # 3^2 : 1 : 1 : 1
    np.testing.assert_allclose(sharp, [[1 / 12, 9 / 12, 1 / 12, 1 / 12]])


def test_the_three_kernels_by_hand():
    d = jnp.array([0.0, 1.5])
    np.testing.assert_allclose(log_kernel(d, Observer(beta=2.0)), [0.0, -3.0])
    laplace = Observer(beta=2.0, kernel="laplace")
    np.testing.assert_allclose(log_kernel(d, laplace, state_dims=3), 3 * np.log(2.0) - 2.0 * np.asarray(d))
    mixture = Observer(beta=2.0, kernel="mixture", outlier=0.25, broad_beta=0.5)
    want = np.log(0.75 * 2.0 ** 3 * np.exp(-2.0 * np.asarray(d)) + 0.25 * 0.5 ** 3 * np.exp(-0.5 * np.asarray(d)))
    np.testing.assert_allclose(log_kernel(d, mixture, state_dims=3), want, rtol=1e-12)
    for kernel in ("laplace", "mixture"):
        with pytest.raises(SettingsError, match=rf"^the '{kernel}' kernel needs the state's dimensions "
                           r"\(state_dims\)$"):
            log_kernel(d, Observer(kernel=kernel))


def test_a_force_scale_of_one_is_the_tables_own_distance_and_another_needs_predictions():
    tables = {"distance": jnp.arange(4.0)}
    assert physics_distance(tables, 1.0) is tables["distance"]
    with pytest.raises(SettingsError, match=r"^a force scale other than 1 needs the predicted next states "
                       r"\(TableSettings\(keep_predictions=True\)\)$"):
        physics_distance(tables, 2.0)
    with pytest.raises(SettingsError, match="^a force scale other than 1 needs the velocity weight of the state "
                       "distance$"):
        physics_distance({**tables, "prediction_positions": None}, 2.0)


def test_a_force_scale_scales_each_pushs_predicted_effect_from_the_passive_motion():
    """One step, one strength each, one entity: every push predicts position (a_i + a_j, 0) and velocity 0,
    NOOP-NOOP (9, 9) predicts (18, 0); the observation is (18, 0). At scale c the prediction is
    18 + c (a_i + a_j - 18), so its distance is |c (a_i + a_j - 18)| plus the velocity term and mismatches."""
    a = np.arange(12.0)
    pos = np.zeros((1, 12, 12, 1, 1, 1, 2))
    pos[..., 0] = (a[:, None] + a[None, :])[None, :, :, None, None, None]
    tables = {"distance": jnp.zeros((1, 12, 12, 1, 1)), "prediction_positions": jnp.asarray(pos),
              "prediction_velocities": jnp.zeros_like(pos), "prediction_attached": jnp.zeros((1, 12, 12, 1, 1, 2)),
              "prediction_observed_positions": jnp.array([[[18.0, 0.0]]]),
              "prediction_observed_velocities": jnp.zeros((1, 1, 2)),
              "prediction_observed_attached": jnp.array([[0, 1]])}
    d = np.asarray(physics_distance(tables, 0.5, velocity_weight=0.1))
    want = 0.5 * np.abs(a[:, None] + a[None, :] - 18.0) + 1.0  # one mismatch of what is held
    np.testing.assert_allclose(d[0, :, :, 0, 0], want)
    traced = jax.jit(lambda s: physics_distance(tables, s, velocity_weight=0.1))
    np.testing.assert_allclose(np.asarray(traced(1.0)), 0.0)  # traced at 1: the table's own distance
    np.testing.assert_allclose(np.asarray(traced(0.5)), d)


def test_noise_combinations_vary_the_last_declared_site_fastest():
    observer = Observer(beta=7.0, lapse=0.1)
    out = noise_combinations(observer, {"lapse": (0.0, 0.2), "beta": (1.0, 2.0, 3.0)})
    assert list(out) == list(NOISE_SITES)
    np.testing.assert_array_equal(out["beta"], [1.0, 1.0, 2.0, 2.0, 3.0, 3.0])
    np.testing.assert_array_equal(out["lapse"], [0.0, 0.2] * 3)
    np.testing.assert_array_equal(out["action_temperature"], [observer.action_temperature] * 6)
    none = noise_combinations(observer, {})
    assert {k: v.tolist() for k, v in none.items()} == {k: [float(getattr(observer, k))] for k in NOISE_SITES}


def test_kernel_noise_has_the_gamma_norms_of_the_kernel():
    """Under exp(-beta d) over 2n dimensions, |dp| is Gamma(2n, 1/beta) and |dv| Gamma(2n, 1/(beta w)): means
    2n / beta and 2n / (beta w)."""
    rng = np.random.default_rng(0)
    observer = Observer(beta=4.0, kernel="laplace")
    draws = [sample_kernel_noise(rng, observer, n_entities=3, velocity_weight=0.5) for _ in range(4000)]
    assert draws[0][0].shape == (3, 2) and draws[0][1].shape == (3, 2)
    assert np.mean([np.linalg.norm(p) for p, _ in draws]) == pytest.approx(6 / 4.0, rel=0.03)
    assert np.mean([np.linalg.norm(v) for _, v in draws]) == pytest.approx(6 / 2.0, rel=0.03)
    outliers = Observer(beta=4.0, kernel="mixture", outlier=0.5, broad_beta=0.5)
    mixed = [np.linalg.norm(sample_kernel_noise(rng, outliers, n_entities=3, velocity_weight=1.0)[0])
             for _ in range(4000)]
    assert np.mean(mixed) == pytest.approx(0.5 * 6 / 4.0 + 0.5 * 6 / 0.5, rel=0.05)
    with pytest.raises(SettingsError, match=r"^the paper's exp\(-beta d\) kernel is not a density over the state: "
                       "nothing to sample$"):
        sample_kernel_noise(rng, Observer(), n_entities=3, velocity_weight=1.0)
