"""Each agent's mass unknown to the observer (``MASS_FACTORS``; the default ``models/gspi_robust.py``): the
likelihood's sum over the mass factors against the sum written out by hand, the strength posterior by hand, the
timeline against the filtered posterior by hand, the DataTree's per-step log-likelihoods, SBC's simulated
strengths, and the model-file errors."""

import itertools
import textwrap
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from flatland_ppl.errors import ModelError
from flatland_ppl.gspi.contraction import GSPILikelihood
from flatland_ppl.gspi.model_file import load_model_file
from flatland_ppl.inference import enumerate_model
from flatland_ppl.results.summary import summarise_grid

MASS_MODEL = Path(__file__).parents[2] / "models" / "gspi_robust.py"
NOISE = {"beta": (10.0, 20.0, 40.0, 80.0), "action_temperature": (0.05, 0.3), "lapse": (0.05, 0.2),
         "objective_temperature": (0.05, 0.5), "force_scale": (1.0, 3.0)}
MASS_PRIOR = (0.25, 0.5, 0.25)  # mass x 1/1.5, x 1, x 1.5 ...
SHIFT = (1, 0, -1)  # ... moves like a push one strength level stronger, the same, one weaker
SHAPE = (2, 3, 3, 2, 3, 3, 4, 2, 2, 2, 2)


def demo():
    from flatland_ppl.physics.stimulus import load_stimulus

    return load_stimulus(Path(__file__).parents[2] / "docs" / "demo" / "stimulus.npz")


@pytest.fixture(scope="module")
def mass_model():
    return load_model_file(MASS_MODEL)


def likelihood_on(grid, mf):
    """The package's likelihood with a given log P(x | H) grid in place of the planner's tables."""
    lik = GSPILikelihood(None, n_goals=grid.shape[0], strengths=mf.strengths, alphas=mf.alphas,
                         agent_names=("a", "b"), goal_labels=[[f"g{k}" for k in range(grid.shape[0])]] * 2,
                         noise_grids=NOISE, mass_shifts=mf.mass_shifts, mass_prior=mf.mass_prior)
    lik._grid = jnp.asarray(grid)
    return lik


def prior(shape):
    """The default model's prior over the grid's hypotheses, written out: uniform goals, strengths and noise
    levels; alpha (hinder, neutral, help) at most one social agent, each social with P 1/3 in all."""
    alpha = np.array([[0.0, 1 / 6, 0.0],
                      [1 / 6, 1 / 3, 1 / 6],
                      [0.0, 1 / 6, 0.0]])  # [first agent's alpha, second's]
    p = np.ones(shape) / np.prod([shape[k] for k in (0, 1, 3, 4, *range(6, len(shape)))])
    return p * alpha[None, None, :, None, None, :, None, None, None, None, None]


def mixture_by_hand(grid):
    """sum over both agents' mass factors of p(m_i) p(m_j) exp(grid at the levels they read), written out."""
    out = np.zeros(grid.shape)
    for index in itertools.product(*(range(n) for n in grid.shape)):
        g0, f0, a0, g1, f1, a1, *noise = index
        out[index] = sum(MASS_PRIOR[m0] * MASS_PRIOR[m1] * np.exp(grid[(g0, min(max(f0 + SHIFT[m0], 0), 2), a0,
                                                                        g1, min(max(f1 + SHIFT[m1], 0), 2), a1,
                                                                        *noise)])
                         for m0 in range(3) for m1 in range(3))
    return out


def test_the_model_file_declares_the_factors_as_strength_level_shifts(mass_model):
    assert mass_model.mass_factors == (1 / 1.5, 1.0, 1.5) and mass_model.mass_prior == MASS_PRIOR
    assert mass_model.mass_shifts == SHIFT


