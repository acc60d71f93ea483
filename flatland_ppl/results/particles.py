"""What GSPI reports from weighted particles over continuous strengths (importance sampling, SMC).

Each particle n is a pair of forces (f_i, f_j) with a log weight and, Rao–Blackwellised, the exact joint
over the discrete hypotheses given its forces, log p(x, f_n, g_i, alpha_i, g_j, alpha_j). Everything below
is a weighted average over particles of exact conditional answers:

- goal labels, their entropy and the relationship, as for the grid (``flatland_ppl.results.summary``), from
  p(g, alpha | x) = sum_n W_n p(g, alpha | x, f_n);
- strengths: each agent's posterior mean, sd and quantiles; E[f_i - f_j]; P(stronger / same / weaker) with
  "same" meaning |f_i - f_j| < ``same_tolerance`` (relative, default 10 %) times the pair's mean force;
  ``strength_probs`` is the mass nearest each lattice level (cells bounded by the geometric midpoints);
- the filtered goal-label posterior after each decision step; the log evidence, ESS and Pareto k.

The particles themselves (``WeightedParticles``) come from ``flatland_ppl.gspi.continuous.run_continuous``;
``flatland_ppl.results.datatree.from_particles`` turns them into an ArviZ DataTree.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from flatland_ppl.gspi.continuous import ContinuousRun, WeightedParticles
from flatland_ppl.gspi.labels import label_probs
from flatland_ppl.results.summary import GSPISummary, plain_language, to_json
from flatland_ppl.vocabulary import RELATIONS, pair_relationship

SAME_STRENGTH_TOLERANCE = 0.1  # "same strength": |f_i - f_j| < 10 % of the pair's mean force
QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)


@dataclass(frozen=True, kw_only=True)
class ContinuousSummary(GSPISummary):
    """A ``GSPISummary`` (``strengths`` = the lattice, ``strength_probs`` = mass nearest each level) plus the
    continuous strength posterior and the weights' diagnostics."""

    strength_mean: np.ndarray  # (m,)
    strength_sd: np.ndarray  # (m,)
    quantile_levels: tuple[float, ...]  # (Q,)
    strength_quantiles: np.ndarray  # (m, Q)
    difference_quantiles: np.ndarray  # (Q,) of f_0 - f_1
    same_tolerance: float  # relative tolerance of "same strength"
    n_particles: int
    ess: float
    pareto_k: float
    weight_warnings: tuple[str, ...]
    method: str


def weighted_quantiles(x: np.ndarray, w: np.ndarray, q: Sequence[float]) -> np.ndarray:
    """Quantiles of the weighted sample (x, w) (midpoint interpolation of the weighted CDF)."""
    order = np.argsort(x)
    x, w = x[order], w[order] / w.sum()
    cdf = np.cumsum(w) - 0.5 * w
    return np.interp(q, cdf, x)


def lattice_cells(lattice: Sequence[float], f: np.ndarray) -> np.ndarray:
    """Index of the lattice level nearest (in log f) to each force."""
    lat = np.asarray(lattice)
    edges = np.sqrt(lat[1:] * lat[:-1])
    return np.searchsorted(edges, f)


