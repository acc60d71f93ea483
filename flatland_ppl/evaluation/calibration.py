"""Simulation-based calibration (SBC) of GSPI: stimuli drawn from the model's own prior, ranks of the truth.

If the data are drawn from the model's own generative process, H ~ p(H) and x ~ p(x | H), and the posterior
p(H | x) is exact, then the rank of the true H under its posterior is uniform. For a discrete quantity X
with posterior probabilities p (in a fixed order of its values) and true value x*, the randomised PIT

    u = P(X < x*) + V P(X = x*),   V ~ U(0, 1)

is exactly U(0, 1) (``randomised_pit``). A posterior that is too confident piles u near 0 and 1, one that is
too vague piles it near 1/2, and one that is biased along the order shifts it.

The generative process simulated here (``simulate_from_prior``) is the one GSPI inverts:
1. the scene (layout, radii, positions) is drawn with the generator's scene sampling,
   ``flatland_ppl.agents.generator.sample_setup``, whose minds are discarded, so the scene does not depend on H
   (GSPI treats the scene as given);
2. H is drawn from the model file's own prior (``sample_prior_hypothesis``): its ``model`` runs under
   ``numpyro.handlers.seed`` and ``trace`` with a stand-in likelihood whose value is 0, so the
   ``numpyro.factor`` is flat and the sites are draws from whatever prior the file declares, conditional
   ones included (``models/gspi_friendly.py``). It runs after the scene because a prior may depend on the
   scene's goal labels. (``sample_prior_hypotheses`` draws many at once with ``jax.vmap``, to check a prior.);
3. the minds are built from H as GSPI reads it: agent k's goal is ``personal_goals(scene, agent)[g]``, its
   strength ``STRENGTHS[f]``, its alpha ``ALPHAS[a]`` towards the other agent (0 towards itself), and its
   own weight ``OWN_WEIGHT_WHEN_SOCIAL`` if that alpha is not 0, else 1; with ``MASS_FACTORS`` each agent's
   mass factor is drawn from ``MASS_PRIOR`` and its strength is the level that mass makes it act at, as the
   likelihood reads it (``contraction.mass_marginal_grid``);
4. the agents act with ``flatland_ppl.agents.episodes.run_episode`` under the planner the observer assumes: the
   model file's action temperature, lapse and objective temperature (the drawn levels where the model
   file makes them latent sites), and the MCTS simulations and depth that inference uses. The observed state
   after each decision step is the one the likelihood models (``observed_step``), and the world goes on
   from it: with a force scale c the pushes move it c times as far from the passive motion as the nominal
   strengths would (the linear reading of the likelihood; the agents plan with the nominal strengths, as
   the observer's tables assume), and with a kernel that is a density over the state (``Observer.kernel``
   "laplace" or "mixture") it deviates as that kernel says, at the drawn beta. The episode is packaged by
   ``generate.make_stimulus`` (a ``GeneratorConfig`` subclass carries that planner); the ground truth holds
   the raw prior indices in ``ground_truth["generator"]["prior_indices"]``.
Each stimulus is seeded by ``SeedSequence([seed, index])`` alone (``streams``), so it does not depend on the
number of workers or the order they finish in.

Even then GSPI is not exact: its likelihood tables come from its own motion-planner searches (other random
streams than the agents'), its physics kernel has a finite sharpness beta, and ``stride`` > 1 drops steps. SBC
measures how much these approximations cost in calibration.

The quantities ranked (``pit_values``): each site of the model (``goal_<agent>``, ``strength_<agent>``,
``alpha_<agent>``, in the order of its values), each agent's 12-way goal label (``goal_label_<agent>``,
``goal_labels`` order: personal goals, help, hinder), the pair's relationship (``RELATIONS`` order) and the
strength comparison of agent 0 against agent 1 (``COMPARISONS`` order). Goal labels are nominal: any fixed
order gives uniform ranks under calibration, but a miscalibration is only seen along that order.

Uniformity (``uniformity_tests``), per quantity over the stimuli: Kolmogorov-Smirnov against U(0, 1), a
chi-square on 10 equal bins, and ArviZ's ``pot_c`` test (``arviz_stats`` ``uniformity_test``, the default of
``arviz_plots.plot_ecdf_pit``). With many quantities some small p-values are expected by chance; compare the
smallest with a Bonferroni threshold.

The figure (``plot_ecdf_pit``) is ``arviz_plots.plot_ecdf_pit`` fed the PIT values directly (a
``prior_sbc`` group; its Δ-ECDF = ECDF(u) - u per quantity, with the pot_c p-value and the points that
drive a departure highlighted), plus a simultaneous 95% band for the Δ-ECDF of uniform values drawn on each
panel with matplotlib from ``arviz_stats.ecdf_utils.ecdf_pit`` (the band of Säilynoja et al. 2022).
``plot_ecdf_pit(method="envelope")``, which would draw that band itself, fails in the installed arviz-plots
1.3.2 (``np.linspace`` is given a DataArray), hence the overlay.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from flatland_ppl.agents.generator import GeneratorConfig, make_stimulus, sample_setup
from flatland_ppl.agents.goals import personal_goals
from flatland_ppl.agents.planner.hierarchical import AgentMind, PlannerConfig
from flatland_ppl.agents.planner.mcts import MCTSConfig
from flatland_ppl.errors import ModelError, SettingsError
from flatland_ppl.gspi.contraction import NOISE_SITES, GSPILikelihood
from flatland_ppl.gspi.model_file import ModelFile, load_model_file
from flatland_ppl.gspi.prepare import prepare, site_names
from flatland_ppl.inference.importance import NullLikelihood
from flatland_ppl.physics.stimulus import Stimulus
from flatland_ppl.vocabulary import GENERIC_LABELS, RELATIONS, comparison_index

ENVELOPE_PROB = 0.95
CHI2_BINS = 10


@dataclass(frozen=True)
class PriorSimulationConfig(GeneratorConfig):
    """The generator's settings with the planner the observer model assumes (``planner()`` uses them)."""

    objective_temperature: float = 0.05
    action_temperature: float = 0.05
    lapse: float = 0.05

    def planner(self) -> PlannerConfig:
        return PlannerConfig(mcts=MCTSConfig(simulations=self.simulations, depth=self.depth),
                             objective_temperature=self.objective_temperature,
                             action_temperature=self.action_temperature, lapse=self.lapse)