def test_the_mass_factors_are_summed_out_as_written_by_hand(mass_model):
    grid = np.random.default_rng(3).normal(0.0, 3.0, size=SHAPE)
    result = enumerate_model(mass_model.model, likelihood_on(grid, mass_model))
    assert result.sites == ("goal_a", "strength_a", "alpha_a", "goal_b", "strength_b", "alpha_b", *NOISE)
    joint = prior(SHAPE) * mixture_by_hand(grid)
    np.testing.assert_allclose(result.posterior, joint / joint.sum(), rtol=1e-10, atol=1e-14)


def test_a_strong_light_agent_is_read_as_perhaps_a_weaker_one(mass_model):
    """Motion that only effective strengths (45, 20) explain: agent a is 45 at its mass or lighter (P 3/4), or 30
    and lighter (1/4); agent b is 20 at its mass or heavier (3/4), or 30 and heavier (1/4)."""
    grid = np.full(SHAPE, -200.0)
    grid[:, 2, :, :, 0] = 0.0
    result = enumerate_model(mass_model.model, likelihood_on(grid, mass_model))
    strength_a = result.posterior.sum(axis=tuple(k for k in range(len(SHAPE)) if k != 1))
    strength_b = result.posterior.sum(axis=tuple(k for k in range(len(SHAPE)) if k != 4))
    np.testing.assert_allclose(strength_a, [0.0, 0.25, 0.75], atol=1e-12)
    np.testing.assert_allclose(strength_b, [0.75, 0.25, 0.0], atol=1e-12)


def test_the_timeline_is_the_filtered_posterior_with_the_masses_summed_out_at_every_step(mass_model):
    """p(H | x_1..t) = p(H) sum_m p(m) prod_{s <= t} L_s(H at m's levels), by hand at every step, against the
    summary's timeline; without the masses in the timeline the first steps come out otherwise."""
    rng = np.random.default_rng(5)
    shape = (2, 3, 3, 2, 3, 3)
    steps = rng.normal(0.0, 2.0, size=(4, *shape))
    p_h = prior(shape + (1,) * 5).reshape(shape)
    labels = [["g0", "g1"]] * 2
    by_hand = []
    for t in range(1, 5):
        joint = p_h * mixture_by_hand(steps[:t].sum(axis=0))
        by_hand.append(joint / joint.sum())
    with np.errstate(divide="ignore"):  # hypotheses the prior rules out: log 0
        log_joint = np.log(p_h) + np.log(mixture_by_hand(steps.sum(axis=0)))
    masses = (mass_model.mass_shifts, mass_model.mass_prior)
    summary = summarise_grid(log_joint, steps, strengths=mass_model.strengths, alphas=mass_model.alphas,
                             agent_names=("a", "b"), goal_labels=labels, times=np.arange(1.0, 5.0), masses=masses)
    from flatland_ppl.results.summary import label_probs

    np.testing.assert_allclose(summary.timeline_probs, [label_probs(p, mass_model.alphas)[0] for p in by_hand],
                               rtol=1e-9, atol=1e-12)
    unmixed = summarise_grid(log_joint, steps, strengths=mass_model.strengths, alphas=mass_model.alphas,
                             agent_names=("a", "b"), goal_labels=labels, times=np.arange(1.0, 5.0))
    assert not np.allclose(unmixed.timeline_probs[0], summary.timeline_probs[0], atol=1e-6)


def test_the_datatree_reads_each_draw_at_the_levels_of_a_mass_drawn_for_it(mass_model):
    """A draw of H with strengths (45, 20) whose motion only levels (45, 20) explain: its mass factors must
    read levels (2, 0), whatever they are; the per-step log-likelihoods are then the grid's at those levels."""
    from flatland_ppl.results.datatree import _with_masses

    steps = np.full((3, *SHAPE), -100.0)
    steps[:, :, 2, :, :, 0] = -1.0
    cells = tuple(np.full(50, v) for v in (1, 2, 1, 0, 0, 1, 0, 0, 0, 0, 0))  # H: 45 and 20
    read = _with_masses(steps, cells, mass_model, np.random.default_rng(0))
    assert (read[1] == 2).all() and (read[4] == 0).all()
    cells = tuple(np.full(50, v) for v in (1, 1, 1, 0, 1, 1, 0, 0, 0, 0, 0))  # H: 30 and 30, read at 45 and 20
    read = _with_masses(steps, cells, mass_model, np.random.default_rng(0))
    assert (read[1] == 2).all() and (read[4] == 0).all()
    assert np.array_equal(steps[(slice(None), *read)].T, np.full((50, 3), -1.0))


