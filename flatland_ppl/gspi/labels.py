"""What an observer reports, read off the hypothesis grid: each agent's goal labels (the paper's Figure 4: 12 in
its scene; G personal goals + help and hinder in general).

P(personal goal g) = P(g_i = g, alpha_i = 0), P(help) = P(alpha_i > 0), P(hinder) = P(alpha_i < 0), from a
posterior over (g_i, f_i, alpha_i, g_j, f_j, alpha_j). Online SMC reports it after every step; the results
wing builds the whole summary on it (``flatland_ppl.results.summary``).
"""

from __future__ import annotations

import numpy as np


def core_posterior(post: np.ndarray) -> np.ndarray:
    """The (G, F, K, G, F, K) marginal of a posterior whose trailing axes (after the six) are noise levels."""
    post = np.asarray(post)
    return post.sum(axis=tuple(range(6, post.ndim))) if post.ndim > 6 else post


def label_probs(post: np.ndarray, alphas) -> tuple[np.ndarray, np.ndarray]:
    """(m, G + 2) goal-label probabilities and (m,) their entropies in bits, from a (G, F, K, G, F, K) posterior
    (trailing noise axes, if any, are summed out)."""
    post = core_posterior(post)
    alphas = np.asarray(alphas)
    out = []
    for agent_axes in ((0, 2), (3, 5)):
        other = tuple(a for a in range(6) if a not in agent_axes)
        ga = post.sum(axis=other)  # (G, K)
        personal = ga[:, alphas == 0].sum(axis=1)
        out.append(np.concatenate([personal, [ga[:, alphas > 0].sum(), ga[:, alphas < 0].sum()]]))
    probs = np.array(out)
    p = np.clip(probs, 1e-300, 1)
    return probs, -(probs * np.log2(p)).sum(axis=1)


__all__ = ["core_posterior", "label_probs"]
