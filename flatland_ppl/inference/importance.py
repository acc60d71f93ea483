"""Rao–Blackwellised importance sampling over a model's continuous sites, enumerating its discrete ones.

The model (the project's contract: ``model(likelihood)``) has continuous latent sites c (e.g. the agents'
strengths) and discrete sites z marked for enumeration (goals, relationships). N draws c_n ~ q come from a
proposal; for each, every z is enumerated exactly (``enumerate_given``: one model run for all particles), so

    log p(x, c_n) = logsumexp_z log p(z, x, c_n),   log w_n = log p(x, c_n) - log q(c_n),
    p(x) ≈ mean_n w_n,   p(z | x) ≈ sum_n W_n p(z | x, c_n)   (W = normalised weights).

Proposals (``importance_sample(proposal=...)``):
- ``"prior"``: the continuous sites' prior, sampled by running the model under ``seed``/``trace`` with a
  likelihood that returns 0; log q is their prior log density (the given sites' ``log_prob`` in the joint),
  which is only their marginal prior if it does not depend on the enumerated sites (checked: EnumerationError).
- ``"adaptive"``: a pilot run with the prior, then a Gaussian fitted to its weighted draws in each site's
  unconstrained space (``numpyro``'s ``biject_to(support)``: log f for a positive strength), its covariance
  widened by ``widen**2``, mixed with the prior (weight ``defensive``) so that the weights stay bounded
  (w <= p(x | c) / defensive). The deterministic mixture: round(defensive N) draws from the prior, the rest
  from the Gaussian, all weighted by the mixture density.
- any ``Proposal`` (``sample(rng_key, n) -> (n, c)``, ``log_density(values, log_prior) -> (n,)``).

Diagnostics: the effective sample size (sum w)^2 / sum w^2 and the Pareto k-hat of the weights' right tail
(PSIS, ``arviz_stats``; k > 0.7 means the estimate is unreliable). ``warnings.warn`` and
``ImportanceResult.warnings`` report k > 0.7 or ESS / N < 0.1.
"""

from __future__ import annotations

import warnings
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from numpyro import handlers
from numpyro.distributions.transforms import biject_to

from .enumerate import EnumerationError, enumerate_given

PARETO_K_THRESHOLD = 0.7
ESS_FRACTION_THRESHOLD = 0.1


class ImportanceSamplingWarning(UserWarning):
    """The importance weights are unreliable (high Pareto k or low effective sample size)."""


class Proposal(NamedTuple):
    """An importance proposal over c continuous sites."""

    name: str
    sample: Callable  # (rng_key, n) -> (n, c) values
    log_density: Callable  # (values (n, c), log prior (n,)) -> (n,) log q


class ImportanceResult(NamedTuple):
    """N weighted particles over c continuous sites, with n enumerated discrete sites of K_1..K_n values."""

    continuous_sites: tuple[str, ...]  # the importance-sampled sites, in model order
    values: np.ndarray  # (N, c) their draws
    sites: tuple[str, ...]  # the enumerated sites, in model order
    supports: tuple[np.ndarray, ...]  # (K_k,) values of each
    log_joint: np.ndarray  # (N, K_1, ..., K_n) log p(z, x, c_n)
    log_prior: np.ndarray  # (N,) log p(c_n)
    log_proposal: np.ndarray  # (N,) log q(c_n)
    log_weights: np.ndarray  # (N,) log p(x, c_n) - log q(c_n), unnormalised
    log_evidence: float  # log mean_n w_n
    ess: float  # effective sample size
    pareto_k: float  # PSIS k-hat of the weights (-inf when all weights are equal)
    warnings: tuple[str, ...]  # why the estimate may be unreliable (empty when fine)
    proposal: str

    @property
    def n_particles(self) -> int:
        return int(self.log_weights.shape[0])

    @property
    def ess_fraction(self) -> float:
        return self.ess / self.n_particles

    @property
    def weights(self) -> np.ndarray:
        """(N,) normalised weights W_n."""
        return normalised_weights(self.log_weights)

    @property
    def discrete_posterior(self) -> np.ndarray:
        """(N, K_1, ..., K_n) p(z | x, c_n) per particle (zeros for a particle of zero weight)."""
        return conditional_posterior(self.log_joint)

    @property
    def posterior(self) -> np.ndarray:
        """(K_1, ..., K_n) p(z | x) = sum_n W_n p(z | x, c_n)."""
        return np.tensordot(self.weights, self.discrete_posterior, axes=1)


