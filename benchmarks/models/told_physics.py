"""An observer of the robustness benchmark's "physics" condition told the physics the agents lived in instead of
inferring it: the default model file's hypotheses, priors and noise sites (``models/gspi_robust.py``), with
every push 3 times harder (its strength levels are the default's times 3, so no ``force_scale`` site), and each
body's mass and the world's drag and friction, which ``benchmarks/robustness.py`` gives it by judging a copy of
each stimulus with the world's scene and physics (``world_stimulus``). What the default loses against it is
what inferring the physics costs. Used by ``benchmarks/robustness.py``; not a model for users.

A model file is Python that runs with your rights.
"""

import numpyro

from flatland_ppl.models.gspi_robust import (  # noqa: F401 (read by the loader)
    ACTION_TEMPERATURES,
    ALPHAS,
    BETAS,
    ENUM,
    LAPSES,
    OBJECTIVE_TEMPERATURES,
    OBSERVER,
    hypothesis_sites,
    uniform,
)
from flatland_ppl.models.gspi_robust import STRENGTHS as NOMINAL_STRENGTHS

FORCE_SCALE = 3.0  # the condition's force scale (benchmarks/robustness.py CONDITIONS["physics"])
STRENGTHS = tuple(FORCE_SCALE * f for f in NOMINAL_STRENGTHS)  # the pushes the world gave


def model(likelihood):
    """The default's priors and noise sites, without the force scale and the masses (told)."""
    goals, strengths, alphas = hypothesis_sites(likelihood)
    noise = {name: numpyro.sample(name, uniform(len(levels)), infer=ENUM)
             for name, levels in (("beta", BETAS), ("action_temperature", ACTION_TEMPERATURES), ("lapse", LAPSES),
                                  ("objective_temperature", OBJECTIVE_TEMPERATURES))}
    numpyro.factor("trajectory", likelihood(goals, strengths, alphas, **noise))
