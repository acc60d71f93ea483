"""The files of a GSPI result folder (``flatland infer --out``): the DataTree, summary.json and the figures.

- ``posterior.nc``: the ArviZ DataTree (``flatland_ppl.results.datatree``);
- ``summary.json``: schema ``flatland-gspi-summary/1`` (``flatland_ppl.results.summary.to_json``), plus the
  stimulus, its ground truth, the observer and the search budget the result was computed with, and what
  the method adds (SMC diagnostics, the offline exact answer, continuous strengths);
- ``posterior.png`` (goal labels, relationship, strength) and ``timeline.png`` (the goal posterior over
  time under key frames of the video), for every method; ``arviz_posterior.png`` (``arviz_plots.plot_forest``
  of the labelled draws: one row per goal label and relationship, at its probability) for enumeration;
  ``smc_diagnostics.png`` for SMC; ``strength.png`` for continuous strengths.
Every file is written atomically (a reader sees the old file or the whole new one).
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import NamedTuple

import numpy as np

from flatland_ppl.gspi.continuous import ContinuousRun
from flatland_ppl.gspi.online import OnlineRun
from flatland_ppl.gspi.prepare import Prepared
from flatland_ppl.gspi.run import ExactRun
from flatland_ppl.physics.files import atomic_open
from flatland_ppl.physics.stimulus import Stimulus
from flatland_ppl.results.datatree import from_exact, from_online, from_particles
from flatland_ppl.results.particles import ContinuousSummary, to_json_continuous
from flatland_ppl.results.plots import (
    plot_online_timeline,
    plot_posterior,
    plot_smc_diagnostics,
    plot_strength_posterior,
    plot_timeline,
)
from flatland_ppl.results.summary import RELATIONS, GSPISummary, to_json


def write_summary(out: Path, payload: dict) -> None:
    """summary.json, written atomically."""
    with atomic_open(Path(out) / "summary.json", "w", encoding="utf-8") as fh:
        json.dump(payload, fh, indent=1)


def _payload(summary_json: dict, prepared: Prepared, *, stimulus_path, ground_truth) -> dict:
    import hashlib

    digest = None
    if stimulus_path and Path(stimulus_path).is_file():
        digest = hashlib.sha256(Path(stimulus_path).read_bytes()).hexdigest()
    return {**summary_json, "stimulus": str(stimulus_path) if stimulus_path else None, "stimulus_sha256": digest,
            "ground_truth": ground_truth, "model_file": Path(prepared.model.path).name,
            "observer": prepared.observer.to_dict(), "budget": prepared.budget.to_dict()}


def _write_netcdf(dt, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    dt.to_netcdf(tmp)
    tmp.replace(path)


def plot_judgement(summary: GSPISummary, scene, frames, out: Path, *, truth, fps: float, duration: float,
                   timeline=None, **timeline_kw) -> None:
    """posterior.png and timeline.png (the goal posterior over time under key frames of the video);
    ``timeline`` draws the latter instead of ``plots.plot_timeline`` (e.g. ``plot_online_timeline``)."""
    from flatland_ppl.physics.render import default_keyframe_indices, render_frames

    colours = [scene.entities[a].colour for a in scene.agent_indices]
    plot_posterior(summary, out / "posterior.png", truth=truth, colours=colours)
    indices = default_keyframe_indices(len(frames.positions), count=6)
    images = render_frames(scene, frames, fps=fps, size=160, trails=1.0, time_bar=False, frame_indices=indices,
                           labels=False)
    draw = timeline or plot_timeline
    draw(summary, out / "timeline.png", keyframes=images, keyframe_times=[(i + 1) / fps for i in indices],
         duration=duration, **timeline_kw)


def write_exact_outputs(stim: Stimulus, run: ExactRun, summary: GSPISummary, out: Path, *, draws: int, seed: int,
                        stimulus_path=None):
    """Write the folder of exact enumeration; returns (the DataTree, the names of the files written)."""
    import arviz_plots as azp
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    dt = from_exact(run, summary, draws=draws, seed=seed, stimulus=stim, relative_to=out)
    _write_netcdf(dt, out / "posterior.nc")
    write_summary(out, _payload(to_json(summary), run.prepared, stimulus_path=stimulus_path,
                                ground_truth=stim.ground_truth))
    plot_judgement(summary, stim.scene, stim.frames, out, truth=stim.ground_truth, fps=stim.fps, duration=stim.duration)
    labelled = [f"goal_{a}" for a in run.prepared.agent_names] + ["relationship"]
    with warnings.catch_warnings():  # arviz-plots 1.3 calls a deprecated xarray method
        warnings.simplefilter("ignore", FutureWarning)
        pc = azp.plot_forest(dt, var_names=labelled, combined=True, point_estimate="mean", backend="matplotlib",
                             visuals={"trunk": False, "twig": False})  # the point is the probability
    pc.savefig(out / "arviz_posterior.png")
    plt.close("all")
    return dt, ["posterior.nc", "summary.json", "posterior.png", "timeline.png", "arviz_posterior.png"]


def write_online_outputs(run: OnlineRun, summary: GSPISummary, out: Path, *, offline: GSPISummary | None,
                         exact_log_evidence, online_query_fraction: np.ndarray, stimulus_path=None,
                         offline_run: ExactRun | None = None, seed: int = 0):
    """Write the folder of online SMC; ``online_query_fraction`` is ``run.query_fraction`` before the tables
    were completed; ``offline_run`` the offline enumeration ``offline`` summarises (its per-step
    log-likelihoods fill the DataTree's ``log_likelihood``). Returns (the DataTree, the names of the files)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    dt = from_online(run, summary, offline_run, exact_log_evidence, seed=seed, relative_to=out,
                     offline_summary=offline)
    _write_netcdf(dt, out / "posterior.nc")
    smc, settings = run.smc, run.settings
    payload = to_json(summary)
    payload["method"] = "smc"
    payload["smc"] = {"n_particles": settings.particles, "ess_threshold": settings.ess_threshold,
                      "resampler": settings.resampler, "sweeps": settings.sweeps, "ess": np.asarray(smc.ess).tolist(),
                      "resampled_steps": int(np.asarray(smc.resampled).sum()),
                      "log_evidence": np.asarray(smc.log_evidence).tolist(),
                      "step_seconds": run.step_seconds.tolist(), "wall_seconds": run.wall_seconds,
                      "warmup_seconds": run.warmup_seconds,
                      "prune_margin": settings.prune_margin,
                      "online_query_fraction": float(np.mean(online_query_fraction)),
                      "alive_fraction": run.alive_fraction.tolist()}
    if offline is not None:
        payload["offline"] = {"log_evidence": offline.log_evidence,
                              "goal_probs": {n: offline.goal_label_probs[k].tolist()
                                             for k, n in enumerate(offline.agent_names)},
                              "relationship": dict(zip(RELATIONS, offline.relationship_probs.tolist()))}
    truth = run.stimulus.ground_truth
    write_summary(out, _payload(payload, run.prepared, stimulus_path=stimulus_path, ground_truth=truth))
    stim = run.stimulus
    pruned = settings.prune_margin is not None
    plot_judgement(summary, stim.scene, stim.frames, out, truth=truth, fps=stim.fps, duration=stim.duration,
                   timeline=lambda s, path, **kw: plot_online_timeline(s, offline, path, **kw),
                   ess=np.asarray(smc.ess), n_particles=settings.particles)
    plot_smc_diagnostics(summary.timeline_times, np.asarray(smc.ess), np.asarray(smc.resampled),
                         np.asarray(smc.log_evidence), out / "smc_diagnostics.png", n_particles=settings.particles,
                         exact_log_evidence=exact_log_evidence,
                         query_fraction=online_query_fraction if pruned else None,
                         alive_fraction=run.alive_fraction if pruned else None)
    return dt, ["posterior.nc", "summary.json", "posterior.png", "timeline.png", "smc_diagnostics.png"]


