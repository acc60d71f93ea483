"""The default model file with each agent's mass known to the observer (its nominal mass), for
``benchmarks/robustness.py``'s comparison: what summing the masses out (``MASS_FACTORS`` in
``models/gspi_robust.py``) changes. This was the default before the masses were summed out.

A model file is Python that runs with your rights.
"""

from flatland_ppl.models.gspi_robust import *  # noqa: F403  (the default's levels, priors and observer)

del MASS_FACTORS, MASS_PRIOR  # noqa: F821  (no mass factors: every body has its nominal mass)
