"""The default model file with each agent's mass unknown to the observer, for ``benchmarks/robustness.py``'s
comparison: does an observer that allows for a body heavier or lighter than it looks stop reading a mass
difference as a strength difference?

A push of force f on a body of m times its nominal mass moves it like a push of f / m on the nominal body. Each
agent's mass factor is m in (1/1.5, 1, 1.5) with prior (1/4, 1/2, 1/4) (``MASS_FACTORS``, ``MASS_PRIOR``; see
``flatland_ppl.gspi.model_file``). The strength grid is geometric with ratio 1.5, so hypothesis (f_k, m) reads the
planner's tables at level k - log_1.5(m), clipped to the grid: no tables beyond the default's. At the grid's ends
the clip is an approximation (the strongest agent, lighter than it looks, moves like the strongest level, not 1.5
times it). The likelihood sums the factors out, in the final posterior and in the timeline.

A model file is Python that runs with your rights.
"""

from flatland_ppl.models.gspi_robust import *  # noqa: F403  (the default's levels, priors and observer)

MASS_FACTORS = (1 / 1.5, 1.0, 1.5)
MASS_PRIOR = (0.25, 0.5, 0.25)
