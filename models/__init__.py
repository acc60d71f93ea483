"""NumPyro model files (priors over goals, strengths and relationships)."""