def observer_config(mf: ModelFile, *, duration: float, simulations: int, depth: int,
                    objects: int = 1) -> PriorSimulationConfig:
    """The generator config whose agents act as the model file's observer expects them to, in scenes with
    ``objects`` objects and goals of the model file's goal types."""
    obs = mf.observer
    return PriorSimulationConfig(duration=duration, objects=objects, goal_types=mf.goal_types,
                                 strength_levels=mf.strengths, alpha_levels=mf.alphas,
                                 social="independent", social_own_weight=obs.own_weight_when_social,
                                 simulations=simulations, depth=depth,
                                 objective_temperature=obs.objective_temperature,
                                 action_temperature=obs.action_temperature, lapse=obs.lapse)


def _prior_draw_fn(mf: ModelFile, agent_names, n_goals: int, goal_labels):
    """key -> {site: value}: the model run under seed + trace with a flat likelihood."""
    from numpyro import handlers

    if goal_labels is None:
        generic = GENERIC_LABELS[:n_goals] if n_goals <= 10 else tuple(f"goal {g}" for g in range(n_goals))
        goal_labels = [generic] * len(agent_names)
    lik = NullLikelihood(GSPILikelihood(None, n_goals=int(n_goals), strengths=mf.strengths, alphas=mf.alphas,
                                        agent_names=agent_names, goal_labels=goal_labels))

    def draw(key):
        tr = handlers.trace(handlers.seed(mf.model, key)).get_trace(lik)
        return {name: site["value"] for name, site in tr.items()
                if site["type"] == "sample" and not site["is_observed"]}

    return draw


