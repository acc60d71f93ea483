"""The likelihood tables, and the generator behind the stimulus, bit for bit as the reference implementation
computed them when ``tests/data/make_tables_fixture.py`` wrote the fixture (issue #16: any faster inner loop must
leave every bit of them unchanged)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).resolve().parent.parent / "data"
SPEC = importlib.util.spec_from_file_location("make_tables_fixture", DATA / "make_tables_fixture.py")
fixture = importlib.util.module_from_spec(SPEC)
sys.modules["make_tables_fixture"] = fixture
SPEC.loader.exec_module(fixture)


@pytest.fixture(scope="module")
def recorded():
    from flatland_ppl.physics.stimulus import load_stimulus

    with np.load(fixture.TABLES) as data:
        return load_stimulus(fixture.STIMULUS), {k: data[k] for k in data.files}


# The one stated bound: ``distance`` sums squares with numpy's dot, which OpenBLAS computes with a kernel chosen for
# the CPU, so the order of the sum, and with it the last bit, differ between machines (on an AMD EPYC, 1,269 of its
# 12,960 entries were 1 ulp, at most 1.1e-16, from the fixture written on another machine). Everything the planner
# and the physics compute (every other table, every predicted state) stays bit for bit.
MACHINE_ROUNDED = {"distance": 1e-15}  # relative tolerance: a few ulps


def test_the_tables_are_bit_identical_to_the_fixture(recorded):
    stim, expected = recorded
    got = fixture.compute(stim)
    assert set(got) == set(expected)
    for name, arr in expected.items():
        assert got[name].dtype == arr.dtype and got[name].shape == arr.shape, name
        if name in MACHINE_ROUNDED:
            np.testing.assert_allclose(got[name], arr, rtol=MACHINE_ROUNDED[name], atol=0, err_msg=name)
        else:
            assert np.array_equal(got[name], arr, equal_nan=True), f"{name}: {np.sum(got[name] != arr)} entries differ"


def test_the_generator_reproduces_the_fixture_stimulus(recorded):
    from flatland_ppl.agents.generator import GeneratorConfig, generate_one

    stim, _ = recorded
    again = generate_one(fixture.INDEX, fixture.SEED, GeneratorConfig(**fixture.GENERATOR))
    for a, b in zip(again.frames, stim.frames):
        assert a.dtype == b.dtype and np.array_equal(a, b)
    assert np.array_equal(again.actions, stim.actions) and again.ground_truth == stim.ground_truth


@pytest.mark.parametrize("entities,agents", [(2, 2), (3, 2), (6, 2), (7, 2), (9, 2)])
def test_the_distances_of_many_states_are_those_of_one_state_at_a_time(entities, agents):
    """``state_distances`` (one pass over every prediction of a step) against ``state_distance`` (the one-state
    reference): bit for bit up to 7 entities (14 coordinates, where numpy's dot sums in order), within 2 ulps
    beyond."""
    from flatland_ppl.gspi.tables import state_distance, state_distances
    from flatland_ppl.physics import WorldState

    rng = np.random.default_rng(entities)
    k = 500

    def states(n):
        scale = rng.choice([1e-3, 1.0, 10.0], size=(n, 1, 1))
        return WorldState(rng.normal(size=(n, entities, 2)) * scale, rng.normal(size=(n, entities, 2)) * scale,
                          rng.normal(size=(n, entities)), rng.normal(size=(n, entities)),
                          rng.integers(-1, entities, size=(n, agents)))

    predicted, observed = states(k), WorldState(*(field[0] for field in states(1)))
    got = state_distances(predicted, observed, 0.1)
    one = np.array([state_distance(WorldState(*(field[i] for field in predicted)), observed, 0.1) for i in range(k)])
    assert got.shape == (k,) and (got != np.round(got)).any()  # real distances, not attachment counts alone
    if entities <= 7:
        assert np.array_equal(got, one)
    else:
        np.testing.assert_allclose(got, one, rtol=4.5e-16, atol=0)