def test_sbc_moves_each_agents_strength_to_the_level_its_mass_reads(mass_model):
    from flatland_ppl.evaluation.calibration import minds_from_hypothesis

    scene = demo().scene
    names = [scene.entities[a].name for a in scene.agent_indices]
    hypothesis = {f"goal_{n}": 0 for n in names} | {f"alpha_{n}": 1 for n in names} | {
        f"strength_{names[0]}": 2, f"strength_{names[1]}": 0}
    nominal = minds_from_hypothesis(scene, hypothesis, mass_model)
    assert [m.strength for m in nominal] == [45.0, 20.0]
    heavy_light = minds_from_hypothesis(scene, hypothesis, mass_model, {names[0]: 2, names[1]: 0})
    assert [m.strength for m in heavy_light] == [30.0, 30.0]
    light_heavy = minds_from_hypothesis(scene, hypothesis, mass_model, {names[0]: 0, names[1]: 2})
    assert [m.strength for m in light_heavy] == [45.0, 20.0]  # clipped to the grid's ends


@pytest.mark.parametrize("body,message", [
    ("STRENGTHS = (20.0, 30.0, 45.0)\nMASS_PRIOR = (0.5, 0.5)", "MASS_PRIOR needs MASS_FACTORS"),
    ("STRENGTHS = (20.0, 30.0, 40.0)\nMASS_FACTORS = (1.0, 1.5)", "need a geometric STRENGTHS grid"),
    ("STRENGTHS = (20.0, 30.0, 45.0)\nMASS_FACTORS = (1.0, 1.2)", "must be a power of the STRENGTHS grid's ratio"),
    ("STRENGTHS = (20.0, 30.0, 45.0)\nMASS_FACTORS = (1.0, -1.5)", "distinct positive factors"),
    ("STRENGTHS = (20.0, 30.0, 45.0)\nMASS_FACTORS = (1.0, 1.5)\nMASS_PRIOR = (0.6, 0.6)", "summing to 1"),
    ("STRENGTH_RANGE = (10.0, 50.0)\nMASS_FACTORS = (1.0, 1.5)", "continuous strengths take none"),
])
def test_a_bad_mass_declaration_is_one_line_naming_it(tmp_path, body, message):
    path = tmp_path / "model.py"
    path.write_text(textwrap.dedent("""
        import numpyro
        ALPHAS = (-1.0, 0.0, 1.0)
        def model(likelihood):
            pass
        """) + body + "\n")
    with pytest.raises(ModelError, match=message) as err:
        load_model_file(path)
    assert "\n" not in str(err.value) and str(path) in str(err.value)


def test_the_cells_a_mass_hypothesis_reads_are_its_strengths_moved_by_its_shifts():
    from flatland_ppl.gspi.contraction import mass_read_cells

    rng = np.random.default_rng(2)
    alive = rng.random((2, 3, 3, 2, 3, 3, 2, 3, 3)) < 0.05  # (H, one noise axis, m_i, m_j)
    by_hand = np.zeros((2, 3, 3, 2, 3, 3), bool)
    for g0, f0, a0, g1, f1, a1, n, m0, m1 in zip(*np.nonzero(alive)):
        by_hand[g0, min(max(f0 + SHIFT[m0], 0), 2), a0, g1, min(max(f1 + SHIFT[m1], 0), 2), a1] = True
    np.testing.assert_array_equal(mass_read_cells(alive, SHIFT), by_hand)