def _checked(mf: ModelFile, agent_names, n_goals: int, drawn: dict, order) -> dict:
    """{site: int array} in GSPI's site order, or a ModelError naming what is wrong."""
    noise = {n: mf.noise[n] for n in NOISE_SITES if n in mf.noise}
    expected = site_names(agent_names, noise)
    if sorted(drawn) != sorted(expected):
        raise ModelError(f"{mf.path}: the model's latent sites are {list(drawn)}; GSPI expects exactly {expected}")
    sizes = {"goal": n_goals, "strength": len(mf.strengths), "alpha": len(mf.alphas)}
    out = {}
    for name in order:
        value = np.asarray(drawn[name])
        size = len(noise[name]) if name in noise else sizes[name.split("_")[0]]
        if not np.issubdtype(value.dtype, np.integer):
            raise ModelError(f"{mf.path}: site {name!r} drew {value!r}; expected integer indices")
        if np.any((value < 0) | (value >= size)):
            raise ModelError(f"{mf.path}: site {name!r} drew an index outside 0..{size - 1}")
        out[name] = value
    return out


def _key(rng_key):
    import jax

    return jax.random.PRNGKey(int(rng_key)) if isinstance(rng_key, (int, np.integer)) else rng_key


def sample_prior_hypothesis(mf: ModelFile, agent_names, n_goals: int, rng_key, *, goal_labels=None) -> dict:
    """One H ~ the model file's prior: {site: index} in the model's order.

    ``rng_key`` is a JAX PRNG key or an int seed. ``goal_labels`` are the agents' personal-goal labels, as
    ``GSPILikelihood.goal_labels`` (a prior may depend on them); by default the generic labels.
    """
    import jax

    with jax.enable_x64(True):  # the same draws whatever the caller's precision
        drawn = _prior_draw_fn(mf, agent_names, n_goals, goal_labels)(_key(rng_key))
    for name, value in drawn.items():
        if np.shape(value) != ():
            raise ModelError(f"{mf.path}: site {name!r} has shape {np.shape(value)}; use one scalar site each")
    return {name: int(v) for name, v in _checked(mf, agent_names, n_goals, drawn, list(drawn)).items()}


def sample_prior_hypotheses(mf: ModelFile, agent_names, n_goals: int, rng_key, n: int, *,
                            goal_labels=None) -> dict:
    """``n`` independent H ~ prior at once (``jax.vmap``): {site: (n,) indices} in GSPI's site order.

    For checking a prior; the model must be traceable by JAX (no Python branching on a sampled value).
    """
    import jax

    with jax.enable_x64(True):
        keys = jax.random.split(_key(rng_key), n)
        drawn = jax.vmap(_prior_draw_fn(mf, agent_names, n_goals, goal_labels))(keys)
    order = site_names(agent_names, [n for n in NOISE_SITES if n in mf.noise])
    return _checked(mf, agent_names, n_goals, drawn, [s for s in order if s in drawn])


def streams(seed: int, index: int) -> dict:
    """The independent random streams of SBC stimulus ``index``, from ``SeedSequence([seed, index])`` alone."""
    scene, prior, episode, pit, inference, mass = np.random.SeedSequence([seed, index]).spawn(6)
    return {"scene": np.random.default_rng(scene), "prior": int(prior.generate_state(1)[0] % 2**31),
            "episode": np.random.default_rng(episode), "pit": np.random.default_rng(pit),
            "inference": int(inference.generate_state(1)[0] % 2**31), "mass": np.random.default_rng(mass)}


