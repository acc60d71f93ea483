"""Flatland-PPL: goals, planning and Bayesian inverse planning in Flatland."""