def test_online_smc_sums_the_masses_out_and_agrees_with_enumeration(mass_model, tiny_stimulus_path):
    """Online SMC with MASS_FACTORS (20000 particles over (H, noise), the masses summed out exactly): each step's
    particle marginals
    within 0.03 of the exact filtered posterior with the masses summed out, the log evidence within 0.35 (the
    tolerances of the default model's test in test_online.py), and the offline answer equal to enumeration's."""
    import jax

    from flatland_ppl.gspi.online import SMCSettings, gibbs_blocks, offline_exact, run_online, stimulus_frames
    from flatland_ppl.gspi.run import run_exact
    from flatland_ppl.physics.stimulus import load_stimulus
    from flatland_ppl.results.summary import _filtered_core_posteriors
    from flatland_ppl.settings import Execution, SearchBudget

    assert gibbs_blocks(5) == ((0, 1, 2), (3, 4, 5), (0, 2, 3, 5), (6, 7, 8, 9, 10))
    budget, one = SearchBudget(simulations=6, depth=2), Execution(workers=1, progress=False)
    stim = load_stimulus(tiny_stimulus_path)
    run = run_online(stim.scene, stim.params, stimulus_frames(stim), mass_model, rng_key=jax.random.PRNGKey(0),
                     budget=budget, execution=one, settings=SMCSettings(particles=20000))
    exact, running = offline_exact(run)
    masses = (mass_model.mass_shifts, mass_model.mass_prior)
    filtered = _filtered_core_posteriors(exact.log_prior, exact.step_log_likelihoods, masses)
    particles = np.asarray(run.smc.posteriors)
    assert particles.shape == exact.step_log_likelihoods.shape
    core = particles.sum(axis=tuple(range(7, particles.ndim)))
    for t in range(len(filtered)):
        for axes in ((0, 2), (3, 5), (1, 4), (2, 5)):
            drop = tuple(a for a in range(6) if a not in axes)
            np.testing.assert_allclose(core[t].sum(axis=drop), filtered[t].sum(axis=drop), atol=0.03,
                                       err_msg=f"step {t}: axes {axes}")
    np.testing.assert_allclose(np.asarray(run.smc.log_evidence), running, atol=0.35)
    enum = run_exact(stim, MASS_MODEL, budget=budget, execution=one)
    assert np.logaddexp.reduce(exact.log_joint.ravel()) == pytest.approx(np.logaddexp.reduce(enum.log_joint.ravel()),
                                                                         abs=1e-9)
    np.testing.assert_allclose(exact.log_joint, enum.log_joint, atol=1e-9)
    from flatland_ppl.results.datatree import from_online
    from flatland_ppl.results.summary import summarise

    dt = from_online(run, summarise(run), exact, seed=0)
    assert "log_likelihood" in dt.children


def log_mixture_by_hand(grid):
    """log of ``mixture_by_hand``, each term in logs (for likelihoods far beyond exp's range)."""
    out = np.empty(grid.shape)
    for index in itertools.product(*(range(n) for n in grid.shape)):
        g0, f0, a0, g1, f1, a1, *noise = index
        out[index] = np.logaddexp.reduce([np.log(MASS_PRIOR[m0] * MASS_PRIOR[m1])
                                          + grid[(g0, min(max(f0 + SHIFT[m0], 0), 2), a0,
                                                  g1, min(max(f1 + SHIFT[m1], 0), 2), a1, *noise)]
                                          for m0 in range(3) for m1 in range(3)])
    return out


def laid_out(steps: np.ndarray, layout: str):
    """(T, H, beta, lapse) steps as ``_filtered_core_posteriors`` may get them: (steps, device array or None)."""
    if layout == "steps first":
        return steps, None
    memory = np.ascontiguousarray(np.transpose(steps, (8, 7, 0, 1, 2, 3, 4, 5, 6)))  # noise-major, lapse outermost
    with jax.enable_x64(True):
        device = jnp.asarray(memory) if layout == "noise-major view of a JAX array" else None
    view = np.transpose(memory if device is None else np.asarray(device), (2, 3, 4, 5, 6, 7, 8, 1, 0))
    assert view.shape == steps.shape and not view.flags.c_contiguous
    return view, device


LAYOUTS = ["steps first", "noise-major view", "noise-major view of a JAX array"]


