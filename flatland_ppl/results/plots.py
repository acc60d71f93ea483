"""Figures of a GSPI posterior: goal labels per agent, relationship, strength, the goal timeline under the
video's time axis (key frames above it), online SMC's diagnostics and continuous strengths.

Every function draws into a new figure, saves it and closes it; none chooses a matplotlib backend (the
command line picks Agg; a notebook keeps its own)."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from flatland_ppl.gspi.continuous import WeightedParticles
from flatland_ppl.results.summary import GSPISummary
from flatland_ppl.vocabulary import COMPARISONS, RELATIONS


def _truth_labels(truth: dict | None) -> list[str | None]:
    if not truth or "outcomes" not in truth:
        return [None, None]
    return list(truth["outcomes"].get("goal_labels", [None, None]))


def plot_posterior(summary: GSPISummary, path: Path, *, truth: dict | None = None, colours=None) -> Path:
    """One figure: goal-label posterior per agent, relationship, strength comparison (ground truth marked)."""
    m = len(summary.agent_names)
    fig, axes = plt.subplots(1, m + 2, figsize=(4.2 * m + 6, 4.2), gridspec_kw={"width_ratios": [3] * m + [1.4, 1.4]})
    true_goals = _truth_labels(truth)
    for k, name in enumerate(summary.agent_names):
        ax = axes[k]
        labels = summary.goal_labels[k]
        y = np.arange(len(labels))[::-1]
        colour = colours[k] if colours else "C0"
        ax.barh(y, summary.goal_label_probs[k], color=colour)
        ax.set_yticks(y, labels)
        ax.set_xlim(0, 1)
        ax.set_title(f"{name}: goal  (H = {summary.goal_entropy_bits[k]:.2f} bits)")
        ax.set_xlabel("posterior probability")
        if true_goals[k] in labels:
            j = labels.index(true_goals[k])
            ax.get_yticklabels()[j].set_fontweight("bold")
            ax.plot([summary.goal_label_probs[k, j]], [y[j]], marker="*", color="black", ms=12, ls="none",
                    label="ground truth")
            ax.legend(loc="best", fontsize=8)
    ax = axes[m]
    ax.bar(RELATIONS, summary.relationship_probs, color=["#999999", "#4daf4a", "#e41a1c"])
    ax.set_ylim(0, 1)
    ax.set_title(f"{summary.agent_names[0]}–{summary.agent_names[1]}")
    if truth and truth.get("relationship") in RELATIONS:
        ax.annotate("truth", (RELATIONS.index(truth["relationship"]), 1.0), ha="center", va="top", fontsize=8)
    ax.tick_params(axis="x", rotation=30)
    ax = axes[m + 1]
    words = [f"{summary.agent_names[0]}\n{c}" if c != "same" else "same" for c in COMPARISONS]
    ax.bar(words, summary.strength_comparison_probs, color="#377eb8")
    ax.set_ylim(0, 1)
    ax.set_title(f"strength\nE[f₀ − f₁] = {summary.strength_difference_mean:+.1f}", fontsize=10)
    ax.tick_params(axis="x", labelsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _draw_keyframes(fig, ax, keyframes, keyframe_times, end: float) -> None:
    """Key frames in evenly spaced slots of ``ax`` (x: seconds 0..end, y: 0..1), captioned with their time,
    each drawn at its own aspect ratio (a square room stays square). Call after the figure's layout is set."""
    fig.canvas.draw()
    box = ax.get_window_extent()
    px, py = box.width / end, box.height  # pixels per second, per unit of y
    slot = end / len(keyframes)
    for k, (img, tk) in enumerate(zip(keyframes, keyframe_times)):
        aspect = img.shape[1] / img.shape[0]
        h_px = min(0.86 * py, 0.92 * slot * px / aspect)
        w, h = h_px * aspect / px, h_px / py
        centre = (k + 0.5) * slot
        ax.imshow(img, extent=(centre - w / 2, centre + w / 2, 0.12, 0.12 + h), aspect="auto")
        ax.text(centre, 0.0, f"t = {tk:.1f} s", ha="center", va="bottom", fontsize=8)
    ax.set_xlim(0, end)
    ax.set_ylim(0, 1)


