"""What GSPI reports per stimulus, from a posterior over the hypothesis grid (exact, or SMC particles).

- each agent's goal labels (the paper's Figure 4; 12 in its scene): P(personal goal g) = P(g_i = g, alpha_i = 0),
  P(help) = P(alpha_i > 0), P(hinder) = P(alpha_i < 0); and the entropy of that distribution;
- the relationship of the pair (Eq. 9) by the rule of ``flatland_ppl.vocabulary.pair_relationship``:
  adversarial if either agent hinders, else friendly if either helps, else neutral;
- the strength difference E[f_i - f_j] (Eq. 10) and P(stronger / same / weaker);
- the filtered goal-label posterior after every decision step: which goal each agent is seen to pursue
  over time (Eqs. 6-7, online form); and the log evidence;
- the posterior of the observer's latent noise levels (beta, the action temperature, the lapse), when the
  model file declares them;
- ties as ties: the most probable answers within ``vocabulary.TIE_TOLERANCE`` of each other are all named.

``summarise(run)`` reads any run of the GSPI wing (``ExactRun``, ``OnlineRun``); the continuous-strength
runs are summarised by ``flatland_ppl.results.particles``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flatland_ppl.gspi.labels import core_posterior, label_probs
from flatland_ppl.vocabulary import COMPARISONS, RELATIONS, pair_relationship, top_choices


@dataclass(frozen=True)
class GSPISummary:
    agent_names: tuple[str, ...]
    goal_labels: tuple[tuple[str, ...], ...]  # (m, L) per-agent labels (L = 12 in the paper's scene)
    goal_label_probs: np.ndarray  # (m, L)
    goal_entropy_bits: np.ndarray  # (m,)
    relationship_probs: np.ndarray  # (3,) RELATIONS
    strengths: tuple[float, ...]
    strength_probs: np.ndarray  # (m, F)
    strength_difference_mean: float  # E[f_0 - f_1]
    strength_comparison_probs: np.ndarray  # (3,) COMPARISONS, agent 0 vs agent 1
    log_evidence: float
    timeline_times: np.ndarray  # (T,) seconds at the end of each used decision step
    timeline_probs: np.ndarray  # (T, m, L) filtered goal-label posterior
    map_hypothesis: dict
    noise: tuple = ()  # ((site, levels, probabilities), ...) of the observer's latent noise levels


def summarise(run) -> GSPISummary:
    """The summary of a grid run of the GSPI wing: an ``ExactRun`` (``flatland_ppl.gspi.run``) or an online
    ``OnlineRun`` (``flatland_ppl.gspi.online``: the final particles, and the online timeline)."""
    from flatland_ppl.gspi.online import OnlineRun
    from flatland_ppl.gspi.run import ExactRun

    if isinstance(run, ExactRun):
        p = run.prepared
        return summarise_grid(run.log_joint, run.step_log_likelihoods, strengths=p.model.strengths,
                              alphas=p.model.alphas, agent_names=p.agent_names, goal_labels=p.goal_labels,
                              times=run.times, noise_grids=p.noise_grids,
                              masses=_masses(p.model), device_steps=run.noise_major_steps,
                              log_prior=None if run.log_likelihood is None else run.log_prior)
    if isinstance(run, OnlineRun):
        p = run.prepared
        posts = np.asarray(run.smc.posteriors)
        return summarise_posterior(posts[-1], log_evidence=float(run.smc.log_evidence[-1]),
                                   timeline_probs=np.array([label_probs(q, p.model.alphas)[0] for q in posts]),
                                   strengths=p.model.strengths, alphas=p.model.alphas, agent_names=p.agent_names,
                                   goal_labels=p.goal_labels, times=run.times, noise_grids=p.noise_grids)
    raise TypeError(f"summarise: expected an ExactRun or an OnlineRun, got {type(run).__name__} (continuous "
                    "strengths: flatland_ppl.results.particles.summarise_particles)")


def _masses(model) -> tuple | None:
    """(shifts, prior) of a model file's ``MASS_FACTORS``, or None (also for a stand-in without them)."""
    return (model.mass_shifts, model.mass_prior) if getattr(model, "mass_factors", ()) else None


