"""The ideal observer of the robustness benchmark's "noisy agents" condition: the default model file's
hypothesis space and priors (``models/gspi_robust.py``), with the observer told the truth instead of inferring
it: the agents' action temperature 0.3 and lapse 0.1, the generator's objective temperature 0.05, and the
exact physics (a sharp kernel). With the generator's own priors and noise, its most probable answers are the
most accurate any observer can give on those stimuli (up to the planner's search noise), so its accuracy is
the ceiling of what the motion shows. Used by ``benchmarks/robustness.py``; not a model for users.
"""

import jax.numpy as jnp
import numpyro
import numpyro.distributions as dist

from flatland_ppl import Observer
from flatland_ppl.models.gspi_robust import (  # noqa: F401 (ALPHAS: read)
    ALPHAS,
    ENUM,
    FIRST_ALPHA,
    NEUTRAL,
    SECOND_ALPHA_IF_FIRST_NEUTRAL,
    SECOND_ALPHA_IF_FIRST_SOCIAL,
    STRENGTHS,
    uniform,
)

OBSERVER = Observer(kernel="laplace", own_weight_when_social=0.25, beta=80.0, action_temperature=0.3, lapse=0.1,
                    objective_temperature=0.05)


def model(likelihood):
    """The default's priors over goals, strengths and the pair's social structure; no noise sites."""
    goals, strengths, alphas = [], [], []
    for k, name in enumerate(likelihood.agent_names):
        goals.append(numpyro.sample(f"goal_{name}", uniform(likelihood.n_goals), infer=ENUM))
        strengths.append(numpyro.sample(f"strength_{name}", uniform(len(STRENGTHS)), infer=ENUM))
        if k == 0:
            prior = FIRST_ALPHA
        else:
            prior = jnp.where((alphas[0] == NEUTRAL)[..., None], SECOND_ALPHA_IF_FIRST_NEUTRAL,
                              SECOND_ALPHA_IF_FIRST_SOCIAL)
        alphas.append(numpyro.sample(f"alpha_{name}", dist.Categorical(probs=prior), infer=ENUM))
    numpyro.factor("trajectory", likelihood(goals, strengths, alphas))