def write_continuous_outputs(stim: Stimulus, run: ContinuousRun, summary: ContinuousSummary, out: Path, *,
                             method: str, draws: int | None = None, seed: int, stimulus_path=None):
    """Write the folder of continuous strengths (importance sampling or SMC); returns (the DataTree, the names
    of the files written). The DataTree has as many draws as the weights' ESS (``draws`` is not used)."""
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    particles = run.particles
    dt = from_particles(run, summary, seed=seed, stimulus=stim, relative_to=out)
    _write_netcdf(dt, out / "posterior.nc")
    payload = to_json_continuous(summary)
    payload["method"] = method
    if particles.smc is not None:
        r = particles.smc
        payload["smc"] = {"n_particles": particles.n_particles, "ess": r.ess.tolist(),
                          "resampled_steps": int(r.resampled.sum()), "log_evidence": r.log_evidence.tolist(),
                          "acceptance": [None if np.isnan(a) else float(a) for a in r.acceptance],
                          "strength_mean": r.strength_mean.tolist()}
    write_summary(out, _payload(payload, run.prepared, stimulus_path=stimulus_path, ground_truth=stim.ground_truth))
    plot_judgement(summary, stim.scene, stim.frames, out, truth=stim.ground_truth, fps=stim.fps, duration=stim.duration)
    colours = [stim.scene.entities[a].colour for a in stim.scene.agent_indices]
    plot_strength_posterior(particles, out / "strength.png", truth=stim.ground_truth, colours=colours)
    names = ["posterior.nc", "summary.json", "posterior.png", "strength.png", "timeline.png"]
    if particles.smc is not None:
        r = particles.smc
        plot_smc_diagnostics(summary.timeline_times, r.ess, r.resampled, r.log_evidence, out / "smc_diagnostics.png",
                             n_particles=particles.n_particles)
        names.append("smc_diagnostics.png")
    plt.close("all")
    return dt, names


