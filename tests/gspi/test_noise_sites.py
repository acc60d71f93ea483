"""The observer's noise as latent sites: the contraction over noise levels against one contraction per level,
the kernels by hand, enumeration against brute force, sampling from the kernel, model-file errors, summaries."""

import textwrap

import jax.numpy as jnp
import numpy as np
import pytest

from flatland_ppl.errors import ModelError
from flatland_ppl.gspi.contraction import (
    log_kernel,
    noise_combinations,
    noisy_step_log_likelihoods,
    sample_kernel_noise,
    step_log_likelihoods,
)
from flatland_ppl.gspi.model_file import load_model_file
from flatland_ppl.inference import enumerate_model
from flatland_ppl.results.summary import plain_language, summarise_posterior, to_json
from flatland_ppl.settings import Observer

ALPHAS = (-1.0, 0.0, 1.0)
D = 12  # the state dimensions of a scene with 3 entities


def test_the_contraction_over_levels_is_one_contraction_per_level(synthetic_tables):
    tables = synthetic_tables(np.random.default_rng(0))._asdict()
    observer = Observer(kernel="laplace", own_weight_when_social=1.0)
    grids = {"beta": (5.0, 20.0), "action_temperature": (0.05, 0.3, 1.0), "lapse": (0.05, 0.2)}
    noisy = np.asarray(noisy_step_log_likelihoods(tables, ALPHAS, observer, grids, state_dims=D))
    assert noisy.shape == (3, 10, 2, 3, 10, 2, 3, 2, 3, 2)
    for b, beta in enumerate(grids["beta"]):
        for t, tau in enumerate(grids["action_temperature"]):
            for k, lapse in enumerate(grids["lapse"]):
                one = step_log_likelihoods(tables, ALPHAS, observer.replace(beta=beta, action_temperature=tau,
                                                                           lapse=lapse), state_dims=D)
                np.testing.assert_allclose(noisy[..., b, t, k], np.asarray(one), rtol=1e-12, atol=1e-10)
    combos = noise_combinations(observer, {"lapse": (0.1, 0.2)})
    assert combos["lapse"].tolist() == [0.1, 0.2] and combos["beta"].tolist() == [20.0, 20.0]


def test_the_kernels_by_hand():
    d = jnp.asarray([0.0, 0.3, 2.0])
    np.testing.assert_allclose(log_kernel(d, Observer(beta=10.0)), [0.0, -3.0, -20.0])
    laplace = Observer(beta=10.0, kernel="laplace")
    np.testing.assert_allclose(log_kernel(d, laplace, state_dims=D), D * np.log(10.0) - 10.0 * np.asarray(d))
    mix = Observer(beta=10.0, kernel="mixture", outlier=0.1, broad_beta=1.0)
    hand = np.log(0.9 * 10.0 ** D * np.exp(-10.0 * np.asarray(d)) + 0.1 * 1.0 ** D * np.exp(-np.asarray(d)))
    np.testing.assert_allclose(log_kernel(d, mix, state_dims=D), hand, rtol=1e-12)
    # the mixture's tail: at d = 5 the broad component carries it, far above the sharp kernel alone
    assert float(log_kernel(jnp.asarray(5.0), mix, state_dims=D)) > float(log_kernel(jnp.asarray(5.0), laplace,
                                                                                       state_dims=D)) + 10


def test_a_latent_beta_with_a_normalised_kernel_prefers_the_beta_that_fits():
    """With K = beta^D exp(-beta d) and every step at distance d, the likelihood peaks at beta = D / d."""
    d = jnp.asarray(0.5)
    ll = [float(log_kernel(d, Observer(beta=b, kernel="laplace"), state_dims=D)) for b in (6.0, 24.0, 96.0)]
    assert ll[1] > ll[0] and ll[1] > ll[2]  # D / d = 24


