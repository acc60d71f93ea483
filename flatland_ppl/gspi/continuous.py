"""Continuous strengths: the GSPI likelihood at any pair of forces, from host tables on a strength lattice.

The planner's tables depend on each agent's strength, and computing them afresh for every sampled strength
would cost a planner run per particle. Instead they are computed once per stimulus on a **strength
lattice** (``strength_lattice``: L levels, geometric over the model file's ``STRENGTH_RANGE``, default 7;
``compute_tables_with_predictions`` with ``TableSettings(strengths=lattice)``) and interpolated between the
two lattice levels that bracket each force, linearly in log f:

- agent i's action values Q and plan-value changes ΔR (``Tables.action_values``, ``delta_own``,
  ``delta_other``), linearly in log f_i; the observer's noise (softmaxes, lapse) is applied afterwards, as on
  the grid (``flatland_ppl.gspi.contraction.agent_action_probs`` is reused with the particles on its strength axis);
- the physics: the *predicted next state* (positions and velocities) bilinearly in (log f_i, log f_j), then
  its distance to the observed next state. A push changes the state nearly linearly in force, so the
  interpolated prediction at the true force lands next to the observed state and the distance stays near 0;
  interpolating the distances themselves would not (a distance is not linear through its zero);
- attachments are discrete: the nearest lattice level's (in log f) predicted attachments are compared.

At lattice points the interpolation weights are exactly 0 and 1, so the continuous likelihood equals the
grid likelihood (``flatland_ppl.gspi.contraction.step_log_likelihoods``) there. Outside ``STRENGTH_RANGE`` it is 0
(log -inf): the range is the support of the strengths.

``paired_step_log_likelihoods`` is the pure JAX function; ``ContinuousLikelihood`` is what a continuous model
file's ``model(likelihood)`` calls (strengths are forces); ``run_continuous`` runs importance sampling or
SMC on a stimulus with a continuous model file and returns the weighted particles (a ``ContinuousRun``;
``flatland_ppl.results.particles`` summarises it).

Run under JAX's 64-bit mode (``run_continuous`` turns it on for its own work and restores it).
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import partial
from pathlib import Path
from typing import Callable, NamedTuple, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from flatland_ppl.errors import ModelError, SettingsError
from flatland_ppl.gspi.contraction import agent_action_probs, host_arrays, log_kernel
from flatland_ppl.gspi.model_file import ModelFile
from flatland_ppl.gspi.prepare import Prepared, prepare
from flatland_ppl.gspi.tables import (
    DEFAULT_LATTICE_LEVELS,
    Predictions,
    Tables,
    compute_tables_with_predictions,
    strength_lattice,
)
from flatland_ppl.inference.enumerate import EnumerationError
from flatland_ppl.inference.importance import (
    ImportanceResult,
    conditional_posterior,
    importance_sample,
    normalised_weights,
    prior_trace,
    sample_prior,
)
from flatland_ppl.physics.stimulus import Stimulus
from flatland_ppl.settings import Execution, Observer, SearchBudget


class LatticeTables(NamedTuple):
    """Host tables of one stimulus on a strength lattice (F = L levels), with the predicted next states."""

    lattice: np.ndarray  # (L,) forces, increasing
    tables: Tables
    predictions: Predictions
    velocity_weight: float


def lattice_arrays(lt: LatticeTables) -> dict:
    """The arrays ``paired_step_log_likelihoods`` reads (a dict, so it can pass through ``jax.pure_callback``)."""
    t, p = lt.tables, lt.predictions
    return {"lattice": np.asarray(lt.lattice, dtype=np.float64), "action_values": t.action_values,
            "delta_own": t.delta_own, "delta_other": t.delta_other, "own_objective": t.own_objective,
            "help_objective": t.help_objective, "hinder_objective": t.hinder_objective,
            "predicted_positions": p.positions, "predicted_velocities": p.velocities,
            "predicted_attached": p.attached, "observed_positions": p.observed_positions,
            "observed_velocities": p.observed_velocities, "observed_attached": p.observed_attached}


# -- the pure core -------------------------------------------------------------------------------------------

def bracket(lattice: jnp.ndarray, f: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """(lower level index (N,), weight of the upper level (N,) in [0, 1]), linearly in log f; f is clipped
    to the lattice's range. At a lattice level the weight is exactly 0 (exactly 1 at the top level)."""
    log_l = jnp.log(lattice)
    x = jnp.log(jnp.clip(f, lattice[0], lattice[-1]))
    lo = jnp.clip(jnp.searchsorted(log_l, x, side="right") - 1, 0, lattice.shape[0] - 2)
    return lo, (x - log_l[lo]) / (log_l[lo + 1] - log_l[lo])


