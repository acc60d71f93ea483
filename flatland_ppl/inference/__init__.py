"""Inference engines over NumPyro model files: exact enumeration (and, with the SMC issue, SMC and IS)."""

from .enumerate import EnumerationResult, ModelError, brute_force, enumerate_model

__all__ = ["EnumerationResult", "ModelError", "brute_force", "enumerate_model"]
