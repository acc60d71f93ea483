"""Exact enumeration of a NumPyro model's discrete latent sites: the joint tensor, posterior and evidence.

Every latent site must be discrete and marked ``infer={"enumerate": "parallel"}`` (a site that is not marked
would silently be *sampled* by NumPyro's enumeration machinery, so it is an error here). Site k (in the
order the model samples them) gets its own tensor dimension: its support is placed at dim -(k+1), the
model runs once under ``numpyro.handlers.condition`` with those broadcasting values, and the log
densities of all sites (priors, and the likelihood ``numpyro.factor``) broadcast into the joint tensor
log p(z, x) of shape (K_1, ..., K_n). The log evidence is its log-sum-exp; the posterior its softmax.
Plain ``log_density`` would *sum* over such a grid instead, which is why we build the joint ourselves.
"""

from __future__ import annotations

import itertools
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from numpyro import handlers
from numpyro.infer.util import log_density


class ModelError(ValueError):
    """A model file's model cannot be enumerated (a site that is continuous, unmarked, ...)."""


class EnumerationResult(NamedTuple):
    """The exact answer. n = number of latent sites."""

    sites: tuple[str, ...]  # latent site names in model order
    supports: tuple[np.ndarray, ...]  # (K_k,) values of each site
    log_joint: np.ndarray  # (K_1, ..., K_n) log p(z, x)
    log_evidence: float  # log p(x)
    posterior: np.ndarray  # (K_1, ..., K_n) p(z | x)

    def marginal(self, site: str) -> np.ndarray:
        k = self.sites.index(site)
        axes = tuple(a for a in range(len(self.sites)) if a != k)
        return self.posterior.sum(axis=axes)


def latent_sites(model: Callable, *args, **kwargs) -> list[tuple[str, np.ndarray]]:
    """(name, support) of each latent site, checking that each can be enumerated."""
    tr = handlers.trace(handlers.seed(model, jax.random.PRNGKey(0))).get_trace(*args, **kwargs)
    out = []
    for name, site in tr.items():
        if site["type"] != "sample" or site["is_observed"]:
            continue
        fn = site["fn"]
        if not getattr(fn, "has_enumerate_support", False):
            raise ModelError(f"latent site {name!r} ({type(fn).__name__}) is not discrete: exact enumeration "
                             "needs a discrete distribution (use --method is/smc for continuous sites)")
        if site["infer"].get("enumerate") != "parallel":
            raise ModelError(f"latent site {name!r} is not marked for enumeration: add "
                             "infer={'enumerate': 'parallel'} to its numpyro.sample")
        if fn.batch_shape != ():
            raise ModelError(f"latent site {name!r} has batch shape {fn.batch_shape}; use one scalar site each")
        support = np.asarray(fn.enumerate_support(expand=False)).reshape(-1)
        out.append((name, support))
    if not out:
        raise ModelError("the model has no latent sample sites")
    return out


def enumerate_model(model: Callable, *args, **kwargs) -> EnumerationResult:
    """The exact joint, posterior and log evidence over all latent sites of ``model``."""
    sites = latent_sites(model, *args, **kwargs)
    n = len(sites)
    values = {name: jnp.asarray(support).reshape((-1,) + (1,) * k) for k, (name, support) in enumerate(sites)}
    tr = handlers.trace(handlers.condition(handlers.seed(model, jax.random.PRNGKey(0)), data=values)).get_trace(
        *args, **kwargs)
    shape = tuple(len(s) for _, s in reversed(sites))  # dim -1 is the first site
    joint = jnp.zeros(shape)
    for name, site in tr.items():
        if site["type"] != "sample":
            continue
        lp = site["fn"].log_prob(site["value"])
        if site.get("scale") is not None:
            lp = lp * site["scale"]
        lp = jnp.asarray(lp)
        if lp.ndim > n:
            raise ModelError(f"site {name!r} has a log density of shape {lp.shape}, more dims than the "
                             f"{n} enumerated sites: reduce it to a scalar per hypothesis")
        joint = joint + jnp.broadcast_to(lp, shape)
    joint = np.asarray(jnp.transpose(joint, tuple(range(n - 1, -1, -1))), dtype=np.float64)
    if not np.isfinite(joint).any():
        raise ModelError("every hypothesis has zero probability (the joint is -inf everywhere)")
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
