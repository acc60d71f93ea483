"""GSPI's answers as ArviZ DataTrees: one converter for every method, with ArviZ's conventional groups.

``to_datatree(run, summary, ...)`` turns an ``ExactRun`` (enumeration), an ``OnlineRun`` (grid SMC) or a
``ContinuousRun`` (importance sampling or SMC over continuous strengths) into one layout:

- ``posterior``: draws (chain 1, draw n) of what a person reads, labelled: ``goal_<agent>`` is the indicator
  of each goal label (dim ``goal_label``: "self → red", ..., "help", "hinder"; a neutral agent's personal
  goal, a social one's help or hinder), so its mean is the label's probability and ``az.summary`` names
  every row; ``relationship`` the indicator of the pair's relationship (dim ``relation``);
  ``strength_<agent>`` in forces, ``alpha_<agent>`` as values, the observer's latent noise levels as values.
  The draws are split into 4 chains (1 when there are fewer than 40), so ``r_hat`` and rank plots can be
  read. Exact enumeration gives ``draws`` independent draws. Weighted methods (SMC, importance sampling) give
  as many draws as their weights' effective sample size, resampled systematically and shuffled, so that
  ArviZ's ESS and MCSE describe what the particles know, not a number of copies; the particles and their
  weights are kept in ``sample_stats``.
- ``prior``: draws from the model file's prior, the same variables (exact on the grid; sampled by NumPyro
  for continuous strengths).
- ``log_likelihood``: ``trajectory`` (chain, draw, step), the log-likelihood of each decision step under
  each posterior draw's hypothesis (Eq. 5's factors), for ``az.loo`` and ``az.compare`` (absent for online
  SMC without its offline tables).
- ``observed_data``: ``trajectory`` (step, entity, state): the observed state after each used decision step
  (x, y, vx, vy), with ``attached`` (step, agent).
- ``constant_data``: the scene: entity radii and kinds, landmark boxes, wall segments, the room's size.
- ``sample_stats`` (weighted methods): ``particle_index`` (chain, draw) the particle each draw came from,
  ``log_weight`` and ``weight`` (particle), and per step ``ess``, ``resampled`` and ``log_evidence``.
- ``probabilities``: the method's own answer (goal-label, relationship, strength and comparison
  probabilities, the goal timeline): exact for enumeration, the SMC's or the Rao–Blackwellised estimate
  otherwise (attribute ``exact``); ``exact``: the exact answer from enumeration of the same tables, when an
  online run computed it.

Attributes of ``posterior`` record the method, the model file (its name, the path relative to
``relative_to`` when given, its sha256), the observer and the planner's budget.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np

from flatland_ppl.gspi.continuous import ContinuousRun, WeightedParticles
from flatland_ppl.gspi.online import OnlineRun
from flatland_ppl.gspi.prepare import Prepared
from flatland_ppl.gspi.run import ExactRun
from flatland_ppl.physics.stimulus import Stimulus
from flatland_ppl.vocabulary import COMPARISONS, RELATIONS, pair_relationship

PRIOR_DRAWS = 1000
STATE = ("x", "y", "vx", "vy")


def run_attrs(prepared: Prepared, *, method: str = "", relative_to=None) -> dict:
    """What a result was computed with: the method, the model file, the observer's fields and the budget."""
    path = Path(prepared.model.path)
    where = os.path.relpath(path.resolve(), Path(relative_to).resolve()) if relative_to is not None else path.name
    try:
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        digest = ""
    return {"method": method, "model_file": where, "model_file_sha256": digest,
            **{f"observer_{k}": v for k, v in prepared.observer.to_dict().items()},
            **{f"budget_{k}": v for k, v in prepared.budget.to_dict().items()}}


# -- draws in what a person reads ------------------------------------------------------------------------------

def reported_labels(goal: np.ndarray, alpha_value: np.ndarray, n_goals: int) -> np.ndarray:
    """Index into the goal labels (personal goals, help, hinder) of each draw: the personal goal of a neutral
    agent, help (alpha > 0) or hinder (alpha < 0) of a social one."""
    goal, alpha_value = np.asarray(goal, dtype=int), np.asarray(alpha_value, dtype=float)
    return np.where(alpha_value > 0, n_goals, np.where(alpha_value < 0, n_goals + 1, goal))