def summarise_grid(joint_grid: np.ndarray, step_ll: np.ndarray, *, strengths, alphas, agent_names, goal_labels,
                   times: np.ndarray, noise_grids: dict | None = None, masses: tuple | None = None,
                   device_steps=None, log_prior: np.ndarray | None = None) -> GSPISummary:
    """Summaries from the log joint over (g_i, f_i, alpha_i, g_j, f_j, alpha_j, *noise levels) and the per-step
    log-likelihoods (T, ...); ``masses`` = (shifts, prior) when each agent's mass is summed out
    (``contraction.mass_marginal_grid``): the likelihood of the steps so far is then the mass mixture of their sum.
    ``device_steps``: the JAX array that ``step_ll`` views, if any (``_filtered_core_posteriors``); ``log_prior``:
    log p(H), if known (else the log joint less the steps' summed log-likelihood)."""
    log_ev = float(np.logaddexp.reduce(joint_grid.ravel()))
    # filtered posterior after each step: prior x the likelihood of the steps so far
    from flatland_ppl.gspi.contraction import log_prior_grid

    log_prior = log_prior_grid(joint_grid, step_ll, masses) if log_prior is None else log_prior
    if joint_grid.ndim > 6 or masses:  # the filtered posterior in JAX, noise axes summed out step by step
        filtered = _filtered_core_posteriors(log_prior, step_ll, masses, device_steps)
        timeline = [label_probs(p, alphas)[0] for p in filtered]
    else:
        cumulative = np.cumsum(step_ll, axis=0) + log_prior[None]
        timeline = [label_probs(np.exp(c - np.logaddexp.reduce(c.ravel())), alphas)[0] for c in cumulative]
    return summarise_posterior(np.exp(joint_grid - log_ev), log_evidence=log_ev, timeline_probs=np.array(timeline),
                               strengths=strengths, alphas=alphas, agent_names=agent_names, goal_labels=goal_labels,
                               times=times, noise_grids=noise_grids)


def _filtered_core_posteriors(log_prior: np.ndarray, step_ll: np.ndarray, masses: tuple | None = None,
                              device_steps=None) -> np.ndarray:
    """p(g_i, f_i, alpha_i, g_j, f_j, alpha_j | x_{1:t}) for every t, (T, G, F, K, G, F, K), from a grid with
    trailing noise axes (a scan over the steps: the full grid is never held once per step); with ``masses``
    (shifts, prior) the steps' summed likelihood is mixed over each agent's mass at every step.

    The steps are read noise-major, (noise levels, T, hypotheses), as the contraction makes them: ``step_ll``
    a view of that memory (``GSPILikelihood.host_step_log_likelihoods``) is read in place, and from
    ``device_steps``, the JAX array it views, without a copy to JAX; any other ``step_ll`` is copied once."""
    import jax
    import jax.numpy as jnp
    from jax.scipy.special import logsumexp

    from flatland_ppl.gspi.contraction import mass_marginal_grid, mass_mixture

    core_shape = log_prior.shape[:6]
    n_core, n_steps = int(np.prod(core_shape)), step_ll.shape[0]
    # the noise axes in memory order (largest stride first): then (noise, T, hypotheses) is the memory itself
    order = sorted(range(7, step_ll.ndim), key=lambda a: -step_ll.strides[a])
    major = np.transpose(step_ll, order + list(range(7)))
    if not major.flags.c_contiguous:
        order = list(range(7, step_ll.ndim))
        major = np.ascontiguousarray(np.transpose(step_ll, order + list(range(7))))
    prior_axes = [a - 1 for a in order]
    grid_shape = core_shape + tuple(log_prior.shape[a] for a in prior_axes)  # the grid with its noise axes so ordered
    prior = np.transpose(log_prior, list(range(6)) + prior_axes).reshape(n_core, -1)  # (hypotheses, noise)
    separate = _separate_noise_prior(log_prior) if masses else None
    if separate is not None:
        separate = (separate[0], np.transpose(separate[1], [a - 6 for a in prior_axes]))
    with jax.enable_x64(True):
        viewed = device_steps is not None and np.asarray(device_steps).ctypes.data == major.ctypes.data
        steps = device_steps if viewed else jnp.asarray(major)

        @jax.jit
        def core(prior, steps):
            steps = steps.reshape(-1, n_steps, n_core)  # (noise, T, hypotheses); in jit, as an eager reshape copies

            def at(t):
                return jax.lax.dynamic_index_in_dim(steps, t, axis=1, keepdims=False)  # (noise, hypotheses)

            def step(cumulative, t):  # cumulative: log prior + the steps so far, (noise, hypotheses)
                cumulative = cumulative + at(t)
                p = jnp.exp(cumulative - logsumexp(cumulative))
                return cumulative, p.sum(axis=0).reshape(core_shape)

            def in_logs(cumulative):  # the mass mixture in log space, on the whole grid
                joint = prior + mass_marginal_grid(cumulative.T.reshape(grid_shape), *masses).reshape(n_core, -1)
                return jnp.exp(joint - logsumexp(joint)).sum(axis=1).reshape(core_shape)

            def mass_step(cumulative, t):  # cumulative: the steps so far, at the tables' strength levels
                cumulative = cumulative + at(t)  # the mass mixture in linear space, scaled by the largest terms
                weights = jnp.exp(cumulative - cumulative.max())
                if separate is None:
                    mixed = mass_mixture(weights.T.reshape(grid_shape), *masses).reshape(n_core, -1)
                    p = (jnp.exp(prior - prior.max()) * mixed).sum(axis=1).reshape(core_shape)
                else:  # p(H, noise) = p(H) p(noise): the noise summed out first, the masses mixed on the core grid
                    core_prior, noise_prior = separate
                    summed = jnp.exp(noise_prior - noise_prior.max()).reshape(-1) @ weights
                    p = jnp.exp(core_prior - core_prior.max()) * mass_mixture(summed.reshape(core_shape), *masses)
                total = p.sum()  # 0 only when every allowed hypothesis is far below the largest term: then in logs
                return cumulative, jax.lax.cond(total > 1e-250, lambda: p / total, lambda: in_logs(cumulative))

            times = jnp.arange(n_steps)
            if masses:
                return jax.lax.scan(mass_step, jnp.zeros(steps.shape[::2], steps.dtype), times)[1]
            return jax.lax.scan(step, prior.T, times)[1]

        return np.asarray(core(jnp.asarray(prior), steps))


