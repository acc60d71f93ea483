"""Continuous strengths: the lattice likelihood against the grid, interpolation, Rao–Blackwellised importance
sampling against exact enumeration and quadrature, diagnostics, model-file errors, determinism, outputs."""

import inspect
import json
import math
import textwrap
import warnings
from dataclasses import replace

import jax
import numpy as np
import numpyro.distributions as dist
import pytest
import xarray as xr
from numpyro import handlers
from numpyro.infer.util import log_density

from flatland_ppl.errors import ModelError
from flatland_ppl.gspi.continuous import (
    ContinuousLikelihood,
    LatticeTables,
    check_sites,
    filtered_label_posterior,
    interpolated_distance,
    lattice_arrays,
    paired_step_log_likelihoods,
    particles_from_importance,
    run_continuous,
    strength_lattice,
)
from flatland_ppl.gspi.contraction import GSPILikelihood, step_log_likelihoods
from flatland_ppl.gspi.model_file import load_model_file
from flatland_ppl.gspi.prepare import prepare
from flatland_ppl.gspi.tables import (
    Predictions,
    Tables,
    TableSettings,
    compute_tables,
    compute_tables_with_predictions,
    objective_indices,
    objective_lists,
    tables_key,
)
from flatland_ppl.inference import EnumerationError, enumerate_model
from flatland_ppl.inference.enumerate import enumerate_given
from flatland_ppl.inference.importance import (
    ImportanceSamplingWarning,
    effective_sample_size,
    gaussian_proposal,
    importance_sample,
    pareto_k,
)
from flatland_ppl.physics import default_scene
from flatland_ppl.results.datatree import from_particles
from flatland_ppl.results.particles import plain_language_continuous, summarise_continuous, to_json_continuous
from flatland_ppl.results.plots import plot_strength_posterior
from flatland_ppl.settings import Execution, Observer, SearchBudget

G, VW = 10, 0.1
ALPHAS = (-1.0, 0.0, 1.0)
POLICY = Observer(action_temperature=0.1)
NAMES = tuple(default_scene().entities[a].name for a in default_scene().agent_indices)


def synthetic_lattice(rng, *, T=3, lattice=(15.0, 30.0, 60.0), n=3, spread=0.05):
    """Random but valid lattice tables whose ``distance`` is computed from the predictions as the host does."""
    scene = default_scene()
    objs = objective_lists(scene)
    O = max(len(o) for o in objs)
    own, helped, hindered = objective_indices(scene, objs)
    L = len(lattice)
    obs_p, obs_v = rng.normal(size=(T, n, 2)), rng.normal(size=(T, n, 2))
    obs_a = rng.integers(-1, 1, size=(T, 2))
    pos = obs_p[:, None, None, None, None] + rng.normal(scale=spread, size=(T, 12, 12, L, L, n, 2))
    vel = obs_v[:, None, None, None, None] + rng.normal(scale=4 * spread, size=(T, 12, 12, L, L, n, 2))
    att = np.where(rng.random((T, 12, 12, L, L, 2)) < 0.1, 0, obs_a[:, None, None, None, None])
    pred = Predictions(pos, vel, att, obs_p, obs_v, obs_a)
    return LatticeTables(np.asarray(lattice), _tables_from(pred, rng.normal(scale=0.2, size=(2, T, L, O, 12)),
                                                           rng.normal(size=(2, T, L, O, G)),
                                                           rng.normal(size=(2, T, L, O, G)), own, helped, hindered),
                         pred, VW)


def _tables_from(pred, values, d_own, d_other, own, helped, hindered):
    T = pred.positions.shape[0]

    def norm(a, b):
        return np.linalg.norm((a - b[:, None, None, None, None]).reshape(a.shape[:5] + (-1,)), axis=-1)

    distance = (norm(pred.positions, pred.observed_positions) + VW * norm(pred.velocities, pred.observed_velocities)
                + (pred.attached != pred.observed_attached[:, None, None, None, None]).sum(-1))
    return Tables(distance=distance, action_values=values, delta_own=d_own, delta_other=d_other, own_objective=own,
                  help_objective=helped, hinder_objective=hindered, steps=np.arange(T), seconds=np.zeros((T, 2)))


