"""Pareto k with draws of zero weight among ordinary ones: the zero weights stay out of the tail, so the k is the
ordinary draws' (finite, small), not a tail made of them."""

import numpy as np

from flatland_ppl.inference.importance import pareto_k


def test_zero_weights_never_reach_the_tail():
    rng = np.random.default_rng(1)
    ordinary = rng.normal(scale=0.1, size=2000)
    with_zeros = np.concatenate([ordinary, np.full(10, -np.inf)])
    k = pareto_k(with_zeros)
    assert -np.inf < k < 0.5
    assert abs(k - pareto_k(ordinary)) < 0.05
