"""An observer of the robustness benchmark's "all" condition told the world and the agents: ``told_physics.py``
(told the world's masses, drag, friction and force scale), also told the agents' noise (action temperature 0.3,
lapse 0.1, and the generator's objective temperature 0.05, as ``ideal_noisy_agents.py``). The position noise it
is not told: its latent ``beta`` (the default's levels) absorbs it. Used by ``benchmarks/robustness.py``; not a
model for users.

A model file is Python that runs with your rights.
"""

import numpyro

from flatland_ppl import Observer
from flatland_ppl.models.gspi_robust import ALPHAS, BETAS, ENUM, hypothesis_sites, uniform  # noqa: F401
from flatland_ppl.models.gspi_robust import STRENGTHS as NOMINAL_STRENGTHS

FORCE_SCALE = 3.0  # as told_physics.py: the condition's force scale
STRENGTHS = tuple(FORCE_SCALE * f for f in NOMINAL_STRENGTHS)  # the pushes the world gave

OBSERVER = Observer(kernel="laplace", own_weight_when_social=0.25, action_temperature=0.3, lapse=0.1,
                    objective_temperature=0.05)


def model(likelihood):
    """The default's priors over goals, strengths and the pair's social structure; beta the one noise site."""
    goals, strengths, alphas = hypothesis_sites(likelihood)
    numpyro.factor("trajectory", likelihood(goals, strengths, alphas,
                                            beta=numpyro.sample("beta", uniform(len(BETAS)), infer=ENUM)))