def paired(lt, f_i, f_j, **policy):
    return np.asarray(paired_step_log_likelihoods(lattice_arrays(lt), np.asarray(f_i, float), np.asarray(f_j, float),
                                                  ALPHAS, POLICY.replace(**policy), velocity_weight=lt.velocity_weight))


def grid_at_lattice_points(lt, **policy):
    """(T, N, G, K, G, K) of step_log_likelihoods at every lattice pair (x, y), N = L * L, and the forces."""
    grid = np.asarray(step_log_likelihoods(lt.tables._asdict(), ALPHAS, POLICY.replace(**policy)))  # (T,G,F,K,G,F,K)
    L = len(lt.lattice)
    x, y = np.repeat(np.arange(L), L), np.tile(np.arange(L), L)
    return np.moveaxis(grid[:, :, x, :, :, y, :], 0, 1), lt.lattice[x], lt.lattice[y]


@pytest.mark.parametrize("w_social", [0.0, 0.7])
def test_paired_likelihood_equals_the_grid_at_lattice_points(w_social):
    lt = synthetic_lattice(np.random.default_rng(0))
    ref, f_i, f_j = grid_at_lattice_points(lt, own_weight_when_social=w_social, objective_temperature=0.3)
    got = paired(lt, f_i, f_j, own_weight_when_social=w_social, objective_temperature=0.3)
    assert got.shape == ref.shape == (3, 9, G, 3, G, 3)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9)


def test_outside_the_range_the_likelihood_is_zero():
    lt = synthetic_lattice(np.random.default_rng(1))
    ll = paired(lt, [14.9, 30.0, 30.0, 60.0], [30.0, 60.1, 30.0, 15.0])
    assert np.all(ll[:, :2] == -np.inf) and np.all(np.isfinite(ll[:, 2:]))


def linear_world(rng, lattice, f_true, *, T=2, n=3, slope=0.7, offset=1.0):
    """Entity k moves by slope * log(f_k / f_true[k]) (exactly bilinear in log f); action pairs other than the
    observed one predict states ``offset`` away."""
    L = len(lattice)
    obs_p, obs_v = rng.normal(size=(T, n, 2)), rng.normal(size=(T, n, 2))
    logs = np.log(np.asarray(lattice))
    shape = (T, 12, 12, L, L, n, 2)
    pos = np.broadcast_to(obs_p[:, None, None, None, None], shape).copy()
    vel = np.broadcast_to(obs_v[:, None, None, None, None], shape).copy()
    for k in range(2):  # entity k moves with agent k's force
        shift = (slope * (logs - math.log(f_true[k]))).reshape((1, 1, 1, L, 1) if k == 0 else (1, 1, 1, 1, L))
        pos[..., k, 0] += shift
        vel[..., k, 1] += 2.0 * shift
    actions = rng.integers(12, size=(T, 2))
    other = np.ones((T, 12, 12), dtype=bool)
    other[np.arange(T), actions[:, 0], actions[:, 1]] = False
    pos[other] += offset  # every other action pair predicts a state far from the observed one
    att = np.full((T, 12, 12, L, L, 2), -1)
    return Predictions(pos, vel, att, obs_p, obs_v, np.full((T, 2), -1)), actions


def test_interpolated_prediction_recovers_the_true_force_between_lattice_points():
    lattice = strength_lattice((15.0, 60.0), 4)
    f_true = (33.0, 22.0)  # both strictly between lattice levels
    pred, actions = linear_world(np.random.default_rng(2), lattice, f_true)
    arrays = lattice_arrays(synthetic_lattice(np.random.default_rng(2), T=2, lattice=lattice)._replace(
        predictions=pred))
    d = interpolated_distance(arrays, np.array([f_true[0]]), np.array([f_true[1]]), velocity_weight=VW)
    d = np.asarray(d)[..., 0]
    T = d.shape[0]
    assert np.abs(d[np.arange(T), actions[:, 0], actions[:, 1]]).max() < 1e-9  # the state is linear in log f
    # the observed-action distance grows monotonically away from the true force (agent i; agent j fixed)
    f = np.geomspace(15.0, 60.0, 201)
    d = np.asarray(interpolated_distance(arrays, f, np.full_like(f, f_true[1]), velocity_weight=VW))
    d_obs = d[np.arange(T), actions[:, 0], actions[:, 1]].sum(axis=0)
    below, above = f < f_true[0], f > f_true[0]
    assert np.all(np.diff(d_obs[below]) < 0) and np.all(np.diff(d_obs[above]) > 0)