@pytest.mark.parametrize("layout", LAYOUTS)
@pytest.mark.parametrize("case", ["independent noise prior", "noise prior depending on strength",
                                  "the likeliest hypotheses ruled out"])
def test_the_timeline_sums_the_noise_levels_and_masses_out_at_every_step(mass_model, case, layout):
    """With noise axes: p(H | x_1..t) = sum_noise p(H, noise) sum_m p(m) prod_{s <= t} L_s, by hand, for a prior
    that is a product over H and the noise levels (summed out before the masses are mixed), one that is not, and
    likelihoods whose largest terms the prior rules out by more than exp's range (the mixture then in logs);
    the steps in GSPI's order, or a view of them kept noise-major in memory, as the contraction makes them."""
    rng = np.random.default_rng(11)
    shape = (2, 3, 3, 2, 3, 3, 2, 2)
    steps = rng.normal(0.0, 2.0, size=(3, *shape))
    p_h = prior(shape[:6] + (1,) * 5).reshape(shape[:6] + (1, 1)) * np.full(shape, 0.25)
    if case == "noise prior depending on strength":
        p_h = p_h * np.array([[1.0, 3.0], [2.0, 1.0], [1.0, 1.0]])[None, :, None, None, None, None, :, None]
        p_h = p_h / p_h.sum()
    if case == "the likeliest hypotheses ruled out":
        steps[:, :, :, 2, :, :, 2] += 1000.0  # both agents help: the prior's at most one social agent rules it out
    with np.errstate(divide="ignore"):
        log_p = np.log(p_h)
    by_hand = []
    for t in range(1, 4):
        joint = log_p + log_mixture_by_hand(steps[:t].sum(axis=0))
        by_hand.append(np.exp(joint - np.logaddexp.reduce(joint.ravel())).sum(axis=(6, 7)))
    log_joint = log_p + log_mixture_by_hand(steps.sum(axis=0))
    from flatland_ppl.results.summary import _filtered_core_posteriors, _separate_noise_prior

    assert (_separate_noise_prior(log_p) is None) == (case == "noise prior depending on strength")
    masses = (mass_model.mass_shifts, mass_model.mass_prior)
    steps, device = laid_out(steps, layout)
    np.testing.assert_allclose(_filtered_core_posteriors(log_p, steps, masses, device), by_hand, rtol=1e-9,
                               atol=1e-12)
    summary = summarise_grid(log_joint, steps, strengths=mass_model.strengths, alphas=mass_model.alphas,
                             agent_names=("a", "b"), goal_labels=[["g0", "g1"]] * 2, times=np.arange(1.0, 4.0),
                             noise_grids={"beta": (10.0, 20.0), "lapse": (0.05, 0.2)}, masses=masses,
                             device_steps=device)
    from flatland_ppl.results.summary import label_probs

    np.testing.assert_allclose(summary.timeline_probs, [label_probs(p, mass_model.alphas)[0] for p in by_hand],
                               rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("layout", LAYOUTS)
def test_the_timeline_without_masses_sums_the_noise_levels_out_at_every_step(layout):
    """Without mass factors: p(H | x_1..t) = sum_noise p(H, noise) prod_{s <= t} L_s, by hand, in every layout of
    the steps."""
    from flatland_ppl.results.summary import _filtered_core_posteriors

    rng = np.random.default_rng(12)
    shape = (2, 3, 3, 2, 3, 3, 2, 2)
    steps = rng.normal(0.0, 2.0, size=(3, *shape))
    log_p = rng.normal(0.0, 1.0, size=shape)
    by_hand = []
    for t in range(1, 4):
        joint = log_p + steps[:t].sum(axis=0)
        by_hand.append(np.exp(joint - np.logaddexp.reduce(joint.ravel())).sum(axis=(6, 7)))
    view, device = laid_out(steps, layout)
    np.testing.assert_allclose(_filtered_core_posteriors(log_p, view, None, device), by_hand, rtol=1e-9, atol=1e-12)
