"""Inference engines over a model file's latent sites: exact enumeration, SMC on the grid, and importance
sampling and SMC over continuous strengths (goals and alphas enumerated for every particle)."""

from . import smc, smc_continuous
from .enumerate import EnumerationError, EnumerationResult, brute_force, enumerate_given, enumerate_model
from .importance import ImportanceResult, ImportanceSamplingWarning, importance_sample

__all__ = ["EnumerationResult", "EnumerationError", "brute_force", "enumerate_given", "enumerate_model", "smc",
           "smc_continuous", "ImportanceResult", "ImportanceSamplingWarning", "importance_sample"]