def _separate_noise_prior(log_prior: np.ndarray) -> tuple | None:
    """(log p(H), log p(noise)) when the log prior over (H, noise levels) is their sum up to a constant, else None."""
    noise_axes = tuple(range(6, log_prior.ndim))
    if not noise_axes:
        return None
    with np.errstate(divide="ignore", invalid="ignore"):
        core = np.logaddexp.reduce(log_prior, axis=noise_axes)
        noise = np.logaddexp.reduce(log_prior, axis=tuple(range(6)))
        total = np.logaddexp.reduce(core.ravel())
        rebuilt = core.reshape(core.shape + (1,) * len(noise_axes)) + noise - total
    finite = np.isfinite(log_prior)
    if not (np.array_equal(finite, np.isfinite(rebuilt)) and np.allclose(rebuilt[finite], log_prior[finite],
                                                                         rtol=0.0, atol=1e-9)):
        return None
    return core, noise


def summarise_posterior(post: np.ndarray, *, log_evidence: float, timeline_probs: np.ndarray, strengths, alphas,
                        agent_names, goal_labels, times: np.ndarray, noise_grids: dict | None = None) -> GSPISummary:
    """Summaries of a posterior grid (G, F, K, G, F, K, *noise levels) from any engine (enumeration, SMC
    particles); ``noise_grids`` names the trailing axes' levels ({site: levels}, in axis order)."""
    noise_grids = dict(noise_grids or {})
    full = np.asarray(post)
    if full.ndim != 6 + len(noise_grids):
        raise ValueError(f"summarise_posterior: a posterior of {full.ndim} axes for 6 sites and noise levels "
                         f"{sorted(noise_grids)}")
    noise = tuple((site, tuple(levels), tuple(float(x) for x in full.sum(
        axis=tuple(a for a in range(full.ndim) if a != 6 + k))))
        for k, (site, levels) in enumerate(noise_grids.items()))
    post = core_posterior(full)
    probs, entropy = label_probs(post, alphas)
    alphas_arr, f = np.asarray(alphas), np.asarray(strengths)
    rel = np.zeros(3)
    pa = post.sum(axis=(0, 1, 3, 4))  # (K_i, K_j)
    for ki, ai in enumerate(alphas_arr):
        for kj, aj in enumerate(alphas_arr):
            rel[RELATIONS.index(pair_relationship(ai, aj))] += pa[ki, kj]
    pf = post.sum(axis=(0, 2, 3, 5))  # (F_i, F_j)
    diff = f[:, None] - f[None, :]
    comparison = np.array([pf[diff > 0].sum(), pf[diff == 0].sum(), pf[diff < 0].sum()])
    best = np.unravel_index(int(np.argmax(post)), post.shape)

    def label(goal_index, alpha, agent):  # the 12-way label of an agent in the MAP cell
        return "help" if alpha > 0 else "hinder" if alpha < 0 else goal_labels[agent][goal_index]

    map_h = {"goal_labels": [label(best[0], alphas_arr[best[2]], 0), label(best[3], alphas_arr[best[5]], 1)],
             "personal_goals": [goal_labels[0][best[0]], goal_labels[1][best[3]]],
             "strengths": [float(f[best[1]]), float(f[best[4]])],
             "alphas": [float(alphas_arr[best[2]]), float(alphas_arr[best[5]])], "probability": float(post[best])}
    return GSPISummary(tuple(agent_names), tuple(tuple(g) for g in goal_labels), probs, entropy, rel, tuple(strengths),
                       np.stack([post.sum(axis=(0, 2, 3, 4, 5)), post.sum(axis=(0, 1, 2, 3, 5))]),
                       float((pf * diff).sum()), comparison, float(log_evidence), np.asarray(times),
                       np.asarray(timeline_probs), map_h, noise)