def test_interpolation_is_monotone_and_bounded_between_lattice_points():
    """A smooth case: the observed action's value rises linearly in log f; the log-likelihood rises with f and
    stays between its values at the bracketing lattice levels."""
    rng = np.random.default_rng(3)
    lattice = strength_lattice((15.0, 60.0), 4)
    pred, actions = linear_world(rng, lattice, (30.0, 30.0), slope=0.0, offset=5.0)  # physics: force-independent
    lt = synthetic_lattice(rng, T=2, lattice=lattice)
    values = np.zeros_like(lt.tables.action_values)
    logs = np.log(np.asarray(lattice))
    for t in range(2):
        values[0, t, :, :, actions[t, 0]] = 2.0 * (logs - logs[0])[:, None]
    lt = lt._replace(predictions=pred, tables=_tables_from(pred, values, lt.tables.delta_own, lt.tables.delta_other,
                                                           lt.tables.own_objective, lt.tables.help_objective,
                                                           lt.tables.hinder_objective))
    f = np.geomspace(15.0, 60.0, 61)
    ll = paired(lt, f, np.full_like(f, 30.0)).sum(axis=0)[:, 0, 1, 0, 1]  # a neutral hypothesis
    assert np.all(np.diff(ll) > 0)
    at_levels = paired(lt, np.asarray(lattice), np.full(4, 30.0)).sum(axis=0)[:, 0, 1, 0, 1]
    cell = np.clip(np.searchsorted(lattice, f, side="right") - 1, 0, 2)
    assert np.all(ll >= at_levels[cell] - 1e-12) and np.all(ll <= at_levels[cell + 1] + 1e-12)


# -- a real stimulus -----------------------------------------------------------------------------------------

LATTICE3 = strength_lattice((15.0, 60.0), 3)
SMALL = SearchBudget(simulations=4, depth=2)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory, tiny_stimulus, tiny_stimulus_path):
    """The tiny stimulus and its lattice tables (3 levels, tiny planner), cached for run_continuous."""
    root = tmp_path_factory.mktemp("continuous")
    settings = TableSettings(strengths=LATTICE3, budget=SMALL, keep_predictions=True)
    tables, pred = compute_tables_with_predictions(tiny_stimulus, settings, Execution(workers=1, cache_dir=root / "cache",
                                                                                     progress=False))
    (root / "tiny.npz").symlink_to(tiny_stimulus_path)
    return tiny_stimulus, LatticeTables(np.asarray(LATTICE3), tables, pred, settings.velocity_weight), root


def test_real_stimulus_lattice_points_match_the_host_grid(tiny):
    stim, lt, _ = tiny
    ref, f_i, f_j = grid_at_lattice_points(lt, action_temperature=0.05)
    got = paired(lt, f_i, f_j, action_temperature=0.05)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9)
    # keeping the predictions changes neither the tables nor, when off, the cache key
    plain = TableSettings(strengths=LATTICE3, budget=SMALL)
    assert tables_key(stim, plain) != tables_key(stim, replace(plain, keep_predictions=True))
    again = compute_tables(stim, plain, Execution(workers=1, progress=False))
    for field in ("distance", "action_values", "delta_own", "delta_other"):
        np.testing.assert_array_equal(getattr(again, field), getattr(lt.tables, field))


def _likelihood(lt, mf, observer=None, **kw):
    return ContinuousLikelihood(lambda: lt, n_goals=G, lattice=lt.lattice, alphas=mf.alphas, agent_names=NAMES,
                                goal_labels=[[f"goal {k}" for k in range(G)]] * 2, velocity_weight=lt.velocity_weight,
                                observer=(observer or mf.observer).replace(**kw))