def test_kernel_noise_has_the_kernels_scale():
    rng = np.random.default_rng(0)
    draws = [sample_kernel_noise(rng, Observer(beta=20.0, kernel="laplace"), n_entities=3, velocity_weight=0.1)
             for _ in range(4000)]
    r_p = np.array([np.linalg.norm(p) for p, _ in draws])
    r_v = np.array([np.linalg.norm(v) for _, v in draws])
    assert r_p.mean() == pytest.approx(6 / 20, rel=0.03) and r_v.mean() == pytest.approx(6 / 2, rel=0.03)
    assert abs(np.mean([p[0, 0] for p, _ in draws])) < 0.01  # no preferred direction
    with pytest.raises(ValueError, match="not a density"):
        sample_kernel_noise(rng, Observer(), n_entities=3, velocity_weight=0.1)


NOISY_MODEL = textwrap.dedent('''
    import jax.numpy as jnp
    import numpyro
    import numpyro.distributions as dist
    from flatland_ppl import Observer

    STRENGTHS = (20.0, 45.0)
    ALPHAS = (-1.0, 0.0, 1.0)
    OBSERVER = Observer(kernel="mixture", own_weight_when_social=1.0)
    BETAS = (10.0, 40.0)
    LAPSES = (0.05, 0.3)
    E = {"enumerate": "parallel"}

    def model(likelihood):
        g, f, a = [], [], []
        for name in likelihood.agent_names:
            g.append(numpyro.sample(f"goal_{name}", dist.Categorical(logits=jnp.arange(likelihood.n_goals) / 4.0),
                                    infer=E))
            f.append(numpyro.sample(f"strength_{name}", dist.Categorical(probs=jnp.array([0.4, 0.6])), infer=E))
            a.append(numpyro.sample(f"alpha_{name}", dist.Categorical(probs=jnp.array([0.2, 0.5, 0.3])), infer=E))
        beta = numpyro.sample("beta", dist.Categorical(probs=jnp.array([0.7, 0.3])), infer=E)
        lapse = numpyro.sample("lapse", dist.Categorical(probs=jnp.array([0.5, 0.5])), infer=E)
        numpyro.factor("trajectory", likelihood(g, f, a, beta=beta, lapse=lapse))
    ''')


def test_enumeration_with_noise_sites_matches_brute_force(tmp_path, synthetic_tables, compiled_brute_force):
    from flatland_ppl.gspi.prepare import prepare
    from flatland_ppl.physics import default_scene

    path = tmp_path / "noisy.py"
    path.write_text(NOISY_MODEL)
    mf = load_model_file(path)
    assert mf.noise == {"beta": (10.0, 40.0), "lapse": (0.05, 0.3)}
    prepared = prepare(default_scene(), mf)
    assert prepared.site_names[-2:] == ["beta", "lapse"]
    tables = synthetic_tables(np.random.default_rng(5), T=2, F=2)
    lik = prepared.likelihood(lambda: tables)
    exact = enumerate_model(mf.model, lik)
    brute = compiled_brute_force(mf.model, lik)  # 14,400 hypotheses, one at a time
    assert exact.log_joint.shape == (10, 2, 3, 10, 2, 3, 2, 2)
    np.testing.assert_allclose(exact.log_joint, brute, rtol=1e-12, atol=1e-9)
    assert exact.log_evidence == pytest.approx(float(np.logaddexp.reduce(brute.ravel())), rel=1e-12)


HEAD = "import numpyro\nfrom flatland_ppl import Observer\nSTRENGTHS = (20.0,)\nALPHAS = (0.0,)\ndef model(l):\n    pass\n"


@pytest.mark.parametrize("extra, message", [
    ("BETAS = (5.0, 10.0)\n", r"a latent beta \(BETAS\) needs a kernel that is a density"),
    ("OBSERVER = Observer(kernel='laplace')\nBETAS = (5.0, -1.0)\n", "BETAS must hold levels > 0"),
    ("LAPSES = (0.1, 1.0)\n", r"LAPSES must hold levels in \[0, 1\)"),
    ("ACTION_TEMPERATURES = (0.1, 0.1)\n", "repeats a level"),
    ("ACTION_TEMPERATURES = ()\n", "non-empty tuple"),
])
def test_bad_noise_levels_are_refused(tmp_path, extra, message):
    path = tmp_path / "m.py"
    path.write_text(HEAD + extra)
    with pytest.raises(ModelError, match=message):
        load_model_file(path)


