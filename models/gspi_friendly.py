"""GSPI with non-uniform priors: a world where agents tend to be friendly and to care about the object.

Edited from models/gspi.py: the relationship prior favours helping (P = .2 / .3 / .5 for hinder / neutral /
help), personal goals about the object are twice as likely as the others, and equal strengths are likelier
than different ones (a joint prior over the two strength sites, written as a conditional).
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
RELATIONSHIP_PRIOR = jnp.array([0.2, 0.3, 0.5])


def goal_prior(labels):
    weights = jnp.array([2.0 if label.startswith("ball") else 1.0 for label in labels])
    return dist.Categorical(probs=weights / weights.sum())


def model(likelihood):
    goals, strengths, alphas = [], [], []
    n_levels = len(STRENGTHS)
    for k, name in enumerate(likelihood.agent_names):
        goals.append(numpyro.sample(f"goal_{name}", goal_prior(likelihood.goal_labels[k]), infer=ENUM))
        if k == 0:
            prior = dist.Categorical(probs=jnp.ones(n_levels) / n_levels)
        else:  # the second agent's strength is likely the same as the first's
            same = jnp.eye(n_levels)[strengths[0]]
            prior = dist.Categorical(probs=(0.6 * same + 0.4 / n_levels))
        strengths.append(numpyro.sample(f"strength_{name}", prior, infer=ENUM))
        alphas.append(numpyro.sample(f"alpha_{name}", dist.Categorical(probs=RELATIONSHIP_PRIOR), infer=ENUM))
    numpyro.factor("trajectory", likelihood(goals, strengths, alphas))