def test_log_evidence_agrees_with_quadrature(tiny):
    """IS (adaptive proposal, beta = 20) against a midpoint rule on a 50 x 50 grid in log force (converged to
    1e-3: 40, 80 and 120 points agree that closely): the difference must be within 4 standard errors of the
    IS estimate (delta method) plus 0.01."""
    _, lt, _ = tiny
    mf = load_model_file("models/gspi_continuous.py")
    lik = _likelihood(lt, mf, beta=20.0)
    lo, hi = mf.strength_range
    edges = np.linspace(math.log(lo), math.log(hi), 51)
    u = 0.5 * (edges[1:] + edges[:-1])
    ui, uj = np.repeat(u, len(u)), np.tile(u, len(u))
    ll = np.asarray(lik.log_likelihood(np.exp(ui), np.exp(uj))).reshape(len(ui), -1)
    log_marg = np.logaddexp.reduce(ll, axis=1) - 2 * math.log(G * len(mf.alphas))  # uniform goal/alpha priors
    prior = inspect.unwrap(mf.model).__globals__["strength_prior"]()
    log_prior = np.asarray(prior.log_prob(np.exp(ui)) + prior.log_prob(np.exp(uj))) + ui + uj  # density in log f
    quad = float(np.logaddexp.reduce(log_marg + log_prior) + 2 * math.log(edges[1] - edges[0]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ImportanceSamplingWarning)
        res = importance_sample(jax.random.PRNGKey(0), mf.model, lik, n_particles=1000, proposal="adaptive")
    w = np.exp(res.log_weights - res.log_weights.max())
    se = w.std() / (w.mean() * math.sqrt(len(w)))
    assert abs(res.log_evidence - quad) < 4 * se + 0.01, (res.log_evidence, quad, se)
    assert res.ess > 150 and se < 0.1


def test_run_continuous_on_a_tiny_stimulus(tiny, tmp_path):
    stim, _, root = tiny
    run = run_continuous(stim, "models/gspi_continuous.py", particles=300, proposal="adaptive", lattice_levels=3,
                         budget=SMALL, execution=Execution(workers=1, cache_dir=root / "cache", progress=False))
    summary, particles, mf = summarise_continuous(run), run.particles, run.prepared.model
    assert mf.continuous and particles.strengths.shape == (300, 2)
    assert particles.log_joint.shape == (300, G, 3, G, 3) and particles.discrete_posterior.shape == (300, G, 3, G, 3)
    np.testing.assert_allclose(summary.goal_label_probs.sum(axis=1), 1.0, rtol=1e-9)
    assert summary.timeline_probs.shape == (6, 2, 12)
    np.testing.assert_allclose(summary.timeline_probs[-1], summary.goal_label_probs, atol=1e-9)  # all steps seen
    assert summary.strength_comparison_probs.sum() == pytest.approx(1.0)
    assert np.all(summary.strength_quantiles[:, 0] <= summary.strength_quantiles[:, -1])
    assert 15.0 <= summary.strength_mean.min() and summary.strength_mean.max() <= 60.0
    lines = plain_language_continuous(summary)
    assert any(line.startswith(f"{NAMES[0]}: strength ") for line in lines) and "ESS" in lines[-1]
    payload = json.loads(json.dumps(to_json_continuous(summary)))
    assert payload["schema"] == "flatland-gspi-summary/1" and payload["diagnostics"]["n_particles"] == 300
    dt = from_particles(run, summary, draws=200, seed=0)
    dt.to_netcdf(tmp_path / "posterior.nc")
    tree = xr.open_datatree(tmp_path / "posterior.nc")
    assert {"posterior", "prior", "log_likelihood", "sample_stats", "probabilities"} <= set(tree.children)
    for name in NAMES:
        draws = tree["posterior"][f"strength_{name}"].values
        assert draws.shape == (4, 50) and set(np.unique(draws)) <= set(particles.strengths[:, NAMES.index(name)])
        assert set(np.unique(tree["posterior"][f"alpha_{name}"].values)) <= set(mf.alphas)
    assert tree["sample_stats"].attrs["ess"] == pytest.approx(particles.ess)
    plot_strength_posterior(particles, tmp_path / "strength.png", truth=stim.ground_truth)
    assert (tmp_path / "strength.png").stat().st_size > 0


# -- importance sampling against exact answers (synthetic tables) ---------------------------------------------

POINTS_MODEL = '''
import jax.numpy as jnp
import numpyro
import numpyro.distributions as dist

STRENGTH_RANGE = (15.0, 60.0)
ALPHAS = (-1.0, 0.0, 1.0)
LEVELS = jnp.array({levels})
E = {{"enumerate": "parallel"}}

def model(likelihood):
    g, f, a = [], [], []
    for name in likelihood.agent_names:
        g.append(numpyro.sample(f"goal_{{name}}", dist.Categorical(logits=jnp.arange(likelihood.n_goals) / 5.0), infer=E))
        {strength}
        a.append(numpyro.sample(f"alpha_{{name}}", dist.Categorical(probs=jnp.array([0.2, 0.3, 0.5])), infer=E))
    numpyro.factor("trajectory", likelihood(g, f, a))
'''
MIXTURE = ('f.append(numpyro.sample(f"strength_{name}", dist.MixtureSameFamily(dist.Categorical(probs=jnp.array('
           '[0.3, 0.7])), dist.Normal(LEVELS, 1e-6 * LEVELS))))')
GRID = 'f.append(numpyro.sample(f"strength_{name}", dist.Categorical(probs=jnp.array([0.3, 0.7])), infer=E))'


def _write(tmp_path, name, text):
    path = tmp_path / f"{name}.py"
    path.write_text(text)
    return load_model_file(path)


def test_importance_sampling_converges_to_enumeration(tmp_path):
    """A strength prior concentrated on two lattice levels: IS must reproduce the enumerated grid model."""
    lattice = strength_lattice((15.0, 60.0), 5)
    levels = [lattice[1], lattice[3]]
    lt = synthetic_lattice(np.random.default_rng(4), T=2, lattice=lattice, spread=0.03)
    cont = _write(tmp_path, "points", POINTS_MODEL.format(levels=levels, strength=MIXTURE))
    grid = _write(tmp_path, "grid", POINTS_MODEL.format(levels=levels, strength=GRID).replace(
        "STRENGTH_RANGE = (15.0, 60.0)", f"STRENGTHS = {tuple(levels)}"))
    sub = lt.tables._replace(**{k: getattr(lt.tables, k)[:, :, [1, 3]] for k in ("action_values", "delta_own",
                                                                                "delta_other")},
                             distance=lt.tables.distance[:, :, :, [1, 3]][:, :, :, :, [1, 3]])
    exact = enumerate_model(grid.model, GSPILikelihood(lambda: sub, n_goals=G, strengths=levels, alphas=ALPHAS,
                                                       agent_names=NAMES, goal_labels=[["g"] * G] * 2, observer=POLICY))
    res = importance_sample(jax.random.PRNGKey(1), cont.model, _likelihood(lt, cont, POLICY), n_particles=4000)
    assert res.continuous_sites == tuple(f"strength_{a}" for a in NAMES)
    particles = particles_from_importance(res, NAMES, (15.0, 60.0))
    w = particles.weights
    level = (particles.strengths > np.sqrt(levels[0] * levels[1])).astype(int)  # (N, 2) which point
    for k, site in enumerate(f"strength_{a}" for a in NAMES):
        assert w @ level[:, k] == pytest.approx(exact.marginal(site)[1], abs=0.03)
    post = particles.posterior
    for axis, site in ((1, f"alpha_{NAMES[0]}"), (3, f"alpha_{NAMES[1]}")):
        marginal = post.sum(axis=tuple(a for a in range(4) if a != axis))
        np.testing.assert_allclose(marginal, exact.marginal(site), atol=0.02)
    np.testing.assert_allclose(post.sum(axis=(1, 2, 3)), exact.marginal(f"goal_{NAMES[0]}"), atol=0.02)
    assert res.log_evidence == pytest.approx(exact.log_evidence, abs=0.05)


def test_flat_likelihood_gives_equal_weights_and_the_prior(tmp_path):
    mf = load_model_file("models/gspi_continuous.py")
    lt = synthetic_lattice(np.random.default_rng(5), T=2)
    pred = lt.predictions
    flat = pred._replace(positions=np.broadcast_to(pred.observed_positions[:, None, None, None, None],
                                                   pred.positions.shape),
                         velocities=np.broadcast_to(pred.observed_velocities[:, None, None, None, None],
                                                    pred.velocities.shape),
                         attached=np.broadcast_to(pred.observed_attached[:, None, None, None, None],
                                                  pred.attached.shape))
    lt = lt._replace(predictions=flat, tables=lt.tables._replace(action_values=np.zeros_like(lt.tables.action_values)))
    res = importance_sample(jax.random.PRNGKey(2), mf.model, _likelihood(lt, mf), n_particles=500)
    np.testing.assert_allclose(res.log_weights, 0.0, atol=1e-9)
    assert res.ess == pytest.approx(500) and res.pareto_k == -np.inf and res.warnings == ()
    assert res.log_evidence == pytest.approx(0.0, abs=1e-9)
    for k, site in enumerate(res.sites):
        axes = tuple(a for a in range(len(res.sites)) if a != k)
        np.testing.assert_allclose(res.posterior.sum(axis=axes), np.full(len(res.supports[k]), 1 / len(res.supports[k])),
                                   atol=1e-12)
    np.testing.assert_allclose(res.weights @ res.values, res.values.mean(axis=0), rtol=1e-12)


def test_enumerate_given_matches_log_density_cell_by_cell():
    mf = load_model_file("models/gspi_continuous.py")
    lik = _likelihood(synthetic_lattice(np.random.default_rng(6), T=2), mf)
    f = np.array([[18.0, 41.0], [33.0, 25.0], [59.0, 15.5]])
    sites = [f"strength_{a}" for a in NAMES]
    cond = enumerate_given(mf.model, {s: f[:, k] for k, s in enumerate(sites)}, lik)
    assert cond.log_joint.shape == (3, G, 3, G, 3)
    rng = np.random.default_rng(0)
    for _ in range(6):
        n, gi, ki, gj, kj = (int(rng.integers(m)) for m in cond.log_joint.shape)
        params = {sites[0]: f[n, 0], sites[1]: f[n, 1], cond.sites[0]: gi, cond.sites[1]: ki, cond.sites[2]: gj,
                  cond.sites[3]: kj}
        ref = float(log_density(handlers.seed(mf.model, jax.random.PRNGKey(0)), (lik,), {}, params)[0])
        assert cond.log_joint[n, gi, ki, gj, kj] == pytest.approx(ref, rel=1e-12, abs=1e-9)
    prior = inspect.unwrap(mf.model).__globals__["strength_prior"]()
    np.testing.assert_allclose(cond.log_given, np.asarray(prior.log_prob(f[:, 0]) + prior.log_prob(f[:, 1])),
                               rtol=1e-12)


def test_bad_proposals_warn():
    mf = load_model_file("models/gspi_continuous.py")
    lik = _likelihood(synthetic_lattice(np.random.default_rng(7), T=3), mf, beta=200.0)
    with pytest.warns(ImportanceSamplingWarning, match="effective sample size"):
        res = importance_sample(jax.random.PRNGKey(3), mf.model, lik, n_particles=400)
    assert res.ess_fraction < 0.1 and any("effective sample size" in w for w in res.warnings)
    # too narrow, in the wrong place: heavy-tailed weights
    exp = dist.transforms.ExpTransform()
    narrow = gaussian_proposal([math.log(50.0), math.log(17.0)], np.diag([0.05 ** 2, 0.05 ** 2]), [exp, exp],
                               name="narrow")
    with pytest.warns(ImportanceSamplingWarning) as record:
        res = importance_sample(jax.random.PRNGKey(4), mf.model, _likelihood(synthetic_lattice(
            np.random.default_rng(7), T=3), mf, beta=2.0), n_particles=400, proposal=narrow)
    assert res.pareto_k > 0.7 and res.proposal == "narrow"
    assert any("Pareto k" in str(w.message) for w in record) and any("Pareto k" in w for w in res.warnings)


def test_diagnostics_on_known_weights():
    assert effective_sample_size(np.zeros(10)) == pytest.approx(10)
    assert effective_sample_size(np.array([0.0] + [-np.inf] * 9)) == pytest.approx(1)
    uneven = np.log([0.4, 0.3, 0.2, 0.1]) + 7.0  # unnormalised: 1 / sum of the normalised weights squared
    assert effective_sample_size(uneven) == pytest.approx(1 / (0.4**2 + 0.3**2 + 0.2**2 + 0.1**2))
    rng = np.random.default_rng(0)
    assert pareto_k(rng.normal(scale=0.1, size=2000)) < 0.5
    assert pareto_k(rng.normal(scale=4.0, size=2000)) > 0.7


def test_same_seed_same_answer():
    mf = load_model_file("models/gspi_continuous.py")
    lik = _likelihood(synthetic_lattice(np.random.default_rng(8), T=2), mf)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ImportanceSamplingWarning)
        a, b, c = (importance_sample(jax.random.PRNGKey(s), mf.model, lik, n_particles=64, proposal="adaptive")
                   for s in (5, 5, 6))
    np.testing.assert_array_equal(a.values, b.values)
    np.testing.assert_array_equal(a.log_weights, b.log_weights)
    assert a.log_evidence == b.log_evidence
    assert not np.array_equal(a.values, c.values)