def _interpolate(arr: jnp.ndarray, lo: jnp.ndarray, w: jnp.ndarray) -> jnp.ndarray:
    """(T, L, ...) on the lattice -> (T, N, ...) at the particles."""
    w = w.reshape((1, -1) + (1,) * (arr.ndim - 2))
    return (1.0 - w) * arr[:, lo] + w * arr[:, lo + 1]


def interpolated_distance(tables: dict, f_i: jnp.ndarray, f_j: jnp.ndarray, *, velocity_weight: float) -> jnp.ndarray:
    """d(observed s^{t+1}, predicted s_hat^{t+1}(a_i, a_j; f_i[n], f_j[n])), shape (T, 12, 12, N)."""
    lattice = tables["lattice"]
    li, wi = bracket(lattice, f_i)
    lj, wj = bracket(lattice, f_j)
    corners = [(0, 0, (1 - wi) * (1 - wj)), (0, 1, (1 - wi) * wj), (1, 0, wi * (1 - wj)), (1, 1, wi * wj)]

    def bilinear(arr):  # (T, 12, 12, L, L, n, 2) -> (T, 12, 12, N, n, 2)
        out = 0.0
        for ci, cj, w in corners:
            out = out + w[:, None, None] * arr[:, :, :, li + ci, lj + cj]
        return out

    def norm(pred, observed):
        diff = pred - observed[:, None, None, None]
        return jnp.sqrt(jnp.sum(diff * diff, axis=(-2, -1)))

    near_i, near_j = li + (wi > 0.5), lj + (wj > 0.5)
    attached = tables["predicted_attached"][:, :, :, near_i, near_j]  # (T, 12, 12, N, m)
    mismatches = jnp.sum(attached != tables["observed_attached"][:, None, None, None, :], axis=-1)
    return (norm(bilinear(tables["predicted_positions"]), tables["observed_positions"])
            + velocity_weight * norm(bilinear(tables["predicted_velocities"]), tables["observed_velocities"])
            + mismatches)


def paired_step_log_likelihoods(tables: dict, f_i: jnp.ndarray, f_j: jnp.ndarray, alphas: Sequence[float],
                                observer: Observer = Observer(), *, velocity_weight: float,
                                state_dims: int | None = None) -> jnp.ndarray:
    """Per-step log L_t for N strength pairs (f_i[n], f_j[n]) and every (g_i, alpha_i, g_j, alpha_j):
    shape (T, N, G, K, G, K). ``tables`` is ``lattice_arrays(...)``; -inf for a force outside the lattice."""
    alphas = jnp.asarray(alphas, dtype=jnp.float64)
    f_i, f_j = jnp.asarray(f_i, dtype=jnp.float64), jnp.asarray(f_j, dtype=jnp.float64)
    lattice = tables["lattice"]
    (li, wi), (lj, wj) = bracket(lattice, f_i), bracket(lattice, f_j)
    # per-particle tables: the strength axis F of the grid tables becomes the particle axis N
    per = {k: tables[k] for k in ("own_objective", "help_objective", "hinder_objective")}
    for k in ("action_values", "delta_own", "delta_other"):
        per[k] = jnp.stack([_interpolate(tables[k][0], li, wi), _interpolate(tables[k][1], lj, wj)])
    a_i = agent_action_probs(per, 0, alphas, observer)  # (T, N, g, k, h, a)
    a_j = agent_action_probs(per, 1, alphas, observer)  # (T, N, h, l, g, b)
    log_k = log_kernel(interpolated_distance(tables, f_i, f_j, velocity_weight=velocity_weight), observer,
                       state_dims=state_dims)  # (T, a, b, N)
    shift = jnp.max(log_k, axis=(1, 2), keepdims=True)  # keeps exp() from underflowing
    m = jnp.einsum("tabn,tngkha->tngkhb", jnp.exp(log_k - shift), a_i)
    lik = jnp.einsum("tngkhb,tnhlgb->tngkhl", m, a_j)
    ll = jnp.log(lik) + shift[:, 0, 0, :, None, None, None, None]
    inside = (f_i >= lattice[0]) & (f_i <= lattice[-1]) & (f_j >= lattice[0]) & (f_j <= lattice[-1])
    return jnp.where(inside[None, :, None, None, None, None], ll, -jnp.inf)


