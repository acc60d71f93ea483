"""Exact GSPI on a real stimulus: enumeration against brute force on planner-and-physics tables, and the
prologue (``prepare``) every method shares."""

import textwrap

import numpy as np
import pytest

from flatland_ppl.errors import ModelError, SettingsError
from flatland_ppl.gspi.model_file import load_model_file
from flatland_ppl.gspi.prepare import prepare, site_names
from flatland_ppl.gspi.run import prior_grid, run_exact
from flatland_ppl.inference import enumerate_model
from flatland_ppl.physics import DEFAULT_ENTITIES, default_scene, make_scene
from flatland_ppl.settings import Execution, Observer, SearchBudget

SMALL_MODEL = textwrap.dedent('''
    import jax.numpy as jnp
    import numpyro
    import numpyro.distributions as dist

    STRENGTHS = (20.0, 30.0, 45.0)
    ALPHAS = (0.0, 1.0)
    E = {"enumerate": "parallel"}

    def model(likelihood):
        g, f, a = [], [], []
        for name in likelihood.agent_names:
            g.append(numpyro.sample(f"goal_{name}", dist.Categorical(logits=jnp.arange(likelihood.n_goals) / 5.0),
                                    infer=E))
            f.append(numpyro.sample(f"strength_{name}", dist.Categorical(probs=jnp.array([0.3, 0.3, 0.4])), infer=E))
            a.append(numpyro.sample(f"alpha_{name}", dist.Categorical(probs=jnp.array([0.6, 0.4])), infer=E))
        numpyro.factor("trajectory", likelihood(g, f, a))
    ''')
BUDGET = SearchBudget(simulations=6, depth=2)


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    path = tmp_path_factory.mktemp("model") / "small.py"
    path.write_text(SMALL_MODEL)
    return load_model_file(path)


def test_enumeration_matches_brute_force_on_a_real_stimulus(small, tiny_stimulus, tiny_tables, compiled_brute_force):
    """Enumeration against a loop over every hypothesis, with tables computed by the planner and physics."""
    prepared = prepare(tiny_stimulus.scene, small)
    lik = prepared.likelihood(lambda: tiny_tables)
    exact = enumerate_model(small.model, lik)
    brute = compiled_brute_force(small.model, lik)
    np.testing.assert_allclose(exact.log_joint, brute, rtol=1e-12, atol=1e-9)
    assert exact.log_evidence == pytest.approx(float(np.logaddexp.reduce(brute.ravel())), rel=1e-12)


def test_run_exact_is_the_enumeration_in_gspi_axis_order(small, tiny_stimulus, tiny_tables, tmp_path):
    run = run_exact(tiny_stimulus, small, budget=BUDGET, execution=Execution(workers=1, progress=False))
    for field in tiny_tables._fields:
        if field != "seconds":
            assert np.array_equal(getattr(run.tables, field), getattr(tiny_tables, field)), field
    assert run.log_joint.shape == (10, 3, 2, 10, 3, 2)
    np.testing.assert_allclose(run.step_log_likelihoods.sum(axis=0) + prior_grid(run.prepared), run.log_joint,
                               rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(np.exp(run.log_prior).sum(), 1.0, rtol=1e-12)
    assert run.times.tolist() == pytest.approx([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])


def test_a_finished_run_leaves_no_grid_in_memory(small, tiny_stimulus, tmp_path):
    """JAX's compilation caches keep the likelihood's table callback after a run; its grids must not stay with
    it (they grew memory by hundreds of MB per stimulus in a batch with noise sites)."""
    import gc

    import jax

    execution = Execution(workers=1, progress=False, cache_dir=tmp_path)

    def held() -> int:  # live JAX arrays shaped like a run's grids (other tests may hold some of their own)
        gc.collect()
        return sum(a.shape in shapes for a in jax.live_arrays())

    run = run_exact(tiny_stimulus, small, budget=BUDGET, execution=execution)
    shapes = {run.step_log_likelihoods.shape, run.log_joint.shape}
    del run
    before = held()
    for _ in range(2):
        run_exact(tiny_stimulus, small, budget=BUDGET, execution=execution)
        assert held() == before


def test_prepare_names_agents_labels_and_settles_the_observer(small):
    scene = default_scene()
    prepared = prepare(scene, small, observer={"beta": 5.0, "lapse": None})
    assert prepared.agent_names == ("orange", "purple")
    assert prepared.site_names == site_names(prepared.agent_names) == [
        "goal_orange", "strength_orange", "alpha_orange", "goal_purple", "strength_purple", "alpha_purple"]
    assert prepared.observer == Observer(beta=5.0) and prepared.n_goals == 10
    assert prepared.goal_labels[0][-2:] == ("help", "hinder") and len(prepared.goal_labels[0]) == 12
    assert prepare(scene, small, observer=Observer(lapse=0.2)).observer == Observer(lapse=0.2)
    assert prepared.tables.strengths == (20.0, 30.0, 45.0) and prepared.tables.budget == SearchBudget()
    continuous = prepare(scene, "models/gspi_continuous.py", lattice_levels=3)
    assert continuous.tables.strengths == pytest.approx((15.0, 30.0, 60.0)) and continuous.tables.keep_predictions


def test_prepare_refuses_what_gspi_cannot_read(small):
    one_agent = make_scene("empty", [(5.0, 5.0), (15.0, 15.0)], [1.0, 1.0], entities=DEFAULT_ENTITIES[1:])
    with pytest.raises(ModelError, match="GSPI needs exactly 2 agents; the scene has 1"):
        prepare(one_agent, small)
    with pytest.raises(SettingsError, match="unknown setting"):
        prepare(default_scene(), small, observer={"temperature": 1.0})
    with pytest.raises(SettingsError, match=r"lapse = 1.0 must be in \[0, 1\)"):
        prepare(default_scene(), small, observer={"lapse": 1.0})


def test_a_latent_noise_level_cannot_be_fixed_by_an_override():
    with pytest.raises(ModelError, match="beta is a latent site of this model file"):
        prepare(default_scene(), None, observer={"beta": 5.0})
    assert prepare(default_scene(), None, observer={"own_weight_when_social": 0.5}).observer.own_weight_when_social == 0.5


def test_the_table_cache_written_in_the_background_serves_the_next_run(small, tiny_stimulus, tmp_path, monkeypatch):
    """The tables are saved in a thread while the contraction runs; a second run in the same process waits
    for that write and reads the file instead of planning again, and reads the same tables."""
    from flatland_ppl.gspi import tables as tables_module

    execution = Execution(workers=1, progress=False, cache_dir=tmp_path)
    first = run_exact(tiny_stimulus, small, budget=BUDGET, execution=execution)
    planned = []
    real = tables_module.run_step_jobs
    monkeypatch.setattr(tables_module, "run_step_jobs", lambda *a, **k: planned.append(1) or real(*a, **k))
    second = run_exact(tiny_stimulus, small, budget=BUDGET, execution=execution)
    assert planned == [] and len(list(tmp_path.glob("tables_*.npz"))) == 1
    tables_module.wait_for_cache_writes()
    assert not list(tmp_path.glob(".*tmp*")) and not tables_module._WRITING  # no write left behind
    for a, b in zip(first.tables, second.tables):
        np.testing.assert_array_equal(a, b)
