"""Generators seeded in a batch are numpy's ``default_rng(SeedSequence(entropy))``, bit for bit."""

import numpy as np
import pytest

from flatland_ppl.gspi.seeding import SeededGenerators, pcg64_states


def numpy_state(entropy):
    state = np.random.PCG64(np.random.SeedSequence(entropy)).state["state"]
    return state["state"], state["inc"]


@pytest.mark.parametrize("length", [1, 3, 4, 5, 8])
def test_batch_seeding_is_numpys_seed_sequence_and_pcg64(length):
    rng = np.random.default_rng(length)
    rows = rng.integers(0, 2**32, size=(40, length)).tolist() + [[0] * length, [2**32 - 1] * length]
    assert pcg64_states(rows) == [numpy_state(r) for r in rows]


def test_values_beyond_32_bits_are_seeded_by_numpy_in_place():
    rows = [[5, 1, 2], [2**40, 1, 2], [3, 2**33 + 7, 0], [6, 1, 2]]
    assert pcg64_states(rows) == [numpy_state(r) for r in rows]
    assert pcg64_states([]) == []
    with pytest.raises(ValueError, match="one length"):
        pcg64_states([[1, 2], [1]])


def test_the_reused_generator_draws_what_a_fresh_one_draws():
    generators = SeededGenerators()
    for entropy in ([7, 3, 1, 2, 5], [0, 99, 1, 0, 25], [2026]):
        rng = generators.seeded(pcg64_states([entropy])[0])
        fresh = np.random.default_rng(np.random.SeedSequence(entropy))
        assert rng.random(7).tolist() == fresh.random(7).tolist()
        assert rng.integers(0, 1000, 5).tolist() == fresh.integers(0, 1000, 5).tolist()
        assert rng.bit_generator.state == fresh.bit_generator.state