# -- model files ---------------------------------------------------------------------------------------------

HEAD = "import numpyro\nALPHAS = (0.0,)\ndef model(likelihood):\n    pass\n"


@pytest.mark.parametrize("text, message", [
    (HEAD + "STRENGTHS = (20.0,)\nSTRENGTH_RANGE = (15.0, 60.0)\n", "either STRENGTHS (a grid) or STRENGTH_RANGE"),
    (HEAD, "must define STRENGTHS (a tuple of numbers) or STRENGTH_RANGE"),
    (HEAD + "STRENGTH_RANGE = (0.0, 60.0)\n", "STRENGTH_RANGE must be positive"),
    (HEAD + "STRENGTH_RANGE = (-5.0, 60.0)\n", "STRENGTH_RANGE must be positive"),
    (HEAD + "STRENGTH_RANGE = (60.0, 15.0)\n", "needs lo < hi"),
    (HEAD + "STRENGTH_RANGE = (30.0, 30.0)\n", "needs lo < hi"),
    (HEAD + "STRENGTH_RANGE = (15.0, 30.0, 60.0)\n", "must be two numbers"),
    (HEAD + "STRENGTH_RANGE = 'wide'\n", "must be a tuple of numbers"),
])
def test_model_file_strength_errors(text, message, tmp_path):
    path = tmp_path / "m.py"
    path.write_text(text)
    with pytest.raises(ModelError) as err:
        load_model_file(path)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_model_files_grid_and_continuous():
    for name in ("gspi.py", "gspi_friendly.py"):
        mf = load_model_file(f"models/{name}")
        assert not mf.continuous and mf.strength_range is None and mf.strengths == (20.0, 30.0, 45.0)
    mf = load_model_file("models/gspi_continuous.py")
    assert mf.continuous and mf.strength_range == (15.0, 60.0) and mf.strengths == ()