_paired_jit = jax.jit(paired_step_log_likelihoods, static_argnames=("alphas", "observer", "velocity_weight",
                                                                   "state_dims"))


# -- what model files call -----------------------------------------------------------------------------------

def _is_traced(*xs) -> bool:
    return any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(xs))


class ContinuousLikelihood:
    """What a continuous model file's ``model(likelihood)`` calls: ``likelihood(goals, strengths, alphas)``
    with goal and alpha *indices* and strengths as *forces*, all broadcastable; returns log P(trajectory | H)
    with their broadcast shape. Strength pairs are evaluated ``chunk`` at a time (jit-compiled), each pair for
    every (goal, alpha) hypothesis at once; under a JAX transformation (traced strengths, e.g. inside an SMC
    kernel) the tables come through ``jax.pure_callback`` and the pairs are evaluated in one go.
    """

    def __init__(self, tables_fn: Callable[[], LatticeTables], *, n_goals: int, lattice: Sequence[float],
                 alphas: Sequence[float], agent_names: Sequence[str], goal_labels: Sequence[Sequence[str]],
                 observer: Observer = Observer(), velocity_weight: float = 0.1, chunk: int = 64,
                 state_dims: int | None = None):
        self._tables_fn = tables_fn
        self.n_goals = n_goals
        self.lattice = tuple(float(f) for f in lattice)
        self.strength_range = (self.lattice[0], self.lattice[-1])
        self.alphas = tuple(alphas)
        self.agent_names = tuple(agent_names)
        self.goal_labels = tuple(tuple(g) for g in goal_labels)
        self.observer = observer
        self.velocity_weight = velocity_weight
        self.chunk = chunk
        self._host: LatticeTables | None = None
        self._device: dict | None = None
        self._fn = partial(paired_step_log_likelihoods, alphas=self.alphas, observer=observer,
                           velocity_weight=velocity_weight, state_dims=state_dims)
        self._jit = partial(_paired_jit, alphas=tuple(map(float, self.alphas)), observer=observer,
                            velocity_weight=float(velocity_weight), state_dims=state_dims)

    @property
    def n_agents(self) -> int:
        return len(self.agent_names)

    def host_tables(self) -> LatticeTables:
        if self._host is None:
            self._host = self._tables_fn()
            if not np.allclose(self._host.lattice, self.lattice, rtol=1e-12):
                raise SettingsError(f"the tables' lattice {self._host.lattice} is not the likelihood's {self.lattice}")
        return self._host

    def tables(self) -> dict:
        """The lattice arrays as JAX arrays through ``jax.pure_callback`` (for use under jit/vmap)."""
        return host_arrays(lambda: lattice_arrays(self.host_tables()))

    def _device_tables(self) -> dict:
        if self._device is None:
            self._device = {k: jnp.asarray(v) for k, v in lattice_arrays(self.host_tables()).items()}
        return self._device

    def step_log_likelihoods(self, f_i, f_j) -> np.ndarray:
        """(T, N, G, K, G, K) for N strength pairs, evaluated ``chunk`` pairs at a time."""
        f_i, f_j = (np.asarray(f, dtype=np.float64).reshape(-1) for f in (f_i, f_j))
        n = len(f_i)
        size = min(self.chunk, 1 << max(n - 1, 0).bit_length())  # fixed shapes: few compilations
        tables = self._device_tables()
        out = []
        for start in range(0, n, size):
            a, b = f_i[start:start + size], f_j[start:start + size]
            pad = size - len(a)
            if pad:
                a, b = np.pad(a, (0, pad), mode="edge"), np.pad(b, (0, pad), mode="edge")
            out.append(np.asarray(self._jit(tables, jnp.asarray(a), jnp.asarray(b)))[:, :size - pad])
        return np.concatenate(out, axis=1)

    def log_likelihood(self, f_i, f_j) -> jnp.ndarray:
        """log P(trajectory | f_i[n], f_j[n], g_i, alpha_i, g_j, alpha_j), shape (N, G, K, G, K)."""
        if _is_traced(f_i, f_j):
            return jnp.sum(self._fn(self.tables(), jnp.ravel(f_i), jnp.ravel(f_j)), axis=0)
        return jnp.asarray(self.step_log_likelihoods(f_i, f_j).sum(axis=0))

    def __call__(self, goals, strengths, alphas) -> jnp.ndarray:
        if not (len(goals) == len(strengths) == len(alphas) == 2):
            raise SettingsError("GSPI likelihood takes one goal, strength and alpha per agent (2 agents)")
        f_i, f_j = jnp.broadcast_arrays(*(jnp.asarray(f, dtype=jnp.float64) for f in strengths))
        ll = self.log_likelihood(jnp.ravel(f_i), jnp.ravel(f_j))  # (P, G, K, G, K)
        pair = jnp.arange(f_i.size).reshape(f_i.shape)
        idx = jnp.broadcast_arrays(pair, *(jnp.asarray(v, dtype=jnp.int32) for v in
                                           (goals[0], alphas[0], goals[1], alphas[1])))
        return ll[tuple(idx)]


