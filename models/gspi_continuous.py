"""GSPI with continuous strengths: each agent's force is a real number in STRENGTH_RANGE.

Run it with ``flatland infer STIMULUS --model models/gspi_continuous.py --method is`` (importance sampling;
``--method smc`` for sequential Monte Carlo). Goals and relationships stay categorical and are enumerated
exactly for every sampled pair of strengths (Rao–Blackwellised); see ``flatland_ppl.gspi.continuous``.

The contract with ``flatland infer`` (as in models/gspi.py, except for strengths):
- ``STRENGTH_RANGE = (lo, hi)``: the forces strengths can take (instead of a ``STRENGTHS`` grid). The
  likelihood is computed on a geometric lattice over this range and interpolated in log force; it is zero
  (log -inf) outside the range, so the prior should live inside it.
- ``ALPHAS``, ``OWN_WEIGHT_WHEN_SOCIAL``, ``ACTION_TEMPERATURE``, ``LAPSE``, ``OBJECTIVE_TEMPERATURE``: as
  in models/gspi.py.
- ``model(likelihood)``: per agent a categorical ``goal_<agent>`` and ``alpha_<agent>`` site marked
  ``infer={"enumerate": "parallel"}`` and a continuous ``strength_<agent>`` site whose value is a force; the
  strength prior may depend on the other agent's strength but not on goals or relationships. Then one
  ``numpyro.factor`` with ``likelihood(goals, strengths, alphas)``.

The prior here is log-normal around 30 (sd 0.4 in log force), truncated to the range: log(15/30) and
log(60/30) are both 1.73 sd away. ``dist.Uniform(*STRENGTH_RANGE)`` is a flat alternative.
"""

import math

import jax.numpy as jnp
import numpyro
import numpyro.distributions as dist

STRENGTH_RANGE = (15.0, 60.0)
ALPHAS = (-1.0, 0.0, 1.0)
OWN_WEIGHT_WHEN_SOCIAL = 0.0
ACTION_TEMPERATURE = 0.05  # the observer's model of the agents: pi^a = (1 - LAPSE) softmax(Q / T) + LAPSE / 12
LAPSE = 0.05

ENUM = {"enumerate": "parallel"}


def uniform(n):
    return dist.Categorical(probs=jnp.ones(n) / n)


def strength_prior():
    """LogNormal(log 30, 0.4) truncated to STRENGTH_RANGE."""
    lo, hi = STRENGTH_RANGE
    log_force = dist.TruncatedNormal(math.log(30.0), 0.4, low=math.log(lo), high=math.log(hi))
    return dist.TransformedDistribution(log_force, dist.transforms.ExpTransform())


def model(likelihood):
    goals, strengths, alphas = [], [], []
    for name in likelihood.agent_names:
        goals.append(numpyro.sample(f"goal_{name}", uniform(likelihood.n_goals), infer=ENUM))
        strengths.append(numpyro.sample(f"strength_{name}", strength_prior()))
        alphas.append(numpyro.sample(f"alpha_{name}", uniform(len(ALPHAS)), infer=ENUM))
    numpyro.factor("trajectory", likelihood(goals, strengths, alphas))