def test_continuous_strengths_take_a_fixed_observer(tmp_path):
    path = tmp_path / "m.py"
    path.write_text(HEAD.replace("STRENGTHS = (20.0,)", "STRENGTH_RANGE = (10.0, 50.0)") + "LAPSES = (0.1, 0.2)\n")
    with pytest.raises(ModelError, match="continuous strengths take a fixed observer"):
        load_model_file(path)


def test_the_summary_reports_the_noise_posterior():
    rng = np.random.default_rng(1)
    post = rng.dirichlet(np.ones(10 * 2 * 3 * 10 * 2 * 3 * 2)).reshape(10, 2, 3, 10, 2, 3, 2)
    post[..., 0] *= 3  # beta 10 three times as probable as 40, everywhere
    post /= post.sum()
    labels = [tuple(f"g{k}" for k in range(10)) + ("help", "hinder")] * 2
    s = summarise_posterior(post, log_evidence=-1.0, timeline_probs=np.zeros((1, 2, 12)), strengths=(20.0, 45.0),
                            alphas=ALPHAS, agent_names=("a", "b"), goal_labels=labels, times=np.array([0.1]),
                            noise_grids={"beta": (10.0, 40.0)})
    (site, levels, probs), = s.noise
    assert site == "beta" and levels == (10.0, 40.0) and probs[0] == pytest.approx(0.75, abs=0.02)
    assert to_json(s)["observer_posterior"]["beta"]["10"] == probs[0]
    assert any(line.startswith("observer: beta 10 p = .7") for line in plain_language(s))
    np.testing.assert_allclose(s.goal_label_probs.sum(axis=1), 1.0)


def test_a_force_scale_extrapolates_the_pushes_exactly_for_free_bodies():
    """s_hat(c f) = s_hat_0 + c (s_hat(f) - s_hat_0): the simulator pushed with 3 f agrees with the extrapolation
    from f to rounding, for free bodies (no contact), and at a scale of 1 the table's distance is returned."""
    from flatland_ppl.gspi.contraction import NOOP, physics_distance
    from flatland_ppl.physics import Simulator, make_scene, reset

    scene = make_scene("empty", [(5.0, 5.0), (15.0, 15.0), (10.0, 3.0)])
    sim = Simulator(scene)

    def after(actions, strengths):
        sim.restore(reset(scene))
        sim.advance(actions, strengths)
        return sim.snapshot()

    passive = after([NOOP, NOOP], [20.0, 30.0])
    for actions in ([0, 3], [5, NOOP], [2, 6]):
        base, tripled = after(actions, [20.0, 30.0]), after(actions, [60.0, 90.0])
        for field in ("positions", "velocities"):
            p0, p1, p3 = (getattr(s, field) for s in (passive, base, tripled))
            np.testing.assert_allclose(p0 + 3.0 * (p1 - p0), p3, atol=1e-9)
    # the distance from predicted states, by hand, for one synthetic step
    rng = np.random.default_rng(2)
    T, F, n = 1, 2, 3
    pos, vel = rng.normal(size=(T, 12, 12, F, F, n, 2)), rng.normal(size=(T, 12, 12, F, F, n, 2))
    att = np.full((T, 12, 12, F, F, 2), -1)
    obs_p, obs_v, obs_a = rng.normal(size=(T, n, 2)), rng.normal(size=(T, n, 2)), np.full((T, 2), -1)
    tables = {"distance": np.zeros((T, 12, 12, F, F)), "prediction_positions": pos, "prediction_velocities": vel,
              "prediction_attached": att, "prediction_observed_positions": obs_p,
              "prediction_observed_velocities": obs_v, "prediction_observed_attached": obs_a}
    assert physics_distance(tables, 1.0) is tables["distance"]
    got = np.asarray(physics_distance(tables, 2.0, velocity_weight=0.1))
    a, b, x, y = 4, 7, 1, 0
    p = pos[0, NOOP, NOOP, x, y] + 2 * (pos[0, a, b, x, y] - pos[0, NOOP, NOOP, x, y])
    v = vel[0, NOOP, NOOP, x, y] + 2 * (vel[0, a, b, x, y] - vel[0, NOOP, NOOP, x, y])
    hand = np.linalg.norm(p - obs_p[0]) + 0.1 * np.linalg.norm(v - obs_v[0])
    assert got[0, a, b, x, y] == pytest.approx(hand, rel=1e-12)
