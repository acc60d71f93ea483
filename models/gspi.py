"""GSPI with the paper's uniform priors.

Copy this file and edit its sample sites to declare other priors (see models/gspi_friendly.py); run it with
``flatland infer STIMULUS --model path/to/your_model.py``.

The contract with ``flatland infer``:
- ``STRENGTHS``: the force of each strength level; site ``strength_<agent>`` indexes it.
- ``ALPHAS``: the alpha_ij of each relationship level; site ``alpha_<agent>`` indexes it
  (< 0 hinder, 0 neutral, > 0 help).
- ``OWN_WEIGHT_WHEN_SOCIAL``: weight of a social agent's personal goal in Eq. 1 (0: it only helps/hinders,
  as the generator's social agents do).
- ``ACTION_TEMPERATURE``, ``LAPSE`` (optional): how noisily the observer expects agents to follow the motion
  planner's action values; ``OBJECTIVE_TEMPERATURE`` (optional) the softmax over plan values.
- ``model(likelihood)``: one ``goal_<agent>``, ``strength_<agent>`` and ``alpha_<agent>`` categorical site per
  agent, each marked ``infer={"enumerate": "parallel"}``, and one ``numpyro.factor`` with
  ``likelihood(goals, strengths, alphas)`` — the planner-and-physics likelihood (Eq. 5) computed on the host.
"""

import jax.numpy as jnp
import numpyro
import numpyro.distributions as dist

STRENGTHS = (20.0, 30.0, 45.0)
ALPHAS = (-1.0, 0.0, 1.0)
OWN_WEIGHT_WHEN_SOCIAL = 0.0
ACTION_TEMPERATURE = 0.05  # the observer's model of the agents: pi^a = (1 - LAPSE) softmax(Q / T) + LAPSE / 12
LAPSE = 0.05

ENUM = {"enumerate": "parallel"}


def uniform(n):
    return dist.Categorical(probs=jnp.ones(n) / n)


def model(likelihood):
    goals, strengths, alphas = [], [], []
    for name in likelihood.agent_names:
        goals.append(numpyro.sample(f"goal_{name}", uniform(likelihood.n_goals), infer=ENUM))
        strengths.append(numpyro.sample(f"strength_{name}", uniform(len(STRENGTHS)), infer=ENUM))
        alphas.append(numpyro.sample(f"alpha_{name}", uniform(len(ALPHAS)), infer=ENUM))
    numpyro.factor("trajectory", likelihood(goals, strengths, alphas))
