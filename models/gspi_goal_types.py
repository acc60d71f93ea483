"""The default model (``models/gspi_robust.py``) over every declared goal type, not only the paper's two.

Each agent's personal goals are the instances in its scene of ``GOAL_TYPES`` (``flatland_ppl.agents.goals``):
- ``on``: itself or an object on a landmark (the paper's);
- ``approach``: itself touching another entity (the paper's);
- ``touch``: an object touching another entity (the agent brings it there);
- ``avoid``: itself keeping a gap of at least 4 room units from another entity (chasing and fleeing).
In the paper's scene that is 13 personal goals per agent (10 in the paper), and with help and hinder 15 goal
labels. Everything else (priors, the latent observer noise) is the default's. Use it for animations with
chases or deliveries: ``flatland infer STIMULUS --model models/gspi_goal_types.py``. A model file is Python
that runs with your rights.
"""

from flatland_ppl.models.gspi_robust import (  # noqa: F401 (read by the loader)
    ACTION_TEMPERATURES,
    ALPHAS,
    BETAS,
    FORCE_SCALES,
    LAPSES,
    OBJECTIVE_TEMPERATURES,
    OBSERVER,
    STRENGTHS,
    model,
)

GOAL_TYPES = ("on", "approach", "touch", "avoid")