def continuous_likelihood(stim: Stimulus, prepared: Prepared, execution: Execution = Execution()
                          ) -> ContinuousLikelihood:
    """The likelihood of a prepared continuous model file on a stimulus (tables computed on first use, cached)."""
    mf = prepared.model
    if not mf.continuous:
        raise ModelError(f"{mf.path}: the model file defines a STRENGTHS grid; continuous strengths need "
                         "STRENGTH_RANGE = (lo, hi) (or use --method enum)")
    settings = prepared.tables
    lattice = settings.strengths

    def tables():
        t, p = compute_tables_with_predictions(stim, settings, execution)
        return LatticeTables(np.asarray(lattice), t, p, settings.velocity_weight)

    return ContinuousLikelihood(tables, n_goals=prepared.n_goals, lattice=lattice, alphas=mf.alphas,
                                agent_names=prepared.agent_names, goal_labels=prepared.personal_labels,
                                observer=prepared.observer, velocity_weight=settings.velocity_weight,
                                state_dims=prepared.state_dims)


# -- GSPI with continuous strengths --------------------------------------------------------------------------

class WeightedParticles(NamedTuple):
    """N weighted particles of GSPI with continuous strengths (G goals, K alphas per agent)."""

    agent_names: tuple[str, ...]  # (2,)
    strength_range: tuple[float, float]  # the model file's STRENGTH_RANGE
    strengths: np.ndarray  # (N, 2) forces of agents i, j
    log_weights: np.ndarray  # (N,) unnormalised log weights
    log_joint: np.ndarray  # (N, G, K, G, K) log p(x, f_n, g_i, alpha_i, g_j, alpha_j)
    log_proposal: np.ndarray  # (N,) log q(f_n)
    log_evidence: float  # log p(x) estimate
    ess: float  # effective sample size of the weights
    pareto_k: float  # PSIS k-hat of the weights (-inf: all equal)
    warnings: tuple[str, ...]  # why the weights may be unreliable (empty: fine)
    method: str  # e.g. "is (prior)"
    prior_strengths: np.ndarray | None = None  # (M, 2) draws from the strength prior (for plots)
    smc: object | None = None  # inference.smc_continuous.ContinuousSMCResult when made by SMC (per-step traces)

    @property
    def n_particles(self) -> int:
        return int(self.log_weights.shape[0])

    @property
    def weights(self) -> np.ndarray:
        """(N,) normalised weights."""
        return normalised_weights(self.log_weights)

    @property
    def ess_fraction(self) -> float:
        return self.ess / self.n_particles

    @property
    def discrete_posterior(self) -> np.ndarray:
        """(N, G, K, G, K) p(g_i, alpha_i, g_j, alpha_j | x, f_n)."""
        return conditional_posterior(self.log_joint)

    @property
    def posterior(self) -> np.ndarray:
        """(G, K, G, K) p(g_i, alpha_i, g_j, alpha_j | x)."""
        return np.tensordot(self.weights, self.discrete_posterior, axes=1)