def labelled_draws(prepared: Prepared, goals, strengths, alphas, noise: dict | None = None) -> dict:
    """{variable: (1, n, ...)} of n draws given per agent as goal indices, forces and alpha values (and noise
    level values by site): the ``posterior``/``prior`` variables of the module docstring."""
    out = {}
    n_labels = len(prepared.generic_labels)
    for k, name in enumerate(prepared.agent_names):
        index = reported_labels(goals[k], alphas[k], prepared.n_goals)
        out[f"goal_{name}"] = np.eye(n_labels)[index][None]
        out[f"strength_{name}"] = np.asarray(strengths[k], dtype=float)[None]
        out[f"alpha_{name}"] = np.asarray(alphas[k], dtype=float)[None]
    relation = [RELATIONS.index(pair_relationship(a, b)) for a, b in zip(alphas[0], alphas[1])]
    out["relationship"] = np.eye(len(RELATIONS))[relation][None]
    for site, values in (noise or {}).items():
        out[site] = np.asarray(values, dtype=float)[None]
    return out


DIMS = {"relationship": ["relation"], "trajectory": ["step"]}


def _dims(prepared: Prepared) -> dict:
    return {**DIMS, **{f"goal_{name}": ["goal_label"] for name in prepared.agent_names}}


def grid_draws(prepared: Prepared, cells: tuple) -> dict:
    """``labelled_draws`` of grid cells (one index array per axis of GSPI's grid, noise levels last)."""
    mf = prepared.model
    strengths, alphas = np.asarray(mf.strengths), np.asarray(mf.alphas)
    goals = [cells[0], cells[3]]
    noise = {site: np.asarray(levels)[cells[6 + k]] for k, (site, levels) in enumerate(prepared.noise_grids.items())}
    return labelled_draws(prepared, goals, [strengths[cells[1]], strengths[cells[4]]],
                          [alphas[cells[2]], alphas[cells[5]]], noise)


def _with_masses(step_ll: np.ndarray, cells: tuple, mf, rng: np.random.Generator) -> tuple:
    """The grid cells the likelihood read for each posterior draw of H when each agent's mass is summed out
    (``MASS_FACTORS``): the draw's mass factors drawn from p(m_i, m_j | H, x), its strength indices moved to the
    levels they read (``contraction.mass_marginal_grid``), so that its per-step log-likelihoods are those of one
    (H, m)."""
    total = step_ll.sum(axis=0)
    n, levels = len(mf.mass_shifts), total.shape[1]
    shape = (len(cells[0]), n, n)  # (draws, m_i, m_j)
    masses = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    every = tuple(np.broadcast_to(np.asarray(c)[:, None, None], shape) for c in cells) + tuple(
        np.broadcast_to(m, shape) for m in masses)
    with np.errstate(divide="ignore"):  # a mass factor of prior 0: log 0 = -inf, never drawn
        log_p = np.log(np.asarray(mf.mass_prior))
    logw = total[_mass_read(every, mf.mass_shifts, levels)] + log_p[None, :, None] + log_p[None, None, :]
    flat = logw.reshape(len(logw), -1)
    w = np.exp(flat - flat.max(axis=1, keepdims=True))
    pick = (rng.random(len(w))[:, None] * w.sum(axis=1, keepdims=True) < np.cumsum(w, axis=1)).argmax(axis=1)
    return _mass_read((*cells, *np.unravel_index(pick, logw.shape[1:])), mf.mass_shifts, levels)


def _sample_grid(log_p: np.ndarray, n: int, rng: np.random.Generator) -> tuple:
    p = np.exp(log_p - np.logaddexp.reduce(log_p.ravel())).ravel()
    return np.unravel_index(rng.choice(p.size, size=n, p=p / p.sum()), log_p.shape)


def weighted_draw_count(log_weights: np.ndarray) -> int:
    """The number of draws a weighted sample stands for: its effective sample size (at least 1)."""
    w = np.exp(np.asarray(log_weights) - np.logaddexp.reduce(np.asarray(log_weights)))
    return max(1, int(round(1.0 / float(np.sum(w ** 2)))))


def resample(rng_key, weights: np.ndarray, n: int) -> np.ndarray:
    """Indices of ``n`` draws from weighted particles: systematic resampling (blackjax), then shuffled."""
    import jax
    from blackjax.smc.resampling import systematic

    k_resample, k_shuffle = jax.random.split(rng_key)
    idx = np.asarray(systematic(k_resample, jax.numpy.asarray(weights / np.sum(weights)), n))
    return idx[np.asarray(jax.random.permutation(k_shuffle, n))]