def minds_from_hypothesis(scene, hypothesis: dict, mf: ModelFile, masses: dict | None = None) -> tuple[AgentMind, ...]:
    """The agents' minds of H = {site: index}, as GSPI's likelihood reads them; ``masses`` ({agent name: index
    into ``MASS_FACTORS``}) moves each agent's strength to the level its mass makes it act at (clipped to the
    grid), as the likelihood reads a hypothesis with that mass."""
    agents = scene.agent_indices
    minds = []
    for k, a in enumerate(agents):
        name = scene.entities[a].name
        goal = personal_goals(scene, a, mf.goal_types)[hypothesis[f"goal_{name}"]]
        level = mf.alphas[hypothesis[f"alpha_{name}"]]
        alpha = tuple(0.0 if j == k else float(level) for j in range(len(agents)))
        own = mf.observer.own_weight_when_social if level != 0 else 1.0
        level = hypothesis[f"strength_{name}"]
        if masses:
            level = min(max(level + mf.mass_shifts[masses[name]], 0), len(mf.strengths) - 1)
        minds.append(AgentMind(goal, float(mf.strengths[level]), alpha, own_weight=own))
    return tuple(minds)


def simulate_from_prior(mf, index: int, seed: int, *, duration: float = 3.0, simulations: int = 16,
                        depth: int = 3, objects: int = 1) -> Stimulus:
    """SBC stimulus ``index`` of the run ``seed``: scene, H ~ prior, agents acting on H (pure in its arguments).

    ``mf`` is a ModelFile or a path (None: models/gspi.py). ``simulations`` and ``depth`` are the agents'
    MCTS settings; use the ones inference will use. ``objects``: objects per scene (1-4).
    """
    mf = mf if isinstance(mf, ModelFile) else load_model_file(mf)
    config = observer_config(mf, duration=duration, simulations=simulations, depth=depth, objects=objects)
    rngs = streams(seed, index)
    scene, _ = sample_setup(rngs["scene"], config)  # the generator's own minds are discarded
    prepared = prepare(scene, mf)
    names, labels = prepared.agent_names, prepared.personal_labels
    hypothesis = sample_prior_hypothesis(mf, names, prepared.n_goals, rngs["prior"], goal_labels=labels)
    masses = ({name: int(rngs["mass"].choice(len(mf.mass_factors), p=mf.mass_prior)) for name in names}
              if mf.mass_factors else None)
    minds = minds_from_hypothesis(scene, hypothesis, mf, masses)
    observer = mf.observer.replace(**{site: levels[hypothesis[site]] for site, levels in mf.noise.items()})
    config = replace(config, action_temperature=observer.action_temperature, lapse=observer.lapse,
                     objective_temperature=observer.objective_temperature)
    perturb = (observed_step(scene, observer, prepared.tables.velocity_weight, [m.strength for m in minds])
               if observer.normalised or observer.force_scale != 1 else None)
    stim = make_stimulus(scene, minds, rngs["episode"], config, seed=seed, index=index, name=f"sbc_{index:05d}",
                         perturb=perturb)
    truth = dict(stim.ground_truth)
    truth["generator"] = {**truth["generator"], "prior_indices": hypothesis, "model_file": str(mf.path),
                          **({"mass_indices": masses} if masses else {}),
                          "sampler": "flatland_ppl.evaluation.calibration.simulate_from_prior"}
    return replace(stim, ground_truth=truth, metadata={**stim.metadata, "created_by": "flatland calibration"})