class ContinuousRun(NamedTuple):
    """GSPI with continuous strengths on one stimulus (T used decision steps, N particles)."""

    prepared: Prepared
    particles: WeightedParticles
    timeline_posterior: np.ndarray  # (T, G, K, G, K) p(g_i, alpha_i, g_j, alpha_j | x_{1:t})
    times: np.ndarray  # (T,) seconds at the end of each used decision step
    lattice: tuple[float, ...]  # the strength lattice the tables were computed on
    likelihood: "ContinuousLikelihood | None" = None  # its tables: per-step log-likelihoods of any draw


def check_sites(prepared: Prepared, lik: ContinuousLikelihood) -> None:
    """The continuous GSPI contract: goal_/alpha_<agent> categorical, strength_<agent> continuous (no planning)."""
    mf = prepared.model
    tr = prior_trace(mf.model, lik)
    latent = {name: site for name, site in tr.items() if site["type"] == "sample" and not site["is_observed"]}
    expected = prepared.site_names
    if sorted(latent) != sorted(expected):
        raise ModelError(f"{mf.path}: the model's latent sites are {list(latent)}; GSPI expects exactly {expected}")
    want = {"goal": lik.n_goals, "alpha": len(lik.alphas)}
    for name, site in latent.items():
        kind = name.split("_")[0]
        discrete = getattr(site["fn"], "has_enumerate_support", False)
        if kind == "strength":
            if discrete:
                raise ModelError(f"{mf.path}: site {name!r} is discrete; with STRENGTH_RANGE strengths are forces "
                                 "(a continuous distribution), with STRENGTHS they index a grid")
            continue
        if not discrete:
            raise ModelError(f"{mf.path}: site {name!r} ({type(site['fn']).__name__}) must be categorical")
        k = int(np.size(site["fn"].enumerate_support(expand=False)))
        if k != want[kind]:
            raise ModelError(f"{mf.path}: site {name!r} has {k} values; it indexes a grid of {want[kind]}")


def particles_from_importance(res: ImportanceResult, agent_names: Sequence[str], strength_range, *,
                              method: str = "is", prior_strengths: np.ndarray | None = None) -> WeightedParticles:
    """The GSPI view of an importance-sampling result: strengths (N, 2) and the joint (N, G, K, G, K)."""
    strength_sites = [f"strength_{a}" for a in agent_names]
    order = [res.sites.index(f"{kind}_{a}") for a in agent_names for kind in ("goal", "alpha")]
    strengths = res.values[:, [res.continuous_sites.index(s) for s in strength_sites]]
    joint = np.transpose(res.log_joint, (0,) + tuple(k + 1 for k in order))
    return WeightedParticles(agent_names=tuple(agent_names), strength_range=tuple(strength_range),
                             strengths=strengths, log_weights=res.log_weights, log_joint=joint,
                             log_proposal=res.log_proposal, log_evidence=res.log_evidence, ess=res.ess,
                             pareto_k=res.pareto_k, warnings=res.warnings, method=f"{method} ({res.proposal})",
                             prior_strengths=prior_strengths)


def filtered_label_posterior(lik: ContinuousLikelihood, particles: WeightedParticles) -> np.ndarray:
    """p(g_i, alpha_i, g_j, alpha_j | x_{1:t}) after each decision step, (T, G, K, G, K): the particles
    reweighted by the likelihood of the steps so far (same draws, weights p(x_{1:t}, f_n) / q(f_n))."""
    acc, top = None, -np.inf
    n = particles.n_particles
    for start in range(0, n, lik.chunk):
        sl = slice(start, start + lik.chunk)
        step = lik.step_log_likelihoods(particles.strengths[sl, 0], particles.strengths[sl, 1])  # (T, n, ...)
        alive = np.isfinite(particles.log_weights[sl])  # zero-weight particles (e.g. outside the range) add 0
        step = np.where(alive[None, :, None, None, None, None], step, 0.0)
        log_prior = particles.log_joint[sl] - step.sum(axis=0)  # log p(f_n, z)
        terms = np.cumsum(step, axis=0) + log_prior[None] - particles.log_proposal[sl][:, None, None, None, None]
        terms = np.where(alive[None, :, None, None, None, None], terms, -np.inf)
        chunk_top = np.max(terms, axis=(1, 2, 3, 4, 5))  # (T,)
        new_top = np.maximum(top, chunk_top)
        part = np.exp(terms - new_top[:, None, None, None, None, None]).sum(axis=1)
        acc = part if acc is None else acc * np.exp(top - new_top)[:, None, None, None, None] + part
        top = new_top
    return acc / acc.sum(axis=(1, 2, 3, 4), keepdims=True)