# -- the groups every method shares ----------------------------------------------------------------------------

def observed_dataset(stim: Stimulus, steps: np.ndarray):
    """The observed state after each used decision step: ``trajectory`` (step, entity, state), ``attached``."""
    import xarray as xr

    after = [stim.decision_state(int(t) + 1) for t in steps]
    states = np.stack([np.concatenate([s.positions, s.velocities], axis=1) for s in after])
    scene = stim.scene
    return xr.Dataset(
        {"trajectory": (("step", "entity", "state"), states),
         "attached": (("step", "agent"), np.stack([np.asarray(s.attached) for s in after]))},
        coords={"step": np.asarray(steps), "entity": [e.name for e in scene.entities], "state": list(STATE),
                "agent": [scene.entities[a].name for a in scene.agent_indices]})


def scene_dataset(scene):
    """The scene as constant data: entities, landmarks, walls, the room."""
    import xarray as xr

    walls = scene.walls
    return xr.Dataset(
        {"radius": (("entity",), [e.radius for e in scene.entities]),
         "kind": (("entity",), [e.kind for e in scene.entities]),
         "initial_position": (("entity", "axis"), [e.position for e in scene.entities]),
         "landmark_lower": (("landmark", "axis"), [lm.lower for lm in scene.landmarks]),
         "landmark_upper": (("landmark", "axis"), [lm.upper for lm in scene.landmarks]),
         "wall_start": (("wall", "axis"), np.reshape([w.start for w in walls], (len(walls), 2))),
         "wall_end": (("wall", "axis"), np.reshape([w.end for w in walls], (len(walls), 2)))},
        coords={"entity": [e.name for e in scene.entities], "landmark": [lm.name for lm in scene.landmarks],
                "axis": ["x", "y"], "wall": np.arange(len(walls))},
        attrs={"width": scene.width, "height": scene.height, "layout": scene.layout, "wall_radius": scene.wall_radius})


def probabilities_dataset(summary, prepared: Prepared, *, exact: bool, strengths=None, extra=None):
    """The method's answer: goal-label, relationship, strength and comparison probabilities, the timeline."""
    import xarray as xr

    data = {"goal_label_prob": (("agent", "goal_label"), np.asarray(summary.goal_label_probs)),
            "goal_entropy_bits": (("agent",), np.asarray(summary.goal_entropy_bits)),
            "relationship_prob": (("relation",), np.asarray(summary.relationship_probs)),
            "strength_comparison_prob": (("comparison",), np.asarray(summary.strength_comparison_probs)),
            "timeline_goal_label_prob": (("time", "agent", "goal_label"), np.asarray(summary.timeline_probs))}
    coords = {"agent": list(summary.agent_names), "goal_label": list(prepared.generic_labels),
              "relation": list(RELATIONS), "comparison": list(COMPARISONS),
              "time": np.asarray(summary.timeline_times)}
    if getattr(summary, "strength_probs", None) is not None and strengths is not None:
        data["strength_prob"] = (("agent", "strength"), np.asarray(summary.strength_probs))
        coords["strength"] = list(strengths)
    for site, levels, probs in getattr(summary, "noise", ()):
        data[f"{site}_prob"] = ((f"{site}_level",), np.asarray(probs))
        coords[f"{site}_level"] = list(levels)
    data.update(extra or {})
    return xr.Dataset(data, coords=coords, attrs={"exact": int(exact), "log_evidence": float(summary.log_evidence),
                                                  "strength_difference_mean": float(summary.strength_difference_mean)})


CHAINS = 4  # draws are split into this many chains (independent draws: r_hat and rank plots can be read)


def in_chains(arrays: dict, chains: int | None = None) -> dict:
    """{name: (1, n, ...)} as (c, n // c, ...): the draws split into ``chains`` (default ``CHAINS`` when there
    are at least 10 per chain, else 1), the last n mod c dropped."""
    n = next(iter(arrays.values())).shape[1]
    c = chains or (CHAINS if n >= 10 * CHAINS else 1)
    m = n // c
    return {k: np.asarray(v)[0, :c * m].reshape(c, m, *np.shape(v)[2:]) for k, v in arrays.items()}


