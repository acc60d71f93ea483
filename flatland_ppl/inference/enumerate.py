"""Exact enumeration of a NumPyro model's discrete latent sites: the joint tensor, posterior and evidence.

Every latent site must be discrete and marked ``infer={"enumerate": "parallel"}`` (a site that is not marked
would silently be *sampled* by NumPyro's enumeration machinery, so it is an error here). Site k (in the
order the model samples them) gets its own tensor dimension: its support is placed at dim -(k+1), the
model runs once under ``numpyro.handlers.condition`` with those broadcasting values, and the log
densities of all sites (priors, and the likelihood ``numpyro.factor``) broadcast into the joint tensor
log p(z, x) of shape (K_1, ..., K_n). The log evidence is its log-sum-exp; the posterior its softmax.
Plain ``log_density`` would *sum* over such a grid instead, which is why we build the joint ourselves.

``enumerate_given`` does the same with some *continuous* sites held at N given values each (importance
sampling and SMC over continuous strengths, Rao–Blackwellised): those sites share one particle dimension at
-(n+1), so one run gives log p(z, x, c_n) for every particle n and every z, shape (N, K_1, ..., K_n).
"""

from __future__ import annotations

import itertools
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import numpyro
from numpyro import distributions as dist
from numpyro import handlers
from numpyro.infer.util import log_density


class EnumerationError(ValueError):
    """A model cannot be enumerated (a site that is continuous, unmarked, ...); the GSPI wing reports it as a
    ``flatland_ppl.errors.ModelError`` naming the model file."""


class EnumerationResult(NamedTuple):
    """The exact answer. n = number of latent sites."""

    sites: tuple[str, ...]  # latent site names in model order
    supports: tuple[np.ndarray, ...]  # (K_k,) values of each site
    log_joint: np.ndarray  # (K_1, ..., K_n) log p(z, x)
    log_evidence: float  # log p(x)
    posterior: np.ndarray  # (K_1, ..., K_n) p(z | x)

    def site_supports(self) -> list[tuple[str, np.ndarray]]:
        """(name, support) of each site, as ``latent_sites`` gives them (for ``enumerate_over``)."""
        return list(zip(self.sites, self.supports))

    def marginal(self, site: str) -> np.ndarray:
        k = self.sites.index(site)
        axes = tuple(a for a in range(len(self.sites)) if a != k)
        return self.posterior.sum(axis=axes)


class ConditionalEnumeration(NamedTuple):
    """The enumerated sites' joint with N given values of the other sites. n = number of enumerated sites."""

    sites: tuple[str, ...]  # enumerated site names in model order
    supports: tuple[np.ndarray, ...]  # (K_k,) values of each
    log_joint: np.ndarray  # (N, K_1, ..., K_n) log p(z, x, c_n): every site, the given ones included
    log_given: np.ndarray  # (N,) log density of the given sites alone at c_n (their prior)


def latent_sites(model: Callable, *args, **kwargs) -> list[tuple[str, np.ndarray]]:
    """(name, support) of each latent site, checking that each can be enumerated."""
    return _latent_sites(model, args, kwargs)


def _latent_sites(model, args, kwargs, given=frozenset()) -> list[tuple[str, np.ndarray]]:
    supports: dict[str, np.ndarray] = {}

    def first_support_value(msg) -> jnp.ndarray | None:
        """The first value of an enumerable latent site's support (None for any other message: those are
        sampled). Only the sites' distributions are read from this trace, and with no value left to draw the
        seed handler splits no key: lowering JAX's random number programs was most of a model file's first
        trace. Each support is kept for the check below, which then enumerates it no second time."""
        fn = msg.get("fn")
        if (msg["type"] != "sample" or msg["is_observed"] or msg["value"] is not None
                or not getattr(fn, "has_enumerate_support", False) or msg["infer"].get("enumerate") != "parallel"
                or fn.batch_shape != ()):
            return None
        supports[msg["name"]] = support = np.asarray(fn.enumerate_support(expand=False)).reshape(-1)
        return jnp.asarray(support[0])

    tr = handlers.trace(handlers.seed(handlers.substitute(model, substitute_fn=first_support_value),
                                      jax.random.PRNGKey(0))).get_trace(*args, **kwargs)
    out = []
    for name, site in tr.items():
        if site["type"] != "sample" or site["is_observed"] or name in given:
            continue
        fn = site["fn"]
        if not getattr(fn, "has_enumerate_support", False):
            raise EnumerationError(f"latent site {name!r} ({type(fn).__name__}) is not discrete: exact enumeration "
                             "needs a discrete distribution (use --method is/smc for continuous sites)")
        if site["infer"].get("enumerate") != "parallel":
            raise EnumerationError(f"latent site {name!r} is not marked for enumeration: add "
                             "infer={'enumerate': 'parallel'} to its numpyro.sample")
        if fn.batch_shape != ():
            raise EnumerationError(f"latent site {name!r} has batch shape {fn.batch_shape}; use one scalar site each")
        support = supports.get(name)  # not read above if a handler inside the model set its value
        if support is None:
            support = np.asarray(fn.enumerate_support(expand=False)).reshape(-1)
        out.append((name, support))
    missing = sorted(set(given) - {name for name, site in tr.items() if site["type"] == "sample"})
    if missing:
        raise EnumerationError(f"the model has no sample sites {missing}")
    if not out and not given:
        raise EnumerationError("the model has no latent sample sites")
    return out