@pytest.mark.parametrize("strength, message", [
    ('numpyro.sample(f"strength_{name}", dist.Categorical(probs=jnp.ones(3) / 3), infer=E)', "is discrete"),
    ('numpyro.sample(f"strength_{name}", dist.LogNormal(jnp.log(20.0 + 3 * g[-1]), 0.3))', "depends on the enumerated"),
])
def test_continuous_site_contract(strength, message, tmp_path):
    mf = _write(tmp_path, "bad", textwrap.dedent(f'''
        import jax.numpy as jnp, numpyro, numpyro.distributions as dist
        STRENGTH_RANGE = (15.0, 60.0)
        ALPHAS = (-1.0, 0.0, 1.0)
        E = {{"enumerate": "parallel"}}
        def model(likelihood):
            g, f, a = [], [], []
            for name in likelihood.agent_names:
                g.append(numpyro.sample(f"goal_{{name}}", dist.Categorical(probs=jnp.ones(likelihood.n_goals) / likelihood.n_goals), infer=E))
                f.append({strength})
                a.append(numpyro.sample(f"alpha_{{name}}", dist.Categorical(probs=jnp.ones(3) / 3), infer=E))
            numpyro.factor("trajectory", likelihood(g, f, a))
        '''))
    lik = _likelihood(synthetic_lattice(np.random.default_rng(9), T=2), mf)
    with pytest.raises((ModelError, EnumerationError), match=message):  # the GSPI check, or the engine's own
        check_sites(prepare(default_scene(), mf), lik)
        importance_sample(jax.random.PRNGKey(0), mf.model, lik, n_particles=20)