# -- diagnostics ---------------------------------------------------------------------------------------------

def normalised_weights(log_weights: np.ndarray) -> np.ndarray:
    lw = np.asarray(log_weights, dtype=np.float64)
    return np.exp(lw - np.logaddexp.reduce(lw))


def conditional_posterior(log_joint: np.ndarray) -> np.ndarray:
    """(N, ...) -> (N, ...) softmax over all but the first axis; rows that are -inf everywhere give zeros."""
    flat = log_joint.reshape(log_joint.shape[0], -1)
    mass = np.logaddexp.reduce(flat, axis=1)
    ok = np.isfinite(mass)
    out = np.zeros_like(flat)
    out[ok] = np.exp(flat[ok] - mass[ok, None])
    return out.reshape(log_joint.shape)


def log_evidence(log_weights: np.ndarray) -> float:
    """log mean_n w_n."""
    return float(np.logaddexp.reduce(log_weights) - np.log(len(log_weights)))


def effective_sample_size(log_weights: np.ndarray) -> float:
    """(sum w)^2 / sum w^2."""
    lw = np.asarray(log_weights, dtype=np.float64)
    return float(np.exp(2 * np.logaddexp.reduce(lw) - np.logaddexp.reduce(2 * lw)))


def pareto_k(log_weights: np.ndarray) -> float:
    """PSIS k-hat of the importance weights' right tail (Vehtari et al. 2024); -inf if all weights are equal or
    there is no tail to fit (under 5 draws, or a tail of equal weights).

    ``arviz_stats``' ``psislw`` smooths the weights exp(-x) of log-likelihoods x (the LOO convention), so it
    is given -log w. Zero weights (log w = -inf) are put far below the others: they never reach the tail.
    """
    from arviz_stats.base import array_stats

    lw = np.asarray(log_weights, dtype=np.float64)
    finite = np.isfinite(lw)
    if not finite.any() or np.ptp(lw[finite]) < 1e-12 * max(1.0, np.abs(lw[finite]).max()):
        return float("-inf")
    lw = np.where(finite, lw, lw[finite].min() - 1e3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            k = float(array_stats.psislw(-lw, r_eff=1.0)[1])
        except (ValueError, IndexError):  # a flat tail (a few distinct weights), or under 5 draws: no tail to fit
            return float("-inf")
    return float("-inf") if np.isnan(k) else k  # the fit gives NaN on a tail of equal weights


def weight_warnings(ess: float, n: int, k: float) -> tuple[str, ...]:
    out = []
    if k > PARETO_K_THRESHOLD:
        out.append(f"Pareto k = {k:.2f} > {PARETO_K_THRESHOLD}: the importance weights are heavy-tailed and the "
                   "estimates unreliable (more particles or a better proposal, e.g. --proposal adaptive)")
    if ess < ESS_FRACTION_THRESHOLD * n:
        out.append(f"effective sample size {ess:.1f} of {n} particles (< {ESS_FRACTION_THRESHOLD:.0%}): "
                   "the weights are dominated by a few particles")
    return tuple(out)


# -- the model's sites ---------------------------------------------------------------------------------------

class NullLikelihood:
    """Stands in for the likelihood when only the prior is wanted: every attribute of ``likelihood`` (agent
    names, goal counts, ...), but calling it returns zeros of the broadcast shape of its arguments."""

    def __init__(self, likelihood):
        self._likelihood = likelihood

    def __getattr__(self, name):
        return getattr(self._likelihood, name)

    def __call__(self, *args, **kwargs):
        leaves = jax.tree_util.tree_leaves((args, kwargs))
        return jnp.zeros(jnp.broadcast_shapes(*(jnp.shape(x) for x in leaves)) if leaves else ())


def prior_trace(model: Callable, likelihood, rng_key=None) -> dict:
    """One trace of the model under its prior (the likelihood replaced by zeros)."""
    key = jax.random.PRNGKey(0) if rng_key is None else rng_key
    return handlers.trace(handlers.seed(model, key)).get_trace(NullLikelihood(likelihood))


def continuous_sites(model: Callable, likelihood) -> list[str]:
    """Names of the latent sites without an enumerable (discrete) support, in model order."""
    tr = prior_trace(model, likelihood)
    return [name for name, site in tr.items() if site["type"] == "sample" and not site["is_observed"]
            and not getattr(site["fn"], "has_enumerate_support", False)]


def sample_prior(rng_key, model: Callable, likelihood, sites, n: int) -> np.ndarray:
    """(n, c) draws of the continuous ``sites`` from the prior (one seeded model run per draw, vmapped)."""
    def one(key):
        tr = prior_trace(model, likelihood, key)
        return jnp.stack([jnp.asarray(tr[s]["value"], dtype=jnp.float64) for s in sites])

    return np.asarray(jax.jit(jax.vmap(one))(jax.random.split(rng_key, n)), dtype=np.float64)


def _bijectors(model, likelihood, sites):
    tr = prior_trace(model, likelihood)
    return [biject_to(tr[s]["fn"].support) for s in sites]


# -- proposals -----------------------------------------------------------------------------------------------

def prior_proposal(model: Callable, likelihood, sites) -> Proposal:
    return Proposal("prior", lambda key, n: sample_prior(key, model, likelihood, sites, n), lambda v, lp: lp)


def gaussian_proposal(mean: np.ndarray, cov: np.ndarray, bijectors, *, prior: Proposal | None = None,
                      defensive: float = 0.1, name: str = "adaptive") -> Proposal:
    """A Gaussian N(mean, cov) in the sites' unconstrained space z (value = bijector(z)), optionally mixed
    with the prior (``defensive`` weight): q(c) = (1 - d) N(z(c)) |dz/dc| + d p(c)."""
    mean, cov = np.asarray(mean, dtype=np.float64), np.asarray(cov, dtype=np.float64)
    chol = np.linalg.cholesky(cov)
    log_norm = -0.5 * len(mean) * np.log(2 * np.pi) - np.log(np.diag(chol)).sum()
    d = defensive if prior is not None else 0.0

    def to_values(z):
        return np.stack([np.asarray(b(jnp.asarray(z[:, k]))) for k, b in enumerate(bijectors)], axis=1)

    def log_gauss(values):
        z = np.stack([np.asarray(b.inv(jnp.asarray(values[:, k]))) for k, b in enumerate(bijectors)], axis=1)
        log_jac = sum(np.asarray(b.log_abs_det_jacobian(jnp.asarray(z[:, k]), jnp.asarray(values[:, k])))
                      for k, b in enumerate(bijectors))
        u = np.linalg.solve(chol, (z - mean).T)
        out = log_norm - 0.5 * (u ** 2).sum(axis=0) - log_jac
        return np.where(np.isfinite(z).all(axis=1), out, -np.inf)

    def sample(key, n):
        n_prior = int(round(d * n))
        k_prior, k_gauss = jax.random.split(key)
        eps = np.asarray(jax.random.normal(k_gauss, (n - n_prior, len(mean))), dtype=np.float64)
        draws = to_values(mean + eps @ chol.T)
        if n_prior:
            draws = np.concatenate([prior.sample(k_prior, n_prior), draws])
        return draws

    def log_density(values, log_prior):
        lg = log_gauss(np.asarray(values))
        if d == 0:
            return lg
        return np.logaddexp(np.log1p(-d) + lg, np.log(d) + np.asarray(log_prior))

    return Proposal(name, sample, log_density)


def fit_gaussian_proposal(values: np.ndarray, log_weights: np.ndarray, bijectors, *, widen: float = 1.5,
                          prior: Proposal | None = None, defensive: float = 0.1) -> Proposal:
    """The weighted mean and covariance of the draws in unconstrained space, the covariance times widen**2."""
    z = np.stack([np.asarray(b.inv(jnp.asarray(values[:, k]))) for k, b in enumerate(bijectors)], axis=1)
    w = normalised_weights(log_weights)
    ok = np.isfinite(z).all(axis=1) & (w > 0)
    z, w = z[ok], w[ok] / w[ok].sum()
    mean = w @ z
    cov = (w[:, None] * (z - mean)).T @ (z - mean)
    cov = widen ** 2 * (cov + 1e-6 * np.eye(len(mean)))  # a floor for a pilot collapsed onto one particle
    return gaussian_proposal(mean, cov, bijectors, prior=prior, defensive=defensive)


# -- the sampler ---------------------------------------------------------------------------------------------

def weigh(model: Callable, likelihood, sites, values: np.ndarray, proposal: Proposal, *,
          warn: bool = True) -> ImportanceResult:
    """Enumerate the discrete sites for every draw, weight the draws, and diagnose the weights."""
    values = np.asarray(values, dtype=np.float64)
    with warnings.catch_warnings():  # proposals may step outside a prior's support: log p = -inf there
        warnings.filterwarnings("ignore", message="Out-of-support values")
        cond = enumerate_given(model, {s: values[:, k] for k, s in enumerate(sites)}, likelihood)
    with np.errstate(invalid="ignore"):  # a draw outside the support has log p = NaN: weight 0 below
        log_marginal = np.logaddexp.reduce(cond.log_joint.reshape(len(values), -1), axis=1)
    log_q = np.asarray(proposal.log_density(values, cond.log_given), dtype=np.float64)
    lw = np.where(np.isfinite(log_marginal), log_marginal - log_q, -np.inf)
    if not np.isfinite(lw).any():
        raise EnumerationError("every particle has zero weight: the likelihood or prior is 0 at every draw")
    ess, k = effective_sample_size(lw), pareto_k(lw)
    notes = weight_warnings(ess, len(lw), k)
    if warn:
        for note in notes:
            warnings.warn(f"importance sampling ({proposal.name} proposal): {note}", ImportanceSamplingWarning,
                          stacklevel=3)
    return ImportanceResult(tuple(sites), values, cond.sites, cond.supports, cond.log_joint, cond.log_given, log_q,
                            lw, log_evidence(lw), ess, k, notes, proposal.name)


def importance_sample(rng_key, model: Callable, likelihood, *, n_particles: int = 1000,
                      proposal: str | Proposal = "prior", widen: float = 1.5, defensive: float = 0.1,
                      pilot: int | None = None) -> ImportanceResult:
    """Rao–Blackwellised importance sampling of ``model(likelihood)`` (see the module docstring).

    ``proposal="adaptive"`` first weighs ``pilot`` (default ``n_particles``) prior draws and returns the second
    stage only (its log evidence, ESS and Pareto k are those of the fitted proposal's draws); ``defensive`` in
    [0, 1) and ``widen`` > 0 are checked whatever the proposal.
    """
    if n_particles < 2:
        raise ValueError("importance sampling needs at least 2 particles")
    if not 0.0 <= defensive < 1.0:
        raise ValueError(f"the defensive weight must be in [0, 1) (the prior's share of the proposal), got {defensive}")
    if not widen > 0.0:
        raise ValueError(f"widen must be positive (it scales the fitted proposal's spread), got {widen}")
    sites = continuous_sites(model, likelihood)
    if not sites:
        raise EnumerationError("the model has no continuous latent sites to importance-sample (use exact enumeration)")
    prior = prior_proposal(model, likelihood, sites)
    k_pilot, k_main = jax.random.split(rng_key)
    if isinstance(proposal, Proposal):
        q = proposal
    elif proposal == "prior":
        q = prior
    elif proposal == "adaptive":
        first = weigh(model, likelihood, sites, prior.sample(k_pilot, pilot or n_particles), prior, warn=False)
        q = fit_gaussian_proposal(first.values, first.log_weights, _bijectors(model, likelihood, sites),
                                  widen=widen, prior=prior if defensive > 0 else None, defensive=defensive)
    else:
        raise ValueError(f"unknown proposal {proposal!r}: use 'prior', 'adaptive' or a Proposal")
    return weigh(model, likelihood, sites, q.sample(k_main, n_particles), q)
