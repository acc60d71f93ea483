"""Sequential Monte Carlo over the discrete hypothesis grid, one decision step at a time (online GSPI).

The target after step t is the filtered posterior  pi_t(H) ∝ p(H) prod_{s <= t} L_s(H)  (Eq. 5 per step).
Each particle is one hypothesis H, an index per latent site (the grid's axes, e.g.
(g_i, f_i, alpha_i, g_j, f_j, alpha_j)). ``step`` is a resample-move SMC step:

1. reweight by the step's likelihood increment,  w_n <- w_n L_t(H_n),  and add
   log sum_n W_n L_t(H_n) to the running log-evidence estimate (unbiased for p(x_{1:t}));
2. if the effective sample size falls below ``ess_threshold * N``, resample (blackjax's systematic,
   stratified, multinomial or residual resampling) and
3. rejuvenate the resampled particles with ``n_sweeps`` Gibbs sweeps over the sites, each site (or block
   of sites: online GSPI draws each agent's (goal, strength, alpha) jointly, so that a particle can go from
   "helps" to "pursues g" in one move) drawn from its full conditional under pi_t given the particle's
   other sites, so that particles do not collapse onto the few hypotheses that survived resampling. pi_t is kept in ``State.log_target`` (log prior plus the
   summed increments); on a discrete grid that costs one add per step and makes the Gibbs conditionals exact.

Kernels are pure, BlackJAX-style: ``init(rng_key, log_prior, n_particles) -> SMCState`` and
``step(rng_key, state, step_log_likelihood, ...) -> (SMCState, SMCInfo)``, jit-compiled once per grid shape.
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.special import logsumexp

# blackjax.smc.resampling's schemes, by name; blackjax is imported where a step uses it: with optax it takes
# 0.5 s, which exact enumeration, whose results import this module, would otherwise wait for
RESAMPLERS = ("systematic", "stratified", "multinomial", "residual")


class SMCState(NamedTuple):
    """Carried state. N particles over a grid of S sites with shape ``log_target.shape``."""

    particles: jnp.ndarray  # (N, S) int32 site indices
    log_weights: jnp.ndarray  # (N,) normalised: logsumexp = 0
    log_evidence: jnp.ndarray  # () running estimate of log p(x_{1:t})
    log_target: jnp.ndarray  # grid shape: log p(H) + sum_{s <= t} log L_s(H)


class SMCInfo(NamedTuple):
    """Diagnostics of one step (before resampling for ``ess``)."""

    ess: jnp.ndarray  # () effective sample size after reweighting
    resampled: jnp.ndarray  # () bool
    log_evidence_increment: jnp.ndarray  # () log sum_n W_n L_t(H_n)
    move_rate: jnp.ndarray  # () fraction of particles whose hypothesis the Gibbs sweeps changed


def init(rng_key: jax.Array, log_prior: jnp.ndarray, n_particles: int) -> SMCState:
    """N particles drawn exactly from the prior grid, equal weights (by the inverse CDF, so the memory is one
    grid, not particles x grid)."""
    log_prior = jnp.asarray(log_prior, dtype=jnp.float64)
    cdf = jnp.cumsum(jnp.exp(log_prior.reshape(-1) - logsumexp(log_prior)))
    u = jax.random.uniform(rng_key, (n_particles,), dtype=jnp.float64) * cdf[-1]
    flat = jnp.minimum(jnp.searchsorted(cdf, u, side="right"), log_prior.size - 1)
    particles = jnp.stack(jnp.unravel_index(flat, log_prior.shape), axis=-1).astype(jnp.int32)
    return SMCState(particles, jnp.full(n_particles, -np.log(n_particles), dtype=jnp.float64),
                    jnp.zeros((), dtype=jnp.float64), log_prior)


def _gather(grid: jnp.ndarray, particles: jnp.ndarray) -> jnp.ndarray:
    return grid[tuple(particles.T)]


def categorical(rng_key: jax.Array, logits: jnp.ndarray) -> jnp.ndarray:
    """One draw per row of ``logits`` (N, B) from its softmax, by the inverse CDF with one uniform per row
    (``jax.random.categorical`` draws a Gumbel per entry: 5x as long for the Gibbs blocks' 1000 x 900)."""
    top = jnp.max(logits, axis=1, keepdims=True)
    weights = jnp.exp(logits - jnp.where(jnp.isfinite(top), top, 0.0))
    cdf = jnp.cumsum(weights, axis=1)
    total = cdf[:, -1:]
    u = jax.random.uniform(rng_key, total.shape, dtype=cdf.dtype) * total
    below = jnp.sum(cdf <= u, axis=1)  # the first entry whose CDF exceeds u (a zero weight is never it)
    last = jnp.argmax(cdf >= total, axis=1)  # the last entry of non-zero weight: u rounded up to the total
    return jnp.minimum(below, last)


def gibbs_sweep(rng_key: jax.Array, particles: jnp.ndarray, log_target: jnp.ndarray,
                blocks: tuple[tuple[int, ...], ...] | None = None) -> jnp.ndarray:
    """One systematic-scan (block) Gibbs sweep: each block of sites drawn jointly from its exact full
    conditional under ``log_target`` given the other sites (default: every site its own block). A particle's
    conditional is read from the flattened grid at its cell's offset plus the block's offsets (one gather of
    N x block entries)."""
    shape = log_target.shape
    n_sites = len(shape)
    blocks = blocks or tuple((s,) for s in range(n_sites))
    strides = np.array([int(np.prod(shape[k + 1:], dtype=np.int64)) for k in range(n_sites)], dtype=np.int64)
    index_type = jnp.int32 if log_target.size < 2 ** 31 else jnp.int64
    flat_target = log_target.reshape(-1)
    keys = jax.random.split(rng_key, len(blocks))
    for key, block in zip(keys, blocks):
        sizes = tuple(shape[s] for s in block)
        others = [k for k in range(n_sites) if k not in block]
        base = sum((particles[:, k].astype(index_type) * int(strides[k]) for k in others),
                   jnp.zeros(particles.shape[0], dtype=index_type))
        values = np.meshgrid(*(np.arange(n) for n in sizes), indexing="ij")
        offsets = sum(v.ravel() * strides[s] for v, s in zip(values, block))
        logits = flat_target[base[:, None] + jnp.asarray(offsets, dtype=index_type)[None]]
        flat = categorical(key, logits)  # (N,) index into the block's prod(sizes) values
        for s, value in zip(block, jnp.unravel_index(flat, sizes)):
            particles = particles.at[:, s].set(value.astype(jnp.int32))
    return particles


@partial(jax.jit, static_argnames=("ess_threshold", "resampler", "n_sweeps", "blocks"))
def step(rng_key: jax.Array, state: SMCState, step_log_likelihood: jnp.ndarray, *, ess_threshold: float = 0.5,
         resampler: str = "systematic", n_sweeps: int = 1,
         blocks: tuple[tuple[int, ...], ...] | None = None) -> tuple[SMCState, SMCInfo]:
    """Assimilate one decision step whose log L_t(H) over the grid is ``step_log_likelihood``; ``blocks``
    groups the sites that the Gibbs moves draw jointly (default: one site at a time)."""
    from blackjax.smc import resampling
    from blackjax.smc.ess import ess as blackjax_ess

    n = state.particles.shape[0]
    step_log_likelihood = jnp.asarray(step_log_likelihood, dtype=jnp.float64)
    increment = _gather(step_log_likelihood, state.particles)
    unnormalised = state.log_weights + increment
    log_z = logsumexp(unnormalised)
    log_weights = unnormalised - log_z
    # added as one row: XLA's loops over a grid's short trailing axes are several times slower
    log_target = (state.log_target.reshape(-1) + step_log_likelihood.reshape(-1)).reshape(state.log_target.shape)
    ess = blackjax_ess(log_weights)
    resample_key, move_key = jax.random.split(rng_key)

    def resample_move(_):
        ancestors = getattr(resampling, resampler)(resample_key, jnp.exp(log_weights), n)
        before = state.particles[ancestors]
        after = before
        for key in jax.random.split(move_key, n_sweeps):
            after = gibbs_sweep(key, after, log_target, blocks)
        moved = jnp.mean(jnp.any(after != before, axis=1).astype(jnp.float64))
        return after, jnp.full(n, -np.log(n), dtype=jnp.float64), moved

    def keep(_):
        return state.particles, log_weights, jnp.zeros((), dtype=jnp.float64)

    resampled = ess < ess_threshold * n
    particles, log_weights, moved = jax.lax.cond(resampled, resample_move, keep, None)
    return (SMCState(particles, log_weights, state.log_evidence + log_z, log_target),
            SMCInfo(ess, resampled, log_z, moved))


@jax.jit
def particle_posterior(state: SMCState) -> jnp.ndarray:
    """The particle approximation of pi_t as a grid of probabilities (weights summed per hypothesis); jitted, as
    eagerly its dozens of small operations took 20 ms a step of the online filter's main thread."""
    flat = jnp.ravel_multi_index(tuple(state.particles.T), state.log_target.shape, mode="clip")
    probs = jnp.zeros(state.log_target.size).at[flat].add(jnp.exp(state.log_weights))
    return probs.reshape(state.log_target.shape)


class SMCRun(NamedTuple):
    """A whole run: the particle posterior after every step and the diagnostics (T steps)."""

    posteriors: jnp.ndarray  # (T, *grid) particle posterior after each step
    log_evidence: jnp.ndarray  # (T,) running estimate after each step
    ess: jnp.ndarray  # (T,)
    resampled: jnp.ndarray  # (T,) bool
    move_rate: jnp.ndarray  # (T,)
    final: SMCState


def run(rng_key: jax.Array, log_prior: jnp.ndarray, step_log_likelihoods, *, n_particles: int = 1000,
        ess_threshold: float = 0.5, resampler: str = "systematic", n_sweeps: int = 1,
        blocks: tuple[tuple[int, ...], ...] | None = None) -> SMCRun:
    """SMC through an iterable of per-step log-likelihood grids (an array (T, *grid) or a generator that
    yields them as frames arrive)."""
    if resampler not in RESAMPLERS:
        raise ValueError(f"unknown resampler {resampler!r}; choose one of {', '.join(RESAMPLERS)}")
    if not 0.0 <= ess_threshold <= 1.0:
        raise ValueError(f"ess_threshold must be in [0, 1], got {ess_threshold}")
    init_key, key = jax.random.split(rng_key)
    state = init(init_key, log_prior, n_particles)
    out = {k: [] for k in ("posteriors", "log_evidence", "ess", "resampled", "move_rate")}
    for ll in step_log_likelihoods:
        key, sub = jax.random.split(key)
        state, info = step(sub, state, jnp.asarray(ll), ess_threshold=ess_threshold, resampler=resampler,
                           n_sweeps=n_sweeps, blocks=blocks)
        out["posteriors"].append(particle_posterior(state))
        out["log_evidence"].append(state.log_evidence)
        out["ess"].append(info.ess)
        out["resampled"].append(info.resampled)
        out["move_rate"].append(info.move_rate)
    if not out["posteriors"]:
        raise ValueError("SMC needs at least one decision step")
    return SMCRun(*(jnp.stack(out[k]) for k in ("posteriors", "log_evidence", "ess", "resampled", "move_rate")),
                  final=state)


__all__ = ["SMCState", "SMCInfo", "SMCRun", "init", "step", "run", "gibbs_sweep", "particle_posterior", "RESAMPLERS"]
