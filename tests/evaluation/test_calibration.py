"""SBC: randomised PITs are uniform for an exact posterior (and not for a wrong one), prior draws follow the
model file's prior, prior stimuli are deterministic and carry their hypothesis, one tiny SBC step runs."""

import jax
import numpy as np
import pytest

from flatland_ppl.agents.goals import personal_goals
from flatland_ppl.evaluation.calibration import (
    pit_values,
    plot_ecdf_pit,
    randomised_pit,
    sample_prior_hypotheses,
    sample_prior_hypothesis,
    simulate_from_prior,
    streams,
    uniformity_tests,
)
from flatland_ppl.gspi.model_file import load_model_file
from flatland_ppl.gspi.run import run_exact
from flatland_ppl.inference import enumerate_model
from flatland_ppl.physics.stimulus import load_stimulus, save_stimulus
from flatland_ppl.results.summary import summarise
from flatland_ppl.settings import Execution, SearchBudget
from flatland_ppl.vocabulary import GENERIC_LABELS, pair_relationship

NAMES = ("orange", "purple")
FRIENDLY = load_model_file("models/gspi_friendly.py")


def toy_pits(sharpen: float, *, n: int = 2000, seed: int = 0) -> np.ndarray:
    """PITs of z in a categorical toy model: z ~ prior, y | z ~ L[z]; posterior^sharpen (1 = exact)."""
    rng = np.random.default_rng(seed)
    prior = np.array([0.1, 0.2, 0.3, 0.25, 0.15])
    lik = rng.dirichlet(np.ones(4), size=5)  # (z, y)
    out = np.empty(n)
    for r in range(n):
        z = rng.choice(5, p=prior)
        y = rng.choice(4, p=lik[z])
        post = prior * lik[:, y]
        out[r] = randomised_pit((post / post.sum()) ** sharpen, z, rng)
    return out


def test_randomised_pit_is_uniform_for_the_exact_posterior_and_not_for_a_wrong_one():
    tests = uniformity_tests({"exact": toy_pits(1.0), "overconfident": toy_pits(3.0), "vague": toy_pits(0.3)})
    assert tests["exact"]["ks_p"] > 0.01 and tests["exact"]["chi2_p"] > 0.01 and tests["exact"]["pot_c_p"] > 0.01
    for wrong in ("overconfident", "vague"):
        assert tests[wrong]["ks_p"] < 0.01 and tests[wrong]["chi2_p"] < 0.01, wrong
    assert sum(tests["exact"]["chi2_counts"]) == tests["exact"]["n"] == 2000


def test_randomised_pit_lies_in_the_truths_probability_interval_and_checks_its_input():
    rng = np.random.default_rng(1)
    u = [randomised_pit([2.0, 5.0, 3.0], 1, rng) for _ in range(200)]  # normalised to .2 / .5 / .3
    assert 0.2 <= min(u) and max(u) <= 0.7
    with pytest.raises(ValueError, match="outside"):
        randomised_pit([0.5, 0.5], 2, rng)
    with pytest.raises(ValueError, match="non-negative"):
        randomised_pit([0.5, -0.1], 0, rng)


class FlatLikelihood:
    """The attributes a model file reads, and a flat likelihood: enumeration then gives the exact prior."""

    agent_names, n_goals, goal_labels = NAMES, 10, (GENERIC_LABELS[:10],) * 2

    def __call__(self, goals, strengths, alphas):
        return 0.0


def test_prior_draws_follow_the_model_files_non_uniform_prior():
    n = 4000
    draws = sample_prior_hypotheses(FRIENDLY, NAMES, 10, jax.random.PRNGKey(3), n)
    exact = enumerate_model(FRIENDLY.model, FlatLikelihood())
    assert list(draws) == list(exact.sites)
    tolerance = lambda p: 4 * np.sqrt(p * (1 - p) / n) + 1e-12  # 4 standard errors of a frequency
    for site in exact.sites:
        p = exact.marginal(site)
        freq = np.bincount(draws[site], minlength=p.size) / n
        assert np.all(np.abs(freq - p) <= tolerance(p)), (site, freq, p)
    # the conditional prior: P(strength_purple | strength_orange) favours the same level
    joint = exact.posterior.sum(axis=(0, 2, 3, 5))
    freq = np.histogram2d(draws["strength_orange"], draws["strength_purple"], bins=3, range=[[-.5, 2.5]] * 2)[0] / n
    assert np.all(np.abs(freq - joint) <= tolerance(joint))
    assert np.trace(joint) == pytest.approx(0.6 + 0.4 / 3)
    # a single draw is the same draw as the batched one with the same key
    keys = jax.random.split(jax.random.PRNGKey(3), n)
    for i in range(3):
        assert sample_prior_hypothesis(FRIENDLY, NAMES, 10, keys[i]) == {s: int(v[i]) for s, v in draws.items()}


