"""``benchmarks/models/gspi_robust_mass.py``, the observer that does not know the agents' masses: its mass factors,
summed out inside the factor, against the sum written out by hand, and the strength posterior by hand."""

import itertools
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

from flatland_ppl.gspi.model_file import load_model_file
from flatland_ppl.inference import enumerate_model

MASS_MODEL = Path(__file__).parents[2] / "benchmarks" / "models" / "gspi_robust_mass.py"
NOISE = ("beta", "action_temperature", "lapse", "objective_temperature", "force_scale")
MASS_PRIOR = (0.25, 0.5, 0.25)  # mass x 1/1.5, x 1, x 1.5 ...
SHIFT = (1, 0, -1)  # ... moves like a push one strength level stronger, the same, one weaker


class GridLikelihood:
    """A stand-in for ``GSPILikelihood``: log P(x | H) read from a given grid over (goal, strength, alpha) per
    agent and the five noise sites."""

    agent_names = ("a", "b")

    def __init__(self, grid):
        self.grid = jnp.asarray(grid)
        self.n_goals = grid.shape[0]

    def __call__(self, goals, strengths, alphas, **noise):
        assert set(noise) == set(NOISE)
        values = (goals[0], strengths[0], alphas[0], goals[1], strengths[1], alphas[1], *(noise[n] for n in NOISE))
        return self.grid[tuple(jnp.broadcast_arrays(*(jnp.asarray(v, dtype=jnp.int32) for v in values)))]


@pytest.fixture(scope="module")
def mass_model():
    return load_model_file(MASS_MODEL)


def prior(shape):
    """The default model's prior over the grid's hypotheses, written out: uniform goals, strengths and noise
    levels; alpha (hinder, neutral, help) at most one social agent, each social with P 1/3 in all."""
    alpha = np.array([[0.0, 1 / 6, 0.0],
                      [1 / 6, 1 / 3, 1 / 6],
                      [0.0, 1 / 6, 0.0]])  # [first agent's alpha, second's]
    p = np.ones(shape) / np.prod([shape[k] for k in (0, 1, 3, 4, *range(6, len(shape)))])
    return p * alpha[None, None, :, None, None, :, None, None, None, None, None]


def test_the_mass_factors_are_summed_out_as_written_by_hand(mass_model):
    shape = (2, 3, 3, 2, 3, 3, 4, 2, 2, 2, 2)
    grid = np.random.default_rng(3).normal(0.0, 3.0, size=shape)
    result = enumerate_model(mass_model.model, GridLikelihood(grid))
    assert result.sites[:6] == ("goal_a", "strength_a", "alpha_a", "goal_b", "strength_b", "alpha_b")
    assert result.sites[6:] == NOISE  # no mass site: the factors are summed out
    likelihood = np.zeros(shape)
    for index in itertools.product(*(range(n) for n in shape)):
        g0, f0, a0, g1, f1, a1, *noise = index
        likelihood[index] = sum(MASS_PRIOR[m0] * MASS_PRIOR[m1] * np.exp(grid[(g0, min(max(f0 + SHIFT[m0], 0), 2), a0,
                                                                                g1, min(max(f1 + SHIFT[m1], 0), 2), a1,
                                                                                *noise)])
                                for m0 in range(3) for m1 in range(3))
    joint = prior(shape) * likelihood
    np.testing.assert_allclose(result.posterior, joint / joint.sum(), rtol=1e-10, atol=1e-14)


def test_a_strong_light_agent_is_read_as_perhaps_a_weaker_one(mass_model):
    """Motion that only effective strengths (45, 20) explain: agent a is 45 at its mass or lighter (P 3/4), or 30
    and lighter (1/4); agent b is 20 at its mass or heavier (3/4), or 30 and heavier (1/4)."""
    shape = (2, 3, 3, 2, 3, 3, 4, 2, 2, 2, 2)
    grid = np.full(shape, -200.0)
    grid[:, 2, :, :, 0] = 0.0
    result = enumerate_model(mass_model.model, GridLikelihood(grid))
    strength_a = result.posterior.sum(axis=tuple(k for k in range(len(shape)) if k != 1))
    strength_b = result.posterior.sum(axis=tuple(k for k in range(len(shape)) if k != 4))
    np.testing.assert_allclose(strength_a, [0.0, 0.25, 0.75], atol=1e-12)
    np.testing.assert_allclose(strength_b, [0.75, 0.25, 0.0], atol=1e-12)
