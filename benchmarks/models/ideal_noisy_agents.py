"""The ideal observer of the robustness benchmark's "noisy agents" condition: the default model file's
hypothesis space and priors (``models/gspi_robust.py``), with the observer told the truth instead of inferring
it: the agents' action temperature 0.3 and lapse 0.1, the generator's objective temperature 0.05, and the
exact physics (a sharp kernel). With the generator's own priors and noise, its most probable answers are the
most accurate any observer can give on those stimuli (up to the planner's search noise), so its accuracy is
the ceiling of what the motion shows. Used by ``benchmarks/robustness.py``; not a model for users.
"""

import numpyro

from flatland_ppl import Observer
from flatland_ppl.models.gspi_robust import ALPHAS, STRENGTHS, hypothesis_sites  # noqa: F401 (read by the loader)

OBSERVER = Observer(kernel="laplace", own_weight_when_social=0.25, beta=80.0, action_temperature=0.3, lapse=0.1,
                    objective_temperature=0.05)


def model(likelihood):
    """The default's priors over goals, strengths and the pair's social structure; no noise sites."""
    numpyro.factor("trajectory", likelihood(*hypothesis_sites(likelihood)))