def plot_timeline(summary: GSPISummary, path: Path, *, keyframes: np.ndarray | None = None,
                  keyframe_times=None, duration: float | None = None) -> Path:
    """Filtered goal-label posterior over time per agent (stacked), under key frames of the video."""
    m = len(summary.agent_names)
    rows = m + (1 if keyframes is not None else 0)
    heights = ([1.6] if keyframes is not None else []) + [1.0] * m
    fig, axes = plt.subplots(rows, 1, figsize=(11, 1.0 + 2.0 * rows), gridspec_kw={"height_ratios": heights},
                             sharex=False)
    axes = np.atleast_1d(axes)
    t = summary.timeline_times
    end = duration or float(t[-1])
    if keyframes is not None:
        ax = axes[0]
        ax.set_xlim(0, end)
        ax.set_ylim(0, 1)
        ax.axis("off")
    cmap = plt.get_cmap("tab20")
    for k, name in enumerate(summary.agent_names):
        ax = axes[k + (1 if keyframes is not None else 0)]
        probs = summary.timeline_probs[:, k]
        top = np.argsort(probs[-1])[::-1][:5]
        others = probs[:, [i for i in range(probs.shape[1]) if i not in top]].sum(axis=1)
        stack = [probs[:, i] for i in top] + [others]
        names = [summary.goal_labels[k][i] for i in top] + ["other"]
        ax.stackplot(t, *stack, labels=names, colors=[cmap(i) for i in range(len(stack) - 1)] + ["#dddddd"],
                     step="post")
        ax.set_xlim(0, end)
        ax.set_ylim(0, 1)
        ax.set_ylabel(f"{name}\nP(goal | so far)")
        ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8)
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    if keyframes is not None:
        _draw_keyframes(fig, axes[0], keyframes, keyframe_times, end)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_online_timeline(online: GSPISummary, offline: GSPISummary | None, path: Path, *,
                         keyframes: np.ndarray | None = None, keyframe_times=None, duration: float | None = None,
                         ess: np.ndarray | None = None, n_particles: int | None = None) -> Path:
    """The goal posterior over time per agent: online SMC (solid) beside the offline exact answer (dashed),
    under key frames of the video, with the SMC's effective sample size at the bottom."""
    m = len(online.agent_names)
    extra = [1.6] if keyframes is not None else []
    heights = extra + [1.2] * m + ([0.7] if ess is not None else [])
    fig, axes = plt.subplots(len(heights), 1, figsize=(11, 1.0 + 1.9 * len(heights)),
                             gridspec_kw={"height_ratios": heights})
    axes = np.atleast_1d(axes)
    t = online.timeline_times
    end = duration or float(t[-1])
    row = 0
    if keyframes is not None:
        ax = axes[0]
        ax.set_xlim(0, end)
        ax.set_ylim(0, 1)
        ax.axis("off")
        row = 1
    for k, name in enumerate(online.agent_names):
        ax = axes[row + k]
        ref = offline if offline is not None else online
        score = ref.timeline_probs[:, k].max(axis=0) + online.timeline_probs[:, k].max(axis=0)
        for c, i in enumerate(np.argsort(score)[::-1][:4]):
            ax.step(t, online.timeline_probs[:, k, i], where="post", color=f"C{c}", lw=2,
                    label=f"{online.goal_labels[k][i]}")
            if offline is not None:
                ax.step(t, offline.timeline_probs[:, k, i], where="post", color=f"C{c}", lw=1.2, ls="--")
        ax.set_xlim(0, end)
        ax.set_ylim(-0.02, 1.02)
        ax.set_ylabel(f"{name}\nP(goal | so far)")
        handles, labels = ax.get_legend_handles_labels()
        if offline is not None:
            handles += [plt.Line2D([], [], color="k", lw=2), plt.Line2D([], [], color="k", lw=1.2, ls="--")]
            labels += ["online (SMC)", "offline (exact)"]
        ax.legend(handles, labels, loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8)
    if ess is not None:
        ax = axes[-1]
        ax.step(t, ess, where="post", color="k")
        if n_particles:
            ax.axhline(n_particles, color="grey", lw=0.8, ls=":")
            ax.set_ylim(0, n_particles * 1.05)
        ax.set_xlim(0, end)
        ax.set_ylabel("ESS")
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    if keyframes is not None:
        _draw_keyframes(fig, axes[0], keyframes, keyframe_times, end)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_smc_diagnostics(times: np.ndarray, ess: np.ndarray, resampled: np.ndarray, log_evidence: np.ndarray,
                         path: Path, *, n_particles: int, exact_log_evidence: np.ndarray | None = None,
                         query_fraction: np.ndarray | None = None, alive_fraction: np.ndarray | None = None) -> Path:
    """ESS after each step (resampling steps marked), the running log-evidence estimate (vs exact) and, with
    pruning, the share of hypotheses alive and of planner queries computed at each step."""
    pruning = query_fraction is not None
    fig, axes = plt.subplots(3 if pruning else 2, 1, figsize=(8, 7 if pruning else 5), sharex=True)
    a, b = axes[:2]
    a.step(times, ess, where="post", color="k")
    a.plot(times[resampled], ess[resampled], "v", color="C3", ms=4, label="resampled + Gibbs moves")
    a.axhline(n_particles, color="grey", lw=0.8, ls=":")
    a.set_ylim(0, n_particles * 1.05)
    a.set_ylabel("ESS")
    a.legend(fontsize=8)
    b.plot(times, log_evidence, color="k", label="SMC estimate")
    if exact_log_evidence is not None:
        b.plot(times, exact_log_evidence, color="C0", ls="--", label="exact (enumeration)")
    b.set_ylabel("log p(x$_{1:t}$)")
    b.legend(fontsize=8)
    if pruning:
        c = axes[2]
        c.step(times, 100 * np.asarray(query_fraction), where="post", color="C2", label="planner queries computed")
        if alive_fraction is not None:
            c.step(times, 100 * np.asarray(alive_fraction), where="post", color="C1", label="hypotheses alive")
        c.set_yscale("log")
        c.set_ylim(0.01, 150)
        c.set_ylabel("% (pruning)")
        c.legend(fontsize=8)
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _true_strengths(truth) -> list[float | None]:
    if truth is None:
        return [None, None]
    if isinstance(truth, dict):
        truth = truth.get("strengths")
        if truth is None:
            return [None, None]
    return [float(x) for x in truth]