def summarise_particles(p: WeightedParticles, timeline_posterior: np.ndarray, *, lattice: Sequence[float], alphas,
                        goal_labels, times: np.ndarray, same_tolerance: float = SAME_STRENGTH_TOLERANCE,
                        quantiles: Sequence[float] = QUANTILES, agent_names=None) -> ContinuousSummary:
    """The summary of weighted particles; ``timeline_posterior`` is p(g, alpha | x_{1:t}), (T, G, K, G, K)."""
    names = tuple(agent_names or p.agent_names)
    post = p.posterior  # (G, K, G, K)
    def grid(x):  # the grid layout (G, F, K, G, F, K) of flatland_ppl.results.summary, with F = 1
        return x[:, None, :, :, None, :]

    probs, entropy = label_probs(grid(post), alphas)
    alphas_arr = np.asarray(alphas)
    rel = np.zeros(3)
    pa = post.sum(axis=(0, 2))  # (K_i, K_j)
    for ki, ai in enumerate(alphas_arr):
        for kj, aj in enumerate(alphas_arr):
            rel[RELATIONS.index(pair_relationship(ai, aj))] += pa[ki, kj]
    w, f = p.weights, p.strengths
    diff = f[:, 0] - f[:, 1]
    tol = same_tolerance * f.mean(axis=1)
    comparison = np.array([w[diff >= tol].sum(), w[np.abs(diff) < tol].sum(), w[diff <= -tol].sum()])
    cells = np.stack([np.bincount(lattice_cells(lattice, f[:, k]), weights=w, minlength=len(lattice))
                      for k in range(2)])
    mean = w @ f
    sd = np.sqrt(w @ (f - mean) ** 2)
    fq = np.stack([weighted_quantiles(f[:, k], w, quantiles) for k in range(2)])
    median = [float(weighted_quantiles(f[:, k], w, [0.5])[0]) for k in range(2)]
    timeline = np.array([label_probs(grid(pt), alphas)[0] for pt in timeline_posterior])
    best = np.unravel_index(int(np.argmax(post)), post.shape)

    def label(goal_index, alpha, agent):
        return "help" if alpha > 0 else "hinder" if alpha < 0 else goal_labels[agent][goal_index]

    map_h = {"goal_labels": [label(best[0], alphas_arr[best[1]], 0), label(best[2], alphas_arr[best[3]], 1)],
             "personal_goals": [goal_labels[0][best[0]], goal_labels[1][best[2]]],
             "strengths": median,  # the posterior medians (the discrete cell is the MAP)
             "alphas": [float(alphas_arr[best[1]]), float(alphas_arr[best[3]])], "probability": float(post[best])}
    return ContinuousSummary(
        names, tuple(tuple(g) for g in goal_labels), probs, entropy, rel, tuple(float(x) for x in lattice), cells,
        float(w @ diff), comparison, float(p.log_evidence), np.asarray(times), timeline, map_h,
        strength_mean=mean, strength_sd=sd, quantile_levels=tuple(quantiles), strength_quantiles=fq,
        difference_quantiles=weighted_quantiles(diff, w, quantiles), same_tolerance=same_tolerance,
        n_particles=p.n_particles, ess=float(p.ess), pareto_k=float(p.pareto_k), weight_warnings=tuple(p.warnings),
        method=p.method)


def summarise_continuous(run: ContinuousRun, *, same_tolerance: float = SAME_STRENGTH_TOLERANCE,
                         quantiles: Sequence[float] = QUANTILES) -> ContinuousSummary:
    """The summary of a ``ContinuousRun`` (``flatland_ppl.gspi.continuous.run_continuous``)."""
    p = run.prepared
    return summarise_particles(run.particles, run.timeline_posterior, lattice=run.lattice, alphas=p.model.alphas,
                               goal_labels=p.goal_labels, times=run.times, same_tolerance=same_tolerance,
                               quantiles=quantiles, agent_names=p.agent_names)


def plain_language_continuous(s: ContinuousSummary) -> list[str]:
    """``summary.plain_language`` plus each agent's strength estimate and the weights' diagnostics."""
    lines = plain_language(s)
    width = s.quantile_levels[-1] - s.quantile_levels[0]
    for k, name in enumerate(s.agent_names):
        lines.insert(-1, f"{name}: strength {s.strength_mean[k]:.1f} ± {s.strength_sd[k]:.1f} "
                         f"({width:.0%} interval {s.strength_quantiles[k, 0]:.1f}–{s.strength_quantiles[k, -1]:.1f})")
    lines.append(f"{s.method}: ESS {s.ess:.0f} of {s.n_particles} particles, Pareto k {s.pareto_k:.2f}"
                 + ("" if not s.weight_warnings else " — unreliable: " + "; ".join(s.weight_warnings)))
    return lines


def to_json_continuous(s: ContinuousSummary) -> dict:
    """``summary.to_json`` (schema flatland-gspi-summary/1; ``strength_probs`` keyed by lattice level)
    plus ``continuous_strengths`` and ``diagnostics``."""
    out = to_json(s)
    qs = [f"{q:g}" for q in s.quantile_levels]
    out["continuous_strengths"] = {
        "lattice": list(s.strengths), "same_tolerance": s.same_tolerance,
        "agents": {name: {"mean": float(s.strength_mean[k]), "sd": float(s.strength_sd[k]),
                          "quantiles": dict(zip(qs, map(float, s.strength_quantiles[k])))}
                   for k, name in enumerate(s.agent_names)},
        "difference_quantiles": dict(zip(qs, map(float, s.difference_quantiles))),
    }
    out["diagnostics"] = {"method": s.method, "n_particles": s.n_particles, "ess": s.ess,
                          "ess_fraction": s.ess / s.n_particles,
                          "pareto_k": s.pareto_k if np.isfinite(s.pareto_k) else None,
                          "warnings": list(s.weight_warnings)}
    return out


__all__ = ["ContinuousSummary", "QUANTILES", "SAME_STRENGTH_TOLERANCE", "lattice_cells", "plain_language_continuous",
           "summarise_continuous", "summarise_particles", "to_json_continuous", "weighted_quantiles"]