def _joint(model, sites, args, kwargs, given: dict | None = None):
    """log p(z, x[, c]) with site k of ``sites`` at dim -(k+1) and the given sites (if any) at dim -(n+1).

    Returns (joint in model order: ([N,] K_1, ..., K_n), log density of the given sites (N,) or None).
    """
    n = len(sites)
    values = {name: jnp.asarray(support).reshape((-1,) + (1,) * k) for k, (name, support) in enumerate(sites)}
    shape = tuple(len(s) for _, s in reversed(sites))  # dim -1 is the first site
    if given:
        n_particles = {int(np.size(v)) for v in given.values()}
        if len(n_particles) != 1:
            raise ValueError(f"given sites need the same number of values each, got {sorted(n_particles)}")
        values.update({name: jnp.asarray(v).reshape((-1,) + (1,) * n) for name, v in given.items()})
        shape = (n_particles.pop(),) + shape
    # the seed handler outside the condition: it sees every site's value set, so it splits no key
    tr = handlers.trace(handlers.seed(handlers.condition(model, data=values), jax.random.PRNGKey(0))).get_trace(
        *args, **kwargs)
    joint = np.zeros(shape)  # summed in numpy: eager JAX would compile an add and a broadcast per site and shape
    log_given = np.zeros(shape[:1]) if given else None
    for name, site in tr.items():
        if site["type"] != "sample":
            continue
        if not site["is_observed"]:  # every site in ``sites`` and ``given`` is conditioned, so observed
            raise EnumerationError(f"latent site {name!r} is not one of the enumerated sites "
                                   f"{[s for s, _ in sites]}: the model's sites changed between runs")
        if given and name in given:
            lp = site["fn"].log_prob(site["value"])  # NumPyro sets a value outside the support to -inf
        else:
            lp = support_log_prob(site["fn"], site["value"])
        if site.get("scale") is not None:
            lp = lp * site["scale"]
        lp = np.asarray(lp, dtype=np.float64)
        if lp.ndim > len(shape):
            raise EnumerationError(f"site {name!r} has a log density of shape {lp.shape}, more dims than the "
                             f"{n} enumerated sites: reduce it to a scalar per hypothesis")
        if given and name in given:
            padded = lp.reshape((1,) * (n + 1 - lp.ndim) + lp.shape)
            if any(k != 1 for k in padded.shape[1:]):
                raise EnumerationError(f"continuous site {name!r} depends on the enumerated sites (its log density has "
                                 f"shape {lp.shape}): its prior may depend only on other continuous sites")
            log_given = log_given + np.broadcast_to(padded.reshape(padded.shape[:1]), shape[:1])
        joint = joint + np.broadcast_to(lp, shape)
    order = tuple(range(n - 1, -1, -1))
    if given:
        order = (0,) + tuple(k + 1 for k in order)
    joint = np.ascontiguousarray(np.transpose(joint, order))
    return joint, None if log_given is None else np.asarray(log_given, dtype=np.float64)