def readable_table(dt, *, min_probability: float = 0.01) -> str:
    """What ``flatland infer`` prints: the goal labels (probability per agent, those above ``min_probability``
    for either), the relationship, then ``az.summary`` of the numeric sites (forces, alphas, noise levels)."""
    import arviz as az

    post = dt["posterior"]
    agents = [v[len("goal_"):] for v in post.data_vars if v.startswith("goal_")]
    probs = {a: post[f"goal_{a}"].mean(("chain", "draw")).values for a in agents}
    labels = list(post["goal_label"].values)
    width = max(len(x) for x in labels + ["goal label"]) + 2
    lines = ["goal label".ljust(width) + "".join(f"{a:>10s}" for a in agents)]
    for k, label in enumerate(labels):
        if max(probs[a][k] for a in agents) >= min_probability:
            lines.append(label.ljust(width) + "".join(f"{probs[a][k]:10.3f}" for a in agents))
    rel = post["relationship"].mean(("chain", "draw")).values
    lines += ["", "relationship  " + "   ".join(f"{r} {p:.3f}" for r, p in zip(post["relation"].values, rel)), ""]
    numeric = [v for v in post.data_vars if not v.startswith("goal_") and v != "relationship"]
    lines.append(str(az.summary(dt, var_names=numeric, kind="stats")))
    return "\n".join(lines)


class Results(NamedTuple):
    """A result folder read back: the DataTree of ``posterior.nc`` and the contents of ``summary.json``."""

    tree: object  # xarray.DataTree
    summary: dict


def open_results(folder: str | Path) -> Results:
    """Read a result folder written by ``flatland infer`` (or the ``write_*_outputs`` functions)."""
    import xarray as xr

    from flatland_ppl.errors import FlatlandError

    folder = Path(folder)
    for name in ("posterior.nc", "summary.json"):
        if not (folder / name).is_file():
            raise FlatlandError(f"{folder}: not a GSPI result folder (no {name}; 'flatland infer --out' writes one)")
    try:
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise FlatlandError(f"{folder / 'summary.json'}: cannot be read ({err})") from None
    return Results(xr.open_datatree(folder / "posterior.nc"), summary)


__all__ = ["Results", "open_results", "plot_judgement", "readable_table", "write_continuous_outputs", "write_exact_outputs", "write_online_outputs",
           "write_summary"]