def _run_smc(key, mf: ModelFile, lik: ContinuousLikelihood, *, n_particles: int, progress: bool, prior_strengths,
             **options):
    from flatland_ppl.inference import smc_continuous
    from flatland_ppl.inference.importance import weight_warnings

    try:
        res = smc_continuous.run(key, mf.model, lik, n_particles=n_particles, progress=progress, **options)
    except EnumerationError as err:
        raise ModelError(f"{mf.path}: {err}") from None
    order = [res.sites.index(f"strength_{a}") for a in lik.agent_names]
    ess, k = smc_continuous.final_diagnostics(res)
    notes = weight_warnings(ess, n_particles, k)
    particles = WeightedParticles(agent_names=tuple(lik.agent_names), strength_range=tuple(lik.strength_range),
                                  strengths=res.values[:, order], log_weights=res.log_weights, log_joint=res.log_joint,
                                  log_proposal=res.log_prior, log_evidence=float(res.log_evidence[-1]), ess=ess,
                                  pareto_k=k, warnings=notes, method="smc", prior_strengths=prior_strengths, smc=res)
    return particles, res.timeline_posterior


def run_continuous(stim: Stimulus, model: ModelFile | str | Path | None = None, *, method: str = "is",
                   observer: Observer | Mapping | None = None, budget: SearchBudget = SearchBudget(),
                   execution: Execution = Execution(), particles: int = 1000, proposal: str = "prior",
                   lattice_levels: int = DEFAULT_LATTICE_LEVELS, prior_draws: int = 4000,
                   smc_options: dict | None = None) -> ContinuousRun:
    """GSPI with continuous strengths on one stimulus: the weighted particles (``ContinuousRun``).

    ``method="is"`` is importance sampling with ``proposal`` "prior" or "adaptive"; ``method="smc"`` is the
    Rao–Blackwellised SMC of ``inference.smc_continuous`` (``smc_options``: ess_threshold, n_moves,
    step_scale; its per-step diagnostics are in ``run.particles.smc``); ``budget.seed`` seeds the planner
    tables and the sampler. Warns (``ImportanceSamplingWarning``) when the weights are unreliable.
    ``flatland_ppl.results.particles.summarise_particles`` summarises the run.
    """
    if method not in ("is", "smc"):
        raise SettingsError(f"run_continuous: unknown method {method!r} (importance sampling 'is' or 'smc')")
    prepared = prepare(stim.scene, model, observer=observer, budget=budget, lattice_levels=lattice_levels)
    mf = prepared.model
    with jax.enable_x64(True):
        lik = continuous_likelihood(stim, prepared, execution)
        check_sites(prepared, lik)  # before any planning
        k_is, k_prior = jax.random.split(jax.random.PRNGKey(budget.seed))
        names = lik.agent_names
        try:
            prior = sample_prior(k_prior, mf.model, lik, [f"strength_{a}" for a in names], prior_draws)
        except EnumerationError as err:
            raise ModelError(f"{mf.path}: {err}") from None
        if method == "smc":
            result, timeline = _run_smc(k_is, mf, lik, n_particles=particles, progress=execution.progress,
                                        prior_strengths=prior, **(smc_options or {}))
        else:
            try:
                res = importance_sample(k_is, mf.model, lik, n_particles=particles, proposal=proposal)
            except EnumerationError as err:
                raise ModelError(f"{mf.path}: {err}") from None
            result = particles_from_importance(res, names, lik.strength_range, method=method, prior_strengths=prior)
            timeline = filtered_label_posterior(lik, result)
    steps = lik.host_tables().tables.steps
    return ContinuousRun(prepared, result, timeline, (steps + 1) * stim.params.decision_seconds, lik.lattice, lik)


__all__ = ["ContinuousLikelihood", "ContinuousRun", "LatticeTables", "WeightedParticles", "bracket",
           "check_sites", "continuous_likelihood", "filtered_label_posterior", "interpolated_distance",
           "lattice_arrays", "paired_step_log_likelihoods", "particles_from_importance", "run_continuous",
           "strength_lattice"]