def _assemble(prepared: Prepared, *, method: str, posterior: dict, prior: dict, step_ll: np.ndarray | None,
              steps: np.ndarray, stim: Stimulus | None, sample_stats: dict | None, groups: dict, relative_to,
              particle_of_draw: np.ndarray | None = None):
    import arviz as az
    import xarray as xr

    if step_ll is not None:
        posterior = {**posterior, "__trajectory": np.asarray(step_ll)[None]}
    if particle_of_draw is not None:
        posterior = {**posterior, "__particle": np.asarray(particle_of_draw)[None]}
    posterior = in_chains(posterior)
    data = {"posterior": {k: v for k, v in posterior.items() if not k.startswith("__")}, "prior": in_chains(prior)}
    if step_ll is not None:
        data["log_likelihood"] = {"trajectory": posterior["__trajectory"]}
    dims = _dims(prepared)
    coords = {"goal_label": list(prepared.generic_labels), "relation": list(RELATIONS), "step": np.asarray(steps)}
    dt = az.from_dict(data, dims=dims, coords=coords)
    dt["posterior"].attrs.update(run_attrs(prepared, method=method, relative_to=relative_to))
    if stim is not None:
        dt["observed_data"] = xr.DataTree(observed_dataset(stim, steps))
        dt["constant_data"] = xr.DataTree(scene_dataset(stim.scene))
    if sample_stats is not None:
        if particle_of_draw is not None:
            chain, draw = posterior["__particle"].shape
            sample_stats = sample_stats.assign(particle_index=(("chain", "draw"), posterior["__particle"])).assign_coords(
                chain=np.arange(chain), draw=np.arange(draw))
        dt["sample_stats"] = xr.DataTree(sample_stats)
    for name, ds in groups.items():
        dt[name] = xr.DataTree(ds)
    return dt


def _grid_prior(prepared: Prepared, log_prior: np.ndarray, rng: np.random.Generator, n: int) -> dict:
    return grid_draws(prepared, _sample_grid(log_prior, n, rng))


# -- the converters --------------------------------------------------------------------------------------------

def from_exact(run: ExactRun, summary, *, draws: int, seed: int, stimulus: Stimulus | None = None,
               prior_draws: int = PRIOR_DRAWS, relative_to=None):
    """The DataTree of exact enumeration: ``draws`` independent draws from the exact posterior."""
    rng = np.random.default_rng(seed)
    prepared = run.prepared
    cells = _sample_grid(run.log_joint, draws, rng)
    read = _with_masses(run.step_log_likelihoods, cells, prepared.model, rng) if prepared.model.mass_factors else cells
    step_ll = run.step_log_likelihoods[(slice(None), *read)].T  # (draws, T)
    probabilities = probabilities_dataset(summary, prepared, exact=True, strengths=prepared.model.strengths)
    return _assemble(prepared, method="enumeration", posterior=grid_draws(prepared, cells),
                     prior=_grid_prior(prepared, run.log_prior, rng, prior_draws), step_ll=step_ll,
                     steps=run.tables.steps, stim=stimulus, sample_stats=None,
                     groups={"probabilities": probabilities}, relative_to=relative_to)


def _mass_read(cells: tuple, shifts, n_levels: int) -> tuple:
    """The grid cells that hypotheses (H, *levels, m_i, m_j) read: H at each agent's strength level moved by its mass
    factor's shift (clipped), the mass cells dropped."""
    shifts = np.asarray(shifts)
    out = list(cells[:-2])
    out[1] = np.clip(np.asarray(cells[1]) + shifts[np.asarray(cells[-2])], 0, n_levels - 1)
    out[4] = np.clip(np.asarray(cells[4]) + shifts[np.asarray(cells[-1])], 0, n_levels - 1)
    return tuple(out)


