"""GSPI, Bayesian inverse planning: the host tables (``tables``: planner + physics on the host), the JAX
contraction (``contraction``), model files (``model_file``), the prologue every method shares (``prepare``),
exact enumeration (``run``), online SMC (``online``), continuous strengths (``continuous``) and what an
observer reports off the hypothesis grid (``labels``).

Imports the agents, the physics, the inference engines and the ground floor; returns runs (``ExactRun``,
``OnlineRun``, ``ContinuousRun``) that the results wing summarises, writes and draws.
"""
