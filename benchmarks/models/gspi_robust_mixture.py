"""The default model file with the mixture kernel instead of the Laplace one (``Observer(kernel="mixture")``:
K = (1 - eps) beta^D exp(-beta d) + eps broad_beta^D exp(-broad_beta d), eps 0.05, broad_beta 2), for
``benchmarks/robustness.py``'s comparison of kernels: does a broad component help on mismatched motion?
"""

from flatland_ppl import Observer
from flatland_ppl.models.gspi_robust import *  # noqa: F403  (the default, with another kernel)

OBSERVER = Observer(kernel="mixture", own_weight_when_social=0.25)