def test_grid_model_file_is_refused_by_run_continuous(tiny):
    stim, _, _ = tiny
    with pytest.raises(ModelError, match="STRENGTH_RANGE"):
        run_continuous(stim, "models/gspi.py", particles=10, budget=SMALL, execution=Execution(workers=1, progress=False))


def test_timeline_is_independent_of_the_particle_chunk():
    """The filtered posterior is chunk-size independent (streaming log-sum-exp over particle chunks)."""
    mf = load_model_file("models/gspi_continuous.py")
    lik = _likelihood(synthetic_lattice(np.random.default_rng(10), T=3), mf)
    res = importance_sample(jax.random.PRNGKey(7), mf.model, lik, n_particles=100)
    p = particles_from_importance(res, NAMES, (15.0, 60.0))
    whole = filtered_label_posterior(lik, p)
    lik.chunk = 16
    np.testing.assert_allclose(filtered_label_posterior(lik, p), whole, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(whole[-1], p.posterior, rtol=1e-9, atol=1e-12)


def test_likelihood_call_under_jit_matches_eager():
    """Model files call the likelihood with broadcast indices and forces; traced (jit/vmap) it must agree."""
    mf = load_model_file("models/gspi_continuous.py")
    lik = _likelihood(synthetic_lattice(np.random.default_rng(11), T=2), mf)
    goals = [np.arange(G)[:, None], np.array([3])]
    alphas = [np.array([0]), np.arange(3)[:, None, None]]
    f = np.array([17.0, 30.0, 52.0])[:, None, None, None]

    def call(f_i, f_j):
        return lik(goals, [f_i, f_j], alphas)

    eager = np.asarray(call(f, f[::-1]))
    assert eager.shape == (3, 3, G, 1)
    np.testing.assert_allclose(np.asarray(jax.jit(call)(f, f[::-1])), eager, rtol=1e-12)
    direct = np.asarray(lik.log_likelihood(f.ravel(), f[::-1].ravel()))  # (N, G, K, G, K)
    np.testing.assert_allclose(eager[:, :, :, 0], np.moveaxis(direct[:, :, 0, 3, :], -1, 1), rtol=1e-12)


# -- SMC over continuous strengths, and the CLI ----------------------------------------------------------------

def test_continuous_smc_agrees_with_importance_sampling(tiny):
    """Rao–Blackwellised SMC (600 particles) against adaptive IS (4000): strength means within 1.5 (forces of
    15-60; posterior sd ~ 4-6), goal labels within 0.06, log evidence within 0.4, after every step for goals."""
    stim, _, root = tiny
    kw = dict(lattice_levels=3, budget=SMALL, execution=Execution(workers=1, cache_dir=root / "cache", progress=False))
    ref = summarise_continuous(run_continuous(stim, "models/gspi_continuous.py", particles=4000, proposal="adaptive",
                                              **kw))
    run = run_continuous(stim, "models/gspi_continuous.py", method="smc", particles=600, **kw)
    got, particles = summarise_continuous(run), run.particles
    smc = particles.smc
    assert smc.resampled.any() and np.nanmax(smc.acceptance) > 0.05  # the moves ran and moved particles
    np.testing.assert_allclose(got.strength_mean, ref.strength_mean, atol=1.5)
    np.testing.assert_allclose(got.timeline_probs, ref.timeline_probs, atol=0.06)
    assert got.log_evidence == pytest.approx(ref.log_evidence, abs=0.4)
    assert smc.log_evidence.shape == smc.ess.shape == (stim.n_decisions,)
    assert np.all((1.0 <= smc.ess) & (smc.ess <= 600))  # an effective sample size counts particles: 1 to N
    np.testing.assert_array_equal(smc.resampled, smc.ess < 0.5 * 600)  # resampled below half the particles
    p2 = run_continuous(stim, "models/gspi_continuous.py", method="smc", particles=600, **kw).particles
    np.testing.assert_array_equal(p2.strengths, particles.strengths)  # determinism given the seed


def test_cli_continuous_methods(tiny, tmp_path, capsys):
    from flatland_ppl.cli import main

    stim, _, root = tiny
    common = ["--model", "models/gspi_continuous.py", "--simulations", "4", "--depth", "2", "--workers", "1",
              "--lattice-levels", "3", "--particles", "200", "--draws", "100"]
    for method in ("is", "smc"):
        out = tmp_path / method
        assert main(["infer", str(root / "tiny.npz"), "--method", method, "--out", str(out), *common]) == 0
        summary = json.loads((out / "summary.json").read_text())
        assert summary["method"] == method and "continuous_strengths" in summary
        for name in ("posterior.nc", "posterior.png", "strength.png", "timeline.png"):
            assert (out / name).stat().st_size > 0
    assert (tmp_path / "smc" / "smc_diagnostics.png").exists() and "smc" in summary
    capsys.readouterr()
    assert main(["infer", str(root / "tiny.npz"), "--out", str(tmp_path / "e"), *common]) == 2
    assert "exact enumeration cannot sum over: use --method is or --method smc" in capsys.readouterr().err
