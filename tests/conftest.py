"""Shared fixtures: one tiny generated stimulus, its grid tables, and random but valid synthetic tables.

The test suite is an entry point like the command line: it turns JAX's 64-bit mode on for the session (the
exactness checks compare float64 contractions at 1e-10), as ``flatland`` does. That importing the package
leaves the mode alone, and that its functions turn it on for their own work, is tested in a fresh process
(``tests/test_api.py``).
"""

from __future__ import annotations

import jax
import matplotlib
import numpy as np
import pytest

jax.config.update("jax_enable_x64", True)
matplotlib.use("Agg")

TINY_CONFIG = dict(duration=0.6, simulations=12, depth=2)  # the generator's settings of the tiny stimulus
TINY_BUDGET = dict(simulations=6, depth=2)  # GSPI's planner budget on it
N_GOALS = 10


@pytest.fixture(scope="session")
def tiny_stimulus_path(tmp_path_factory):
    """A generated 0.6 s stimulus (6 decision steps) with ground truth, as a file."""
    from flatland_ppl.agents.generator import GeneratorConfig, generate_one
    from flatland_ppl.physics.stimulus import save_stimulus

    path = tmp_path_factory.mktemp("tiny") / "tiny.npz"
    save_stimulus(path, generate_one(2, 11, GeneratorConfig(**TINY_CONFIG)))
    return path


@pytest.fixture(scope="session")
def tiny_stimulus(tiny_stimulus_path):
    from flatland_ppl.physics.stimulus import load_stimulus

    return load_stimulus(tiny_stimulus_path)


@pytest.fixture(scope="session")
def tiny_tables(tiny_stimulus):
    """The tiny stimulus's likelihood tables on the grid (20, 30, 45) with the tiny planner budget."""
    from flatland_ppl.gspi.tables import TableSettings, compute_tables
    from flatland_ppl.settings import Execution, SearchBudget

    settings = TableSettings(strengths=(20.0, 30.0, 45.0), budget=SearchBudget(**TINY_BUDGET))
    return compute_tables(tiny_stimulus, settings, Execution(workers=1, progress=False))


def _synthetic_tables(rng: np.random.Generator, *, T: int = 3, F: int = 2):
    """Random but valid tables for the default scene's objective structure (T steps, F strengths)."""
    from flatland_ppl.gspi.tables import Tables, objective_indices, objective_lists
    from flatland_ppl.physics import default_scene

    scene = default_scene()
    objs = objective_lists(scene)
    O = max(len(o) for o in objs)
    own, helped, hindered = objective_indices(scene, objs)
    values = rng.normal(scale=0.2, size=(2, T, F, O, 12))
    return Tables(distance=rng.exponential(0.1, size=(T, 12, 12, F, F)), action_values=values,
                  delta_own=rng.normal(size=(2, T, F, O, N_GOALS)), delta_other=rng.normal(size=(2, T, F, O, N_GOALS)),
                  own_objective=own, help_objective=helped, hinder_objective=hindered, steps=np.arange(T),
                  seconds=np.zeros((T, 2)))


def _likelihood_on(tables, model_file, *, labels=None):
    """The grid likelihood a model file calls, on given tables, for the default scene's two agents."""
    from flatland_ppl.gspi.contraction import GSPILikelihood
    from flatland_ppl.physics import default_scene

    scene = default_scene()
    labels = labels or [[f"goal {k}" for k in range(N_GOALS)] for _ in range(2)]
    return GSPILikelihood(lambda: tables, n_goals=N_GOALS, strengths=model_file.strengths, alphas=model_file.alphas,
                          agent_names=[scene.entities[a].name for a in scene.agent_indices], goal_labels=labels,
                          observer=model_file.observer)


@pytest.fixture(scope="session")
def synthetic_tables():
    """``synthetic_tables(rng, T=3, F=2)``: random but valid Tables for the default scene (10 goals per agent)."""
    return _synthetic_tables


@pytest.fixture(scope="session")
def likelihood_on():
    """``likelihood_on(tables, model_file, labels=None)``: the GSPILikelihood of a model file on given tables."""
    return _likelihood_on
