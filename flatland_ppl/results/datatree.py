"""GSPI's answers as ArviZ DataTrees, for every method (exact enumeration, online SMC, continuous strengths).

``to_datatree(run, summary, ...)`` picks the converter for the run:
- ``from_exact``: draws from the exact posterior in ``posterior`` (strengths in forces, alphas as values,
  goals as indices), the exact probabilities in ``exact``;
- ``from_online``: the final SMC particles as draws in ``posterior``, the online timeline and the filter's
  diagnostics per step in ``smc``, and the offline exact answer in ``exact`` when it was computed;
- ``from_particles``: draws resampled from weighted particles over continuous strengths (systematic
  resampling, then shuffled; discrete sites drawn from each particle's exact conditional) in ``posterior``,
  the particles and their diagnostics in ``weights``, the Rao–Blackwellised probabilities in ``estimates``.
Every tree records the model file and the observer (``Observer``) it was computed with as attributes of its
``posterior`` group (``model_file``, ``observer_<field>``).
"""

from __future__ import annotations

import numpy as np

from flatland_ppl.gspi.continuous import ContinuousRun, WeightedParticles
from flatland_ppl.gspi.online import OnlineRun
from flatland_ppl.gspi.prepare import Prepared
from flatland_ppl.gspi.run import ExactRun
from flatland_ppl.results.particles import ContinuousSummary
from flatland_ppl.results.summary import GSPISummary
from flatland_ppl.vocabulary import COMPARISONS, RELATIONS


def run_attrs(prepared: Prepared) -> dict:
    """What a result was computed with: the model file, the observer's fields and the search budget."""
    return {"model_file": str(prepared.model.path),
            **{f"observer_{k}": v for k, v in prepared.observer.to_dict().items()},
            **{f"budget_{k}": v for k, v in prepared.budget.to_dict().items()}}


def physical_draws(indices: dict, prepared: Prepared) -> dict:
    """{site: (1, draws)} in physical units: grid indices of strength and alpha sites become forces and
    alpha values, noise levels their values (beta, action temperature, lapse); goal sites stay indices."""
    mf = prepared.model

    def unit(site):
        if site in prepared.noise_grids:
            return np.asarray(prepared.noise_grids[site])
        return {"strength": np.asarray(mf.strengths), "alpha": np.asarray(mf.alphas)}.get(site.split("_")[0])

    return {site: (np.asarray(ix) if unit(site) is None else unit(site)[ix])[None, :] for site, ix in indices.items()}


def _noise_variables(summary: GSPISummary) -> tuple[dict, dict]:
    """The exact posterior of each latent noise level as (variables, coordinates) of a Dataset."""
    data, coords = {}, {}
    for site, levels, probs in summary.noise:
        data[f"{site}_prob"] = ((f"{site}_level",), np.asarray(probs))
        coords[f"{site}_level"] = list(levels)
    return data, coords


def _posterior_tree(draws: dict, prepared: Prepared):
    import arviz as az

    dt = az.from_dict({"posterior": draws})
    dt["posterior"].attrs.update(run_attrs(prepared))
    return dt


def from_exact(run: ExactRun, summary: GSPISummary, *, draws: int, seed: int):
    """The DataTree of exact enumeration: ``draws`` draws from the exact posterior and an ``exact`` group."""
    import xarray as xr

    result, prepared = run.enumeration, run.prepared
    rng = np.random.default_rng(seed)
    flat = rng.choice(result.posterior.size, size=draws, p=result.posterior.ravel())
    idx = np.unravel_index(flat, result.posterior.shape)
    dt = _posterior_tree(physical_draws({site: support[ix] for site, support, ix
                                         in zip(result.sites, result.supports, idx)}, prepared), prepared)
    noise_data, noise_coords = _noise_variables(summary)
    exact = xr.Dataset(
        {
            **noise_data,
            "goal_label_prob": (("agent", "goal_label"), summary.goal_label_probs),
            "goal_entropy_bits": (("agent",), summary.goal_entropy_bits),
            "strength_prob": (("agent", "strength"), summary.strength_probs),
            "relationship_prob": (("relation",), summary.relationship_probs),
            "strength_comparison_prob": (("comparison",), summary.strength_comparison_probs),
            "timeline_goal_label_prob": (("time", "agent", "goal_label"), summary.timeline_probs),
        },
        coords={"agent": list(summary.agent_names), "goal_label": list(prepared.generic_labels),
                "strength": list(prepared.model.strengths), "relation": list(RELATIONS),
                "comparison": list(COMPARISONS), "time": summary.timeline_times, **noise_coords},
        attrs={"log_evidence": summary.log_evidence, "strength_difference_mean": summary.strength_difference_mean,
               "model_file": str(prepared.model.path)},
    )
    dt["exact"] = xr.DataTree(exact)
    return dt


