"""The default model file with each agent's mass unknown to the observer, for ``benchmarks/robustness.py``'s
comparison: does an observer that allows for a body heavier or lighter than it looks stop reading a mass
difference as a strength difference?

A push of force f on a body of m times its nominal mass moves it like a push of f / m on the nominal body. Each
agent's mass factor is m in (1/1.5, 1, 1.5) with prior (1/4, 1/2, 1/4). The strength grid is geometric with
ratio 1.5, so hypothesis (f_k, m) reads the planner's tables at level k - log_1.5(m), clipped to the grid: no
tables beyond the default's, so the cost is the contraction alone. At the grid's ends the clip is an
approximation (the strongest agent, lighter than it looks, moves like the strongest level, not 1.5 times it).

The mass factors are summed out inside the factor, not declared as sites: P(x | H) = sum_m P(m) P(x | H, m),
over two fresh leading axes left of every enumerated site's axis, so the posterior, the summary and every
output have the default model's sites. The final posterior is exact; the timeline (the filtered posterior after
each step) is not: GSPI reads it from the per-step likelihoods at the nominal strengths, and the mass factors'
correction, summed over the whole stimulus, then counts as prior. Read this model file's final judgements only.
A model file is Python that runs with your rights.
"""

import jax.numpy as jnp
import numpyro
from jax.scipy.special import logsumexp

from flatland_ppl.models import gspi_robust as base
from flatland_ppl.models.gspi_robust import *  # noqa: F403  (the default's levels, priors and observer)

MASS_PRIOR = jnp.array([0.25, 0.5, 0.25])  # mass x 1/1.5, x 1, x 1.5
LEVEL_SHIFT = jnp.array([1, 0, -1])  # ... read the tables one level stronger, at the level, one level weaker


def model(likelihood):
    goals, strengths, alphas = base.hypothesis_sites(likelihood)
    levels = {"beta": base.BETAS, "action_temperature": base.ACTION_TEMPERATURES, "lapse": base.LAPSES,
              "objective_temperature": base.OBJECTIVE_TEMPERATURES, "force_scale": base.FORCE_SCALES}
    noise = {name: numpyro.sample(name, base.uniform(len(v)), infer=base.ENUM) for name, v in levels.items()}
    dims = max(jnp.ndim(v) for v in (*goals, *strengths, *alphas, *noise.values()))
    first, second = (LEVEL_SHIFT.reshape(shape + (1,) * dims) for shape in ((3, 1), (1, 3)))
    effective = [jnp.clip(strengths[0] + first, 0, len(base.STRENGTHS) - 1),
                 jnp.clip(strengths[1] + second, 0, len(base.STRENGTHS) - 1)]
    log_lik = likelihood(goals, effective, alphas, **noise)  # (3, 3, *hypotheses)
    log_prior = (jnp.log(MASS_PRIOR)[:, None] + jnp.log(MASS_PRIOR)[None, :]).reshape((3, 3) + (1,) * dims)
    numpyro.factor("trajectory", logsumexp(log_lik + log_prior, axis=(0, 1)))