def from_online(run: OnlineRun, summary, offline: ExactRun | None = None, exact_log_evidence=None, *,
                seed: int = 0, prior_draws: int = PRIOR_DRAWS, relative_to=None, offline_summary=None):
    """The DataTree of an online SMC run: as many draws as the final particles' ESS, the particles and the
    filter's diagnostics per step in ``sample_stats``, the per-step log-likelihoods and ``exact`` from the
    offline enumeration when given."""
    import jax
    import xarray as xr

    prepared, final = run.prepared, run.smc.final
    particles = np.asarray(final.particles)
    log_w = np.asarray(final.log_weights, dtype=float)
    n = weighted_draw_count(log_w)
    idx = resample(jax.random.PRNGKey(seed), np.exp(log_w - np.logaddexp.reduce(log_w)), n)
    cells = tuple(particles[idx, s] for s in range(particles.shape[1]))
    step_ll = None
    if offline is not None:  # with MASS_FACTORS (summed out by the filter) each draw's masses drawn given H
        read = (_with_masses(offline.step_log_likelihoods, cells, prepared.model, np.random.default_rng(seed))
                if prepared.model.mass_factors else cells)
        step_ll = offline.step_log_likelihoods[(slice(None), *read)].T
    smc, steps = run.smc, run.tables.steps
    stats = xr.Dataset(
        {"log_weight": (("particle",), log_w),
         "weight": (("particle",), np.exp(log_w - np.logaddexp.reduce(log_w))),
         "ess": (("step",), np.asarray(smc.ess)), "resampled": (("step",), np.asarray(smc.resampled)),
         "move_rate": (("step",), np.asarray(smc.move_rate)),
         "log_evidence": (("step",), np.asarray(smc.log_evidence)), "step_seconds": (("step",), run.step_seconds)},
        coords={"step": np.asarray(steps)},
        attrs={"n_particles": int(particles.shape[0]), "ess": float(np.asarray(smc.ess)[-1])})
    if exact_log_evidence is not None:
        stats["exact_log_evidence"] = (("step",), np.asarray(exact_log_evidence))
    groups = {"probabilities": probabilities_dataset(summary, prepared, exact=False,
                                                     strengths=prepared.model.strengths)}
    if offline is not None:
        from flatland_ppl.results.summary import summarise

        groups["exact"] = probabilities_dataset(offline_summary or summarise(offline), prepared, exact=True,
                                                strengths=prepared.model.strengths)
    return _assemble(prepared, method="smc", posterior=grid_draws(prepared, cells),
                     prior=_grid_prior(prepared, np.asarray(run.log_prior), np.random.default_rng(seed), prior_draws),
                     step_ll=step_ll, steps=steps, stim=run.stimulus, sample_stats=stats, groups=groups,
                     relative_to=relative_to, particle_of_draw=idx)


def resample_weighted(rng_key, p: WeightedParticles, draws: int) -> tuple[np.ndarray, np.ndarray]:
    """(particle index (draws,), discrete cell (draws, 4) = (g_i, k_i, g_j, k_j)): systematic resampling of the
    particles (blackjax), shuffled, then each draw's discrete hypothesis from its particle's conditional."""
    import jax

    k_resample, k_cell = jax.random.split(rng_key)
    idx = resample(k_resample, np.asarray(p.weights), draws)
    cond = p.discrete_posterior.reshape(p.n_particles, -1)[idx]  # (draws, G K G K)
    u = np.asarray(jax.random.uniform(k_cell, (draws, 1)))
    flat = np.minimum((np.cumsum(cond, axis=1) < u).sum(axis=1), cond.shape[1] - 1)
    return idx, np.stack(np.unravel_index(flat, p.log_joint.shape[1:]), axis=1)


def _continuous_prior(run: ContinuousRun, seed: int, n: int) -> dict:
    import jax

    from flatland_ppl.inference.importance import sample_prior

    prepared, lik = run.prepared, run.likelihood
    names = prepared.agent_names
    sites = [f"{kind}_{a}" for a in names for kind in ("goal", "strength", "alpha")]
    with jax.enable_x64(True):
        drawn = sample_prior(jax.random.PRNGKey(seed), prepared.model.model, lik, sites, n)
    alphas = np.asarray(prepared.model.alphas)
    col = {s: drawn[:, k] for k, s in enumerate(sites)}
    return labelled_draws(prepared, [col[f"goal_{a}"].astype(int) for a in names],
                          [col[f"strength_{a}"] for a in names],
                          [alphas[col[f"alpha_{a}"].astype(int)] for a in names])


def _continuous_step_ll(run: ContinuousRun, idx: np.ndarray, cells: np.ndarray, chunk: int = 32) -> np.ndarray:
    """(draws, T) log L_t of each draw's hypothesis (its particle's forces, its discrete cell)."""
    import jax

    lik, f = run.likelihood, run.particles.strengths[idx]
    out = []
    with jax.enable_x64(True):
        for start in range(0, len(idx), chunk):
            part = lik.step_log_likelihoods(f[start:start + chunk, 0], f[start:start + chunk, 1])  # (T, c, G, K, G, K)
            c = cells[start:start + chunk]
            out.append(part[:, np.arange(len(c)), c[:, 0], c[:, 1], c[:, 2], c[:, 3]].T)
    return np.concatenate(out)