def resample_particles(state) -> np.ndarray:
    """Indices of N equally weighted draws from weighted grid particles (systematic resampling)."""
    import jax
    from blackjax.smc.resampling import systematic

    n = state.particles.shape[0]
    return np.asarray(systematic(jax.random.PRNGKey(0), np.exp(np.asarray(state.log_weights)), n))


def from_online(run: OnlineRun, summary: GSPISummary, offline: GSPISummary | None = None,
                exact_log_evidence: np.ndarray | None = None):
    """The DataTree of an online SMC run: the final particles as draws (physical units), the online timeline
    and diagnostics per step in ``smc``, and the offline exact answer in ``exact`` when computed."""
    import xarray as xr

    prepared = run.prepared
    names = list(prepared.agent_names)
    final = run.smc.final
    particles = np.asarray(final.particles)[resample_particles(final)]
    dt = _posterior_tree(physical_draws({site: particles[:, s] for s, site in enumerate(prepared.site_names)},
                                        prepared), prepared)
    smc = run.smc
    data = {
        "timeline_goal_label_prob": (("time", "agent", "goal_label"), summary.timeline_probs),
        "ess": (("time",), np.asarray(smc.ess)),
        "resampled": (("time",), np.asarray(smc.resampled)),
        "move_rate": (("time",), np.asarray(smc.move_rate)),
        "log_evidence": (("time",), np.asarray(smc.log_evidence)),
        "step_seconds": (("time",), run.step_seconds),
    }
    if exact_log_evidence is not None:
        data["exact_log_evidence"] = (("time",), np.asarray(exact_log_evidence))
    coords = {"agent": names, "goal_label": list(prepared.generic_labels), "time": summary.timeline_times}
    dt["smc"] = xr.DataTree(xr.Dataset(data, coords=coords, attrs={"n_particles": int(final.particles.shape[0]),
                                                                   "model_file": str(prepared.model.path)}))
    if offline is not None:
        noise_data, noise_coords = _noise_variables(offline)
        dt["exact"] = xr.DataTree(xr.Dataset(
            {**noise_data, "goal_label_prob": (("agent", "goal_label"), offline.goal_label_probs),
             "relationship_prob": (("relation",), offline.relationship_probs),
             "strength_comparison_prob": (("comparison",), offline.strength_comparison_probs),
             "timeline_goal_label_prob": (("time", "agent", "goal_label"), offline.timeline_probs)},
            coords={**coords, "relation": list(RELATIONS), "comparison": list(COMPARISONS), **noise_coords},
            attrs={"log_evidence": offline.log_evidence}))
    return dt


def resample_weighted(rng_key, p: WeightedParticles, draws: int) -> tuple[np.ndarray, np.ndarray]:
    """(particle index (draws,), discrete cell (draws, 4) = (g_i, k_i, g_j, k_j)): systematic resampling of the
    particles (blackjax), shuffled, then each draw's discrete hypothesis from its particle's conditional."""
    import jax
    from blackjax.smc.resampling import systematic

    k_resample, k_shuffle, k_cell = jax.random.split(rng_key, 3)
    idx = np.asarray(systematic(k_resample, jax.numpy.asarray(p.weights), draws))
    idx = idx[np.asarray(jax.random.permutation(k_shuffle, draws))]
    cond = p.discrete_posterior.reshape(p.n_particles, -1)[idx]  # (draws, G K G K)
    u = np.asarray(jax.random.uniform(k_cell, (draws, 1)))
    flat = np.minimum((np.cumsum(cond, axis=1) < u).sum(axis=1), cond.shape[1] - 1)
    return idx, np.stack(np.unravel_index(flat, p.log_joint.shape[1:]), axis=1)