def support_log_prob(fn, value) -> np.ndarray:
    """``fn.log_prob(value)`` for values in ``fn``'s support (an enumerated site's own support), in numpy for
    a Categorical: eager JAX compiles several small programs per site and shape (and NumPyro adds a support
    check of its own), which was half of the default model file's trace (1.2 s -> 0.6 s); other distributions
    through NumPyro, its support check left out (the distribution's parameters are checked when it is made)."""
    if isinstance(fn, dist.CategoricalProbs):
        probs = np.asarray(fn.probs, dtype=np.float64)
        with np.errstate(divide="ignore"):
            log_pmf = np.where(probs > 0, np.log(np.where(probs > 0, probs, 1.0)), -np.inf)  # as NumPyro does
    elif isinstance(fn, dist.CategoricalLogits):
        logits = np.asarray(fn.logits, dtype=np.float64)
        log_pmf = logits - np.logaddexp.reduce(logits, axis=-1, keepdims=True)
    else:
        with numpyro.validation_enabled(False):
            return np.asarray(fn.log_prob(value))
    value = np.asarray(value)
    batch = np.broadcast_shapes(value.shape, log_pmf.shape[:-1])
    return np.take_along_axis(np.broadcast_to(log_pmf, batch + log_pmf.shape[-1:]),
                              np.broadcast_to(value[..., None], batch + (1,)).astype(np.intp), axis=-1)[..., 0]


def enumerate_given(model: Callable, given: dict, *args, **kwargs) -> ConditionalEnumeration:
    """The joint over the enumerable sites of ``model`` for each of N values of the ``given`` sites.

    ``given`` maps site names (typically continuous) to (N,) values. Their prior must not depend on the
    enumerated sites (a EnumerationError otherwise): then ``log_given`` is their marginal prior density, the
    log q of a prior proposal.
    """
    sites = _latent_sites(model, args, kwargs, frozenset(given))
    joint, log_given = _joint(model, sites, args, kwargs, dict(given))
    return ConditionalEnumeration(tuple(s for s, _ in sites), tuple(s for _, s in sites), joint, log_given)


def enumerate_model(model: Callable, *args, **kwargs) -> EnumerationResult:
    """The exact joint, posterior and log evidence over all latent sites of ``model``."""
    return enumerate_over(model, latent_sites(model, *args, **kwargs), *args, **kwargs)


def enumerate_over(model: Callable, sites: list[tuple[str, np.ndarray]], *args, **kwargs) -> EnumerationResult:
    """``enumerate_model`` over ``sites`` already known ((name, support) pairs, as ``latent_sites`` gives, or
    an earlier result's ``site_supports()``): the model runs once instead of twice. A latent site the run
    samples that is not among ``sites`` is an error."""
    sites = list(sites)
    joint, _ = _joint(model, sites, args, kwargs)
    nan = np.isnan(joint)
    if nan.any():
        first = np.unravel_index(int(np.flatnonzero(nan.ravel())[0]), joint.shape)
        where = ", ".join(f"{name}={support[i]}" for (name, support), i in zip(sites, first))
        raise EnumerationError(f"the model's log density is NaN for {int(nan.sum())} of {nan.size} hypotheses "
                               f"(the first: {where}); a factor or a prior probability is NaN")
    if not np.isfinite(joint).any():
        raise EnumerationError("every hypothesis has zero probability (the joint is -inf everywhere)")
    log_ev = float(np.logaddexp.reduce(joint.ravel()))
    return EnumerationResult(tuple(s for s, _ in sites), tuple(s for _, s in sites), joint, log_ev,
                             np.exp(joint - log_ev))


def brute_force(model: Callable, *args, **kwargs) -> EnumerationResult:
    """The same answer by a loop over every hypothesis with ``log_density`` (slow; for tests)."""
    sites = latent_sites(model, *args, **kwargs)
    shape = tuple(len(s) for _, s in sites)
    joint = np.empty(shape)
    for index in itertools.product(*(range(k) for k in shape)):
        params = {name: support[i] for (name, support), i in zip(sites, index)}
        joint[index] = float(log_density(handlers.seed(model, jax.random.PRNGKey(0)), args, kwargs, params)[0])
    log_ev = float(np.logaddexp.reduce(joint.ravel()))
    return EnumerationResult(tuple(s for s, _ in sites), tuple(s for _, s in sites), joint, log_ev,
                             np.exp(joint - log_ev))