def most_probable(labels, probs) -> str:
    """The most probable answer, or "tie: a | b" when several are within ``TIE_TOLERANCE`` of each other."""
    top = top_choices(probs)
    return labels[top[0]] if len(top) == 1 else "tie: " + " | ".join(labels[k] for k in top)


def plain_language(s: GSPISummary) -> list[str]:
    """One line per finding, e.g. "orange: goal 'ball → blue' p = .81" (a tie names every tied answer)."""
    lines = []
    for k, name in enumerate(s.agent_names):
        top = top_choices(s.goal_label_probs[k])
        what = (f"goal '{s.goal_labels[k][top[0]]}'" if len(top) == 1 else
                "goal tied between " + " and ".join(f"'{s.goal_labels[k][j]}'" for j in top))
        lines.append(f"{name}: {what} p = {_p(s.goal_label_probs[k, top[0]])} "
                     f"(entropy {max(0.0, float(s.goal_entropy_bits[k])):.2f} bits)")
    top = top_choices(s.relationship_probs)
    lines.append(f"{s.agent_names[0]}–{s.agent_names[1]}: {' or '.join(RELATIONS[r] for r in top)}"
                 f"{' (tie)' if len(top) > 1 else ''} p = {_p(s.relationship_probs[top[0]])}")
    words = {0: f"{s.agent_names[0]} stronger", 1: "equally strong", 2: f"{s.agent_names[1]} stronger"}
    top = top_choices(s.strength_comparison_probs)
    lines.append(f"{' or '.join(words[c] for c in top)}{' (tie)' if len(top) > 1 else ''} "
                 f"p = {_p(s.strength_comparison_probs[top[0]])}; "
                 f"E[f_{s.agent_names[0]} - f_{s.agent_names[1]}] = {s.strength_difference_mean:+.1f}")
    for site, levels, probs in s.noise:
        mean = float(np.dot(levels, probs))
        best = int(np.argmax(probs))
        lines.append(f"observer: {site.replace('_', ' ')} {levels[best]:g} p = {_p(probs[best])} (mean {mean:.3g})")
    lines.append(f"log evidence = {s.log_evidence:.2f}")
    return lines


def _p(x: float) -> str:
    return f"{x:.2f}".lstrip("0") if x < 1 else "1.00"


def to_json(s: GSPISummary) -> dict:
    """The documented machine-readable form (summary.json)."""
    return {
        "schema": "flatland-gspi-summary/1",
        "log_evidence": s.log_evidence,
        "agents": {
            name: {
                "goal_probs": dict(zip(s.goal_labels[k], map(float, s.goal_label_probs[k]))),
                "map_goal": most_probable(s.goal_labels[k], s.goal_label_probs[k]),
                "goal_entropy_bits": float(s.goal_entropy_bits[k]),
                "strength_probs": {f"{f:g}": float(p) for f, p in zip(s.strengths, s.strength_probs[k])},
            } for k, name in enumerate(s.agent_names)
        },
        "relationship": dict(zip(RELATIONS, map(float, s.relationship_probs))),
        "map_relationship": most_probable(RELATIONS, s.relationship_probs),
        "strength": {"pair": list(s.agent_names), "expected_difference": s.strength_difference_mean,
                     **{f"p_{c}": float(p) for c, p in zip(COMPARISONS, s.strength_comparison_probs)}},
        "map_hypothesis": s.map_hypothesis,
        "observer_posterior": {site: {f"{level:g}": p for level, p in zip(levels, probs)}
                               for site, levels, probs in s.noise},
        "timeline": {"times": s.timeline_times.tolist(),
                     "labels": {name: list(s.goal_labels[k]) for k, name in enumerate(s.agent_names)},
                     "probs": {name: s.timeline_probs[:, k].tolist() for k, name in enumerate(s.agent_names)}},
    }