def observed_step(scene, observer, velocity_weight: float, strengths):
    """``run_episode``'s ``perturb``: the observed state after each decision step as the observer's likelihood
    models it. With a force scale c the pushes move the world c times as far from its passive motion,
    s = s_0 + c (s(f) - s_0) in positions and velocities (s(f) the step at the nominal strengths, s_0 the
    passive step, both agents NOOP), the linear reading of ``contraction.physics_distance``; with a
    normalised kernel the state then deviates as the kernel says, at the observer's beta. An entity whose
    new position would leave the room or enter a wall keeps its simulated one (the only truncation)."""
    from flatland_ppl.errors import SceneError
    from flatland_ppl.gspi.contraction import NOOP, sample_kernel_noise
    from flatland_ppl.physics import DEFAULT_PARAMS, Simulator
    from flatland_ppl.physics.stimulus import POSITION_TOLERANCE
    from flatland_ppl.physics.validation import check_position
    from flatland_ppl.physics.world import frozen_state

    n, scale = len(scene.entities), float(observer.force_scale)
    passive_world = Simulator(scene, DEFAULT_PARAMS) if scale != 1 else None
    noops = [NOOP] * len(scene.agent_indices)

    def perturb(before, after, rng):
        positions, velocities = np.array(after.positions, dtype=float), np.array(after.velocities, dtype=float)
        if passive_world is not None:
            passive_world.restore(before)
            passive_world.advance(noops, strengths)
            passive = passive_world.snapshot()
            positions = passive.positions + scale * (positions - passive.positions)
            velocities = passive.velocities + scale * (velocities - passive.velocities)
        if observer.normalised:
            dp, dv = sample_kernel_noise(rng, observer, n_entities=n, velocity_weight=velocity_weight)
            positions, velocities = positions + dp, velocities + dv
        for i in range(n):
            try:
                check_position(scene, i, positions[i], where="observed step", tolerance=POSITION_TOLERANCE / 2)
            except SceneError:
                positions[i] = after.positions[i]
        return frozen_state(positions, velocities, after.angles, after.angular_velocities, after.attached)

    return perturb


def randomised_pit(probs, true_index: int, rng: np.random.Generator) -> float:
    """u = P(X < x*) + V P(X = x*) with V ~ U(0, 1): uniform when x* is drawn from ``probs``."""
    p = np.asarray(probs, dtype=float).ravel()
    if p.size == 0 or not np.all(np.isfinite(p)) or np.any(p < 0) or p.sum() <= 0:
        raise SettingsError(f"randomised_pit: probabilities must be finite, non-negative and not all 0, got {p}")
    if not 0 <= true_index < p.size:
        raise SettingsError(f"randomised_pit: true index {true_index} is outside 0..{p.size - 1}")
    p = p / p.sum()
    u = p[:true_index].sum() + rng.uniform() * p[true_index]
    return float(min(max(u, 0.0), 1.0))


def pit_quantities(result, summary, truth: dict) -> list[tuple[str, np.ndarray, int]]:
    """(name, posterior probabilities, true index) of every quantity ranked, in a fixed order."""
    indices = truth["generator"]["prior_indices"]
    out = [(site, np.asarray(result.marginal(site)), int(indices[site])) for site in result.sites]
    for k, name in enumerate(summary.agent_names):
        label = truth["outcomes"]["goal_labels"][k]
        out.append((f"goal_label_{name}", np.asarray(summary.goal_label_probs[k]),
                    list(summary.goal_labels[k]).index(label)))
    out.append(("relationship", np.asarray(summary.relationship_probs), RELATIONS.index(truth["relationship"])))
    f0, f1 = (float(f) for f in truth["strengths"])
    out.append(("strength_comparison", np.asarray(summary.strength_comparison_probs), comparison_index(f0, f1)))
    return out


def pit_values(result, summary, truth: dict, rng: np.random.Generator, *, with_probs: bool = False) -> dict:
    """{quantity: randomised PIT} of one stimulus; ``result``/``summary`` from ``run_gspi``.

    ``truth`` is the stimulus's ground truth (from ``simulate_from_prior``). With ``with_probs`` the value
    is {quantity: {"pit", "probs", "true_index"}} instead, enough to re-randomise later.
    """
    out = {}
    for name, probs, true_index in pit_quantities(result, summary, truth):
        u = randomised_pit(probs, true_index, rng)
        out[name] = {"pit": u, "probs": probs.tolist(), "true_index": true_index} if with_probs else u
    return out