def plot_strength_posterior(p: WeightedParticles, path, *, truth=None, colours=None, bins: int = 40):
    """Per agent the weighted histogram of its force (prior draws outlined, true value marked), and f_0 - f_1.

    ``truth`` is a stimulus's ground truth (``{"strengths": [f_0, f_1], ...}``) or the two forces."""
    lo, hi = p.strength_range
    true = _true_strengths(truth)
    names = p.agent_names
    w = p.weights
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    edges = np.geomspace(lo, hi, bins + 1)
    panels = [(p.strengths[:, k], edges, f"{names[k]}: strength", true[k],
               None if p.prior_strengths is None else p.prior_strengths[:, k], colours[k] if colours else f"C{k}")
              for k in range(2)]
    span = hi - lo
    diff_true = None if None in true else true[0] - true[1]
    prior_diff = None if p.prior_strengths is None else p.prior_strengths[:, 0] - p.prior_strengths[:, 1]
    panels.append((p.strengths[:, 0] - p.strengths[:, 1], np.linspace(-span, span, 2 * bins + 1),
                   f"{names[0]} − {names[1]}", diff_true, prior_diff, "C2"))
    for ax, (x, e, title, t, prior, colour) in zip(axes, panels):
        ax.hist(x, bins=e, weights=w, density=True, color=colour, alpha=0.75, label="posterior")
        if prior is not None:
            ax.hist(prior, bins=e, density=True, histtype="step", color="black", lw=1.2, label="prior")
        mean = float(w @ x)
        ax.axvline(mean, color=colour, ls="--", lw=1.2, label=f"mean {mean:.1f}")
        if t is not None:
            ax.axvline(t, color="black", lw=2, label=f"truth {t:g}")
        ax.set_title(title)
        ax.set_xlabel("force" if "strength" in title else "force difference")
        ax.set_yticks([])
        ax.legend(fontsize=7, loc="upper right")
    axes[0].set_ylabel("density")
    fig.suptitle(f"{p.method}: ESS {p.ess:.0f} / {p.n_particles}, Pareto k {p.pareto_k:.2f}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