def test_prior_stimulus_is_deterministic_and_carries_the_drawn_hypothesis(tmp_path):
    kw = {"duration": 0.3, "simulations": 2, "depth": 1}
    a, b = simulate_from_prior(FRIENDLY, 2, 5, **kw), simulate_from_prior(FRIENDLY, 2, 5, **kw)
    assert a == b
    assert not np.array_equal(a.frames.positions, simulate_from_prior(FRIENDLY, 3, 5, **kw).frames.positions)
    scene, truth = a.scene, a.ground_truth
    agents = scene.agent_indices
    labels = [[g.label(scene, x) for g in personal_goals(scene, x)] for x in agents]
    hypothesis = sample_prior_hypothesis(FRIENDLY, NAMES, 10, streams(5, 2)["prior"], goal_labels=labels)
    assert truth["generator"]["prior_indices"] == hypothesis
    for k, (x, name) in enumerate(zip(agents, NAMES)):
        level = FRIENDLY.alphas[hypothesis[f"alpha_{name}"]]
        assert truth["goals"][k] == personal_goals(scene, x)[hypothesis[f"goal_{name}"]].to_dict(scene)
        assert truth["strengths"][k] == FRIENDLY.strengths[hypothesis[f"strength_{name}"]]
        assert truth["alpha"][k] == [0.0 if j == k else level for j in range(2)]
        assert truth["generator"]["own_weight"][k] == (FRIENDLY.observer.own_weight_when_social if level else 1.0)
    assert truth["relationship"] == pair_relationship(truth["alpha"][0][1], truth["alpha"][1][0])
    config = truth["generator"]["config"]  # the agents act as the observer model expects
    assert (config["action_temperature"], config["lapse"], config["simulations"], config["depth"]) == (
        FRIENDLY.observer.action_temperature, FRIENDLY.observer.lapse, 2, 1)
    save_stimulus(tmp_path / "s.npz", a)
    assert load_stimulus(tmp_path / "s.npz") == a


def test_one_tiny_sbc_step_gives_pits_in_the_unit_interval(tmp_path):
    stim = simulate_from_prior(None, 0, 1, duration=0.5, simulations=4, depth=2)
    run = run_exact(stim, budget=SearchBudget(simulations=4, depth=2), execution=Execution(workers=1, progress=False))
    summary, result = summarise(run), run.enumeration
    ranked = pit_values(result, summary, stim.ground_truth, np.random.default_rng(0), with_probs=True)
    sites = [f"{kind}_{name}" for name in NAMES for kind in ("goal", "strength", "alpha")]
    noise = list(load_model_file().noise)  # the default model file infers the observer's noise levels too
    assert noise and list(ranked) == sites + noise + ["goal_label_orange", "goal_label_purple", "relationship",
                                                      "strength_comparison"]
    indices = stim.ground_truth["generator"]["prior_indices"]
    for name, r in ranked.items():
        p = np.asarray(r["probs"])
        assert p.sum() == pytest.approx(1.0)
        assert p[:r["true_index"]].sum() - 1e-12 <= r["pit"] <= p[:r["true_index"] + 1].sum() + 1e-12, name
        if name in indices:
            assert r["true_index"] == indices[name]
    again = pit_values(result, summary, stim.ground_truth, np.random.default_rng(0))
    assert again == {k: r["pit"] for k, r in ranked.items()}
    rng = np.random.default_rng(2)
    path = plot_ecdf_pit({"a": rng.uniform(size=30), "b": rng.uniform(size=30) ** 2}, tmp_path / "ecdf.png")
    assert path.stat().st_size > 0


def test_observed_step_scales_the_pushes_as_the_likelihood_reads_them():
    """With a force scale c and no kernel noise, an agent pushing freely (no contact) moves as in a world with c
    times its strength: the linear reading s_0 + c (s(f) - s_0) is exact for free bodies under linear drag."""
    from flatland_ppl.evaluation.calibration import observed_step
    from flatland_ppl.physics import Action, Simulator, default_scene, reset
    from flatland_ppl.settings import Observer

    scene = default_scene()
    strengths = [20.0, 30.0]
    world = Simulator(scene)
    before = reset(scene)
    world.restore(before)
    world.advance([Action.E, Action.NOOP], strengths)
    after = world.snapshot()
    world.restore(before)
    world.advance([Action.E, Action.NOOP], [60.0, 90.0])
    tripled = world.snapshot()
    perturb = observed_step(scene, Observer(force_scale=3.0), 0.25, strengths)
    observed = perturb(before, after, np.random.default_rng(0))
    np.testing.assert_allclose(observed.positions, tripled.positions, atol=1e-9)
    np.testing.assert_allclose(observed.velocities, tripled.velocities, atol=1e-9)
    assert not np.allclose(observed.positions, after.positions)  # the scale did something
    np.testing.assert_array_equal(observed.attached, after.attached)