def from_particles(run: ContinuousRun, summary: ContinuousSummary, *, draws: int, seed: int):
    """The DataTree of continuous strengths: resampled posterior draws (``strength_<agent>`` in force units,
    ``goal_<agent>`` indices, ``alpha_<agent>`` values), the ``weights`` group (per particle; ESS, Pareto k,
    log evidence as attributes) and the Rao–Blackwellised ``estimates``."""
    import jax
    import xarray as xr

    p, prepared = run.particles, run.prepared
    idx, cells = resample_weighted(jax.random.PRNGKey(seed), p, draws)
    alphas = np.asarray(prepared.model.alphas)
    posterior = {}
    for k, name in enumerate(p.agent_names):
        posterior[f"goal_{name}"] = cells[None, :, 2 * k]
        posterior[f"strength_{name}"] = p.strengths[idx, k][None, :]
        posterior[f"alpha_{name}"] = alphas[cells[:, 2 * k + 1]][None, :]
    dt = _posterior_tree(posterior, prepared)
    agents = list(p.agent_names)
    attrs = {"method": p.method, "n_particles": p.n_particles, "ess": float(p.ess), "ess_fraction": p.ess_fraction,
             "pareto_k": float(p.pareto_k), "log_evidence": float(p.log_evidence),
             "warnings": "\n".join(p.warnings), "strength_range": list(p.strength_range),
             "model_file": str(prepared.model.path)}
    dt["weights"] = xr.DataTree(xr.Dataset(
        {"log_weight": (("particle",), p.log_weights), "weight": (("particle",), p.weights),
         "log_proposal": (("particle",), p.log_proposal), "strength": (("particle", "agent"), p.strengths)},
        coords={"agent": agents}, attrs=attrs))
    s = summary
    dt["estimates"] = xr.DataTree(xr.Dataset(
        {"goal_label_prob": (("agent", "goal_label"), s.goal_label_probs),
         "goal_entropy_bits": (("agent",), s.goal_entropy_bits),
         "strength_prob": (("agent", "strength"), s.strength_probs),
         "strength_mean": (("agent",), s.strength_mean), "strength_sd": (("agent",), s.strength_sd),
         "strength_quantile": (("agent", "quantile"), s.strength_quantiles),
         "relationship_prob": (("relation",), s.relationship_probs),
         "strength_comparison_prob": (("comparison",), s.strength_comparison_probs),
         "timeline_goal_label_prob": (("time", "agent", "goal_label"), s.timeline_probs)},
        coords={"agent": agents, "goal_label": list(prepared.generic_labels), "strength": list(s.strengths),
                "quantile": list(s.quantile_levels), "relation": list(RELATIONS),
                "comparison": list(COMPARISONS), "time": s.timeline_times},
        attrs={"log_evidence": s.log_evidence, "strength_difference_mean": s.strength_difference_mean,
               "same_tolerance": s.same_tolerance}))
    return dt


def to_datatree(run, summary, **options):
    """The DataTree of any GSPI run with its summary: ``from_exact``, ``from_online`` or ``from_particles``."""
    if isinstance(run, ExactRun):
        return from_exact(run, summary, **options)
    if isinstance(run, OnlineRun):
        return from_online(run, summary, **options)
    if isinstance(run, ContinuousRun):
        return from_particles(run, summary, **options)
    raise TypeError(f"to_datatree: expected an ExactRun, OnlineRun or ContinuousRun, got {type(run).__name__}")


__all__ = ["from_exact", "from_online", "from_particles", "physical_draws", "resample_particles",
           "resample_weighted", "run_attrs", "to_datatree"]
