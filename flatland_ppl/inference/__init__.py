"""Inference engines over a model file's latent sites: exact enumeration, SMC on the grid, and importance
sampling and SMC over continuous strengths (goals and alphas enumerated for every particle).

The SMC modules (``smc``, ``smc_continuous``: blackjax, with optax, about 0.5 s to import) are imported when
first used, so that exact enumeration does not wait for them.
"""

import importlib

from .enumerate import EnumerationError, EnumerationResult, brute_force, enumerate_given, enumerate_model
from .importance import ImportanceResult, ImportanceSamplingWarning, importance_sample

_LAZY = ("smc", "smc_continuous")


def __getattr__(name: str):
    if name in _LAZY:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["EnumerationResult", "EnumerationError", "brute_force", "enumerate_given", "enumerate_model", "smc",
           "smc_continuous", "ImportanceResult", "ImportanceSamplingWarning", "importance_sample"]