def from_particles(run: ContinuousRun, summary, *, seed: int, stimulus: Stimulus | None = None,
                   prior_draws: int = PRIOR_DRAWS, relative_to=None, draws: int | None = None):
    """The DataTree of continuous strengths: as many draws as the weights' ESS (``draws`` overrides), each a
    resampled particle's forces with a discrete hypothesis from its exact conditional; the particles and
    their weights in ``sample_stats``; the Rao–Blackwellised answer in ``probabilities``."""
    import jax
    import xarray as xr

    p, prepared = run.particles, run.prepared
    n = draws or weighted_draw_count(p.log_weights)
    idx, cells = resample_weighted(jax.random.PRNGKey(seed), p, n)
    alphas = np.asarray(prepared.model.alphas)
    posterior = labelled_draws(prepared, [cells[:, 0], cells[:, 2]], [p.strengths[idx, 0], p.strengths[idx, 1]],
                               [alphas[cells[:, 1]], alphas[cells[:, 3]]])
    step_ll = _continuous_step_ll(run, idx, cells) if run.likelihood is not None else None
    prior = _continuous_prior(run, seed, prior_draws) if run.likelihood is not None else posterior
    stats = {"log_weight": (("particle",), p.log_weights),
             "weight": (("particle",), p.weights), "log_proposal": (("particle",), p.log_proposal),
             "particle_strength": (("particle", "agent"), p.strengths)}
    if p.smc is not None:
        stats.update({"ess": (("step",), np.asarray(p.smc.ess)), "resampled": (("step",), np.asarray(p.smc.resampled)),
                      "log_evidence": (("step",), np.asarray(p.smc.log_evidence))})
    coords = {"agent": list(p.agent_names)}
    if p.smc is not None:
        coords["step"] = np.arange(len(np.asarray(p.smc.ess)))
    stats = xr.Dataset(stats, coords=coords,
                       attrs={"method": p.method, "n_particles": p.n_particles, "ess": float(p.ess),
                              "ess_fraction": p.ess_fraction, "pareto_k": float(p.pareto_k),
                              "log_evidence": float(p.log_evidence), "warnings": "\n".join(p.warnings),
                              "strength_range": list(p.strength_range)})
    s = summary
    extra = {"strength_mean": (("agent",), s.strength_mean), "strength_sd": (("agent",), s.strength_sd),
             "strength_quantile": (("agent", "quantile"), s.strength_quantiles)}
    probabilities = probabilities_dataset(s, prepared, exact=False, strengths=s.strengths, extra=extra)
    probabilities = probabilities.assign_coords(quantile=list(s.quantile_levels))
    probabilities.attrs["same_tolerance"] = s.same_tolerance
    steps = run.likelihood.host_tables().tables.steps if run.likelihood is not None else np.arange(len(run.times))
    return _assemble(prepared, method=p.method, posterior=posterior, prior=prior, step_ll=step_ll, steps=steps,
                     stim=stimulus, sample_stats=stats, groups={"probabilities": probabilities},
                     relative_to=relative_to, particle_of_draw=idx)


def to_datatree(run, summary, **options):
    """The DataTree of any GSPI run with its summary: ``from_exact``, ``from_online`` or ``from_particles``."""
    if isinstance(run, ExactRun):
        return from_exact(run, summary, **options)
    if isinstance(run, OnlineRun):
        options.pop("draws", None)  # a weighted sample gives as many draws as its ESS
        return from_online(run, summary, **options)
    if isinstance(run, ContinuousRun):
        options.pop("draws", None)
        return from_particles(run, summary, **options)
    raise TypeError(f"to_datatree: expected an ExactRun, OnlineRun or ContinuousRun, got {type(run).__name__}")


__all__ = ["CHAINS", "PRIOR_DRAWS", "in_chains", "from_exact", "from_online", "from_particles", "grid_draws", "labelled_draws",
           "observed_dataset", "probabilities_dataset", "reported_labels", "resample", "resample_weighted",
           "run_attrs", "scene_dataset", "to_datatree", "weighted_draw_count"]