def uniformity_tests(pits: dict, *, bins: int = CHI2_BINS) -> dict:
    """Per quantity: KS against U(0, 1), chi-square on ``bins`` equal bins, ArviZ pot_c; p-values and more."""
    import arviz_stats  # noqa: F401  (registers the .azstats accessor)
    import xarray as xr
    from scipy import stats

    out = {}
    for name, values in pits.items():
        u = np.asarray(values, dtype=float).ravel()
        if u.size < 2 or np.any((u < 0) | (u > 1)) or not np.all(np.isfinite(u)):
            raise SettingsError(f"uniformity_tests: {name}: need at least 2 PIT values in [0, 1]")
        ks = stats.kstest(u, "uniform")
        counts = np.histogram(u, bins=bins, range=(0.0, 1.0))[0]
        chi2 = stats.chisquare(counts)
        da = xr.DataArray(u[None, :], dims=("chain", "draw"))
        pot_c = float(np.asarray(xr.Dataset({"u": da}).azstats.uniformity_test(
            dim=["chain", "draw"], method="pot_c")[0]["u"]))
        out[name] = {"n": int(u.size), "mean": float(u.mean()), "ks_statistic": float(ks.statistic),
                     "ks_p": float(ks.pvalue), "chi2_statistic": float(chi2.statistic), "chi2_p": float(chi2.pvalue),
                     "chi2_counts": counts.tolist(), "pot_c_p": pot_c}
    return out


def plot_ecdf_pit(pits: dict, path, *, prob: float = ENVELOPE_PROB, n_simulations: int = 1000, seed: int = 0,
                  title: str | None = None) -> Path:
    """One Δ-ECDF panel per quantity (``arviz_plots.plot_ecdf_pit``) with ArviZ's simultaneous ``prob`` band."""
    import arviz_base as azb
    import arviz_plots as azp
    import matplotlib.pyplot as plt
    from arviz_stats.ecdf_utils import ecdf_pit

    names = list(pits)
    data = {name: np.asarray(pits[name], dtype=float).reshape(1, -1) for name in names}
    dt = azb.from_dict({"prior_sbc": data})
    cols = min(5, len(names))
    rows = math.ceil(len(names) / cols)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        pc = azp.plot_ecdf_pit(dt, backend="matplotlib", envelope_prob=prob, col_wrap=cols,
                               figure_kwargs={"figsize": (3.2 * cols, 2.6 * rows + 0.6), "layout": "constrained"})
    top = 0.0
    for k, name in enumerate(names):
        ax = pc.get_target(name, {})
        x, _, lower, upper = ecdf_pit(data[name][0], prob, n_simulations, rng=np.random.default_rng([seed, k]))
        lower, upper = lower - x, upper - x
        lower[[0, -1]], upper[[0, -1]] = lower[[1, -2]], upper[[1, -2]]  # as arviz_plots draws a stepped band
        ax.fill_between(x, lower, upper, step="pre", color="0.55", alpha=0.25, linewidth=0)
        top = max(top, *np.abs(ax.get_ylim()), float(np.max(upper)), float(-np.min(lower)))
    for name in names:  # the axes may be shared: set the limits once
        pc.get_target(name, {}).set_ylim(-1.05 * top, 1.05 * top)
    fig = pc.get_target(names[0], {}).figure
    fig.suptitle(title or f"SBC of GSPI: Δ-ECDF of randomised PITs (n = {data[names[0]].size}); grey: "
                 f"{prob:.0%} simultaneous band for uniform PITs")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


__all__ = ["PriorSimulationConfig", "minds_from_hypothesis", "observer_config", "pit_quantities", "pit_values",
           "plot_ecdf_pit", "randomised_pit", "sample_prior_hypotheses", "sample_prior_hypothesis",
           "simulate_from_prior", "streams", "uniformity_tests"]
